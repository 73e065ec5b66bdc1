"""Atomic output: write to a temporary file beside the target, then rename over it."""
from __future__ import annotations

import contextlib
import errno
import os
from pathlib import Path
from typing import IO, Iterable, Iterator

from lazyrig.errors import OutputError


# tempfile.mkstemp's flags and tries: a new file only (never an existing one or a symlink), private.
TEMP_FLAGS = os.O_RDWR | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_BINARY", 0)
TEMP_MODE = 0o600
TEMP_TRIES = 10000  # tempfile.TMP_MAX
TEMP_NAME_BYTES = 6  # random bytes of a name (12 hex digits; mkstemp's 8 letters hold ~41 bits)


def make_temp(directory: str | os.PathLike, prefix: str = "", suffix: str = "") -> tuple[int, str]:
    """(descriptor, absolute path) of a new private file in `directory`, as tempfile.mkstemp
    makes it, without importing tempfile (with random and shutil, ~15 ms of a cached rig's start)."""
    folder = os.path.abspath(directory)
    for _ in range(TEMP_TRIES):
        path = os.path.join(folder, f"{prefix}{os.urandom(TEMP_NAME_BYTES).hex()}{suffix}")
        try:
            return os.open(path, TEMP_FLAGS, TEMP_MODE), path
        except FileExistsError:
            continue
    raise FileExistsError(errno.EEXIST, "No usable temporary file name found")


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
        fd, tmp = make_temp(directory, prefix=f".{target.name}.", suffix=".part")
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
