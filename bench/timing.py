"""Shared timing helper for the bench scripts (run as scripts, so this folder is on sys.path)."""
from __future__ import annotations

import time
from pathlib import Path


def best_of(fn, runs: int = 3) -> tuple[float, object]:
    """Best wall time of `runs` calls of `fn`, and the last result."""
    best, result = float("inf"), None
    for _ in range(runs):
        t0 = time.perf_counter()
        result = fn()
        best = min(best, time.perf_counter() - t0)
    return best, result


BYTECODE_NOTE = "bytecode allowed: the package compiled once, PYTHONDONTWRITEBYTECODE unset, as in a user's install"


def bytecode_env(env: dict) -> dict:
    """`env` for timing whole `lazyrig` commands as users run them: the lazyrig package compiled
    once (compileall) and PYTHONDONTWRITEBYTECODE removed, so no run recompiles its modules."""
    import compileall

    import lazyrig
    import lazyrig.cli

    for package in (lazyrig, lazyrig.cli):
        compileall.compile_dir(str(Path(package.__file__).parent), quiet=1)
    return {k: v for k, v in env.items() if k != "PYTHONDONTWRITEBYTECODE"}
