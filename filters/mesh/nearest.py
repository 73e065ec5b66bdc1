"""Each working vertex's nearest chain candidate, found once for two users: the extra limbs
(`extra_limbs.unexplained`: the distance and the candidate's radius) and the mirror plane's
limb shares (`symmetry.find_mirror_plane`: the candidate's chain). Each used to build its own
k-d tree of the same candidates (in another order) and query every vertex.

One query for the two nearest candidates serves both exactly: where the nearest is nearer than
the second by more than TIE_GAP (relative), it is the one candidate any nearest-neighbour
search returns, whatever the tree (a k-d tree computes each pair's distance the same way, and
its pruning errs by far less than TIE_GAP), with the same distance. Where the two are about as
near (a candidate shared by two chains, an equidistant vertex), the answer depends on the
tree's traversal: those rows are left to the caller's own tree (`index` -1).

Every k-d tree of the package comes from `kd_tree`: scipy's cKDTree itself, its compiled module
loaded on its own (~3 ms CPU) when the process has not imported scipy.spatial, whose package
import (qhull, scipy.special, rotations; ~0.08 s CPU even where scipy.sparse.csgraph has brought
scipy.linalg in) a rig never uses. The same class,
so the same answers bit for bit, ties included (a numpy grid could not give the k-d tree's
order of a ball query, on which the re-cuts' sums depend, and was several times slower)."""
from __future__ import annotations

import functools
import importlib.machinery
import importlib.util
import os
import sys
from dataclasses import dataclass

import numpy as np

from lazyrig.memo import kept, remembered

CKDTREE_MODULE = "scipy.spatial._ckdtree"  # not tuning: where scipy keeps cKDTree (scipy.spatial re-exports it)

PROBE_ROWS = 256  # not tuning: rows `nearest_within` tries first (about 2 % of a 13k-vertex query)
PROBE_SHARE = 0.9  # not tuning: below this share found within the bound, the plain query is the cheaper one
TIE_GAP = 1e-9  # not tuning: a margin far above a k-d tree's rounding (a few ulps), far below real gaps
MEMBER_K = 8  # not tuning: neighbours `nearest_member` asks first (makehuman_base: 53 of its 970 unlabelled vertices have no labelled one among 8, 3 among 16, none among 32)
MEMBER_K_GROWTH = 4  # not tuning: the factor by which it asks the rows left again (8, 32, 128)
MEMBER_K_LIMIT = 128  # not tuning: past this many neighbours the rows left are asked a tree of the members alone
WORK_TREE = "work_vertex_tree"  # memo key (lazyrig.memo): the prepared mesh's k-d tree of its working vertices


@dataclass(frozen=True, eq=False)
class NearestCandidates:
    """The chains' candidates and each vertex's nearest among them."""

    points: np.ndarray  # (P, 3) the candidates, chain after chain (each chain's ids in order)
    chain: np.ndarray  # (P,) the chain (index into roles) of each row
    roles: tuple  # each chain's role, in chain order
    dist: np.ndarray  # (V,) distance to the nearest, as cKDTree(points).query(v) gives it
    index: np.ndarray  # (V,) its row of points; -1 where the second nearest is about as near
    tree: object = None  # kd_tree(points), built for the query (nearest_rows asks it again over the same points)


def kd_tree(points: np.ndarray, **options):
    """scipy.spatial.cKDTree(points, **options), without importing the scipy.spatial package."""
    return ckdtree_class()(points, **options)


def same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    """Whether two arrays hold the same float64 values bit for bit (a k-d tree built over either
    is the same tree: the same answers)."""
    a, b = np.asarray(a), np.asarray(b)
    if a.shape != b.shape or a.dtype != np.float64 or b.dtype != np.float64:
        return False
    return a is b or bool(np.array_equal(np.ascontiguousarray(a).view(np.int64), np.ascontiguousarray(b).view(np.int64)))


def work_tree(prepared, points: np.ndarray):
    """kd_tree(points); where the points are the prepared mesh's working vertices bit for bit, the
    one tree of them remembered on the mesh (prepare's own, `keep_work_tree`, or built here once):
    prepare, the skin's shells and touching pairs and the input vertices' nearest working vertex
    each built it again (the same tree: the same answers)."""
    work = getattr(prepared, "work_vertices", None)
    if work is None or not same_bits(points, work):
        return kd_tree(points)
    return remembered(prepared, WORK_TREE, lambda: kd_tree(work))


def kept_work_tree(prepared):
    """The prepared mesh's remembered tree of its working vertices, or None (nothing is built)."""
    return kept(prepared, WORK_TREE)


def keep_work_tree(prepared, tree) -> None:
    """Remember `tree` (kd_tree(prepared.work_vertices), built by prepare) on the prepared mesh."""
    remembered(prepared, WORK_TREE, lambda: tree)


