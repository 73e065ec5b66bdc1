"""The one table of file formats lazyrig reads and writes, by extension (meshio style).

A leaf: it imports nothing of lazyrig and no numpy, so the CLI, batch, the MeshLab side and the
plugin can all ask it what a path is without paying for the readers.
"""
from __future__ import annotations

import importlib
import os
from pathlib import Path
from typing import Callable

# What each kind of file may end with, in the order messages list them.
EXTENSIONS: dict[str, tuple[str, ...]] = {
    "mesh": (".obj", ".ply", ".stl", ".off", ".gltf", ".glb", ".fbx"),  # read: a body to rig
    "motion": (".bvh", ".asf", ".fbx", ".glb", ".gltf"),  # read: a motion bringing its skeleton
    "rig": (".glb", ".gltf", ".fbx"),  # written: the skinned, animated mesh
    "report": (".json",),  # written: the JSON report
    "image": (".png",),  # written: the picture of a fit
    "prepared": (".npz",),  # written and read: a prepared mesh
}

FORMAT_NAMES: dict[str, str] = {
    ".obj": "Wavefront OBJ (with its MTL)",
    ".ply": "Stanford PLY",
    ".stl": "STL",
    ".off": "OFF",
    ".gltf": "glTF 2.0 (JSON)",
    ".glb": "glTF 2.0 (binary)",
    ".fbx": "FBX (binary or ASCII 7.x)",
    ".bvh": "Biovision BVH",
    ".asf": "Acclaim ASF (frames in AMC)",
    ".json": "JSON",
    ".png": "PNG",
    ".npz": "numpy npz",
}


# Which function reads or writes each extension, as "module:function" strings imported on first
# use (so this table stays a leaf and a command pays only for the formats it touches).
# mesh readers: (path: Path) -> SourceMesh, the user's mesh as given.
# motion readers: (data: bytes, path: str, warnings: list[str]) -> Motion; the ASF one also takes
#   the AMC file's (path, bytes) or None.
# rig writers: (rigged: RiggedMesh, path: str) -> None, atomic.
READERS: dict[str, dict[str, str]] = {
    "mesh": {
        ".obj": "lazyrig.formats.obj_read:read_obj",
        ".ply": "lazyrig.formats.ply_read:read_with_pymeshlab",
        ".stl": "lazyrig.formats.ply_read:read_with_pymeshlab",
        ".off": "lazyrig.formats.ply_read:read_with_pymeshlab",
        ".gltf": "lazyrig.formats.gltf_mesh_read:read_gltf",
        ".glb": "lazyrig.formats.gltf_mesh_read:read_gltf",
        ".fbx": "lazyrig.formats.fbx_mesh_read:read_fbx",
    },
    "motion": {
        ".bvh": "lazyrig.formats.bvh:parse_bvh_data",
        ".asf": "lazyrig.formats.amc:parse_asf_data",
        ".fbx": "lazyrig.formats.fbx_motion:parse_fbx_motion",
        ".glb": "lazyrig.formats.gltf_motion:parse_gltf_motion",
        ".gltf": "lazyrig.formats.gltf_motion:parse_gltf_motion",
    },
}
WRITERS: dict[str, dict[str, str]] = {
    "rig": {
        ".glb": "lazyrig.formats.gltf_write:save_gltf",
        ".gltf": "lazyrig.formats.gltf_write:save_gltf",
        ".fbx": "lazyrig.formats.fbx_write:save_fbx",
    },
}
# Motion format names (LoadedMotion.format, report fields) by extension.
MOTION_FORMATS: dict[str, str] = {".bvh": "bvh", ".asf": "asf", ".fbx": "fbx", ".glb": "gltf", ".gltf": "gltf"}


def suffix(path: str | os.PathLike) -> str:
    """The lower-case extension of `path`, with its dot ('' when there is none)."""
    return Path(path).suffix.lower()


def extensions(kind: str) -> tuple[str, ...]:
    """The extensions a `kind` of file ('mesh', 'motion', 'rig', ...) may have."""
    return EXTENSIONS[kind]


def is_kind(path: str | os.PathLike, kind: str) -> bool:
    """Whether `path`'s extension is one of `kind`'s."""
    return suffix(path) in EXTENSIONS[kind]


def listing(kind: str) -> str:
    """The extensions of `kind` as a message lists them: '.obj, .ply, ...'."""
    return ", ".join(EXTENSIONS[kind])


def load(spec: str) -> Callable:
    """The function a "module:function" spec names, importing its module on first use."""
    module, _, name = spec.partition(":")
    return getattr(importlib.import_module(module), name)


def reader(kind: str, path: str | os.PathLike, fallback: str | None = None) -> Callable:
    """The reader of `kind` ('mesh', 'motion') for `path`'s extension (`fallback`'s reader
    when the extension has none; else KeyError)."""
    table = READERS[kind]
    return load(table.get(suffix(path)) or table[fallback or suffix(path)])


def writer(kind: str, path: str | os.PathLike) -> Callable:
    """The writer of `kind` ('rig') for `path`'s extension (KeyError when it has none)."""
    return load(WRITERS[kind][suffix(path)])
