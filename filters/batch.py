"""Batch runs over folders of scans on a dask.distributed cluster: crash-proof, resumable, with a
deterministic summary.

Every mesh under SCANS_DIR (recursively: .obj .ply .stl .off .glb .gltf) is rigged with the
motion (`lazyrig.rig.rig_mesh`) or run through an .mlx script, each as one dask task. The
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
"""
from __future__ import annotations

import contextlib
import json
import logging
import multiprocessing
import os
import signal
import sys
import time
from collections import deque
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from lazyrig.atomic import write_text_atomic
from lazyrig.errors import InputError, LazyrigError, RefusedError

MESH_SUFFIXES = (".obj", ".ply", ".stl", ".off", ".glb", ".gltf")
STAMP_NAME = ".lazyrig_scan.json"
SUMMARY_SCHEMA = "lazyrig.batch/1"
STATUSES = ("ok", "refused", "failed")
PNG_NAME = "rig.png"
DEFAULT_TIMEOUT_S = 900.0  # a scan running this long is hung (pymeshlab on some corrupt files)
CRASH_REASON = ("worker process died on every try at this scan (e.g. a segfault reading the file, "
                "or out of memory)")
LOW_CONFIDENCE = 0.5  # a joint below this was placed on weak evidence (unmatched joints sit at 0.3)
POLL_S = 0.05  # main-loop tick: results, timeouts, progress and Ctrl-C are all seen within this
LOCAL_ALLOWED_FAILURES = 1  # local cluster: a scan that killed a worker is re-run once, elsewhere
RESTART_TIMEOUT_S = 30.0  # restarting the worker of a timed-out scan
CLOSE_TIMEOUT_S = 1.0  # closing the local cluster; Ctrl-C must stop within a second
GRACEFUL_CLOSE_S = 20.0  # closing it after a finished batch (idle workers close in about a second)
PR_SET_PDEATHSIG = 1  # Linux prctl option: a signal for this process when its parent dies
SCAN_CRASH_EXIT = 70  # exit status of a dask worker whose scan process died (EX_SOFTWARE)
START_TOPIC = "lazyrig-batch-start"  # worker -> client event: a scan started on this worker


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
    png: bool = True

    def settings(self) -> dict:
        """What the result depends on besides file contents (a change forces a re-run)."""
        return {"motion": self.motion, "amc": self.amc, "script": self.script, "formats": list(self.formats),
                "face_budget": self.face_budget, "png": self.png}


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
    confidence: dict | None = None  # {"mean", "min", "low"} over the report's joints
    unmatched: int | None = None  # joints the report lists as unmatched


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
              formats: tuple[str, ...] = ("glb",), face_budget: int = 50000, cache_dir: str | None = None,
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
    from lazyrig.fit.motion_anatomy import analyse_motion
    from lazyrig.formats.motion_io import read_motion

    loaded = read_motion(motion, amc)
    analyse_motion(loaded.motion.skeleton, loaded.motion, loaded.path)


# ----------------------------------------------------------------------------- one scan


def confidence_summary(report: dict) -> tuple[dict | None, int | None]:
    """({"mean", "min", "low"} of the joints' confidence, unmatched count) of a rig report."""
    conf = [float(j["confidence"]) for j in report.get("joints") or [] if isinstance(j.get("confidence"), (int, float))]
    unmatched = report.get("unmatched")
    count = len(unmatched) if isinstance(unmatched, list) else None
    if not conf:
        return None, count
    return {"mean": round(sum(conf) / len(conf), 4), "min": round(min(conf), 4),
            "low": sum(c < LOW_CONFIDENCE for c in conf)}, count


