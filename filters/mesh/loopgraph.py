"""Small numpy graph routines for joining cut segments into loops, in place of scipy's sparse
connected_components and a k-d tree: the graphs of one cut are small (tens to thousands of
nodes), where scipy's set-up cost (sparse matrix checks, tree building) dominates the work.

`components` numbers components exactly as scipy.sparse.csgraph.connected_components
(undirected) does: in order of each component's smallest node. `gap_pairs` lists the
(end, start) pairs closer than a tolerance in the order a k-d tree query with sorted
neighbours gives (ends ascending, then starts ascending); `gap_pairs_on_planes` the same pairs
among those on one plane, measuring only those (a body of open shells has hundreds of loose
ends per family, spread over its planes: ends x starts distances were most of its join)."""
from __future__ import annotations

import numpy as np

SMALL_GRAPH = 4096  # not tuning: below this many nodes, jumping on without a convergence check is cheaper
UNCHECKED_ROUNDS = 4  # not tuning: doubling rounds before the first convergence test (extra rounds change nothing)
PAIR_BLOCK = 1 << 15  # not tuning: ends x starts distances computed per block (bounds memory to ~1 MB)


def _chain_roots(a: np.ndarray, b: np.ndarray, n: int) -> np.ndarray | None:
    """Each node's smallest node of its component when no node starts or ends two arcs (a cut
    through a manifold: each crossed mesh edge joins the two faces beside it), so that the
    components are paths and cycles: the minimum over each node's successors by pointer
    doubling, then over its predecessors of those minima; None for any other graph."""
    if np.bincount(a, minlength=n).max() > 1 or np.bincount(b, minlength=n).max() > 1:
        return None
    low = np.arange(n, dtype=np.int64)
    for src, dst in ((a, b), (b, a)):  # along the arcs, then against them
        step = np.arange(n, dtype=np.int64)
        step[src] = dst  # a path's last node steps onto itself
        for _ in range(UNCHECKED_ROUNDS):  # a family's loops are longer than 2**UNCHECKED_ROUNDS: no test yet
            low, step = np.minimum(low, low.take(step)), step.take(step)
        while True:  # after round r, low[i]: the minimum over the 2**r nodes from i on
            nxt = np.minimum(low, low.take(step))
            if np.array_equal(nxt, low):  # unchanged once: unchanged for every longer reach
                break
            low, step = nxt, step.take(step)
    return low


def components(a: np.ndarray, b: np.ndarray, n: int) -> tuple[int, np.ndarray]:
    """Connected components of the undirected graph with arcs a[i]-b[i] over n nodes:
    (count, label per node), labels ordered by each component's smallest node."""
    root = np.arange(n, dtype=np.int64)
    if len(a) == 0:
        return n, root
    chains = _chain_roots(a, b, n) if n > SMALL_GRAPH else None  # a family's cut: fewer passes than hooking
    if chains is not None:
        return _ranked(chains, n)
    jumps = range(max(1, int(n).bit_length()))  # pointer jumps that flatten any forest of n nodes
    while True:
        ra, rb = root[a], root[b]
        if not (ra != rb).any():
            break
        low = np.minimum(ra, rb)
        np.minimum.at(root, ra, low)  # hook each root under the smaller root across an arc
        np.minimum.at(root, rb, low)
        for _ in jumps:  # shortcut: every node straight to its root (depth halves per jump)
            nxt = root[root]
            if n > SMALL_GRAPH and (nxt == root).all():
                break
            root = nxt
    return _ranked(root, n)


def _ranked(root: np.ndarray, n: int) -> tuple[int, np.ndarray]:
    """(count, label per node) from each node's root (its component's smallest node):
    np.unique's inverse without sorting, the roots ranked by a running count."""
    is_root = np.zeros(n, dtype=bool)
    is_root[root] = True
    rank = is_root.cumsum() - 1
    return int(rank[-1]) + 1, rank[root]


def gap_pairs(end_pos: np.ndarray, start_pos: np.ndarray, tol: float) -> np.ndarray:
    """(i, j) index pairs with |end_pos[i] - start_pos[j]| <= tol, i ascending then j ascending."""
    if len(end_pos) == 0 or len(start_pos) == 0:
        return np.zeros((0, 2), dtype=np.int64)
    rows = max(1, PAIR_BLOCK // len(start_pos))
    found = []
    for lo in range(0, len(end_pos), rows):
        diff = end_pos[lo : lo + rows, None, :] - start_pos[None, :, :]
        i, j = np.nonzero(np.einsum("ijk,ijk->ij", diff, diff) <= tol * tol)
        found.append(np.column_stack([i + lo, j]))
    return np.concatenate(found).astype(np.int64)


def gap_pairs_on_planes(end_pos: np.ndarray, end_plane: np.ndarray, start_pos: np.ndarray, start_plane: np.ndarray,
                        tol: float) -> np.ndarray:
    """The pairs of gap_pairs(end_pos, start_pos, tol) whose end and start lie on the same plane,
    in its order: each end's same-plane starts listed (ends ascending, starts ascending within),
    their squared distances summed by the very einsum gap_pairs uses (its bits), a block of
    about PAIR_BLOCK pairs at a time."""
    if len(end_pos) == 0 or len(start_pos) == 0:
        return np.zeros((0, 2), dtype=np.int64)
    by_plane = start_plane.argsort(kind="stable")  # starts grouped by plane, ascending within
    planes = start_plane.take(by_plane)
    lo, hi = planes.searchsorted(end_plane, side="left"), planes.searchsorted(end_plane, side="right")
    count = hi - lo
    ends = count.cumsum()
    found, first = [], 0
    while first < len(end_pos):
        last = max(first + 1, int(ends.searchsorted(ends[first] - count[first] + PAIR_BLOCK, side="right")))
        i = np.repeat(np.arange(first, last), count[first:last])
        at = np.arange(len(i)) - np.repeat(ends[first:last] - count[first:last] - (ends[first] - count[first]), count[first:last])
        j = by_plane.take(lo.take(i) + at)
        diff = (end_pos.take(i, axis=0) - start_pos.take(j, axis=0))[:, None, :]
        near = np.einsum("ijk,ijk->ij", diff, diff)[:, 0] <= tol * tol
        found.append(np.column_stack([i[near], j[near]]))
        first = last
    return np.concatenate(found).astype(np.int64)
