"""LMSA quadruple semantics {Orientation, Degree, Distance, MagicNumber} for any tree of joints.

One implementation for motion skeletons and mesh candidate skeletons (seed, definition 4,
eqs. 1-3, 5-6). Everything is name-free and independent of sibling order; all tolerances
are fractions of the skeleton's size H (its extent along up).

Rules (documented choices where the seed is fragile)
----------------------------------------------------
Facing (eq. 5).  O = root, C = centroid of the leaves. Left = up x OC, Dir = Left x up.
  Fallbacks, in order, when the previous cue is degenerate (horizontal part < its threshold):
  1. the seed's OC, if |OC_h| >= 0.02 H;
  2. the feet: mean horizontal direction of the last segments of the low chain ends (leaves
     within 0.12 H of the lowest joint), toes point forward, if >= 0.01 H;
  3. front/back asymmetry: mean horizontal offset of all joints from O, if >= 0.002 H;
  4. the file's convention: +Z projected off up (or -Y when up is along Z).
  A caller that already knows the facing (the mesh side's BodyFrame) passes `facing=`.

Orientation (eq. 6, made robust).  Instead of the sign of oj . Left per joint, whole branches
  are classified: a joint whose parent is middle (0) gets a side from its own subtree S
  (itself and its descendants): with lateral offsets l_q = (q - parent) . Left and
  t = max(0.004 H, 0.05 R) where R is the subtree's reach from the parent, S is left (+1)
  when max l > t and min l >= -t, right (-1) symmetrically, else middle (0) -- a subtree that
  spans both sides (the spine, which carries both arms) or stays within t of the parent's
  sagittal plane (a neck slightly off-centre, the head's end site) is middle. A joint whose
  parent is sided inherits the side (fingers of the left hand are left whatever their
  geometry). The root is middle. So a zero-length first joint of a limb (CMU's LHipJoint,
  MakeHuman's __Clavicle_L) gets the side of the limb it carries.

Distance (eq. 1).  Arc length is measured from the fork: the first joint, walking down from
  the root, with two or more children (Bandai Namco's floor-level joint_Root and a pelvis-
  rooted mesh candidate skeleton then share the same origin: the hips). Joints above the
  fork get 0. Zero-length segments add 0. A joint lies on every chain through it; its chain
  is, among those whose leaf has the joint's own Orientation (all of them if none does), the
  one with the greatest arc length from the fork; ties (within 1e-6 H) go to the leaf that is
  highest, then most forward, then most to the left (body-frame coordinates, never names or
  order). Only the chain's total length matters for the value: the path to the joint is
  unique in a tree. A chain of total length 0 gives 0.

MagicNumber (eqs. 2-3).  Joints of degree >= 3 from the root up to and including the joint.

Theorem 1 check.  Two joints collide when Orientation, Degree and MagicNumber are equal and
  their Distances differ by at most `collision_tol` (0.01). Ties are broken by a geometric key
  (up, then front, then left coordinate of the joint, then arc length from the root); `tie_rank`
  gives the rank inside the collision group and `key(j)` appends it to the quadruple.
  `collisions` lists each colliding pair once, lower rank first.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

FACING_OC_MIN = 0.02
FACING_FEET_MIN = 0.01
FACING_MASS_MIN = 0.002
FEET_BAND = 0.12
FOOT_RISE = 0.03
SIDE_ABS_TOL = 0.004
SIDE_REL_TOL = 0.05
TIE_TOL = 1e-6
COLLISION_TOL = 0.01


@dataclass(frozen=True, eq=False)
class JointSemantics:
    """Per-joint quadruples plus the body frame and chain bookkeeping they came from."""

    orientation: np.ndarray  # (J,) int64 in {-1, 0, +1}: right / middle / left
    degree: np.ndarray  # (J,) int64: parent (0/1) + children
    distance: np.ndarray  # (J,) float64 in [0, 1]
    magic_number: np.ndarray  # (J,) int64
    chain: np.ndarray  # (J,) int64: index into `chains`
    chains: tuple[tuple[int, ...], ...]  # root-to-leaf paths
    up: np.ndarray
    facing: np.ndarray
    left: np.ndarray
    collisions: tuple[tuple[int, int], ...]
    tie_rank: np.ndarray  # (J,) int64: rank inside the joint's collision group (0 if none)
    fork: int  # joint from which Distance is measured
    facing_source: str  # "oc" | "feet" | "mass" | "convention" | "given"
    size: float  # H: extent along up (tolerances are fractions of it)

    @property
    def n_joints(self) -> int:
        return int(self.degree.shape[0])

    def quadruple(self, j: int) -> tuple[int, int, float, int]:
        """(Orientation, Degree, Distance, MagicNumber) of joint j."""
        return (int(self.orientation[j]), int(self.degree[j]), float(self.distance[j]), int(self.magic_number[j]))

    def key(self, j: int) -> tuple[int, int, float, int, int]:
        """The quadruple plus the deterministic tie-break rank (unique per joint up to tolerance)."""
        return self.quadruple(j) + (int(self.tie_rank[j]),)


def _unit(v: np.ndarray) -> np.ndarray:
    n = float(np.linalg.norm(v))
    return v / n if n > 0 else v


def _check_tree(positions: np.ndarray, parents: np.ndarray) -> None:
    n = parents.shape[0]
    if positions.shape != (n, 3):
        raise ValueError("positions must be (J, 3) with one row per parent entry")
    if n == 0 or parents[0] != -1 or np.any(parents[1:] < 0) or np.any(parents[1:] >= np.arange(1, n)):
        raise ValueError("parents must be topologically ordered with a single root at index 0")
    if not np.all(np.isfinite(positions)):
        raise ValueError("joint positions must be finite")


def _ancestry(parents: np.ndarray) -> np.ndarray:
    """anc[j, i] is True when i is j itself or one of its ancestors."""
    n = parents.shape[0]
    anc = np.zeros((n, n), dtype=bool)
    anc[0, 0] = True
    for j in range(1, n):
        anc[j] = anc[parents[j]]
        anc[j, j] = True
    return anc


def _fork(parents: np.ndarray, n_children: np.ndarray) -> int:
    """First joint, walking down from the root, with two or more children (or the leaf)."""
    fork = 0
    while n_children[fork] == 1:
        fork = int(np.flatnonzero(parents == fork)[0])
    return fork


def detect_up(positions: np.ndarray, parents: np.ndarray) -> np.ndarray:
    """Signed axis-aligned up for a skeleton whose file does not say (rest pose, any of T/A/V/I).

    The front/back axis is the thinnest; of the other two the lateral one is the better mirror
    axis (reflecting the joints about the root fits them best); up is the remaining axis,
    signed so that most of the joints' mass lies above the lowest chain ends (the feet are the
    extreme below, the head and arms above the root)."""
    from scipy.spatial import cKDTree

    pos = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    parents = np.asarray(parents, dtype=np.int64)
    n_children = np.bincount(parents[1:], minlength=len(parents))
    rel = pos - pos[_fork(parents, n_children)]
    extent = np.ptp(pos, axis=0) if len(pos) > 1 else np.ones(3)
    size = float(extent.max()) or 1.0
    thin = int(np.argmin(extent))
    others = [a for a in range(3) if a != thin]
    tree = cKDTree(rel)
    misfit = []
    for a in others:
        mirrored = rel.copy()
        mirrored[:, a] *= -1
        misfit.append(float(tree.query(mirrored)[0].mean()))
    lateral = others[int(np.argmin(misfit))] if abs(misfit[0] - misfit[1]) > 1e-9 * size else others[1]
    axis = [a for a in others if a != lateral][0]
    coord = rel[:, axis]
    # The median joint sits above the root's level far more often than below (arms, spine,
    # head above; only legs below); the lowest extreme is where the feet are.
    lo, hi = coord.min(), coord.max()
    mid = 0.5 * (lo + hi)
    above = np.count_nonzero(coord > mid)
    below = np.count_nonzero(coord < mid)
    sign = 1.0 if above >= below else -1.0
    up = np.zeros(3)
    up[axis] = sign
    return up


def _facing(pos: np.ndarray, parents: np.ndarray, leaves: np.ndarray, fork: int, up: np.ndarray, size: float) -> tuple[np.ndarray, str]:
    """Facing from the seed's eq. 5 with the documented fallbacks."""
    def horizontal(v: np.ndarray) -> np.ndarray:
        return v - np.outer(v @ up, up) if v.ndim == 2 else v - (v @ up) * up

    o = pos[fork]
    oc = horizontal(pos[leaves].mean(axis=0) - o)
    if np.linalg.norm(oc) >= FACING_OC_MIN * size:
        return _unit(oc), "oc"
    height = pos @ up
    low = leaves[height[leaves] <= height.min() + FEET_BAND * size]
    feet = []
    for leaf in low:
        a = int(leaf)
        while parents[a] >= 0 and height[a] < height[leaf] + FOOT_RISE * size:
            a = int(parents[a])
        feet.append(horizontal(pos[leaf] - pos[a]))
    if feet:
        f = np.mean(feet, axis=0)
        if np.linalg.norm(f) >= FACING_FEET_MIN * size:
            return _unit(f), "feet"
    m = horizontal(pos.mean(axis=0) - o)
    if np.linalg.norm(m) >= FACING_MASS_MIN * size:
        return _unit(m), "mass"
    conv = np.array([0.0, -1.0, 0.0]) if abs(up[2]) > 0.9 else np.array([0.0, 0.0, 1.0])
    conv = horizontal(conv)
    if np.linalg.norm(conv) < 1e-9:
        conv = horizontal(np.array([1.0, 0.0, 0.0]))
    return _unit(conv), "convention"