def run_scan(job: ScanJob) -> ScanResult:
    """Process one scan (in a worker); every expected failure becomes a status, never a raise."""
    t0 = time.perf_counter()
    out = Path(job.out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
        report_path = out / "report.json"
        if job.script:
            from lazyrig.meshlab.mlx import run_mlx_on_file

            _, saved = run_mlx_on_file(job.script, job.mesh, out, motion=job.motion, amc=job.amc)
            outputs = [str(Path(s)) for s in saved]
            outputs += [str(p) for p in sorted(out.iterdir()) if p.suffix.lower() in (".glb", ".gltf", ".fbx")]
        else:
            from lazyrig.rig import rig_mesh

            outputs = [str(out / f"{Path(job.mesh).stem}.{fmt}") for fmt in job.formats]
            png = str(out / PNG_NAME) if job.png else None
            rig_mesh(job.mesh, job.motion, amc=job.amc, outputs=tuple(outputs), report_path=str(report_path),
                     png_path=png, face_budget=job.face_budget, cache_dir=job.cache_dir)
            outputs += [png] if png else []
        root = Path(job.out_root).resolve()
        rel = lambda p: Path(p).resolve().relative_to(root).as_posix()  # noqa: E731
        report = rel(report_path) if report_path.is_file() else None
        conf, unmatched = confidence_summary(json.loads(report_path.read_text())) if report else (None, None)
        outs = sorted({rel(p) for p in outputs if Path(p).exists()})
        return ScanResult(job.rel, "ok", None, report, outs, seconds=time.perf_counter() - t0,
                          confidence=conf, unmatched=unmatched)
    except RefusedError as exc:
        return ScanResult(job.rel, "refused", one_line(exc.reason), seconds=time.perf_counter() - t0)
    except LazyrigError as exc:
        return ScanResult(job.rel, "failed", one_line(str(exc)), seconds=time.perf_counter() - t0)
    except MemoryError:
        return ScanResult(job.rel, "failed", "out of memory", seconds=time.perf_counter() - t0)
    except Exception as exc:  # one bad file never kills the batch
        return ScanResult(job.rel, "failed", one_line(f"internal error: {type(exc).__name__}: {exc}"),
                          seconds=time.perf_counter() - t0)


_SCAN_POOL: ProcessPoolExecutor | None = None  # per dask worker: the process its scans run in


def _scan_process_init() -> None:
    """Scan-process initializer: get SIGKILL when the dask worker dies (restart, Ctrl-C, kill),
    and import the rig now, so a scan's wall time is its own work."""
    with contextlib.suppress(Exception):
        import ctypes

        ctypes.CDLL(None).prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
    with contextlib.suppress(Exception):
        from lazyrig import rig  # noqa: F401


def _scan_pool(processes: int = 1) -> ProcessPoolExecutor:
    global _SCAN_POOL
    if _SCAN_POOL is None:
        # dask starts its worker processes as daemons, which multiprocessing forbids to have
        # children; the scan process dies with the worker anyway (_scan_process_init).
        multiprocessing.current_process()._config["daemon"] = False
        _SCAN_POOL = ProcessPoolExecutor(max_workers=max(1, processes), mp_context=multiprocessing.get_context("spawn"),
                                         initializer=_scan_process_init)
    return _SCAN_POOL


def _warm(runner: Callable) -> None:
    """Nothing: unpickling `runner` imports its module (start-up is not a scan's wall time)."""


def scan_task(runner: Callable, job: ScanJob) -> ScanResult:
    """The dask task: tell the client this scan starts here (its timeout clock), then run it on
    the main thread of this worker's scan process (pymeshlab corrupts the heap when run on a
    worker thread). A scan that kills that process takes this worker down with it, so the
    scheduler re-runs it elsewhere or, past its allowed failures, reports KilledWorker."""
    worker = None
    with contextlib.suppress(Exception):  # no worker context (called directly): just run
        from distributed import get_worker

        worker = get_worker()
    try:
        pool = _scan_pool(getattr(getattr(worker, "state", None), "nthreads", 1))  # one scan process per thread
        pool.submit(_warm, runner).result()  # the scan process is up and has imported the runner
        if worker is not None:
            worker.log_event(START_TOPIC, {"rel": job.rel, "worker": worker.address})
        return pool.submit(runner, job).result()
    except BrokenProcessPool:
        os._exit(SCAN_CRASH_EXIT)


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
        return ScanResult(job.rel, data["status"], data.get("reason"), data.get("report"), outputs, skipped=True,
                          seconds=float(data.get("seconds") or 0.0), confidence=data.get("confidence"),
                          unmatched=data.get("unmatched"))
    except (OSError, ValueError, TypeError, AttributeError):
        return None


def _write_stamp(job: ScanJob, result: ScanResult) -> None:
    Path(job.out_dir).mkdir(parents=True, exist_ok=True)
    data = {"scan": job.rel, "status": result.status, "reason": result.reason, "report": result.report,
            "outputs": result.outputs, "settings": job.settings(), "seconds": round(result.seconds, 2),
            "confidence": result.confidence, "unmatched": result.unmatched}
    write_text_atomic(_stamp_path(job), json.dumps(data, indent=1, sort_keys=True) + "\n")


# ----------------------------------------------------------------------------- progress


class Progress:
    """A tqdm bar on a terminal (done/total, ok/refused/failed, rate, ETA, the scans running
    now); silent when the stream is not a terminal or when quiet."""

    def __init__(self, total: int, stream=None, quiet: bool = False, initial: list[ScanResult] | None = None):
        self.total, self.done = total, 0
        self.counts = {s: 0 for s in STATUSES}
        self.skipped = 0
        self.running: list[str] = []
        self.stream = stream or sys.stderr
        tty = bool(getattr(self.stream, "isatty", lambda: False)())
        for r in initial or []:
            self._count(r)
        self.bar = None
        if tty and not quiet:
            from tqdm import tqdm

            self.bar = tqdm(total=total, initial=self.done, file=self.stream, unit="scan", dynamic_ncols=True,
                            smoothing=0.1, desc="batch")
            self._refresh()

    def _count(self, result: ScanResult) -> None:
        self.done += 1
        self.counts[result.status] += 1
        self.skipped += int(result.skipped)

    def postfix(self) -> str:
        """The bar's tail: counts so far and the scans running now."""
        text = f"ok {self.counts['ok']} refused {self.counts['refused']} failed {self.counts['failed']}"
        if self.running:
            names = ", ".join(Path(r).name for r in self.running[:3])
            more = f" +{len(self.running) - 3}" if len(self.running) > 3 else ""
            text += f" | running {names}{more}"
        return text

    def _refresh(self) -> None:
        if self.bar is not None:
            self.bar.set_postfix_str(self.postfix(), refresh=True)

    def update(self, result: ScanResult) -> None:
        self._count(result)
        if self.bar is not None:
            self.bar.update(1)
            self._refresh()

    def set_running(self, rels: list[str]) -> None:
        if rels != self.running:
            self.running = list(rels)
            self._refresh()

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


# ----------------------------------------------------------------------------- the engine


@contextlib.contextmanager
def dask_client(scheduler: str | None = None, workers: int = 1):
    """A dask Client on `scheduler`, or on a LocalCluster of `workers` one-thread worker
    processes (each restarted by its nanny when it dies)."""
    import dask
    from distributed import Client, LocalCluster

    if scheduler:
        try:
            client = Client(scheduler, timeout=30, set_as_default=False)
        except OSError as exc:
            raise InputError(scheduler, f"cannot reach the dask scheduler: {exc}") from None
        try:
            yield client
        finally:
            with contextlib.suppress(Exception):
                client.close(timeout=2)
        return
    with dask.config.set({"distributed.scheduler.allowed-failures": LOCAL_ALLOWED_FAILURES}):
        cluster = LocalCluster(n_workers=max(1, workers), threads_per_worker=1, processes=True,
                               dashboard_address=None, silence_logs=logging.CRITICAL, scheduler_port=0,
                               host="127.0.0.1", memory_limit=0,
                               scheduler_kwargs={"dashboard": False, "dashboard_address": "127.0.0.1:0"})
        client = Client(cluster, set_as_default=False)
    try:
        yield client
    except BaseException:
        _close_local(cluster, client, kill=True)
        raise
    _close_local(cluster, client, kill=False)


def _close_local(cluster, client, kill: bool) -> None:
    """Close a LocalCluster; on an interrupt or error kill its worker processes first, which
    stops running scans at once (a graceful close would wait for them)."""
    if kill:
        for nanny in list(getattr(cluster, "workers", {}).values()):
            with contextlib.suppress(Exception):
                nanny.process.process.kill()  # the worker process under the nanny
    wait_s = CLOSE_TIMEOUT_S if kill else GRACEFUL_CLOSE_S
    with contextlib.suppress(Exception):
        client.close(timeout=wait_s)
    with contextlib.suppress(Exception):
        cluster.close(timeout=wait_s)


def _result_of(fut, job: ScanJob) -> ScanResult:
    """A finished future's ScanResult; a task that killed too many workers is a failed scan."""
    from distributed import KilledWorker

    try:
        return fut.result()
    except KilledWorker:
        return ScanResult(job.rel, "failed", CRASH_REASON)
    except Exception as exc:  # a result that could not be sent back, say
        return ScanResult(job.rel, "failed", one_line(f"internal error: {type(exc).__name__}: {exc}"))


def _slots(client) -> int:
    """Scans to keep in flight: one per worker thread, so each submitted scan is running (exact
    timeouts, exact crash attribution) and a new one starts the moment one ends."""
    with contextlib.suppress(Exception):
        return max(1, sum(client.nthreads().values()))
    return 1


def run_on_cluster(client, jobs: list[ScanJob], runner: Callable, on_result: Callable,
                   timeout: float | None = None, progress: Progress | None = None) -> None:
    """Run every job on the client's cluster, calling on_result(job, result) as each ends."""
    started: dict[str, tuple[float, str]] = {}  # rel -> (monotonic start, worker address)

    def on_start(event) -> None:
        msg = event[1] if isinstance(event, tuple) else event
        started[msg["rel"]] = (time.monotonic(), msg["worker"])

    client.subscribe_topic(START_TOPIC, on_start)
    queue = deque(jobs)
    inflight: dict = {}  # future -> job
    try:
        while queue or inflight:
            if queue:
                room = _slots(client) - len(inflight)
                while queue and room > 0:
                    job = queue.popleft()
                    started.pop(job.rel, None)
                    inflight[client.submit(scan_task, runner, job, pure=False)] = job
                    room -= 1
            finished = [f for f in inflight if f.done()]
            for fut in finished:
                job = inflight.pop(fut)
                started.pop(job.rel, None)
                on_result(job, _result_of(fut, job))
            if timeout:
                now = time.monotonic()
                for fut, job in list(inflight.items()):
                    t_start, worker = started.get(job.rel, (now, ""))
                    if now - t_start > timeout:
                        inflight.pop(fut)
                        started.pop(job.rel, None)
                        fut.cancel()
                        with contextlib.suppress(Exception):  # a worker without a nanny stays busy
                            client.restart_workers([worker], timeout=RESTART_TIMEOUT_S, raise_for_error=False)
                        on_result(job, ScanResult(job.rel, "failed", f"timed out after {timeout:g} s"))
            if progress is not None:
                progress.set_running([j.rel for j in inflight.values() if j.rel in started])
            if not finished:
                time.sleep(POLL_S)
    finally:
        if inflight:  # interrupted: drop what is still running
            with contextlib.suppress(Exception):
                client.cancel(list(inflight), force=True)
        with contextlib.suppress(Exception):
            client.unsubscribe_topic(START_TOPIC)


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
              formats: tuple[str, ...] = ("glb",), face_budget: int = 50000, cache_dir: str | None = None,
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
        from lazyrig.meshlab.mlx import check_mlx, mlx_variables

        check_mlx(script, mlx_variables("scan.obj", str(out_dir), motion, amc))  # bad script: fail before any scan
    if motion:
        check_motion(motion, amc)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    job_list = plan_jobs(scans_dir, out, motion, amc, script, formats, face_budget, cache_dir, png)
    if not job_list:
        raise InputError(str(scans_dir), f"no meshes ({', '.join(MESH_SUFFIXES)}) found")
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
        _write_stamp(job, result)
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
            from lazyrig.report.html import write_review_page

            write_review_page(out)
    return summary


def batch_exit_code(summary: dict) -> int:
    """0 when every scan is ok, 1 when any was refused or failed."""
    c = summary["counts"]
    return 0 if c["refused"] == 0 and c["failed"] == 0 else 1

