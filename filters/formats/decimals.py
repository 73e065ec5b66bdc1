"""Plain decimal numbers ("-12.5", "0.000301", "7", "+.5") read from bytes with whole-array
numpy operations, the bits Python's float() gives.

Each number's digits make an exact integer mantissa m (below 2**53) that is divided by 10**k, k
the digits after the point (at most 22, so 10**k is an exact double): one IEEE division of two
exact values is correctly rounded, and so is float() (the classic fast path of decimal
conversion). A number of at most WORD bytes (nearly all) is read from the 8 bytes where it ends
as one 64-bit word: the bytes before it cleared, the digits after its point moved down one byte
onto the point (so the word holds 10 m, read as the same value: 10 m / 10**(k + 1) is the same
real number, rounded once), checked, then joined by three multiply-and-shift steps (the SWAR
digit parse), every number's word at once; its sign multiplies the mantissa (an exact sign
flip: -m / 10**k rounds as m / 10**k does, to the negated value). A longer one is read
one character column at a time across all of them (Horner's m = 10 m + digit, the point passing m
on), longest first, so each column's numbers are a prefix of one array. An exponent ("1.5e-014")
of at most EXPONENT_DIGITS digits is cut off and read apart: m * 10**(e - k) is then one IEEE
product or quotient of exact values (|e - k| at most 22: Clinger's fast path), float()'s bits again.
Anything else (too many digits, a stray sign or point, another character) gives None and the
caller reads the text its own way.
"""
from __future__ import annotations

import numpy as np

from lazyrig.bit_count import bit_count as _bit_count, swar_bit_count as _swar_bit_count  # (decimals' names: its tests swap them)

MAX_MANTISSA = 2.0**53  # integers below this are exact doubles (and so is each Horner step on the way)
MAX_WIDTH = 24  # bytes of one number at most, its sign aside: a longer one is the caller's
BLOCK_BYTES = 1 << 17  # bytes read at a time (about 17k numbers: 130 KB a temporary); not tuning (the values do not
# depend on it), only the per-block numpy calls: the CMU walk's read (2 MB, 264k numbers) costs 227.8 M instructions
# at 64 KB, 216.9 M at 96 KB, 214.0 M at 128 KB, 212.5 M at 192 KB, 216.9 M at 256 KB, 217.4 M at 512 KB, 213.0 M at
# 1 MB (callgrind, session 19; the larger blocks no cheaper, and their temporaries leave the cache)
WORD = 8  # bytes of a number read as one 64-bit word (`_word_values`); longer ones by columns (`_column_values`)
_POW10 = np.array([10.0**k for k in range(23)])  # 10**22 is the largest exact power of ten
_SPACE, _TAB, _LF, _CR, _PLUS, _MINUS, _POINT, _ZERO = b" \t\n\r+-.0"
_PLAIN = b"0123456789+-.eE \t\r\n"  # the only bytes the fast path reads
_LOWER_E, _UPPER_E = b"eE"
EXPONENT_DIGITS = 3  # digits of an exponent at most (beyond 22 + 17 the fast path is out of reach anyway)
_TIMES = np.where(np.arange(256) == _POINT, 1.0, 10.0)  # Horner's factor per byte: the point keeps m
_ADD = np.where((np.arange(256) >= _ZERO) & (np.arange(256) < _ZERO + 10), np.arange(256) - _ZERO, 0).astype(np.float64)
_HIGH = np.array([((1 << 64) - 1) ^ ((1 << (8 * (WORD - k))) - 1) for k in range(WORD + 1)], dtype=np.uint64)  # a word's k high bytes
_PAD = b" " * WORD
_ONE, _SEVEN, _EIGHT = np.uint64(1), np.uint64(7), np.uint64(8)
_SIGNED = ((np.arange(256) == _MINUS) | (np.arange(256) == _PLUS)).astype(np.int64)  # a sign's byte per lead byte
_SIGN = np.where(np.arange(256) == _MINUS, -1.0, 1.0)  # the mantissa's factor per lead byte
_EACH = {c: np.uint64(int(f"{c:02x}" * WORD, 16)) for c in (0x01, 0x10, 0x80, _POINT)}  # c in every byte
# The SWAR join of 8 digit bytes (first digit in the low byte): pairs, then quads, then the 8.
_JOIN = ((np.uint64(0x0F0F0F0F0F0F0F0F), np.uint64(10 * 256 + 1), np.uint64(8)),
         (np.uint64(0x00FF00FF00FF00FF), np.uint64(100 * 65536 + 1), np.uint64(16)),
         (np.uint64(0x0000FFFF0000FFFF), np.uint64(10000 * 2**32 + 1), np.uint64(32)))


