"""A file's sha256, remembered for an owner (a prepared mesh) under the file's stamp, so that a
warm process re-matching motions on one mesh does not read and hash its source again.

The stamp (device, inode, size, mtime, ctime) is read from the opened file (fstat after open: on
NFS, open revalidates the attributes, a bare stat may serve cached ones). Every change of a
file's bytes sets its ctime to the time of the change, and no call sets a ctime (utime sets it
to now too); a file replaced by another (an editor's save by rename) has another inode or ctime.
So a file whose stamp equals the one it had when it was hashed, and whose ctime was then already
`RACY_NS` old, has the same bytes: a later change would have a later ctime. A file changed less
than RACY_NS before it was hashed (a write within the file system's timestamp granularity could
leave the stamp as it was) is hashed again at every call, as git treats a "racily clean" entry.
Only where ctime is the change time (POSIX): Windows' st_ctime is the creation time, so there
every call hashes the file.
"""
from __future__ import annotations

import hashlib
import os
import time
from typing import NamedTuple

from lazyrig.memo import kept, remembered

HASH_BLOCK = 1 << 20  # not tuning: bytes read at a time while hashing a file (mesh.io hashes with it too)

# A hash is trusted under its stamp only if the file was last changed this long before it was
# read: longer than any file system's timestamp granularity (a coarse kernel clock tick, a few
# ms; FAT's 2 s) and than the lag of the clock it stamps with. Not tuning: any value >= 2 s is safe.
RACY_NS = 3_000_000_000
CTIME_IS_CHANGE_TIME = os.name == "posix"  # Windows' st_ctime is the creation time


class FileStamp(NamedTuple):
    """What a change of the file's bytes changes: its identity, size and change times (ns)."""

    device: int
    inode: int
    size: int
    mtime_ns: int
    ctime_ns: int

    @classmethod
    def of(cls, fd: int) -> "FileStamp":
        """The stamp of an open file."""
        st = os.fstat(fd)
        return cls(st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns, st.st_ctime_ns)

    def settled_before(self, read_start_ns: int) -> bool:
        """Whether bytes read from `read_start_ns` on are trusted to be the ones this stamp names:
        the file last changed more than RACY_NS before, on a system whose ctime is a change time."""
        return CTIME_IS_CHANGE_TIME and max(self.ctime_ns, self.mtime_ns) < read_start_ns - RACY_NS


def remembered_sha256(owner: object, path: str | os.PathLike) -> str:
    """Hex sha256 of the file's bytes: the one remembered for (owner, path) when the file's stamp is
    the one it had when it was hashed (and was not racy then), else read and hashed afresh."""
    fd = os.open(path, os.O_RDONLY | getattr(os, "O_BINARY", 0))  # (Windows: no newline translation)
    try:
        stamp = FileStamp.of(fd)
        known = kept(owner, ("source_sha256", str(path), stamp))
        if known is not None:
            return known
        start = time.time_ns()
        digest = _sha256_of(fd)
    finally:
        os.close(fd)
    if stamp.settled_before(start):
        remembered(owner, ("source_sha256", str(path), stamp), lambda: digest, limit=1)
    return digest


def seed_sha256(owner: object, path: str | os.PathLike, stamp: FileStamp | None, digest: str) -> None:
    """Remember `digest`, the sha256 of the bytes a caller read from `path` under `stamp` (None: not
    settled before that read, nothing is kept), as `remembered_sha256` keeps its own: prepare has
    hashed the source it read, so the export's check of that source does not read and hash it again
    while its stamp holds (a changed file has another stamp and is hashed afresh)."""
    if stamp is not None:
        remembered(owner, ("source_sha256", str(path), stamp), lambda: digest, limit=1)


def _sha256_of(fd: int) -> str:
    """Hex sha256 of an open file's bytes, read from its start in blocks."""
    digest = hashlib.sha256()
    with os.fdopen(os.dup(fd), "rb") as handle:
        for block in iter(lambda: handle.read(HASH_BLOCK), b""):
            digest.update(block)
    return digest.hexdigest()
