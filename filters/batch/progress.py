"""The progress of a batch on a terminal (tqdm): done/total, statuses, rate, ETA, scans running."""
from __future__ import annotations

import sys
from pathlib import Path

from lazyrig.batch.scan import STATUSES, ScanResult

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