def nearest_member(tree, points: np.ndarray, member: np.ndarray) -> np.ndarray:
    """(P,) each point's nearest member row of tree.data (`member`: (N,) bool), as a tree of the
    member rows alone would answer it, or -1 where this cannot tell. The tree's k nearest
    (MEMBER_K, growing to MEMBER_K_LIMIT for the rows left): where the nearest member among them
    is strictly nearer than the next member among them and than the k-th neighbour (every row not
    returned is at least that far), it is the unique nearest member, which any exact search
    returns (a pair's distance is computed the same way in any tree). Rows with no member among
    the k nearest, or two members at the least distance (a tie, answered by the other tree's
    traversal), stay -1."""
    points = np.asarray(points, dtype=np.float64)
    out = np.full(len(points), -1, dtype=np.int64)
    ask, k = np.arange(len(points)), MEMBER_K
    while ask.size and k <= MEMBER_K_LIMIT:
        kk = min(k, tree.n)
        d, i = tree.query(np.take(points, ask, axis=0), k=kk)
        d, i = d.reshape(len(ask), kk), i.reshape(len(ask), kk)
        is_member = np.take(member, i)
        first = np.argmax(is_member, axis=1)
        rows = np.arange(len(ask))
        found = is_member[rows, first]
        later = is_member.copy()
        later[rows, first] = False
        tied = later.any(axis=1)  # another member among them: where as near as the first, a tie
        second = np.where(tied, d[rows, np.argmax(later, axis=1)], d[:, -1])
        best = d[rows, first]
        sure = found & (best < second)  # (second <= d[:, -1]: nearer than every row not returned too)
        out[ask[sure]] = i[rows[sure], first[sure]]
        if kk == tree.n:
            break
        ask, k = ask[~sure & ~tied], k * MEMBER_K_GROWTH  # none found, or the first at the k-th distance
    return out


def tree_loaded() -> bool:
    """Whether this process has scipy's k-d tree already (kd_tree then costs no import)."""
    return "scipy.spatial" in sys.modules or CKDTREE_MODULE in sys.modules


@functools.cache
def ckdtree_class() -> type:
    """scipy's cKDTree class: scipy.spatial's when the process has it (or the compiled module
    cannot be found alone), else from its compiled module loaded by itself and registered
    under its own name (a later `import scipy.spatial` then finds it: one class)."""
    if tree_loaded():
        return _package_class()
    import scipy

    folder = os.path.join(os.path.dirname(scipy.__file__), "spatial")
    names = [n for n in sorted(os.listdir(folder)) if n.startswith("_ckdtree.") and n.endswith(tuple(importlib.machinery.EXTENSION_SUFFIXES))]
    if not names:
        return _package_class()
    spec = importlib.util.spec_from_file_location(CKDTREE_MODULE, os.path.join(folder, names[0]))
    try:
        module = importlib.util.module_from_spec(spec)
        sys.modules[CKDTREE_MODULE] = module
        spec.loader.exec_module(module)
        return module.cKDTree
    except Exception:  # noqa: BLE001  (another scipy layout: the package import, as before)
        sys.modules.pop(CKDTREE_MODULE, None)
        return _package_class()


def _package_class() -> type:
    """cKDTree through the scipy.spatial package (its compiled module, when already loaded alone)."""
    module = sys.modules.get(CKDTREE_MODULE)
    if module is not None and hasattr(module, "cKDTree"):
        return module.cKDTree
    from scipy.spatial import cKDTree

    return cKDTree


def brute_nearest_distance(points: np.ndarray, data: np.ndarray, block: int) -> np.ndarray:
    """(P,) each point's distance to its nearest row of `data`, by brute force `block` points at a
    time (their (block, N) squared distances summed x, y, z in that order, the least one's sqrt:
    cKDTree.query's distance bit for bit): for a few hundred rows, cheaper than building a tree
    (and importing scipy)."""
    pts, s = np.asarray(points, dtype=np.float64), np.asarray(data, dtype=np.float64)
    out, step = np.empty(len(pts)), max(1, block)
    for i in range(0, len(pts), step):
        p = pts[i : i + step]
        total = np.subtract.outer(p[:, 0], s[:, 0])
        total *= total
        for k in (1, 2):
            d = np.subtract.outer(p[:, k], s[:, k])
            d *= d
            total += d
        out[i : i + step] = total.min(axis=1)
    return np.sqrt(out, out=out)


def nearest_within(tree, points: np.ndarray, bound: float) -> tuple[np.ndarray, np.ndarray]:
    """tree.query(points) (distance, index), bit for bit, the rows with a nearest point closer
    than `bound` found by a bounded search (much cheaper where most points have one that close:
    a reflected vertex of a mirror-symmetric body lands on its partner). A bounded two-nearest
    query finds the rows whose nearest is closer than `bound` and strictly closer than any other
    point (every other is at least the second distance, or at least `bound`, away): that nearest
    is the one any search returns, at the same distance (the tree computes a point pair's
    distance the same way however it got there). The other rows (none so close, or a tie, whose
    answer depends on the tree's traversal) are asked the tree's plain query. Where a probe of
    PROBE_ROWS evenly strided rows finds fewer than PROBE_SHARE so close (an asymmetric body),
    all rows are asked the plain query at once (the bounded one would cost more there)."""
    found = pairing(tree, points, bound)
    return found.dist, found.idx


