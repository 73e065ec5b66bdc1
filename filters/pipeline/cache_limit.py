"""A bound on the disk caches' total size, the least recently used entries evicted first.

The mesh cache (mesh-KEY.arrays, `lazyrig.mesh.prepare`; KEY.npz before session 13, still
counted and evicted) and the online caches (KIND-KEY.arrays, `lazyrig.pipeline.online_cache`)
share one directory and gain entries with every new scan, motion and fitted skeleton: a batch over thousands of scans would fill the disk. After a run
that wrote an entry, the entries' total size is brought under the limit by deleting the oldest
by modification time; a hit refreshes its entry's time (`touch`), so "oldest" is "least
recently used", and the entries the run itself used or wrote are never deleted. Only files
named as entries are counted or deleted (other files in the folder, and the temporary files of
writes in progress, are left alone); a file another process deletes first is skipped.

The limit: DEFAULT_CACHE_LIMIT_MB, else $LAZYRIG_CACHE_LIMIT_MB, else `--cache-limit MB` (the
command line wins); 0 means no limit.
"""
from __future__ import annotations

import contextlib
import os
import re
from pathlib import Path

from lazyrig.errors import InputError

DEFAULT_CACHE_LIMIT_MB = 2048.0  # about 400 prepared 27k-face bodies with a motion and a skin each
CACHE_LIMIT_ENV = "LAZYRIG_CACHE_LIMIT_MB"
MB = 1024 * 1024
MTIME_SLACK_S = 2.0  # seconds: a file system's coarse clock may date a run's own entry a little before it began
ENTRY_NAME = re.compile(r"[0-9a-f]{32}\.npz|[a-z]+-[0-9a-f]{32}\.arrays")  # older mesh entries; mesh and online entries


def cache_limit_bytes(limit_mb: float | None = None) -> int | None:
    """The limit in bytes (None: no limit): `limit_mb` when given, else $LAZYRIG_CACHE_LIMIT_MB,
    else DEFAULT_CACHE_LIMIT_MB. A negative or unreadable value is an InputError naming it."""
    source = "--cache-limit"
    if limit_mb is None:
        text = os.environ.get(CACHE_LIMIT_ENV)
        source = f"${CACHE_LIMIT_ENV}"
        if text is None or not text.strip():
            limit_mb, source = DEFAULT_CACHE_LIMIT_MB, "the default"
        else:
            try:
                limit_mb = float(text)
            except ValueError:
                raise InputError(None, f"{source} {text!r}: a number of megabytes (0: no limit)") from None
    if not limit_mb >= 0:  # NaN too
        raise InputError(None, f"{source} {limit_mb!r}: a number of megabytes >= 0 (0: no limit)")
    return None if limit_mb == 0 else int(limit_mb * MB)


def touch(path: str | os.PathLike) -> None:
    """Mark a cache entry as just used (its modification time now); a vanished entry is ignored."""
    with contextlib.suppress(OSError):
        os.utime(path)


def _entries(directory: Path) -> list[tuple[float, int, Path]]:
    """(modification time, size, path) of every cache entry in `directory`."""
    out = []
    with contextlib.suppress(OSError), os.scandir(directory) as it:
        for item in it:
            if ENTRY_NAME.fullmatch(item.name):
                with contextlib.suppress(OSError):
                    st = item.stat()
                    out.append((st.st_mtime, st.st_size, Path(item.path)))
    return out


def bound_cache(directory: str | os.PathLike, limit_bytes: int | None, keep_since: float | None = None) -> list[Path]:
    """Delete the oldest entries of `directory` until their total size is at most `limit_bytes`
    (None: nothing is deleted); entries modified at or after `keep_since` (a time.time(): the
    run's own) are kept whatever the total. The deleted paths, oldest first."""
    if limit_bytes is None:
        return []
    entries = sorted(_entries(Path(directory)), key=lambda e: (e[0], e[2].name))
    total = sum(size for _, size, _ in entries)
    evicted = []
    for mtime, size, path in entries:
        if total <= limit_bytes:
            break
        if keep_since is not None and mtime >= keep_since:
            continue
        try:
            path.unlink()
            evicted.append(path)
        except FileNotFoundError:  # another process evicted it first
            pass
        except OSError:  # not ours to delete: an unwritable cache never fails a run
            continue
        total -= size
    return evicted
