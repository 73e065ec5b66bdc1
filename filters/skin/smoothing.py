"""Weights averaged over the surface: neighbouring vertices that picked different bones (a
contour boundary, a Gaussian tie) would otherwise fold the surface into creases when posed."""
from __future__ import annotations

import numpy as np

from lazyrig.mesh.vec import edge_squares
from lazyrig.skin.thresholds import SKIN_THRESHOLDS
from lazyrig.skin.weights import as_sparse, top_of_csr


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
        short = edge_squares(points, f, np.float32) <= SKIN_THRESHOLDS.smoothing_reach ** 2  # each edge once
        if not short.all():
            short = np.tile(short.T.ravel(), 2)
            rows, cols = rows[short], cols[short]
    adj = sparse.csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(n, n))
    adj.data[:] = 1.0
    return _with_own_share(adj, keep)


def _with_own_share(adj, keep: float):
    """diags(share) @ adj + diags(keep) for a 0/1 adjacency, laid out as those two scipy products
    lay it (each row's own entry first, then its neighbours in column order, the same values),
    written directly; a self-loop (a face naming a vertex twice) or an unsorted adjacency goes
    through the products."""
    from scipy import sparse

    n = adj.shape[0]
    counts = np.diff(adj.indptr)
    row = np.repeat(np.arange(n), counts)
    degree = counts.astype(np.float64)
    lonely = degree == 0
    share = np.where(lonely, 0.0, (1.0 - keep) / np.maximum(degree, 1))
    if not adj.has_canonical_format or np.any(adj.indices == row):
        return sparse.diags(share) @ adj + sparse.diags(np.where(lonely, 1.0, keep))
    indptr = adj.indptr + np.arange(n + 1)
    indices = np.empty(indptr[-1], dtype=adj.indices.dtype)
    data = np.empty(indptr[-1])
    indices[indptr[:-1]], data[indptr[:-1]] = np.arange(n), np.where(lonely, 1.0, keep)
    rest = np.arange(len(row)) + row + 1  # entry e of row r moves past the r + 1 own entries before it
    indices[rest], data[rest] = adj.indices, share[row]
    return sparse.csr_matrix((data, indices, indptr), shape=(n, n))


def smooth_weights(joints: np.ndarray, weights: np.ndarray, faces: np.ndarray, n_joints: int,
                   allowed: np.ndarray | None = None, iterations: int = SKIN_THRESHOLDS.smoothing_iterations,
                   keep: float = SKIN_THRESHOLDS.smoothing_keep, step=None,
                   allowed_by: tuple[np.ndarray, np.ndarray] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Average each vertex's weights with its surface neighbours' a few times, then keep the 4
    largest again: neighbouring vertices that picked different bones (a contour boundary, a
    Gaussian tie) would otherwise fold the surface into creases and spikes when posed.
    `allowed` (V, J) bool limits what a vertex may pick up from its neighbours (a left-leg
    vertex never takes the right leg's joints across the crotch); its own joints stay allowed.
    `step`: `smoothing_step(faces, len(joints), keep)` when the caller already has it.
    `allowed_by`: (table (R, J), labels (V,)), `allowed` as table[labels] without making it."""
    n = len(joints)
    if iterations <= 0 or n == 0 or len(faces) == 0:
        return joints, weights
    if step is None:
        step = smoothing_step(faces, n, keep)
    w = _sparse_positive(joints, weights, n_joints)
    for _ in range(iterations):
        w = (step @ w).tocsr()
    if allowed_by is None and allowed is not None:  # every vertex its own row of the table
        allowed_by = (allowed, np.arange(n))
    may = None if allowed_by is None else _may(allowed_by[0], allowed_by[1], joints, weights)
    return top_of_csr(w, may)


def _may(table: np.ndarray, labels: np.ndarray, joints: np.ndarray, weights: np.ndarray):
    """(rows, cols) -> whether each entry's row may keep its joint: its label's `table` row
    allows it, or it is one of the row's own joints (a positive weight); per entry, without
    the (V, J) table of every row."""
    flat = np.ascontiguousarray(table, dtype=bool).reshape(-1)
    labels = np.asarray(labels, dtype=np.int64)

    def may(rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
        ok = np.take(flat, np.take(labels, rows) * table.shape[1] + cols)
        for k in range(joints.shape[1]):
            ok |= (np.take(joints[:, k], rows) == cols) & np.take(weights[:, k] > 0, rows)
        return ok

    return may


def _sparse_positive(joints: np.ndarray, weights: np.ndarray, n_joints: int):
    """The positive entries of the (V, 4) table as a (V, J) csr matrix (float64), written
    directly when no row names a joint twice (as `as_sparse` then `eliminate_zeros` give it,
    but for the order within rows, which a product's sums do not depend on)."""
    from scipy import sparse

    pos = weights > 0
    j = joints.astype(np.int64)
    k = j.shape[1]
    twice = np.zeros(len(j), dtype=bool)
    for a in range(k):
        for b in range(a + 1, k):
            twice |= (j[:, a] == j[:, b]) & pos[:, a] & pos[:, b]
    if twice.any():
        w = as_sparse(joints, weights, n_joints)
        w.eliminate_zeros()
        return w
    counts = pos[:, 0].astype(np.int64)
    for a in range(1, k):  # a column at a time: no per-row reduction
        counts += pos[:, a]
    indptr = np.concatenate([[0], np.cumsum(counts)])
    return sparse.csr_matrix((weights[pos].astype(np.float64), j[pos], indptr), shape=(len(j), n_joints))
