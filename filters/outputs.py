"""Output paths checked before any work: known extension, folder present (created when
missing, one rule for every command), writable, not an input. Each error names its own path
(OutputError, exit code 2)."""
from __future__ import annotations

import contextlib
import os
from pathlib import Path

from lazyrig.atomic import make_temp
from lazyrig.errors import OutputError
from lazyrig.formats.registry import EXTENSIONS

RIG_EXTENSIONS = EXTENSIONS["rig"]
REPORT_EXTENSIONS = EXTENSIONS["report"]
PNG_EXTENSIONS = EXTENSIONS["image"]
PREPARED_EXTENSIONS = EXTENSIONS["prepared"]


def ensure_folder(path: str | os.PathLike, what: str = "output folder") -> Path:
    """`path` as a writable folder, created (with its parents) when missing."""
    folder = Path(path)
    if folder.exists() and not folder.is_dir():
        raise OutputError(str(path), f"{what} is an existing file, not a folder")
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(str(path), f"cannot create the {what}: {exc.strerror or exc}") from None
    _probe_writable(folder, path, what)
    return folder


def _probe_writable(folder: Path, path: str | os.PathLike, what: str) -> None:
    """A file can be created in `folder` (made and removed at once); else OutputError naming `path`."""
    try:
        fd, probe = make_temp(folder, prefix=".lazyrig-write-test.")
    except OSError as exc:
        raise OutputError(str(path), f"{what} is not writable: {exc.strerror or exc}") from None
    os.close(fd)
    with contextlib.suppress(OSError):
        os.unlink(probe)


def check_output_name(path: str | os.PathLike, extensions: tuple[str, ...], option: str) -> Path:
    """`path` has one of `extensions` (case-insensitive) and is not an existing folder."""
    p = Path(path)
    ext = p.suffix.lower()
    if ext not in extensions:
        raise OutputError(str(path), f"{option} must end in {' or '.join(extensions)} (got {ext or 'no extension'})")
    if p.is_dir():
        raise OutputError(str(path), f"{option} names an existing folder, not a file")
    return p


def check_folder_reachable(folder: str | os.PathLike, path: str | os.PathLike) -> None:
    """`folder` exists as a writable folder or can be created (its nearest existing ancestor is
    a writable folder); creates nothing. Errors name `path`, the output that needs it."""
    anc = Path(folder) if str(folder) else Path(".")
    while not anc.exists() and anc != anc.parent:
        anc = anc.parent
    if not anc.is_dir():
        raise OutputError(str(path), f"folder {anc} is an existing file, not a folder")
    _probe_writable(anc, path, f"folder {anc}")


def check_output_file(path: str | os.PathLike, extensions: tuple[str, ...], option: str, create: bool = True) -> str:
    """`path` ready to be written by `option`: its extension is one of `extensions`
    (case-insensitive), it is not a folder, and its folder exists (created if missing, unless
    `create` is False) and is writable."""
    p = check_output_name(path, extensions, option)
    if p.exists() and not os.access(p, os.W_OK):
        raise OutputError(str(path), f"{option} exists and is read-only")
    folder = p.parent if str(p.parent) else Path(".")
    check_folder_reachable(folder, path)
    if create:
        try:
            ensure_folder(folder)
        except OutputError as exc:
            raise OutputError(str(path), exc.message.replace("output folder", f"folder {folder}")) from None
    return str(path)


def check_distinct(outputs: list[str], inputs: list[str]) -> None:
    """No output given twice and none that is one of the inputs (inputs are never modified)."""
    seen: dict[str, str] = {}
    ins = {os.path.realpath(p) for p in inputs if p}
    for out in outputs:
        real = os.path.realpath(out)
        if real in ins:
            raise OutputError(out, "is one of the inputs; inputs are never overwritten")
        if real in seen:
            raise OutputError(out, f"given twice (also as {seen[real]})")
        seen[real] = out
