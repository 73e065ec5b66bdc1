"""Is a point inside a triangle mesh? Ray parity along +X, +Y and +Z, majority vote, so a few
holes or loose parts (scans, separately modelled hands) do not flip the answer."""
from __future__ import annotations

import numpy as np


def _parity(tri: np.ndarray, points: np.ndarray, axis: int) -> np.ndarray:
    """Odd number of crossings of the ray from each point along +axis (vectorized)."""
    u, v = [(1, 2), (2, 0), (0, 1)][axis]
    tu, tv, ta = tri[:, :, u], tri[:, :, v], tri[:, :, axis]
    umin, umax = tu.min(axis=1), tu.max(axis=1)
    vmin, vmax = tv.min(axis=1), tv.max(axis=1)
    amax = ta.max(axis=1)
    pu, pv, pa = points[:, u], points[:, v], points[:, axis]
    hit = (
        (pu[:, None] >= umin[None]) & (pu[:, None] <= umax[None])
        & (pv[:, None] >= vmin[None]) & (pv[:, None] <= vmax[None])
        & (pa[:, None] <= amax[None])
    )
    pi, ti = np.nonzero(hit)
    if len(pi) == 0:
        return np.zeros(len(points), dtype=bool)
    a, b, c = tri[ti, 0], tri[ti, 1], tri[ti, 2]
    qu, qv = pu[pi], pv[pi]

    def edge(p0, p1):
        return (p1[:, u] - p0[:, u]) * (qv - p0[:, v]) - (p1[:, v] - p0[:, v]) * (qu - p0[:, u])

    e0, e1, e2 = edge(a, b), edge(b, c), edge(c, a)
    inside2d = ((e0 > 0) & (e1 > 0) & (e2 > 0)) | ((e0 < 0) & (e1 < 0) & (e2 < 0))
    area = e0 + e1 + e2
    ok = inside2d & (np.abs(area) > 0)
    w0, w1, w2 = e1 / np.where(ok, area, 1.0), e2 / np.where(ok, area, 1.0), e0 / np.where(ok, area, 1.0)
    depth = w0 * a[:, axis] + w1 * b[:, axis] + w2 * c[:, axis]
    cross = ok & (depth > pa[pi])
    counts = np.bincount(pi[cross], minlength=len(points))
    return counts % 2 == 1


def inside_mesh(vertices: np.ndarray, faces: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(P,) bool: True where at least two of the three axis rays see an odd number of crossings."""
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if len(pts) == 0:
        return np.zeros(0, dtype=bool)
    v = np.asarray(vertices, dtype=np.float64)
    scale = float(np.ptp(v, axis=0).max()) or 1.0
    jitter = np.array([0.7071e-7, 0.3183e-7, 0.5772e-7]) * scale  # keeps rays off shared edges
    tri = v[np.asarray(faces, dtype=np.int64)]
    votes = sum(_parity(tri, pts + jitter, axis).astype(np.int64) for axis in range(3))
    return votes >= 2
