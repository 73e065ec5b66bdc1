"""Batch runs over folders of scans on a dask.distributed cluster: crash-proof, resumable, with a
deterministic summary.

Every mesh under SCANS_DIR (recursively: every mesh extension of lazyrig.formats.registry) is rigged with the
motion (`lazyrig.pipeline.rig.rig_mesh`) or run through an .mlx script, each as one dask task. The
cluster is either a `LocalCluster` of `jobs` single-threaded worker processes started here, or
an existing scheduler (`scheduler="tcp://host:8786"`) whose workers see SCANS_DIR, the motion
and OUT at the same absolute paths (a shared file system). Both go through one code path.
Outputs mirror the relative path: scan `a/b/body.obj` writes into `OUT/a/b/body/` (the folder
is `body_obj` when two scans of one folder share a stem) its `report.json`, `body.glb`,
`rig.png` and a stamp `.lazyrig_scan.json` recording the status. `OUT/summary.json` lists every
scan (path relative to SCANS_DIR, status ok|refused|failed, reason, report path relative to OUT,
wall time, confidence summary, unmatched joint count) and the counts; apart from the per-scan
`seconds` it holds no timings and no absolute output paths, so two runs of the same inputs give
the same bytes timings aside.

Faults: a worker process that dies in a scan (a segfault inside pymeshlab, the OOM killer, a
lost machine) makes the scheduler re-run the scan on another worker; a scan that kills every
worker it touches (more than the scheduler's `allowed-failures`) is marked failed and the batch
goes on. A scan running longer than `timeout` seconds of its own wall time is cancelled, its
worker restarted, and the scan marked failed. Ctrl-C cancels the running scans at once and
writes the summary of what finished; the interrupted scans have no stamp, so a rerun does them.

Resume: a scan whose stamp is newer than its inputs (mesh, motion, AMC, script), was made
with the same settings and whose outputs all exist is skipped and keeps its previous status.
The parts: one scan (lazyrig.batch.scan), resume stamps (lazyrig.batch.resume), progress
(lazyrig.batch.progress), the dask loop (lazyrig.batch.cluster).
"""
from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Callable

from lazyrig.atomic import write_text_atomic
from lazyrig.batch.cluster import dask_client, run_on_cluster
from lazyrig.batch.progress import Progress
from lazyrig.batch.resume import previous_result, write_stamp
from lazyrig.batch.scan import STATUSES, ScanJob, ScanResult, run_scan
from lazyrig.errors import InputError
from lazyrig.fit.motion_anatomy import analyse_motion
from lazyrig.formats.motion_io import read_motion
from lazyrig.formats.registry import extensions, listing
from lazyrig.mesh import DEFAULT_FACE_BUDGET
from lazyrig.meshlab.mlx import check_mlx, mlx_variables
from lazyrig.report.html import write_review_page

SUMMARY_SCHEMA = "lazyrig.batch/1"
DEFAULT_TIMEOUT_S = 900.0  # a scan running this long is hung (pymeshlab on some corrupt files)


def find_scans(scans_dir: str | os.PathLike, exclude: str | os.PathLike | None = None) -> list[Path]:
    """Mesh files under `scans_dir` (recursive, sorted, hidden entries and `exclude` left out)."""
    root = Path(scans_dir)
    if not root.is_dir():
        raise InputError(str(root), "not a folder")
    skip = Path(exclude).resolve() if exclude else None
    found = []
    for dirpath, dirnames, filenames in os.walk(root, followlinks=True):
        here = Path(dirpath)
        dirnames[:] = sorted(d for d in dirnames if not d.startswith(".")
                             and (skip is None or (here / d).resolve() != skip))
        for name in sorted(filenames):
            if not name.startswith(".") and Path(name).suffix.lower() in extensions("mesh"):
                found.append((here / name).relative_to(root))
    return sorted(found, key=lambda p: p.as_posix())


def plan_jobs(scans_dir, out_dir, motion: str, amc: str | None = None, script: str | None = None,
              formats: tuple[str, ...] = ("glb",), face_budget: int = DEFAULT_FACE_BUDGET, cache_dir: str | None = None,
              png: bool = True) -> list[ScanJob]:
    """One ScanJob per mesh under `scans_dir`, output folders mirroring the relative paths."""
    root = Path(scans_dir)
    out = Path(out_dir).resolve()
    rels = find_scans(root, exclude=out)
    stems: dict[tuple[str, str], int] = {}
    for r in rels:
        key = (r.parent.as_posix(), r.stem)
        stems[key] = stems.get(key, 0) + 1
    jobs = []
    for r in rels:
        clash = stems[(r.parent.as_posix(), r.stem)] > 1
        name = f"{r.stem}_{r.suffix.lstrip('.').lower()}" if clash else r.stem
        out_rel = (r.parent / name).as_posix()
        jobs.append(ScanJob(r.as_posix(), str((root / r).resolve()), str(out / out_rel), out_rel, str(out),
                            str(Path(motion).resolve()), str(Path(amc).resolve()) if amc else None,
                            str(Path(script).resolve()) if script else None, tuple(formats), int(face_budget), cache_dir,
                            bool(png)))
    return jobs


