"""Vertex normals of a triangle mesh: a geometry helper shared by ATTACH (bone heat's normal
penalty), the glTF writer and the sample's textured glTF."""
from __future__ import annotations

import numpy as np

MIN_NORMAL_LENGTH = 1e-20  # a summed normal shorter than this is degenerate: +up instead


def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted unit vertex normals; isolated or degenerate vertices get +up (0, 1, 0).
    An axis at a time ((F, 3) gathers of one coordinate, not (F, 3) rows gathered three times):
    the bits of np.cross of the edges, summed per vertex in corner order and divided by
    np.linalg.norm's length, half the time (a cold rig makes them twice: skin and glTF)."""
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    e1, e2 = [], []
    for k in range(3):
        c = np.take(np.ascontiguousarray(v[:, k]), f)  # (F, 3) the corners' k-th coordinate
        e1.append(c[:, 1] - c[:, 0])
        e2.append(c[:, 2] - c[:, 0])
    idx = f.reshape(-1)
    sums = []
    for i, j in ((1, 2), (2, 0), (0, 1)):  # np.cross's terms, axis by axis: a_i b_j - a_j b_i
        fn = e1[i] * e2[j]
        fn -= e1[j] * e2[i]
        sums.append(np.bincount(idx, weights=np.repeat(fn, 3), minlength=len(v)))
    sq = sums[0] * sums[0]  # ((x^2 + y^2) + z^2): the norm's order
    sq += sums[1] * sums[1]
    sq += sums[2] * sums[2]
    length = np.sqrt(sq, out=sq)
    bad = length < MIN_NORMAL_LENGTH
    length[bad] = 1.0
    out = np.empty((len(v), 3))
    for k in range(3):
        np.divide(sums[k], length, out=out[:, k])
    out[bad] = (0.0, 1.0, 0.0)
    return out
