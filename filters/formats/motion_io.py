"""One entry point for motion files (BVH, ASF/AMC, FBX, glTF/GLB): picks the reader by extension
and fingerprints the input."""
from __future__ import annotations

import hashlib
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lazyrig.errors import InputError
from lazyrig.model.skeleton import Motion
from lazyrig.formats import registry
from lazyrig.formats.text import read_motion_bytes

_WARNING_RE = re.compile(r"^(.*?):(\d+): (.*)$", re.DOTALL)


@dataclass(frozen=True)
class LoadedMotion:
    """A motion with where it came from.

    `sha256` is the hex digest of the file's bytes; for ASF it is the digest of the ASF bytes
    followed directly by the AMC bytes (just the ASF bytes when there is no AMC).
    """

    motion: Motion
    format: str  # "bvh" | "asf" | "fbx" | "gltf"
    path: str
    sha256: str
    amc_path: str | None = None
    warnings: tuple[str, ...] = ()  # lenient readings, "FILE:LINE: message"


def motion_format(path: str | Path) -> str:
    """'bvh', 'asf', 'fbx' or 'gltf' from the file extension (case-insensitive); InputError otherwise."""
    suffix = registry.suffix(path)
    if suffix in registry.MOTION_FORMATS:
        return registry.MOTION_FORMATS[suffix]
    if suffix == ".amc":
        raise InputError(str(path), "an .amc file needs its skeleton: pass the .asf file and the .amc with --amc")
    raise InputError(str(path), f"unknown motion file extension {suffix or '(none)'!r}; expected .bvh, .fbx, "
                                ".glb, .gltf or .asf (+ .amc)")


def refuse_warnings(loaded: LoadedMotion) -> LoadedMotion:
    """`loaded` unchanged when it has no warnings; else the InputError that ``--strict`` gives."""
    if loaded.warnings:
        more = f" (and {len(loaded.warnings) - 1} more)" if len(loaded.warnings) > 1 else ""
        first = loaded.warnings[0]
        m = _WARNING_RE.match(first)
        if m:
            path, line, message = m.group(1), int(m.group(2)), m.group(3)
        else:
            path, line, message = loaded.path, None, first.removeprefix(f"{loaded.path}: ")
        raise InputError(path, f"{message}{more} (a warning; --strict refuses warnings)", line)
    return loaded


def read_motion(path: str | Path, amc: str | Path | None = None, strict: bool = False) -> LoadedMotion:
    """Read a BVH, FBX or glTF/GLB file, or an ASF skeleton with an optional AMC motion, by extension.

    `strict` turns the reader's warnings (lenient readings) into an InputError (exit 2)."""
    loaded = _read_motion(path, amc)
    return refuse_warnings(loaded) if strict else loaded


def _read_motion(path: str | Path, amc: str | Path | None) -> LoadedMotion:
    """The motion at `path` by the registry's reader for its extension; for ASF, its digest
    covers the AMC bytes too."""
    p = Path(path)
    fmt = motion_format(p)
    data = read_motion_bytes(p)
    if amc is not None and fmt != "asf":
        raise InputError(str(amc), "an AMC motion can only accompany an .asf skeleton")
    warnings: list[str] = []
    parse = registry.reader("motion", p)
    if fmt != "asf":
        motion = parse(data, str(p), warnings)
        if motion.n_frames == 0:  # as an ASF without AMC: the skeleton's rest pose is the clip
            motion = rest_frame(motion)
            warnings.append(f"{p}: the motion has no frames: the rig holds the rest pose only (1 frame)")
        return LoadedMotion(motion, fmt, str(p), hashlib.sha256(data).hexdigest(), warnings=tuple(warnings))
    motion = parse(data, str(p), warnings, amc)
    digest = hashlib.sha256(data)
    if amc is not None:
        digest.update(read_motion_bytes(Path(amc)))
    return LoadedMotion(motion, "asf", str(p), digest.hexdigest(), None if amc is None else str(amc))


def rest_frame(motion: Motion) -> Motion:
    """One frame of `motion`'s skeleton at rest (root at its offset, no rotation): what a clip
    without frames still animates, so every exporter and step downstream sees a frame."""
    sk = motion.skeleton
    rotations = np.broadcast_to(np.eye(3), (1, sk.n_joints, 3, 3)).copy()
    return Motion(skeleton=sk, frame_time=motion.frame_time, root_translation=sk.offsets[:1].copy(),
                  rotations=rotations)
