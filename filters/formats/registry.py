"""The one table of file formats lazyrig reads and writes, by extension (meshio style).

A leaf: it imports nothing of lazyrig and no numpy, so the CLI, batch, the MeshLab side and the
plugin can all ask it what a path is without paying for the readers.
"""
from __future__ import annotations

import os
from pathlib import Path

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