def plain_decimals(data: bytes, lines: bool = False, start: int = 0):
    """The numbers of `data[start:]` (separated by spaces, tabs, CRs and LFs) as float64, in order;
    with `lines`, also how many numbers each line break-separated line holds (blank lines count 0).
    None when any token is not a plain decimal within the fast path (see the module docstring).
    Read BLOCK_BYTES (up to the next line break) at a time: the temporaries of a block stay in
    cache, where a whole file's would be mapped afresh. `start`: where a caller's text begins in
    `data` (a file's frames after its head), read in place: the same numbers as data[start:]'s."""
    if len(data.translate(None, _PLAIN)) != (len(data[:start].translate(None, _PLAIN)) if start else 0):
        return None  # another character (bytes.translate: one C pass; what it keeps comes in order, the head's first)
    parts = []
    view = memoryview(data)  # blocks as views: `_block_decimals` copies each once, padded
    while True:
        end = data.find(b"\n", start + BLOCK_BYTES) if len(data) - start > 2 * BLOCK_BYTES else -1
        part = _block_decimals(view[start:] if end < 0 else view[start:end], lines)
        if part is None:
            return None
        parts.append(part)
        if end < 0:
            break
        start = end + 1
    if len(parts) == 1:
        return parts[0]
    if not lines:
        return np.concatenate(parts)
    return np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts])


def _block_decimals(data: bytes | memoryview, lines: bool):
    """`plain_decimals` of one block (its bytes already checked)."""
    padded = b"".join((_PAD, data, b" "))  # a word's bytes before the first number (a word ends at each), a gap after
    # the last; one copy of a memoryview's block
    b = np.frombuffer(padded, dtype=np.uint8)
    gap = b[WORD - 1 :] <= _SPACE
    edges = np.flatnonzero(gap[:-1] != gap[1:])  # each number's first byte in `data`, then one past its last
    starts = edges[0::2]
    values = _values(padded, starts, edges[1::2]) if len(starts) else np.zeros(0)
    if values is None or not lines:
        return values
    text = b[WORD : len(data) + WORD]
    breaks = text == _LF
    if _CR in padded:
        breaks |= text == _CR
    at = np.searchsorted(starts, np.concatenate([[0], np.flatnonzero(breaks), [len(data)]]))
    return values, np.diff(at)


def _values(padded: bytes, starts: np.ndarray, ends: np.ndarray) -> np.ndarray | None:
    """The values of the numbers at data bytes starts[t]:ends[t] (`padded` = WORD spaces, the
    data, a space); None outside the fast path."""
    b = np.frombuffer(padded, dtype=np.uint8, offset=WORD)
    lead = b[starts]
    first = starts + np.take(_SIGNED, lead)  # its first byte after the sign
    power = None
    if b"e" in padded or b"E" in padded:
        split = _exponents(b, starts, ends)
        if split is None:
            return None
        ends, power = split
    width = ends - first
    if width.min() < 1 or width.max() > MAX_WIDTH:
        return None
    short = width <= WORD
    if short.all():
        digits = _word_digits(padded, ends, width, power is not None)
    else:
        parts = (_word_digits(padded, ends[short], width[short], power is not None),
                 _column_digits(b, first[~short], width[~short]))
        if parts[0] is None or parts[1] is None:
            return None
        digits = (np.empty(len(first)), np.empty(len(first), dtype=np.int64))
        for whole, a, c in zip(digits, *parts):
            whole[short], whole[~short] = a, c
    if digits is None:
        return None
    mantissa, scale = digits
    mantissa *= np.take(_SIGN, lead)  # the sign (exact): -m / 10**k is the negated m / 10**k
    return _scaled(mantissa, scale, power)


def _scaled(mantissa: np.ndarray, scale: np.ndarray, power: np.ndarray | None) -> np.ndarray | None:
    """mantissa * 10**(power - scale) by one IEEE operation of two exact values (a division by
    10**k, or with an exponent a product by it); None when |power - scale| exceeds 22."""
    if power is None:
        return mantissa / _POW10[scale]
    p = power - scale
    if np.abs(p).max() >= len(_POW10):
        return None
    return np.where(p >= 0, mantissa * _POW10[np.maximum(p, 0)], mantissa / _POW10[np.maximum(-p, 0)])


