"""The dask side of a batch: a local cluster or a remote scheduler, and the loop that keeps one
scan per worker thread in flight with timeouts, crash attribution and Ctrl-C."""
from __future__ import annotations

import contextlib
import logging
import time
from collections import deque
from typing import Callable

from lazyrig.batch.progress import Progress
from lazyrig.batch.scan import START_TOPIC, ScanJob, ScanResult, one_line, scan_task
from lazyrig.errors import InputError

CRASH_REASON = ("worker process died on every try at this scan (e.g. a segfault reading the file, "
                "or out of memory)")
POLL_S = 0.05  # main-loop tick: results, timeouts, progress and Ctrl-C are all seen within this
LOCAL_ALLOWED_FAILURES = 1  # local cluster: a scan that killed a worker is re-run once, elsewhere
RESTART_TIMEOUT_S = 30.0  # restarting the worker of a timed-out scan
CLOSE_TIMEOUT_S = 1.0  # closing the local cluster; Ctrl-C must stop within a second
GRACEFUL_CLOSE_S = 20.0  # closing it after a finished batch (idle workers close in about a second)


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
