"""One scan of a batch: what to do (ScanJob), what came of it (ScanResult), running it (rig or
.mlx script), and the dask task that runs it in a process of its own beside the worker, so a
crash in pymeshlab takes down one worker, never the batch."""
from __future__ import annotations

import contextlib
import ctypes
import json
import multiprocessing
import os
import signal
import time
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from lazyrig.errors import LazyrigError, RefusedError
from lazyrig.fit.thresholds import FIT_THRESHOLDS
from lazyrig.formats.registry import extensions
from lazyrig.meshlab.mlx import run_mlx_on_file
from lazyrig.pipeline.rig import rig_mesh

STATUSES = ("ok", "refused", "failed")
PNG_NAME = "rig.png"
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
    """What came of one scan (its summary entry and stamp)."""

    rel: str
    status: str
    reason: str | None = None
    report: str | None = None  # relative to OUT
    outputs: list[str] = field(default_factory=list)  # relative to OUT
    skipped: bool = False
    seconds: float = 0.0
    confidence: dict | None = None  # {"mean", "min", "low"} over the report's joints
    unmatched: int | None = None  # joints the report lists as unmatched


def confidence_summary(report: dict) -> tuple[dict | None, int | None]:
    """({"mean", "min", "low"} of the joints' confidence, unmatched count) of a rig report."""
    conf = [float(j["confidence"]) for j in report.get("joints") or [] if isinstance(j.get("confidence"), (int, float))]
    unmatched = report.get("unmatched")
    count = len(unmatched) if isinstance(unmatched, list) else None
    if not conf:
        return None, count
    return {"mean": round(sum(conf) / len(conf), 4), "min": round(min(conf), 4),
            "low": sum(c < FIT_THRESHOLDS.low_confidence for c in conf)}, count


def run_scan(job: ScanJob) -> ScanResult:
    """Process one scan (in a worker); every expected failure becomes a status, never a raise."""
    t0 = time.perf_counter()
    out = Path(job.out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
        report_path = out / "report.json"
        if job.script:
            _, saved = run_mlx_on_file(job.script, job.mesh, out, motion=job.motion, amc=job.amc)
            outputs = [str(Path(s)) for s in saved]
            outputs += [str(p) for p in sorted(out.iterdir()) if p.suffix.lower() in extensions("rig")]
        else:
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
    """Scan-process initializer: get SIGKILL when the dask worker dies (restart, Ctrl-C, kill).
    Unpickling it imports this module and with it the rig, so a scan's wall time is its own work."""
    with contextlib.suppress(Exception):
        ctypes.CDLL(None).prctl(PR_SET_PDEATHSIG, signal.SIGKILL)


def _scan_pool(processes: int = 1) -> ProcessPoolExecutor:
    """This worker's scan process pool, started on first use."""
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