def compute_semantics(
    positions: np.ndarray,
    parents: np.ndarray,
    up: np.ndarray | None = None,
    *,
    epsilon: float | None = None,
    facing: np.ndarray | None = None,
    collision_tol: float = COLLISION_TOL,
) -> JointSemantics:
    """LMSA semantics of a tree given rest positions (J, 3) and topologically ordered parents.

    `up` defaults to `detect_up`; `epsilon` overrides the relative side tolerance (0.05 of the
    branch reach); `facing` (any vector with a horizontal part) skips the facing estimate."""
    pos = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    parents = np.asarray(parents, dtype=np.int64).reshape(-1)
    _check_tree(pos, parents)
    n = parents.shape[0]
    up = _unit(np.asarray(up, dtype=np.float64)) if up is not None else detect_up(pos, parents)
    if np.linalg.norm(up) == 0:
        raise ValueError("up must be a non-zero vector")
    rel_tol = SIDE_REL_TOL if epsilon is None else float(epsilon)

    n_children = np.bincount(parents[1:], minlength=n)
    degree = n_children.copy()
    degree[1:] += 1
    leaves = np.flatnonzero(n_children == 0)
    fork = _fork(parents, n_children)
    anc = _ancestry(parents)  # anc[j, i]: i ancestor-or-self of j
    depth = anc.sum(axis=1) - 1

    height = pos @ up
    size = float(np.ptp(height)) if n > 1 else 0.0
    if size <= 0:
        size = float(np.ptp(pos, axis=0).max()) if n > 1 else 0.0
    size = size or 1.0

    if facing is not None:
        f = np.asarray(facing, dtype=np.float64)
        f = f - (f @ up) * up
        if np.linalg.norm(f) == 0:
            raise ValueError("facing must not be parallel to up")
        facing_dir, source = _unit(f), "given"
    else:
        facing_dir, source = _facing(pos, parents, leaves, fork, up, size)
    left = _unit(np.cross(up, facing_dir))
    facing_dir = _unit(np.cross(left, up))

    # --- Orientation: classify each joint's subtree against its parent, then inherit down.
    lateral = pos @ left
    par = np.where(parents >= 0, parents, 0)
    sub = anc.T  # sub[j, q]: q in subtree of j
    rel_lat = np.where(sub, lateral[None, :] - lateral[par][:, None], np.nan)
    reach = np.where(sub, np.linalg.norm(pos[None, :, :] - pos[par][:, None, :], axis=2), 0.0).max(axis=1)
    tol = np.maximum(SIDE_ABS_TOL * size, rel_tol * reach)
    hi = np.nanmax(rel_lat, axis=1)
    lo = np.nanmin(rel_lat, axis=1)
    cls = np.where((hi > tol) & (lo >= -tol), 1, np.where((lo < -tol) & (hi <= tol), -1, 0)).astype(np.int64)
    anc_fork = anc[fork]
    cls[anc_fork] = 0  # the root, any joints above the fork, and the fork are middle
    sided_anc = anc & (cls[None, :] != 0)
    has_side = sided_anc.any(axis=1)
    first = np.argmin(np.where(sided_anc, depth[None, :], n + 1), axis=1)
    orientation = np.where(has_side, cls[first], 0).astype(np.int64)

    # --- Distance: arc length from the fork along the chosen chain.
    seg = np.linalg.norm(pos - pos[par], axis=1)
    seg[0] = 0.0
    arc_root = anc.astype(np.float64) @ seg
    arc = np.maximum(arc_root - arc_root[fork], 0.0)
    arc[anc_fork] = 0.0  # joints from the root down to the fork

    leaf_arc = arc[leaves]
    chains = tuple(tuple(int(i) for i in np.flatnonzero(anc[leaf])) for leaf in leaves)
    through = sub[:, leaves]  # through[j, c]: chain c passes through joint j
    same_side = through & (orientation[leaves][None, :] == orientation[:, None])
    pool = np.where(same_side.any(axis=1)[:, None], same_side, through)
    # Rank leaves once by (length rounded to the tie tolerance, up, front, left), best first.
    tie = TIE_TOL * size
    order = np.lexsort((-(pos[leaves] @ left), -(pos[leaves] @ facing_dir), -height[leaves], -np.round(leaf_arc / tie)))
    rank_of_leaf = np.empty(len(leaves), dtype=np.int64)
    rank_of_leaf[order] = np.arange(len(leaves))
    chain = np.argmin(np.where(pool, rank_of_leaf[None, :], len(leaves) + 1), axis=1).astype(np.int64)
    total = leaf_arc[chain]
    distance = np.where(total > tie, np.clip(arc / np.where(total > 0, total, 1.0), 0.0, 1.0), 0.0)

    # --- MagicNumber (eq. 2): degree >= 3 joints from the root to the joint, inclusive.
    magic = (anc & (degree >= 3)[None, :]).sum(axis=1).astype(np.int64)

    # --- Theorem 1 check with a deterministic geometric tie-break.
    same = (
        (orientation[:, None] == orientation[None, :])
        & (degree[:, None] == degree[None, :])
        & (magic[:, None] == magic[None, :])
        & (np.abs(distance[:, None] - distance[None, :]) <= collision_tol)
    )
    np.fill_diagonal(same, False)
    geo_order = np.lexsort((arc_root, lateral, pos @ facing_dir, height))
    geo_rank = np.empty(n, dtype=np.int64)
    geo_rank[geo_order] = np.arange(n)
    tie_rank = (same & (geo_rank[None, :] < geo_rank[:, None])).sum(axis=1).astype(np.int64)
    ii, jj = np.nonzero(np.triu(same))
    pairs = sorted(
        (int(a), int(b)) if geo_rank[a] < geo_rank[b] else (int(b), int(a)) for a, b in zip(ii, jj)
    )

    return JointSemantics(
        orientation=orientation,
        degree=degree.astype(np.int64),
        distance=distance,
        magic_number=magic,
        chain=chain,
        chains=chains,
        up=up,
        facing=facing_dir,
        left=left,
        collisions=tuple(pairs),
        tie_rank=tie_rank,
        fork=int(fork),
        facing_source=source,
        size=size,
    )


def skeleton_semantics(skeleton, up: np.ndarray | None = None, **kwargs) -> JointSemantics:
    """Semantics of a `lazyrig.skeleton.Skeleton` from its rest positions."""
    return compute_semantics(skeleton.rest_positions, skeleton.parents, up, **kwargs)
