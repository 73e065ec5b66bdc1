"""The set bits of uint64 words: numpy's bitwise_count where it exists (numpy >= 2), else the SWAR
count (numpy 1.26, pyproject's floor, has none): the same integers either way."""
from __future__ import annotations

import numpy as np

# The SWAR bit count of a word: pairs, nibbles, bytes, then their sum.
_COUNT = (np.uint64(0x5555555555555555), np.uint64(0x3333333333333333), np.uint64(0x0F0F0F0F0F0F0F0F),
          np.uint64(0x0101010101010101))


def bit_count(x: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """The set bits of each uint64 of `x` (any shape), into `out` (any integer dtype) when given."""
    if hasattr(np, "bitwise_count"):
        return np.bitwise_count(x) if out is None else np.bitwise_count(x, out=out, casting="unsafe")
    got = swar_bit_count(x)
    if out is None:
        return got
    np.copyto(out, got, casting="unsafe")
    return out


def swar_bit_count(x: np.ndarray) -> np.ndarray:
    """The set bits of each uint64 by the SWAR steps (`_COUNT`), as uint64."""
    pairs, nibbles, bytes_, ones = _COUNT
    x = x - ((x >> np.uint64(1)) & pairs)
    x = (x & nibbles) + ((x >> np.uint64(2)) & nibbles)
    x = (x + (x >> np.uint64(4))) & bytes_
    return (x * ones) >> np.uint64(56)
