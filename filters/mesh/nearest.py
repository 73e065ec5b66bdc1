"""Each working vertex's nearest chain candidate, found once for two users: the extra limbs
(`extra_limbs.unexplained`: the distance and the candidate's radius) and the mirror plane's
limb shares (`symmetry.find_mirror_plane`: the candidate's chain). Each used to build its own
k-d tree of the same candidates (in another order) and query every vertex.

One query for the two nearest candidates serves both exactly: where the nearest is nearer than
the second by more than TIE_GAP (relative), it is the one candidate any nearest-neighbour
search returns, whatever the tree (a k-d tree computes each pair's distance the same way, and
its pruning errs by far less than TIE_GAP), with the same distance. Where the two are about as
near (a candidate shared by two chains, an equidistant vertex), the answer depends on the
tree's traversal: those rows are left to the caller's own tree (`index` -1)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

TIE_GAP = 1e-9  # not tuning: a margin far above a k-d tree's rounding (a few ulps), far below real gaps


@dataclass(frozen=True, eq=False)
class NearestCandidates:
    """The chains' candidates and each vertex's nearest among them."""

    points: np.ndarray  # (P, 3) the candidates, chain after chain (each chain's ids in order)
    chain: np.ndarray  # (P,) the chain (index into roles) of each row
    roles: tuple  # each chain's role, in chain order
    dist: np.ndarray  # (V,) distance to the nearest, as cKDTree(points).query(v) gives it
    index: np.ndarray  # (V,) its row of points; -1 where the second nearest is about as near


def nearest_candidates(v: np.ndarray, positions: np.ndarray, chains: list) -> NearestCandidates:
    """The nearest chain candidate (chains: (role, side, ids)) of every vertex v, one query."""
    from scipy.spatial import cKDTree  # here: a cached rig imports this module, never runs it

    ids = [np.asarray(c, dtype=np.int64) for _, _, c in chains]
    points = positions[np.concatenate(ids)]
    chain = np.repeat(np.arange(len(ids)), [len(c) for c in ids])
    d, i = cKDTree(points).query(v, k=2)
    clear = d[:, 1] - d[:, 0] > TIE_GAP * d[:, 1]
    return NearestCandidates(points, chain, tuple(role for role, _, _ in chains), d[:, 0].copy(),
                             np.where(clear, i[:, 0], -1))


def nearest_rows(near: NearestCandidates, tree_points: np.ndarray, row_of: np.ndarray, v: np.ndarray):
    """(distance, row of tree_points) of every vertex's nearest, as cKDTree(tree_points).query(v)
    gives them, where tree_points[row_of[r]] is near.points[r]: the clear rows from `near`, the
    others from that tree itself."""
    from scipy.spatial import cKDTree

    dist, idx = near.dist.copy(), np.take(row_of, np.maximum(near.index, 0))
    ask = np.flatnonzero(near.index < 0)
    if ask.size:
        dist[ask], idx[ask] = cKDTree(tree_points).query(v[ask])
    return dist, idx
