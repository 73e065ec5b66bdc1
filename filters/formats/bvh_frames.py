"""The frame lines of a BVH file read into its (frames, channels) table (`parse_frames`):
a clean file a block of lines at a time by `plain_decimals` (float()'s bits), anything else
line by line, each defect named with its line (see `lazyrig.formats.bvh`)."""
from __future__ import annotations

import itertools
import re
from warnings import catch_warnings, simplefilter

import numpy as np

from lazyrig.errors import InputError
from lazyrig.formats.bvh_hierarchy import warn
from lazyrig.formats.decimals import plain_decimals

_GLUED_NUMBERS = re.compile(r"^[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?[-+]\d")  # "1.5-2.25"
_PLAIN_BYTES = b"0123456789eE+-. \t\r\n"  # what a clean frame block holds: `_plain_block` reads it in one pass
_SECTION_KEYWORDS = ("HIERARCHY", "ROOT", "MOTION", "FRAMES:", "JOINT")
# Frame values converted at a time (whole lines): a few frames' strings alive, not every frame's, and the
# conversion's temporaries (8 bytes a value) below glibc's 128 KB mmap threshold, so they are not
# mapped and faulted in afresh for every block (256 lines of the CMU walk's 96 values were: 1.6x the time).
BLOCK_VALUES = 12288


def _bad_line_error(rows: list[list[str]], keep: list[int], k: int, start: int, n_channels: int,
                    path: str | None) -> InputError:
    """The error for frame line `keep[k]`, whose value count is wrong: name the real defect."""
    i = keep[k]
    row, line = rows[i], start + i + 1
    if row[0].upper() in _SECTION_KEYWORDS:
        return InputError(path, f"{row[0]!r} inside the frame data: two BVH files glued together? "
                                f"(the first one's frames end at line {line - 1})", line)
    glued = next((t for t in row if _GLUED_NUMBERS.match(t)), None)
    if glued is not None:
        return InputError(path, f"frame line has {len(row)} values, expected {n_channels}: {glued!r} is two "
                                "numbers run together (misaligned columns)", line)
    last = k == len(keep) - 1
    hint = " (truncated file?)" if last and len(row) < n_channels else " (the hierarchy's channel count)"
    return InputError(path, f"frame line has {len(row)} values, expected {n_channels}{hint}", line)


def parse_frames(lines: list[str], start: int, n_frames: int, n_channels: int,
                  path: str | None, warnings: list[str] | None = None, frames_line: int = 0) -> np.ndarray:
    """Frame values (F, C) from the data lines, checked line by line for count and numbers.

    Every non-blank line is a frame (as Blender reads); a `Frames:` count that disagrees is a warning.
    A clean file is read BLOCK_VALUES values' lines at a time (only those lines' strings alive at once);
    anything else (a defect, a stale count, no channels) by `_parse_frames_checked`, which names it."""
    if n_channels > 0:
        values = _clean_frames(lines, start, n_frames, n_channels)
        if values is not None:
            return values
    return _parse_frames_checked(lines, start, n_frames, n_channels, path, warnings, frames_line)


def _clean_frames(lines: list[str], start: int, n_frames: int, n_channels: int) -> np.ndarray | None:
    """The (F, C) values when every non-blank line has C finite numbers and there are F of them, else None.
    Read BLOCK_VALUES values' lines at a time, each block's straight into the table."""
    if n_frames > len(lines) - start:
        return None  # fewer lines than frames (a huge stale count allocates nothing)
    step = max(1, BLOCK_VALUES // n_channels)
    out = np.empty(n_frames * n_channels)
    filled = 0
    plain = True  # every block plain decimals so far (those are finite: nothing to check)
    for s in range(start, len(lines), step):
        block = lines[s : s + step]
        values, fast = _plain_block(block, n_channels)
        plain = plain and fast and values is not None
        if values is None:  # anything but plain decimal numbers: each token as Python's float() reads it
            rows = [r for r in (ln.split() for ln in block) if r]
            if any(len(r) != n_channels for r in rows):
                return None
            try:
                values = np.array(list(itertools.chain.from_iterable(rows)), dtype=np.float64)
            except ValueError:
                return None
        if filled + values.size > out.size:
            return None
        out[filled : filled + values.size] = values.reshape(-1)
        filled += values.size
    if filled != out.size or not (plain or np.isfinite(out).all()):
        return None
    return out.reshape(n_frames, n_channels)


def _plain_block(block: list[str], n_channels: int) -> tuple[np.ndarray | None, bool]:
    """(lines, C) values of frame lines holding only plain decimal numbers, C a line (blank
    lines skipped), the bits float() gives: by `plain_decimals` (whole-array arithmetic), or one
    np.loadtxt pass for what it leaves (an exponent, a long number); None for anything else,
    which the token-by-token reading then judges; with whether `plain_decimals` read them (finite then)."""
    text = "\n".join(block)
    if not text.isascii():
        return None, False
    data = text.encode("ascii")
    fast = plain_decimals(data, lines=True)
    if fast is not None:
        values, counts = fast
        return (values.reshape(-1, n_channels) if np.all((counts == 0) | (counts == n_channels)) else None), True
    if data.translate(None, _PLAIN_BYTES):
        return None, False  # a character outside _PLAIN_BYTES (checked by bytes.translate: no regex scan)
    with catch_warnings():
        simplefilter("ignore")  # an all-blank block: "input contained no data"
        try:
            values = np.loadtxt(block, dtype=np.float64, comments=None, ndmin=2)
        except ValueError:  # a line of another length, a token such as "1-2" or "."
            return None, False
    return (values if values.size == 0 or values.shape[1] == n_channels else None), False


def _parse_frames_checked(lines: list[str], start: int, n_frames: int, n_channels: int,
                          path: str | None, warnings: list[str] | None = None, frames_line: int = 0) -> np.ndarray:
    """`parse_frames` line by line: every line's strings at once, each defect named with its line."""
    rows = [ln.split() for ln in lines[start:]]
    keep = [i for i, r in enumerate(rows) if r]
    counts = np.fromiter((len(rows[i]) for i in keep), dtype=np.int64, count=len(keep))
    bad = np.flatnonzero(counts != n_channels)
    if bad.size:
        raise _bad_line_error(rows, keep, int(bad[0]), start, n_channels, path)
    if n_channels == 0 and not keep:  # nothing animated: every frame is the rest pose, one is enough
        return np.zeros((min(n_frames, 1), 0))  # (a huge stale count must not allocate its frames)
    if len(keep) != n_frames:
        where = frames_line if len(keep) < n_frames else start + keep[n_frames] + 1
        warn(warnings, path, where, f"'Frames: {n_frames}' but the file has {len(keep)} frame line"
                                     f"{'s' if len(keep) != 1 else ''}; read the {len(keep)} present")
        n_frames = len(keep)
    if n_channels == 0 or n_frames == 0:
        return np.zeros((n_frames, n_channels))
    flat = list(itertools.chain.from_iterable(rows[i] for i in keep))
    try:
        values = np.array(flat, dtype=np.float64)
    except ValueError:
        for i in keep:
            for tok in rows[i]:
                try:
                    float(tok)
                except ValueError:
                    raise InputError(path, f"{tok!r} is not a number", start + i + 1) from None
        raise InputError(path, "frame values are not numbers", start + 1) from None
    values = values.reshape(n_frames, n_channels)
    finite = np.isfinite(values)
    if not finite.all():
        f, c = np.argwhere(~finite)[0]
        raise InputError(path, f"{rows[keep[f]][c]!r} is not a finite number", start + keep[f] + 1)
    return values
