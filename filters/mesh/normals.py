"""Vertex normals of a triangle mesh: a geometry helper shared by ATTACH (bone heat's normal
penalty), the glTF writer and the sample's textured glTF."""
from __future__ import annotations

import numpy as np

from lazyrig.mesh.vec import cross_rows, norm_rows

MIN_NORMAL_LENGTH = 1e-20  # a summed normal shorter than this is degenerate: +up instead


def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted unit vertex normals; isolated or degenerate vertices get +up (0, 1, 0)."""
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    a = v[f[:, 0]]
    fn = cross_rows(v[f[:, 1]] - a, v[f[:, 2]] - a)
    idx = f.reshape(-1)
    n = np.stack([np.bincount(idx, weights=np.repeat(fn[:, c], 3), minlength=len(v)) for c in range(3)], axis=1)
    length = norm_rows(n)[:, None]
    bad = length[:, 0] < MIN_NORMAL_LENGTH
    n = np.where(bad[:, None], np.array([0.0, 1.0, 0.0]), n / np.where(bad[:, None], 1.0, length))
    return n
