"""Weights averaged over the surface: neighbouring vertices that picked different bones (a
contour boundary, a Gaussian tie) would otherwise fold the surface into creases when posed.

Plain numpy (no scipy.sparse: its import was the largest piece of a new motion on a cached
mesh). The operator is laid out as scipy's `diags(share) @ adj + diags(keep)` lays it, and each
iteration adds a vertex's terms in that order, as scipy's csr product adds them: the same bits
(the layouts, once per mesh and once per skin: `skin.smoothing_layout`).
"""
from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from lazyrig.mesh.edges import EdgeKeys, face_edges
from lazyrig.mesh.vec import edge_squares, unique
from lazyrig.skin.smoothing_layout import Entries, Neighbours, Terms, own_bits, packed, shut_entries, top_of_rounds
from lazyrig.skin.thresholds import SKIN_THRESHOLDS


@dataclass(frozen=True, eq=False)
class SmoothingStep:
    """(V, V) averaging operator as csr arrays: each row's own entry first (in column order
    where a face names the vertex twice), then its neighbours in column order. Skeleton-free:
    made once per mesh."""

    indptr: np.ndarray  # (V + 1,) int64
    indices: np.ndarray  # (nnz,) int64
    data: np.ndarray  # (nnz,) float64
    by_size: np.ndarray  # (V,) the rows by entries, most first (stable); kept in the skin cache's entries (`pipeline.skin_mesh_cache`), the layout (`neighbours`) no longer reads it
    own_first: bool  # every row's own entry first (no self-loop): slot 0 is the vertex itself

    @property
    def shape(self) -> tuple[int, int]:
        n = len(self.indptr) - 1
        return n, n

    @functools.cached_property
    def neighbours(self) -> Neighbours:
        """The operator's rows by slot in vertex order (`Neighbours`), once per mesh: a skin's
        iterations, reach and layout read it, no per-skin pass over the csr arrays."""
        return Neighbours.of(self.indptr, self.indices, self.data, self.own_first)


def smoothing_step(faces: np.ndarray, n: int, keep: float, points: np.ndarray | None = None,
                   edges: EdgeKeys | None = None) -> SmoothingStep:
    """`keep` of a vertex's own value plus the rest shared equally among its edge neighbours (a
    vertex in no face keeps all of its own). Given the points (body heights), an edge longer
    than smoothing_reach joins nothing: a coarse mesh's long edge (a box figure's shin, knee to
    ankle in one edge) is not a neighbourhood to average over, and a vertex with no shorter edge
    keeps its own weights. `edges`: `edge_keys(faces, n)` where made already (a symmetric one
    is the adjacency's entries, by row then column: both directions of every edge, once each)."""
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    short = edge_squares(points, f, np.float32) <= SKIN_THRESHOLDS.smoothing_reach ** 2 if points is not None and len(f) else None
    if edges is not None and edges.symmetric and (short is None or short.all()):
        return _with_own_share(edges.rows.astype(np.int64), edges.cols.astype(np.int64), n, keep)
    rows, cols = face_edges(f, n)
    rows, cols = np.concatenate([rows, cols]), np.concatenate([cols, rows])  # both directions of each face edge
    if short is not None and not short.all():
        short = np.tile(short.T.ravel(), 2)  # each edge once
        rows, cols = rows[short], cols[short]
    key = unique(rows * rows.dtype.type(n) + cols)  # the adjacency's entries once each, by row then column
    r, c = np.divmod(key, rows.dtype.type(n))
    return _with_own_share(r.astype(np.int64), c.astype(np.int64), n, keep)


def _with_own_share(r: np.ndarray, c: np.ndarray, n: int, keep: float) -> SmoothingStep:
    """diags(share) @ adj + diags(keep) of the 0/1 adjacency entries (r, c) (by row, then
    column), as scipy lays it: a row's own entry first, keep (1 for a lonely vertex), then its
    neighbours' share; a row with a self-loop (a face naming a vertex twice) keeps its column
    order, its own entry share + keep."""
    counts = np.bincount(r, minlength=n)
    loop = np.flatnonzero(r == c)
    own_first = np.ones(n, dtype=np.int64)
    own_first[r[loop]] = 0
    lonely = counts == 0
    share = np.where(lonely, 0.0, (1.0 - keep) / np.maximum(counts, 1).astype(np.float64))
    indptr = np.concatenate([[0], np.cumsum(counts + own_first)])
    indices = np.empty(indptr[-1], dtype=np.int64)
    data = np.empty(indptr[-1])
    if len(loop):
        first = indptr[:-1][own_first == 1]
        indices[first], data[first] = np.flatnonzero(own_first), np.where(lonely, 1.0, keep)[own_first == 1]
        at = np.arange(len(r)) + np.cumsum(own_first)[r]  # entry e of row r moves past the own entries up to r's
    else:  # every row's own entry first: row r's entries move past r + 1 own entries (no cumsum gathered)
        indices[indptr[:-1]], data[indptr[:-1]] = np.arange(n), np.where(lonely, 1.0, keep)
        at = np.arange(1, len(r) + 1) + r
    indices[at], data[at] = c, share[r]
    data[at[loop]] += keep
    size = counts + own_first
    most = int(size.max(initial=0))
    by_size = np.argsort((most - size).astype(np.uint16) if most <= np.iinfo(np.uint16).max else -size, kind="stable")  # 16 bits: a radix sort, the same order
    return SmoothingStep(indptr, indices, data, by_size, bool(own_first.all()))


def smooth_weights(joints: np.ndarray, weights: np.ndarray, faces: np.ndarray, n_joints: int,
                   allowed: np.ndarray | None = None, iterations: int = SKIN_THRESHOLDS.smoothing_iterations,
                   keep: float = SKIN_THRESHOLDS.smoothing_keep, step: SmoothingStep | None = None,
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
    neighbours = step.neighbours
    own = weights > 0
    mine = own_bits(joints, own, n_joints)
    words = neighbours.reach(mine, iterations)
    entries = Entries.of(words)
    lookup = entries.positions(n_joints)
    size = len(entries.col)
    w = np.zeros(size + 1)  # the last: the zero an absent neighbour entry reads
    keys = joints.astype(np.intp) * (n + 1) + np.arange(n)[:, None]  # each own entry's joint * (V + 1) + vertex
    w[:-1] = np.bincount(np.take(lookup, keys[own]), weights[own].astype(np.float64), minlength=size)
    if allowed_by is None and allowed is not None:  # every vertex its own row of the table
        allowed_by = (allowed, np.arange(n))
    shut = None
    if allowed_by is not None:  # a vertex's own joints stay allowed
        table, labels = allowed_by
        shut = shut_entries(words, np.take(packed(np.asarray(table, dtype=bool)), np.asarray(labels, dtype=np.intp), axis=0) | mine, lookup, n_joints)
    terms = Terms.of(entries, neighbours, lookup)
    del lookup, words, keys
    spare = np.zeros_like(w)
    for _ in range(iterations):
        w, spare = terms.apply(w, spare), w
    w = w[:-1]
    del spare, terms  # fresh pages are dear: the reads' memory serves what follows
    if shut is not None:
        w[shut] = -np.inf  # not allowed
    w[~(w > 0)] = -np.inf  # never positive: in place, no new (E,) array
    return top_of_rounds(entries, w, n)
