"""Batch runs over folders of scans: parallel, crash-proof, resumable, with a deterministic summary.

Every mesh under SCANS_DIR (recursively: .obj .ply .stl .off .glb .gltf) is rigged with the
motion (`lazyrig.rig.rig_mesh`) or run through an .mlx script, each in a worker process.
Outputs mirror the relative path: scan `a/b/body.obj` writes into `OUT/a/b/body/` (the folder
is `body_obj` when two scans of one folder share a stem) its `report.json`, `body.glb` and a
stamp `.lazyrig_scan.json` recording the status. `OUT/summary.json` lists every scan
(path relative to SCANS_DIR, status ok|refused|failed, reason, report path relative to OUT)
and the counts; it holds no timings and no absolute output paths, so two runs of the same
inputs give the same bytes.

Resume: a scan whose stamp is newer than its inputs (mesh, motion, AMC, script), was made
with the same settings and whose outputs all exist is skipped and keeps its previous status.
A worker that dies (a segfault inside pymeshlab on a corrupt file) breaks the process pool;
the scans that were in flight are then re-run one at a time in fresh single-worker pools, so
the culprit is found and marked failed, and the batch goes on with the rest.
"""
from __future__ import annotations

import contextlib
import json
import os
import sys
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from .atomic import write_text_atomic
from .errors import InputError, LazyrigError, RefusedError

MESH_SUFFIXES = (".obj", ".ply", ".stl", ".off", ".glb", ".gltf")
STAMP_NAME = ".lazyrig_scan.json"
SUMMARY_SCHEMA = "lazyrig.batch/1"
STATUSES = ("ok", "refused", "failed")
DEFAULT_TIMEOUT_S = 900.0  # no scan finishing for this long = a hung worker (pymeshlab on some corrupt files)
CRASH_REASON = "worker process crashed while processing this scan (e.g. a segfault reading the file)"


@dataclass(frozen=True)
class ScanJob:
    """One scan to process and where its results go."""

    rel: str  # path relative to SCANS_DIR, posix
    mesh: str  # absolute mesh path
    out_dir: str  # absolute per-scan output folder
    out_rel: str  # per-scan output folder relative to OUT, posix
    out_root: str  # OUT, absolute
    motion: str
    amc: str | None
    script: str | None
    formats: tuple[str, ...]
    face_budget: int
    cache_dir: str | None

    def settings(self) -> dict:
        """What the result depends on besides file contents (a change forces a re-run)."""
        return {"motion": self.motion, "amc": self.amc, "script": self.script, "formats": list(self.formats),
                "face_budget": self.face_budget}


def one_line(text: str | None) -> str | None:
    """A reason on one line (pymeshlab's messages span several)."""
    return None if text is None else " ".join(str(text).split())


@dataclass
class ScanResult:
    rel: str
    status: str
    reason: str | None = None
    report: str | None = None  # relative to OUT
    outputs: list[str] = field(default_factory=list)  # relative to OUT
    skipped: bool = False
    seconds: float = 0.0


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
            if not name.startswith(".") and Path(name).suffix.lower() in MESH_SUFFIXES:
                found.append((here / name).relative_to(root))
    return sorted(found, key=lambda p: p.as_posix())


def plan_jobs(scans_dir, out_dir, motion: str, amc: str | None = None, script: str | None = None,
              formats: tuple[str, ...] = ("glb",), face_budget: int = 50000, cache_dir: str | None = None) -> list[ScanJob]:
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
                            str(Path(script).resolve()) if script else None, tuple(formats), int(face_budget), cache_dir))
    return jobs


# ----------------------------------------------------------------------------- one scan