@dataclass(frozen=True, eq=False)
class Pairing:
    """Points' nearest data rows as tree.query gives them, and how far every other row is at least."""

    points: np.ndarray  # (n, 3) the points asked
    dist: np.ndarray  # (n,) tree.query(points)[0]
    idx: np.ndarray  # (n,) tree.query(points)[1]
    floor: np.ndarray  # (n,) every other data row is at least this far from the point (0: not known)


def pairing(tree, points: np.ndarray, bound: float, before: Pairing | None = None) -> Pairing:
    """nearest_within's answers with each row's floor (the second distance, or `bound` where the
    bounded search found no second). With `before`, the pairing of the same rows' points before
    they moved: a row whose point moved by s keeps its partner where before.dist + s stays below
    before.floor - s by TIE_GAP (the old partner is then at most d + s away, every other row at
    least floor - s: it is the unique nearest, which any search returns), its distance computed
    as the tree computes it (`tree_distance`); only the other rows are searched again."""
    points = np.asarray(points, dtype=np.float64)
    if before is None or before.points.shape != points.shape:
        return _searched(tree, points, bound)
    shift = tree_distance(points, before.points)
    lower = before.floor - shift
    kept = before.dist + shift < lower * (1.0 - TIE_GAP)
    if not kept.all():
        again = np.flatnonzero(~kept)
        found = _searched(tree, np.take(points, again, axis=0), bound)
    idx = np.where(kept, before.idx, 0)
    dist = tree_distance(points, np.take(tree.data, idx, axis=0))
    floor = np.where(kept, lower * (1.0 - TIE_GAP), 0.0)
    if not kept.all():
        dist[again], idx[again], floor[again] = found.dist, found.idx, found.floor
    return Pairing(points, dist, idx, floor)


def tree_distance(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(n,) distances of rows a[i], b[i] as cKDTree computes a pair's (p = 2): the squares of the
    differences summed x, y, z in that order, then the square root."""
    d = a - b
    total = d[:, 0] * d[:, 0]
    total += d[:, 1] * d[:, 1]
    total += d[:, 2] * d[:, 2]
    return np.sqrt(total, out=total)


def _searched(tree, points: np.ndarray, bound: float) -> Pairing:
    """`pairing` without a pairing before: the bounded search, the plain query for the rest."""
    none = np.zeros(len(points))
    if len(points) > PROBE_ROWS:
        probe = tree.query(points[:: len(points) // PROBE_ROWS], k=2, distance_upper_bound=bound)[0]
        if np.count_nonzero(probe[:, 0] < probe[:, 1]) < PROBE_SHARE * len(probe):
            return Pairing(points, *tree.query(points), none)
    d, i = tree.query(points, k=2, distance_upper_bound=bound)
    dist, idx = d[:, 0].copy(), i[:, 0].copy()
    floor = np.where(np.isfinite(d[:, 1]), d[:, 1], bound)
    rest = np.flatnonzero(~(d[:, 0] < d[:, 1]))  # none within the bound (inf, inf), or a tie
    if rest.size:
        dist[rest], idx[rest] = tree.query(np.take(points, rest, axis=0))
        floor[rest] = 0.0
    return Pairing(points, dist, idx, floor)


def nearest_candidates(v: np.ndarray, positions: np.ndarray, chains: list) -> NearestCandidates:
    """The nearest chain candidate (chains: (role, side, ids)) of every vertex v, one query."""
    ids = [np.asarray(c, dtype=np.int64) for _, _, c in chains]
    points = positions[np.concatenate(ids)]
    chain = np.repeat(np.arange(len(ids)), [len(c) for c in ids])
    tree = kd_tree(points)
    d, i = tree.query(v, k=2)
    clear = d[:, 1] - d[:, 0] > TIE_GAP * d[:, 1]
    return NearestCandidates(points, chain, tuple(role for role, _, _ in chains), d[:, 0].copy(),
                             np.where(clear, i[:, 0], -1), tree)


def nearest_rows(near: NearestCandidates, tree_points: np.ndarray, row_of: np.ndarray, v: np.ndarray):
    """(distance, row of tree_points) of every vertex's nearest, as cKDTree(tree_points).query(v)
    gives them, where tree_points[row_of[r]] is near.points[r]: the clear rows from `near`, the
    others from that tree itself."""
    dist, idx = near.dist.copy(), np.take(row_of, np.maximum(near.index, 0))
    ask = np.flatnonzero(near.index < 0)
    if ask.size:
        tree = near.tree if near.tree is not None and same_bits(tree_points, near.points) else kd_tree(tree_points)
        dist[ask], idx[ask] = tree.query(v[ask])
    return dist, idx