def check_motion(motion: str, amc: str | None = None) -> None:
    """Read and analyse the motion once, up front: a bad motion is one error, not one per scan."""
    loaded = read_motion(motion, amc)
    analyse_motion(loaded.motion.skeleton, loaded.motion, loaded.path)


def build_summary(jobs: list[ScanJob], results: dict[str, ScanResult], scans_dir: str, motion: str,
                  amc: str | None, script: str | None, interrupted: bool = False) -> dict:
    """The summary.json dict: deterministic except each scan's `seconds`; scans an interrupted
    batch did not finish are left out (and counted as not_run)."""
    scans = []
    counts = {s: 0 for s in STATUSES}
    skipped = 0
    for job in jobs:
        r = results.get(job.rel)
        if r is None:
            continue
        counts[r.status] += 1
        skipped += int(r.skipped)
        scans.append({"path": job.rel, "status": r.status, "reason": r.reason, "report": r.report,
                      "outputs": list(r.outputs), "skipped": r.skipped, "seconds": round(r.seconds, 2),
                      "confidence": r.confidence, "unmatched": r.unmatched})
    return {
        "schema": SUMMARY_SCHEMA,
        "scans_dir": str(scans_dir),
        "motion": str(motion),
        "amc": None if amc is None else str(amc),
        "script": None if script is None else str(script),
        "counts": {**counts, "total": len(scans), "skipped": skipped, "not_run": len(jobs) - len(scans)},
        "interrupted": bool(interrupted),
        "scans": scans,
    }


def run_batch(scans_dir, out_dir, motion: str, amc: str | None = None, script: str | None = None, jobs: int = 1,
              formats: tuple[str, ...] = ("glb",), face_budget: int = DEFAULT_FACE_BUDGET, cache_dir: str | None = None,
              retry_failed: bool = False, runner: Callable = run_scan, progress_stream=None,
              timeout: float | None = DEFAULT_TIMEOUT_S, scheduler: str | None = None, quiet: bool = False,
              png: bool = True, html: bool = True) -> dict:
    """Process every scan under `scans_dir` into `out_dir` on a local or remote dask cluster;
    returns the summary (also written, with the review page index.html beside it). On Ctrl-C the
    summary of what finished is written, then KeyboardInterrupt propagates."""
    for label, path in (("motion", motion), ("amc", amc), ("script", script)):
        if path and not Path(path).is_file():
            raise InputError(str(path), f"{label} file not found")
    if script:
        check_mlx(script, mlx_variables("scan.obj", str(out_dir), motion, amc))  # bad script: fail before any scan
    if motion:
        check_motion(motion, amc)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    job_list = plan_jobs(scans_dir, out, motion, amc, script, formats, face_budget, cache_dir, png)
    if not job_list:
        raise InputError(str(scans_dir), f"no meshes ({listing('mesh')}) found")
    results: dict[str, ScanResult] = {}
    todo = []
    for job in job_list:
        prev = previous_result(job, out.resolve())
        if prev is not None and not (retry_failed and prev.status == "failed"):
            results[job.rel] = prev
        else:
            todo.append(job)
    progress = Progress(len(job_list), progress_stream, quiet, initial=list(results.values()))

    def finished(job: ScanJob, result: ScanResult) -> None:
        write_stamp(job, result)
        results[job.rel] = result
        progress.update(result)

    interrupted = False
    try:
        if todo:
            with dask_client(scheduler, jobs) as client:
                run_on_cluster(client, todo, runner, finished, timeout, progress)
    except BaseException:  # Ctrl-C, a lost scheduler: the summary says the batch did not finish
        interrupted = True
        raise
    finally:
        progress.close()
        summary = build_summary(job_list, results, str(scans_dir), motion, amc, script, interrupted)
        write_text_atomic(out / "summary.json", json.dumps(summary, indent=1, sort_keys=True) + "\n")
        if html and not interrupted:
            write_review_page(out)
    return summary


def batch_exit_code(summary: dict) -> int:
    """0 when every scan is ok, 1 when any was refused or failed."""
    c = summary["counts"]
    return 0 if c["refused"] == 0 and c["failed"] == 0 else 1
