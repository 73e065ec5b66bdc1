"""Shared timing helper for the bench scripts (run as scripts, so this folder is on sys.path)."""
from __future__ import annotations

import time


def best_of(fn, runs: int = 3) -> tuple[float, object]:
    """Best wall time of `runs` calls of `fn`, and the last result."""
    best, result = float("inf"), None
    for _ in range(runs):
        t0 = time.perf_counter()
        result = fn()
        best = min(best, time.perf_counter() - t0)
    return best, result
