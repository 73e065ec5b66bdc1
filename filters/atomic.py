"""Atomic output: write to a temporary file beside the target, then rename over it."""
from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path
from typing import IO, Iterable, Iterator

from lazyrig.errors import OutputError


@contextlib.contextmanager
def atomic_open(path: str | os.PathLike, mode: str = "wb", durable: bool = True) -> Iterator[IO]:
    """Open a temporary sibling of `path`; on success it replaces `path` in one rename, on any
    error it is removed, so readers never see a half-written file. `durable`: its bytes are on
    disk (fsync) before the rename; a cache entry, checked when read and rebuilt when damaged,
    may skip that (an fsync is ~10 ms, and a 10 MB entry's ~0.1 s)."""
    target = Path(path)
    directory = target.parent if str(target.parent) else Path(".")
    if not directory.is_dir():
        raise OutputError(str(target), f"directory {directory} does not exist")
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".part", dir=directory)
    except OSError as exc:
        raise OutputError(str(target), exc.strerror or str(exc)) from None
    try:
        with os.fdopen(fd, mode) as handle:
            yield handle
            if durable:
                handle.flush()
                os.fsync(handle.fileno())
        os.chmod(tmp, 0o644)
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def write_bytes_atomic(path: str | os.PathLike, data: bytes, durable: bool = True) -> None:
    """Write `data` to `path` atomically (`durable` as atomic_open's)."""
    write_chunks_atomic(path, (data,), durable)


def write_chunks_atomic(path: str | os.PathLike, chunks: Iterable, durable: bool = True) -> None:
    """Write the buffers `chunks` one after the other to `path` atomically, without joining them
    first (`durable` as atomic_open's)."""
    with atomic_open(path, "wb", durable) as handle:
        for chunk in chunks:
            handle.write(chunk)


def write_text_atomic(path: str | os.PathLike, text: str) -> None:
    """Write `text` (UTF-8) to `path` atomically."""
    write_bytes_atomic(path, text.encode("utf-8"))
