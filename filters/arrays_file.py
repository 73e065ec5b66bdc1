"""The disk caches' entry file: named numeric arrays stored exactly, beside a JSON header, read
with no zip, no per-array parse and no copy (`lazyrig.pipeline.online_cache`'s KIND-KEY.arrays
and the mesh cache's `lazyrig.mesh.prepare` entries).

Layout: ENTRY_MAGIC, the header's length (HEADER_LENGTH_BYTES, little-endian), the JSON header
({"meta": ..., "arrays": {name: [dtype, shape, offset]}}), then, from the next ENTRY_ALIGN
boundary, each array's bytes in C order, each on such a boundary. A read maps the file
(MAP_ENTRIES) or reads it in one call, and the arrays are views of that buffer: an .npz's
inflating and per-array copies cost a 7 MB motion ten times as long.
"""
from __future__ import annotations

import json
import mmap
import os
from pathlib import Path

import numpy as np

from lazyrig.atomic import write_chunks_atomic

ENTRY_SUFFIX = ".arrays"  # KIND-KEY.arrays: an entry file's name ends so (not .npz: see above)
ENTRY_MAGIC = b"LZRARR\x00\x01"  # the first bytes of an entry file (format version 1)
HEADER_LENGTH_BYTES = 8  # the JSON header's length, little-endian, after the magic
ENTRY_ALIGN = 64  # bytes: every array starts on such a boundary of the file (views aligned for any dtype)
NUMERIC_KINDS = "biuf"  # dtype kinds an entry may hold (bool, ints, floats): never objects
MAP_ENTRIES = os.name == "posix"  # mapped where a mapped file can be replaced: a hit reads only the pages it uses


def read_arrays(path: Path) -> tuple[dict, dict] | None:
    """(arrays, the header's meta) of the entry file at `path`, or None when it is missing,
    truncated or not one; the arrays are writable views of a private mapping (the file never changes)."""
    try:
        buf = _entry_bytes(path)
        if buf is None or bytes(buf[: len(ENTRY_MAGIC)]) != ENTRY_MAGIC:
            return None
        at = len(ENTRY_MAGIC) + HEADER_LENGTH_BYTES
        end = at + int.from_bytes(bytes(buf[len(ENTRY_MAGIC) : at]), "little")
        header, start = json.loads(bytes(buf[at:end])), _aligned(end)
        meta, arrays = header["meta"], {}
        for name, (dtype, shape, offset) in header["arrays"].items():
            dt = np.dtype(dtype)
            count = int(np.prod(shape, dtype=np.int64))
            if dt.kind not in NUMERIC_KINDS or offset < 0 or start + offset + count * dt.itemsize > len(buf):
                return None
            arrays[name] = np.frombuffer(buf, dtype=dt, count=count, offset=start + offset).reshape(tuple(shape))
    except Exception:  # missing, truncated or foreign: rebuilt, never trusted
        return None
    return (arrays, meta) if isinstance(meta, dict) else None


def _entry_bytes(path: Path) -> np.ndarray | None:
    """The entry file's bytes, writable: a private mapping, or one read (None if it ends early)."""
    with open(path, "rb", buffering=0) as handle:
        size = os.fstat(handle.fileno()).st_size
        if MAP_ENTRIES and size:
            return np.frombuffer(mmap.mmap(handle.fileno(), size, access=mmap.ACCESS_COPY), dtype=np.uint8)
        buf = np.empty(size, dtype=np.uint8)  # not zero-filled first, as a bytearray is
        return buf if handle.readinto(memoryview(buf)) == size else None


def write_arrays(path: Path, arrays: dict, meta: dict) -> None:
    """Write one entry file atomically (not fsync'd: a reader checks it and a damaged one is
    rebuilt); OSError / LazyrigError when it cannot be written."""
    blobs = {name: np.asarray(a) for name, a in arrays.items()}  # tobytes: C order, whatever the strides
    table, offset = {}, 0
    for name, a in blobs.items():
        table[name] = [a.dtype.str, list(a.shape), offset]
        offset += _aligned(a.nbytes)
    text = json.dumps({"meta": meta, "arrays": table}).encode("utf-8")
    head = ENTRY_MAGIC + len(text).to_bytes(HEADER_LENGTH_BYTES, "little") + text
    chunks, at, start = [head], len(head), _aligned(len(head))
    for name, a in blobs.items():
        chunks.append(b"\0" * (start + table[name][2] - at))
        chunks.append(np.ascontiguousarray(a).reshape(-1).view(np.uint8))  # its bytes in C order, no copy when contiguous
        at = start + table[name][2] + a.nbytes
    path.parent.mkdir(parents=True, exist_ok=True)
    write_chunks_atomic(path, chunks, durable=False)


def _aligned(n: int) -> int:
    """`n` rounded up to ENTRY_ALIGN."""
    return -(-n // ENTRY_ALIGN) * ENTRY_ALIGN