def _exponents(b: np.ndarray, starts: np.ndarray, ends: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """(each number's end with its exponent cut off, each number's exponent, 0 without one);
    None unless every 'e' or 'E' starts an exponent of 1..EXPONENT_DIGITS digits after an
    optional sign, at most one in a number."""
    at = np.flatnonzero((b == _LOWER_E) | (b == _UPPER_E))
    number = np.searchsorted(starts, at, side="right") - 1  # the number each one is in
    if np.any(number[1:] == number[:-1]):
        return None  # two in one number
    lead = b[at + 1]
    signed = (lead == _MINUS) | (lead == _PLUS)
    first, count = at + 1 + signed, ends[number] - (at + 1 + signed)
    if count.min() < 1 or count.max() > EXPONENT_DIGITS:
        return None
    value = np.zeros(len(at), dtype=np.int64)
    for c in range(int(count.max())):
        more = count > c
        ch = b[np.where(more, first + c, first)].astype(np.int64)
        if np.any(more & ((ch < _ZERO) | (ch > _ZERO + 9))):
            return None  # a point, a sign or another 'e' in the exponent
        value = np.where(more, value * 10 + ch - _ZERO, value)
    power = np.zeros(len(starts), dtype=np.int64)
    power[number] = np.where(lead == _MINUS, -value, value)
    cut = ends.copy()
    cut[number] = at
    return cut, power


def _word_digits(padded: bytes, ends: np.ndarray, width: np.ndarray,
                 least: bool = False) -> tuple[np.ndarray, np.ndarray] | None:
    """(mantissa, its scale) of the numbers of 1..WORD bytes (no sign, no exponent) ending before
    data bytes `ends`, each read from the word of the 8 bytes where it ends (its last byte the
    high one): the bytes before it cleared, the bytes after its point moved down one onto the
    point (the high byte then zero: the word holds 10 m, and the scale is k + 1 for the k digits
    after the point, 0 without a point), every byte checked a digit or a cleared one (a second
    point or a sign is not), then joined (`_JOIN`); None if any is not a plain decimal.
    `least` (a block with exponents, whose powers must stay within 10**22): (m, k) instead, the
    mantissa divided by 10 again where it was multiplied (exact: an integer's tenth)."""
    if len(ends) == 0:
        return np.zeros(0), np.zeros(0, dtype=np.int64)
    words = np.ndarray((len(padded) - WORD + 1,), dtype="<u8", buffer=padded, strides=(1,))
    x = words[ends]  # the word ending at data byte end - 1 starts at padded byte end (an index, not np.take:
    # take would first copy the whole strided view, 8 bytes per data byte)
    x &= np.take(_HIGH, width)
    t = np.bitwise_xor(x, _EACH[_POINT])  # a zero byte where x holds a point
    keep = np.subtract(t, _EACH[0x01])
    np.invert(t, out=t)
    keep &= t
    keep &= _EACH[0x80]  # its lowest set bit (bit 8 p + 7) marks the first zero byte p
    np.negative(keep, out=t)  # (two's complement: the lowest set bit alone survives the and)
    keep &= t
    keep >>= _SEVEN
    keep -= _ONE  # the p bytes below the point (all of them without one)
    np.right_shift(x, _EIGHT, out=t)  # x with the bytes at and above the point from t: t ^ ((x ^ t) & keep)
    x ^= t
    x &= keep
    x ^= t
    np.right_shift(x, _ONE, out=t)
    t ^= x
    t &= _EACH[0x10]
    if t.any() or not x.all():
        return None  # a byte 0x2_ (bit 5 without bit 4: a point or a sign), or no digit at all (a lone point)
    scale = WORD - (_bit_count(keep).astype(np.int64) >> 3)  # k + 1 after a point, 0 without one
    for mask, times, shift in _JOIN:
        x &= mask
        x *= times
        x >>= shift
    mantissa = x.astype(np.float64)
    if least:
        pointed = scale > 0
        np.divide(mantissa, 10.0, out=mantissa, where=pointed)
        scale -= pointed
    return mantissa, scale

def _column_digits(b: np.ndarray, first: np.ndarray, width: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """(mantissa, digits after the point) of the numbers of WORD+1..MAX_WIDTH bytes (no sign, no
    exponent) at data bytes `first` (`b` the data's bytes), read a character column at a time,
    longest first; None if any is not a plain decimal."""
    order = np.argsort((MAX_WIDTH - width).astype(np.uint8), kind="stable")  # longest first (a radix sort)
    at, longest = first[order], np.bincount(width, minlength=MAX_WIDTH + 1)[::-1].cumsum()[::-1]
    mantissa, point = np.zeros(len(at)), np.full(len(at), -1, dtype=np.int64)
    points, other = np.zeros(len(at), dtype=np.int64), False
    for c in range(int(width.max())):
        n = longest[c + 1]  # the numbers with more than c bytes
        ch = np.take(b, at[:n] + c)
        mantissa[:n] = mantissa[:n] * _TIMES[ch] + _ADD[ch]
        is_point = ch == _POINT
        np.copyto(point[:n], c, where=is_point)
        points[:n] += is_point
        other = other or bool(np.any(~is_point & ((ch < _ZERO) | (ch > _ZERO + 9))))
    if other or points.max() > 1 or mantissa.max() >= MAX_MANTISSA:
        return None  # a sign inside, two points in one number, or too many digits
    scale = np.where(point >= 0, width[order] - 1 - point, 0)  # digits after the point
    if scale.max() >= len(_POW10):
        return None
    out = (np.empty(len(at)), np.empty(len(at), dtype=np.int64))
    out[0][order], out[1][order] = mantissa, scale
    return out
