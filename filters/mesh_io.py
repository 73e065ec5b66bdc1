"""Load a triangle mesh through pymeshlab (OBJ, PLY, STL, OFF, glTF/GLB) and clean it.

Cleaning removes duplicate and unreferenced vertices, duplicate and null (zero-area) faces,
and nothing else: separately modelled shells (a head, hands, eyes) are kept, because the
method needs them to be present. The input file is only read, never written.
"""
from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import InputError

SUPPORTED_SUFFIXES = (".obj", ".ply", ".stl", ".off", ".gltf", ".glb")


@dataclass(frozen=True, eq=False)
class LoadedMesh:
    """A cleaned triangle mesh in the input's own coordinates and units."""

    path: str
    sha256: str
    vertices: np.ndarray  # (V, 3) float64
    faces: np.ndarray  # (T, 3) int64
    faces_in: int  # faces as read, before cleaning


def file_sha256(path: str | os.PathLike) -> str:
    """Hex sha256 of the file's bytes (the cache key of a mesh)."""
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def _check_readable(path: Path) -> None:
    if not path.exists():
        raise InputError(str(path), "no such file")
    if not path.is_file():
        raise InputError(str(path), "not a regular file")
    if path.stat().st_size == 0:
        raise InputError(str(path), "file is empty")
    if path.suffix.lower() not in SUPPORTED_SUFFIXES:
        raise InputError(
            str(path), f"unsupported mesh format {path.suffix!r}; use one of {', '.join(SUPPORTED_SUFFIXES)}"
        )


def _read_with_pymeshlab(path: Path):
    import pymeshlab

    ms = pymeshlab.MeshSet()
    try:
        ms.load_new_mesh(str(path))
    except Exception as exc:  # pymeshlab raises its own PyMeshLabException
        first = (str(exc).strip().splitlines() or ["unknown error"])[0]
        raise InputError(str(path), f"cannot read mesh: {first}") from None
    if ms.mesh_number() > 1:  # glTF scenes load one layer per primitive: merge them
        ms.generate_by_merging_visible_meshes()
    return ms


def clean_arrays(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Drop faces with repeated or out-of-range indices and unreferenced vertices (pure numpy)."""
    faces = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    ok = (faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2]) & (faces[:, 0] != faces[:, 2])
    ok &= (faces >= 0).all(axis=1) & (faces < len(vertices)).all(axis=1)
    faces = faces[ok]
    used = np.zeros(len(vertices), dtype=bool)
    used[faces.ravel()] = True
    remap = np.cumsum(used) - 1
    return np.asarray(vertices, dtype=np.float64)[used], remap[faces]


def load_mesh(path: str | os.PathLike) -> LoadedMesh:
    """Read and clean a mesh; InputError for a missing, empty, corrupt or face-less file."""
    p = Path(path)
    _check_readable(p)
    sha = file_sha256(p)
    ms = _read_with_pymeshlab(p)
    mesh = ms.current_mesh()
    faces_in = int(mesh.face_number())
    if faces_in == 0 or mesh.vertex_number() < 3:
        raise InputError(str(p), "mesh has no triangles (a point cloud or an empty scene)")
    ms.meshing_remove_duplicate_vertices()
    ms.meshing_remove_unreferenced_vertices()
    ms.meshing_remove_duplicate_faces()
    ms.meshing_remove_null_faces()
    mesh = ms.current_mesh()
    vertices = np.array(mesh.vertex_matrix(), dtype=np.float64)
    faces = np.array(mesh.face_matrix(), dtype=np.int64)
    vertices, faces = clean_arrays(vertices, faces)
    if len(faces) == 0:
        raise InputError(str(p), "mesh has no non-degenerate triangles")
    if not np.isfinite(vertices).all():
        raise InputError(str(p), "mesh has non-finite vertex coordinates")
    if float(np.ptp(vertices, axis=0).max()) <= 0.0:
        raise InputError(str(p), "mesh has zero extent")
    return LoadedMesh(str(p), sha, vertices, faces, faces_in)
