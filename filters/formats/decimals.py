"""Plain decimal numbers ("-12.5", "0.000301", "7", "+.5") read from bytes with whole-array
numpy operations, the bits Python's float() gives.

Each number's digits make an exact integer mantissa m (below 2**53) that is divided by 10**k, k
the digits after the point (at most 22, so 10**k is an exact double): one IEEE division of two
exact values is correctly rounded, and so is float() (the classic fast path of decimal
conversion). The numbers are read one character column at a time across all of them (Horner's
m = 10 m + digit, the point passing m on), longest first, so each column's numbers are a prefix of
one array. Anything else (an exponent, too many digits, a stray sign or point, another character)
gives None and the caller reads the text its own way.
"""
from __future__ import annotations

import numpy as np

MAX_MANTISSA = 2.0**53  # integers below this are exact doubles (and so is each Horner step on the way)
MAX_WIDTH = 24  # bytes of one number at most, its sign aside: a longer one is the caller's
_POW10 = np.array([10.0**k for k in range(23)])  # 10**22 is the largest exact power of ten
_SPACE, _TAB, _LF, _CR, _PLUS, _MINUS, _POINT, _ZERO = b" \t\n\r+-.0"
_PLAIN = b"0123456789+-. \t\r\n"  # the only bytes the fast path reads
_TIMES = np.where(np.arange(256) == _POINT, 1.0, 10.0)  # Horner's factor per byte: the point keeps m
_ADD = np.where((np.arange(256) >= _ZERO) & (np.arange(256) < _ZERO + 10), np.arange(256) - _ZERO, 0).astype(np.float64)


def plain_decimals(data: bytes, lines: bool = False):
    """The numbers of `data` (separated by spaces, tabs, CRs and LFs) as float64, in order; with
    `lines`, also how many numbers each line break-separated line holds (blank lines count 0).
    None when any token is not a plain decimal within the fast path (see the module docstring)."""
    if data.translate(None, _PLAIN):
        return None  # another character (bytes.translate: one C pass)
    b = np.frombuffer(data, dtype=np.uint8)
    gap = b <= _SPACE
    begins = ~gap
    begins[1:] &= gap[:-1]
    starts = np.flatnonzero(begins)
    ends = np.flatnonzero(~gap & np.append(gap[1:], True)) + 1
    values = _values(b, begins, starts, ends) if len(starts) else np.zeros(0)
    if values is None or not lines:
        return values
    edges = np.searchsorted(starts, np.concatenate([[0], np.flatnonzero((b == _LF) | (b == _CR)), [len(b)]]))
    return values, np.diff(edges)


def _values(b: np.ndarray, begins: np.ndarray, starts: np.ndarray, ends: np.ndarray) -> np.ndarray | None:
    """The values of the numbers at bytes starts[t]:ends[t]; None outside the fast path."""
    lead = b[starts]
    signed = (lead == _MINUS) | (lead == _PLUS)
    is_point = b == _POINT
    if np.count_nonzero((b == _MINUS) | (b == _PLUS)) != np.count_nonzero(signed):
        return None  # a sign inside a number
    first = starts + signed
    width = ends - first
    if width.min() < 1 or width.max() > MAX_WIDTH:
        return None
    order = np.argsort((MAX_WIDTH - width).astype(np.uint8), kind="stable")  # longest first (a radix sort)
    at, longest = first[order], np.bincount(width, minlength=MAX_WIDTH + 1)[::-1].cumsum()[::-1]
    mantissa, point = np.zeros(len(at)), np.full(len(at), -1, dtype=np.int64)
    for c in range(int(width.max())):
        n = longest[c + 1]  # the numbers with more than c bytes
        ch = np.take(b, at[:n] + c)
        mantissa[:n] = mantissa[:n] * _TIMES[ch] + _ADD[ch]
        np.copyto(point[:n], c, where=ch == _POINT)
    if np.count_nonzero(point >= 0) != np.count_nonzero(is_point) or mantissa.max() >= MAX_MANTISSA:
        return None  # two points in one number, or too many digits
    scale = np.where(point >= 0, width[order] - 1 - point, 0)  # digits after the point
    if scale.max() >= len(_POW10) or np.any(width[order] == (point >= 0)):
        return None  # a lone point
    values = np.empty(len(at))
    values[order] = mantissa / _POW10[scale]
    np.negative(values, out=values, where=lead == _MINUS)
    return values