def run_scan(job: ScanJob) -> ScanResult:
    """Process one scan (in a worker); every expected failure becomes a status, never a raise."""
    t0 = time.perf_counter()
    out = Path(job.out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
        report_path = out / "report.json"
        if job.script:
            from .meshlab.mlx import run_mlx_on_file

            _, saved = run_mlx_on_file(job.script, job.mesh, out, motion=job.motion, amc=job.amc)
            outputs = [str(Path(s)) for s in saved]
            outputs += [str(p) for p in sorted(out.iterdir()) if p.suffix.lower() in (".glb", ".gltf", ".fbx")]
        else:
            from .rig import rig_mesh

            outputs = [str(out / f"{Path(job.mesh).stem}.{fmt}") for fmt in job.formats]
            rig_mesh(job.mesh, job.motion, amc=job.amc, outputs=tuple(outputs), report_path=str(report_path),
                     face_budget=job.face_budget, cache_dir=job.cache_dir)
        root = Path(job.out_root).resolve()
        rel = lambda p: Path(p).resolve().relative_to(root).as_posix()  # noqa: E731
        report = rel(report_path) if report_path.is_file() else None
        outs = sorted({rel(p) for p in outputs if Path(p).exists()})
        return ScanResult(job.rel, "ok", None, report, outs, seconds=time.perf_counter() - t0)
    except RefusedError as exc:
        return ScanResult(job.rel, "refused", one_line(exc.reason), seconds=time.perf_counter() - t0)
    except LazyrigError as exc:
        return ScanResult(job.rel, "failed", one_line(str(exc)), seconds=time.perf_counter() - t0)
    except MemoryError:
        return ScanResult(job.rel, "failed", "out of memory", seconds=time.perf_counter() - t0)
    except Exception as exc:  # one bad file never kills the batch
        return ScanResult(job.rel, "failed", one_line(f"internal error: {type(exc).__name__}: {exc}"),
                          seconds=time.perf_counter() - t0)


# ----------------------------------------------------------------------------- resume


def _stamp_path(job: ScanJob) -> Path:
    return Path(job.out_dir) / STAMP_NAME


def _input_mtime(job: ScanJob) -> float:
    paths = [job.mesh, job.motion] + ([job.amc] if job.amc else []) + ([job.script] if job.script else [])
    return max(os.stat(p).st_mtime for p in paths if os.path.exists(p))


def previous_result(job: ScanJob, out_root: Path) -> ScanResult | None:
    """The stamped result of an earlier run when it is still valid, else None."""
    stamp = _stamp_path(job)
    try:
        data = json.loads(stamp.read_text())
        if data.get("settings") != job.settings() or stamp.stat().st_mtime <= _input_mtime(job):
            return None
        outputs = list(data.get("outputs") or [])
        if any(not (out_root / o).exists() for o in outputs):
            return None
        if data.get("report") and not (out_root / data["report"]).exists():
            return None
        if data.get("status") not in STATUSES:
            return None
        return ScanResult(job.rel, data["status"], data.get("reason"), data.get("report"), outputs, skipped=True)
    except (OSError, ValueError, TypeError, AttributeError):
        return None


def _write_stamp(job: ScanJob, result: ScanResult) -> None:
    Path(job.out_dir).mkdir(parents=True, exist_ok=True)
    data = {"scan": job.rel, "status": result.status, "reason": result.reason, "report": result.report,
            "outputs": result.outputs, "settings": job.settings()}
    write_text_atomic(_stamp_path(job), json.dumps(data, indent=1, sort_keys=True) + "\n")


# ----------------------------------------------------------------------------- progress


class Progress:
    """A text bar on a terminal, else one line per finished scan (stderr)."""

    def __init__(self, total: int, stream=None):
        self.total, self.done = total, 0
        self.counts = {s: 0 for s in STATUSES}
        self.skipped = 0
        self.stream = stream or sys.stderr
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())

    def update(self, result: ScanResult) -> None:
        self.done += 1
        self.counts[result.status] += 1
        self.skipped += int(result.skipped)
        tag = "skipped (" + result.status + ")" if result.skipped else result.status
        if self.tty:
            width = 30
            filled = int(width * self.done / max(self.total, 1))
            line = (f"\r[{'#' * filled}{'.' * (width - filled)}] {self.done}/{self.total} "
                    f"ok {self.counts['ok']} refused {self.counts['refused']} failed {self.counts['failed']}  "
                    f"{result.rel[-40:]:<40}")
            self.stream.write(line)
            if self.done == self.total:
                self.stream.write("\n")
        else:
            extra = f": {one_line(result.reason)}" if result.reason and not result.skipped else ""
            self.stream.write(f"[{self.done}/{self.total}] {tag} {result.rel} ({result.seconds:.1f} s){extra}\n")
        self.stream.flush()


# ----------------------------------------------------------------------------- the batch


def _kill_workers(pool: ProcessPoolExecutor) -> None:
    """Kill a pool's worker processes (a hung scan); its futures then fail as BrokenProcessPool."""
    for proc in list((getattr(pool, "_processes", None) or {}).values()):
        with contextlib.suppress(Exception):
            proc.kill()


def _run_pool(jobs: list[ScanJob], workers: int, runner: Callable, on_result: Callable,
              timeout: float | None = None) -> tuple[list[ScanJob], bool]:
    """Run `jobs` in a pool. Returns the jobs whose futures died with the pool (in order) and
    whether the pool was killed because no scan finished for `timeout` seconds."""
    broken: list[ScanJob] = []
    order = {j.rel: k for k, j in enumerate(jobs)}
    hung = False
    pool = ProcessPoolExecutor(max_workers=max(1, workers))
    try:
        futures = {pool.submit(runner, j): j for j in jobs}
        pending = set(futures)
        while pending:
            done, pending = wait(pending, timeout=timeout, return_when=FIRST_COMPLETED)
            if not done:  # nothing finished for `timeout` seconds: a worker hangs
                hung = True
                _kill_workers(pool)
                done, pending = wait(pending, timeout=60)
                for fut in pending:  # should not happen: the pool breaks at once
                    broken.append(futures[fut])
                pending = set()
            for fut in done:
                job = futures[fut]
                try:
                    on_result(job, fut.result())
                except BrokenProcessPool:
                    broken.append(job)
                except Exception as exc:  # a result that could not be pickled back, say
                    on_result(job, ScanResult(job.rel, "failed", one_line(f"internal error: {type(exc).__name__}: {exc}")))
    finally:
        pool.shutdown(wait=not hung, cancel_futures=True)
    return sorted(broken, key=lambda j: order[j.rel]), hung


