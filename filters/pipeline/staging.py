"""The outputs of a rig run: every path checked before any work, each written as a temporary
sibling, and all renamed into place only when every one of them succeeded (a failing run
leaves nothing behind)."""
from __future__ import annotations

import contextlib
import os
import time
from pathlib import Path
from typing import Callable

from lazyrig.atomic import make_temp
from lazyrig.errors import OutputError
from lazyrig.formats.registry import extensions, suffix as file_suffix
from lazyrig.outputs import check_distinct, check_output_file, check_output_name

OUTPUT_MODE = 0o644  # staged files are made private by make_temp (as mkstemp); outputs are readable by all


def output_kind(path: str) -> str:
    """The format of a rig output by its extension (glb, gltf, fbx); OutputError otherwise."""
    ext = file_suffix(path)
    if ext not in extensions("rig"):
        raise OutputError(path, f"unknown output format {ext or '(none)'}; use .glb, .gltf or .fbx")
    return ext[1:]


def temp_sibling(path: str) -> str:
    """A new empty temporary file beside `path` (same folder, so the final rename is atomic)."""
    target = Path(path)
    fd, tmp = make_temp(target.parent if str(target.parent) else ".", prefix=f".{target.name}.", suffix=".part" + target.suffix)
    os.close(fd)
    return tmp


def check_rig_outputs(mesh_path: str, motion_paths: list[str], outputs: list[str], report_path: str | None,
                      png_path: str | None) -> list[str]:
    """Every output of a rig run checked before any work (extension, folder, writable, not an
    input, not given twice); returns each output's format."""
    wanted = [(p, extensions("rig"), "-o") for p in outputs]
    wanted += [(p, ext, opt) for p, ext, opt in ((report_path, extensions("report"), "--report"),
                                                 (png_path, extensions("image"), "--png")) if p]
    for path, exts, option in wanted:  # every name first, so a bad one creates no folder
        check_output_name(path, exts, option)
    check_distinct([p for p, _, _ in wanted], [mesh_path, *motion_paths])
    for path, exts, option in wanted:  # every folder usable before any is created
        check_output_file(path, exts, option, create=False)
    for path, exts, option in wanted:
        check_output_file(path, exts, option)
    return [output_kind(p) for p in outputs]


class Staging:
    """Outputs written as temporary siblings, renamed into place together by `commit`."""

    def __init__(self) -> None:
        self.staged: list[tuple[str, str]] = []  # (temporary, final)

    def write(self, final: str, make: Callable[[str], None]) -> float:
        """Stage `final` by `make(temporary path)`; the seconds it took."""
        ts = time.perf_counter()
        tmp = temp_sibling(final)
        self.staged.append((tmp, final))
        make(tmp)
        return time.perf_counter() - ts

    def commit(self) -> None:
        """Every staged file made readable and renamed into place."""
        for tmp, _ in self.staged:
            os.chmod(tmp, OUTPUT_MODE)
        for tmp, final in self.staged:
            os.replace(tmp, final)
        self.staged = []

    def failed_path(self, fallback: str) -> str:
        """The output a failure is reported on: the last staged one, else `fallback`."""
        return self.staged[-1][1] if self.staged else fallback

    def discard(self) -> None:
        """Remove what is still staged (after a failure)."""
        for tmp, _ in self.staged:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
        self.staged = []
