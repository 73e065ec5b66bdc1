"""Weights averaged over the surface: neighbouring vertices that picked different bones (a
contour boundary, a Gaussian tie) would otherwise fold the surface into creases when posed."""
from __future__ import annotations

import numpy as np

from lazyrig.skin.thresholds import SKIN_THRESHOLDS
from lazyrig.skin.weights import as_sparse, top_of_rows


def smoothing_step(faces: np.ndarray, n: int, keep: float, points: np.ndarray | None = None):
    """(V, V) csr averaging operator: `keep` of a vertex's own value plus the rest shared
    equally among its edge neighbours (a vertex in no face keeps all of its own). Given the
    points (body heights), an edge longer than smoothing_reach joins nothing: a coarse mesh's
    long edge (a box figure's shin, knee to ankle in one edge) is not a neighbourhood to average
    over, and a vertex with no shorter edge keeps its own weights."""
    from scipy import sparse

    f = np.asarray(faces, dtype=np.int64)
    rows = np.concatenate([f[:, 0], f[:, 1], f[:, 2], f[:, 1], f[:, 2], f[:, 0]])
    cols = np.concatenate([f[:, 1], f[:, 2], f[:, 0], f[:, 0], f[:, 1], f[:, 2]])
    if points is not None and len(f):
        length2 = None  # (F, 3) squared length of the edges (0, 1), (1, 2), (2, 0): each edge once, an axis at a time
        for k in range(3):
            c = np.ascontiguousarray(np.asarray(points)[:, k], dtype=np.float32)[f]
            d = c[:, [1, 2, 0]] - c
            d *= d
            length2 = d if length2 is None else length2 + d
        short = length2 <= SKIN_THRESHOLDS.smoothing_reach ** 2
        if not short.all():
            short = np.tile(short.T.ravel(), 2)
            rows, cols = rows[short], cols[short]
    adj = sparse.csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(n, n))
    adj.data[:] = 1.0
    degree = np.asarray(adj.sum(axis=1)).ravel()
    lonely = degree == 0
    step = sparse.diags(np.where(lonely, 0.0, (1.0 - keep) / np.maximum(degree, 1))) @ adj
    return step + sparse.diags(np.where(lonely, 1.0, keep))


def smooth_weights(joints: np.ndarray, weights: np.ndarray, faces: np.ndarray, n_joints: int,
                   allowed: np.ndarray | None = None, iterations: int = SKIN_THRESHOLDS.smoothing_iterations,
                   keep: float = SKIN_THRESHOLDS.smoothing_keep, step=None) -> tuple[np.ndarray, np.ndarray]:
    """Average each vertex's weights with its surface neighbours' a few times, then keep the 4
    largest again: neighbouring vertices that picked different bones (a contour boundary, a
    Gaussian tie) would otherwise fold the surface into creases and spikes when posed.
    `allowed` (V, J) bool limits what a vertex may pick up from its neighbours (a left-leg
    vertex never takes the right leg's joints across the crotch); its own joints stay allowed.
    `step`: `smoothing_step(faces, len(joints), keep)` when the caller already has it."""
    n = len(joints)
    if iterations <= 0 or n == 0 or len(faces) == 0:
        return joints, weights
    if step is None:
        step = smoothing_step(faces, n, keep)
    w = as_sparse(joints, weights, n_joints)
    w.eliminate_zeros()
    own_keys = np.sort(w.tocoo().row.astype(np.int64) * n_joints + w.tocoo().col)
    for _ in range(iterations):
        w = (step @ w).tocsr()
    w = w.tocoo()
    rows, cols, vals = w.row, w.col, w.data
    if allowed is not None:
        keys = rows.astype(np.int64) * n_joints + cols
        pos = np.minimum(np.searchsorted(own_keys, keys), len(own_keys) - 1)
        ok = allowed[rows, cols] | (own_keys[pos] == keys)
        rows, cols, vals = rows[ok], cols[ok], vals[ok]
    return top_of_rows(rows, cols, vals, n)
