"""numpy's ufunc buffer for the library's entry points: small, and the caller's size restored after.

A ufunc whose operands broadcast over short rows ((n, 1) against (n, k), a (3,) vector against
(n, 3) rows) or need a cast takes numpy's buffered loop, which copies every operand through
buffers of the buffer's size (numpy's default 8192 elements) even where the rows are a few
elements long. At a few hundred elements the operands are read in place: the same arithmetic on
the same elements, so the same bits (checked on every output: `tests/test_ufunc_buffer.py`,
report and GLB bytes on every body x motion). The size is a process-global numpy setting, so an
entry point sets it for its own call only (`in_small_buffers`): a library that runs inside other
programs never leaves it changed."""
from __future__ import annotations

import functools
from typing import Callable, TypeVar

import numpy as np

F = TypeVar("F", bound=Callable)

UFUNC_BUFFER = 512  # elements of numpy's ufunc buffer inside the rig's entry points (not tuning: the same bits for any value; session 19 measured it on one makehuman_base + pirouette `skin.gaussian.skin_vertices` call, its first user: 8192 132.2M, 4096 118.3M, 2048 108.4M, 1536 108.9M, 1024 109.1M, 512 108.7M, 256 109.1M, 128 110.8M instructions; 512: the flat region's middle). Session 20 (makehuman_base, pirouette re-match with a new skeleton): analyse + match + retarget 242.7 -> 240.2 M instructions a re-match at 512 against numpy's 8192; the walk rig's GLB 3.13 -> 2.88 ms CPU (best of 25, alternated)


def in_small_buffers(fn: F) -> F:
    """`fn` run with numpy's ufunc buffer at UFUNC_BUFFER elements, the caller's size restored after
    (also on an error); a nested call leaves it as its caller set it."""
    @functools.wraps(fn)
    def run(*args, **kwargs):
        old = np.setbufsize(UFUNC_BUFFER)
        try:
            return fn(*args, **kwargs)
        finally:
            np.setbufsize(old)
    return run  # type: ignore[return-value]