def run_jobs(jobs: list[ScanJob], workers: int = 1, runner: Callable = run_scan,
             on_result: Callable | None = None, timeout: float | None = None) -> dict[str, ScanResult]:
    """Run every job, surviving worker crashes and hangs; {rel: ScanResult}."""
    results: dict[str, ScanResult] = {}

    def record(job: ScanJob, result: ScanResult) -> None:
        results[job.rel] = result
        if on_result:
            on_result(job, result)

    pending = list(jobs)
    while pending:
        broken, _ = _run_pool(pending, workers, runner, record, timeout)
        if not broken:
            break
        # The culprit was among the scans in flight, which are the first unfinished ones in
        # submission order: at most `workers` running plus one queued. Run those alone; one
        # that crashes (or hangs) alone is the culprit.
        suspects, pending = broken[: workers + 1], broken[workers + 1:]
        for job in suspects:
            again, hung = _run_pool([job], 1, runner, record, timeout)
            if again:
                reason = f"timed out: no result after {timeout:g} s" if hung else CRASH_REASON
                record(job, ScanResult(job.rel, "failed", reason))
    return results


def build_summary(jobs: list[ScanJob], results: dict[str, ScanResult], scans_dir: str, motion: str,
                  amc: str | None, script: str | None) -> dict:
    """The deterministic summary.json dict."""
    scans = []
    counts = {s: 0 for s in STATUSES}
    skipped = 0
    for job in jobs:
        r = results[job.rel]
        counts[r.status] += 1
        skipped += int(r.skipped)
        scans.append({"path": job.rel, "status": r.status, "reason": r.reason, "report": r.report,
                      "outputs": list(r.outputs), "skipped": r.skipped})
    return {
        "schema": SUMMARY_SCHEMA,
        "scans_dir": str(scans_dir),
        "motion": str(motion),
        "amc": None if amc is None else str(amc),
        "script": None if script is None else str(script),
        "counts": {**counts, "total": len(jobs), "skipped": skipped},
        "scans": scans,
    }


def run_batch(scans_dir, out_dir, motion: str, amc: str | None = None, script: str | None = None, jobs: int = 1,
              formats: tuple[str, ...] = ("glb",), face_budget: int = 50000, cache_dir: str | None = None,
              retry_failed: bool = False, runner: Callable = run_scan, progress_stream=None,
              timeout: float | None = DEFAULT_TIMEOUT_S) -> dict:
    """Process every scan under `scans_dir` into `out_dir`; returns the summary (also written)."""
    for label, path in (("motion", motion), ("amc", amc), ("script", script)):
        if path and not Path(path).is_file():
            raise InputError(str(path), f"{label} file not found")
    if script:
        from .meshlab.mlx import check_mlx, mlx_variables

        check_mlx(script, mlx_variables("scan.obj", str(out_dir), motion, amc))  # bad script: fail before any scan
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    job_list = plan_jobs(scans_dir, out, motion, amc, script, formats, face_budget, cache_dir)
    if not job_list:
        raise InputError(str(scans_dir), f"no meshes ({', '.join(MESH_SUFFIXES)}) found")
    progress = Progress(len(job_list), progress_stream)
    results: dict[str, ScanResult] = {}
    todo = []
    for job in job_list:
        prev = previous_result(job, out.resolve())
        if prev is not None and not (retry_failed and prev.status == "failed"):
            results[job.rel] = prev
            progress.update(prev)
        else:
            todo.append(job)

    def finished(job: ScanJob, result: ScanResult) -> None:
        _write_stamp(job, result)
        progress.update(result)

    results.update(run_jobs(todo, jobs, runner, finished, timeout))
    summary = build_summary(job_list, results, str(scans_dir), motion, amc, script)
    write_text_atomic(out / "summary.json", json.dumps(summary, indent=1, sort_keys=True) + "\n")
    return summary


def batch_exit_code(summary: dict) -> int:
    """0 when every scan is ok, 1 when any was refused or failed."""
    c = summary["counts"]
    return 0 if c["refused"] == 0 and c["failed"] == 0 else 1
