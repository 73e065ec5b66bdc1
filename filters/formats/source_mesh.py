"""The user's mesh exactly as given (what gets skinned and exported), and what its readers share.

The preparation (:mod:`lazyrig.mesh.io`) cleans and welds the mesh for analysis; the source-mesh
readers keep what the user made: every vertex (an OBJ corner with its own `vt`/`vn` is its own
vertex, so UV seams stay split), faces, normals, UVs, vertex colours, materials and their
base-colour textures. Readers: obj_read (OBJ + MTL), gltf_mesh_read (glTF/GLB), fbx_mesh_read
(FBX), ply_read (PLY, STL, OFF); :mod:`.mesh_read` picks one by extension.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lazyrig.model.rigged import Material, Texture

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
JPEG_MAGIC = b"\xff\xd8\xff"
DENSE_KEY_RANGE = 4  # keys spanning at most this many times their count are ranked by counting (no sort)


@dataclass(frozen=True, eq=False)
class SourceMesh:
    """A triangle mesh with the attributes the user gave, in the file's own coordinates."""

    vertices: np.ndarray  # (V, 3) float64
    faces: np.ndarray  # (T, 3) int64
    normals: np.ndarray | None = None  # (V, 3), as given
    uvs: np.ndarray | None = None  # (V, 2), v up (OBJ/FBX convention)
    colors: np.ndarray | None = None  # (V, 4) in 0..1
    face_materials: np.ndarray | None = None  # (T,) int64 into materials
    materials: tuple[Material, ...] = ()


def image_mime(data: bytes) -> str:
    """MIME type from an image's magic bytes ("" when neither PNG nor JPEG)."""
    if data.startswith(PNG_MAGIC):
        return "image/png"
    if data.startswith(JPEG_MAGIC):
        return "image/jpeg"
    return ""


def read_texture(path: Path) -> Texture | None:
    """A texture file beside the mesh; None when it is missing (the material keeps its colour)."""
    try:
        data = path.read_bytes()
    except OSError:
        return None
    return Texture(name=path.stem, mime=image_mime(data), data=data, source=str(path))


def unique_rows(*columns: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """np.unique(rows, axis=0) for non-negative-or--1 integer columns via 1-D int64 keys (a
    structured sort is ~20x slower): (unique rows sorted by the first column, inverse)."""
    if len(columns) == 1:
        only = _dense_unique(np.asarray(columns[0], dtype=np.int64))
        if only is not None:
            return only
    key = np.zeros(len(columns[0]), dtype=np.int64)
    for col in columns[::-1]:
        col = np.asarray(col, dtype=np.int64) + 1
        if len(key) and key.min() == key.max():  # one value (an absent column): its dense rank is 0
            dense = np.zeros_like(key)
        else:
            _, dense = np.unique(key, return_inverse=True)
        key = col * (int(dense.max()) + 1 if len(dense) else 1) + dense.reshape(-1)
    first, inverse = _first_and_inverse(key)
    rows = np.stack([np.asarray(c, dtype=np.int64)[first] for c in columns], axis=1)
    return rows, inverse.reshape(-1)


def _dense_unique(col: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """unique_rows(col) when col + 1 (its key) is in _first_and_inverse's counting range: the
    present values are the rows themselves (no first occurrences to find); else None."""
    if not len(col) or col.min() < -1 or col.max() + 1 > DENSE_KEY_RANGE * len(col):
        return None
    present = np.bincount(col + 1) > 0
    return (np.flatnonzero(present) - 1).astype(np.int64)[:, None], (np.cumsum(present) - 1)[col + 1]


def _first_and_inverse(key: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """np.unique(key, return_index=True, return_inverse=True)'s index and inverse; for
    non-negative keys of a range within a few times their count, by counting instead of sorting
    (the same arrays: the unique keys in order, each one's first occurrence)."""
    if len(key) == 0 or key.min() < 0 or key.max() > DENSE_KEY_RANGE * len(key):
        _, first, inverse = np.unique(key, return_index=True, return_inverse=True)
        return first, inverse
    present = np.bincount(key) > 0
    rank = np.cumsum(present) - 1
    first = np.full(len(present), len(key), dtype=np.int64)
    np.minimum.at(first, key, np.arange(len(key), dtype=np.int64))
    return first[present], rank[key]


def fan_triangles(counts: np.ndarray, corner_vertex: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Polygons of `counts` corners (in corner order) fanned into triangles (first, k, k + 1):
    ((T, 3) output vertices of `corner_vertex`, (T,) polygon of each triangle)."""
    counts = np.asarray(counts, dtype=np.int64)
    if len(counts) and counts.min() == counts.max() == 3:  # all triangles: the corners as they stand
        return corner_vertex[: 3 * len(counts)].reshape(-1, 3), np.arange(len(counts))
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64)
    n_tri = np.maximum(counts - 2, 0)
    face_of = np.repeat(np.arange(len(counts)), n_tri)
    k = np.arange(n_tri.sum()) - np.repeat(np.cumsum(n_tri) - n_tri, n_tri) + 1
    first = starts[face_of]
    tri = np.stack([corner_vertex[first], corner_vertex[first + k], corner_vertex[first + k + 1]], axis=1)
    return tri, face_of


def joined(items: list, parts: list[np.ndarray], width: int, fill: float) -> np.ndarray | None:
    """Per-part attribute arrays stacked, `fill` for a part without one (None when no part has any)."""
    if all(x is None for x in items):
        return None
    return np.concatenate([x if x is not None else np.full((len(v), width), fill) for x, v in zip(items, parts)])


def with_default_material(materials: tuple[Material, ...], face_materials: np.ndarray
                          ) -> tuple[tuple[Material, ...], np.ndarray]:
    """Faces with no material (-1) get a "default" material of their own, when there are materials."""
    if materials and (face_materials < 0).any():
        materials = materials + (Material(name="default"),)
        face_materials = np.where(face_materials < 0, len(materials) - 1, face_materials)
    return materials, face_materials
