"""LMSA quadruple semantics {Orientation, Degree, Distance, MagicNumber} for any tree of joints.

One implementation for motion skeletons and mesh candidate skeletons (seed, definition 4,
eqs. 1-3, 5-6). Everything is name-free and independent of sibling order; all tolerances
are fractions of the skeleton's size H (its extent along up).

Rules (documented choices where the seed is fragile)
----------------------------------------------------
The fork is the first joint, walking down from the root, with two or more children (the root
itself for an unbranched chain): the hips, also for Bandai Namco's floor-level joint_Root,
and the root of a pelvis-rooted mesh candidate skeleton. It stands in for the seed's root O.

Facing (eq. 5).  O = fork, C = centroid of the leaves. Left = up x OC, Dir = Left x up.
  Fallbacks, in order, when the previous cue is degenerate (horizontal part < its threshold):
  1. the seed's OC, if |OC_h| >= 0.02 H;
  2. the feet: mean horizontal direction of the last segments of the low chain ends (leaves
     within 0.12 H of the lowest joint; from the leaf back to the first joint 0.03 H above it,
     kept only when its horizontal part is at least half its rise: a foot, not a shin), toes
     point forward, if >= 0.01 H;
  3. front/back asymmetry: mean horizontal offset of all joints from O, if >= 0.002 H;
  4. the file's convention: +Z projected off up (or -Y when up is along Z).
  A caller that already knows the facing (the mesh side's BodyFrame) passes `facing=`.
  (`lazyrig.fit.facing`.)

Orientation (eq. 6, made robust).  Instead of the sign of oj . Left per joint, whole branches
  are classified: a joint whose parent is middle (0) gets a side from its own subtree S
  (itself and its descendants): with lateral offsets l_q = (q - parent) . Left and
  t = max(0.0025 H, epsilon R), epsilon = 0.05, R the subtree's reach from the parent, S is
  left (+1) when max l > t and min l >= -t, right (-1) symmetrically, else middle (0) -- a
  subtree that spans both sides (the spine, which carries both arms) or stays within t of the
  parent's sagittal plane (a neck slightly off-centre, the head's end site) is middle. A joint
  whose parent is sided inherits the side (fingers of the left hand are left whatever their
  geometry). The root, the joints above the fork and the fork are middle. So a zero-length
  first joint of a limb (CMU's LHipJoint, MakeHuman's __Clavicle_L) gets the side of the limb
  it carries, and the clavicle, whose own oj . Left is nearly 0, is sided.

Distance (eq. 1).  Arc length from the fork; joints above the fork get 0; zero-length
  segments add 0. A joint lies on every chain through it; its chain
  is, among those whose leaf has the joint's own Orientation (all of them if none does), the
  one whose leaf is farthest (straight line) from the fork -- the top of the head for the trunk
  (not a zig-zag jaw/tongue chain of face bones, not an arm), the finger or toe tip for a
  limb; ties (within 1e-6 H) go to the leaf that is highest, then most forward, then most to
  the left (body-frame coordinates, never names or order). Distance is the arc length to the
  joint over the arc length of that chain (eq. 1); only the normaliser depends on the choice,
  since the path to the joint is unique in a tree. A chain of total length 0 gives 0.

MagicNumber (eqs. 2-3).  Joints of degree >= 3 from the root up to and including the joint.

Theorem 1 check.  Two joints collide when Orientation, Degree and MagicNumber are equal and
  their Distances differ by at most `FitThresholds.collision_tol` (0.01). Ties are broken by a geometric key
  (up, then front, then left coordinate of the joint, then arc length from the root, depth,
  subtree size and the subtree's centroid; joints equal in all of these are interchangeable); `tie_rank`
  gives the rank inside the collision group and `key(j)` appends it to the quadruple.
  `collisions` lists each colliding pair once, lower rank first.

Up and pose.  `skeleton_up` finds a signed axis-aligned up from the body's mirror symmetry (for
  files that do not say; MakeHuman's BVHs are Z-up). `semantics_pose` / `motion_semantics` use
  a motion's rest pose unless it is not an upright body (Bandai Namco's, whose offsets all point
  along +X), then the mean over frames of the pose relative to the fork.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lazyrig.fit.facing import seed_facing
from lazyrig.fit.joint_tree import ancestry, check_tree, fork_joint, segment_lengths, unit
from lazyrig.fit.mirror_plane import best_mirrors
from lazyrig.fit.thresholds import FIT_THRESHOLDS, FitThresholds
from lazyrig.fit.upright import rest_pose_is_upright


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


@dataclass(frozen=True, eq=False)
class _Structure:
    """Structure of the tree the quadruples are computed on (one pass, shared by every step)."""

    parents: np.ndarray
    par: np.ndarray  # parents with the root mapped to itself
    degree: np.ndarray
    leaves: np.ndarray
    fork: int
    anc: np.ndarray  # anc[j, i]: i ancestor-or-self of j
    depth: np.ndarray

    @classmethod
    def of(cls, parents: np.ndarray) -> "_Structure":
        n_children = np.bincount(parents[1:], minlength=parents.shape[0])
        degree = n_children.copy()
        degree[1:] += 1
        anc = ancestry(parents)
        return cls(parents=parents, par=np.where(parents >= 0, parents, 0), degree=degree,
                   leaves=np.flatnonzero(n_children == 0), fork=fork_joint(parents, n_children), anc=anc,
                   depth=anc.sum(axis=1) - 1)


@dataclass(frozen=True, eq=False)
class _Frame:
    """The body frame the quadruples are read in: up, facing, left, size H and heights."""

    up: np.ndarray
    facing: np.ndarray
    left: np.ndarray
    source: str
    size: float
    height: np.ndarray


def _size(pos: np.ndarray, height: np.ndarray) -> float:
    """H: the extent along up (else the largest extent, else 1)."""
    n = len(pos)
    size = float(np.ptp(height)) if n > 1 else 0.0
    if size <= 0:
        size = float(np.ptp(pos, axis=0).max()) if n > 1 else 0.0
    return size or 1.0


def _frame(pos: np.ndarray, tree: _Structure, up: np.ndarray, facing: np.ndarray | None, th: FitThresholds) -> _Frame:
    """Up, facing (given or `seed_facing`), left = up x facing and the size H."""
    height = pos @ up
    size = _size(pos, height)
    if facing is not None:
        f = np.asarray(facing, dtype=np.float64)
        f = f - (f @ up) * up
        if np.linalg.norm(f) == 0:
            raise ValueError("facing must not be parallel to up")
        facing_dir, source = unit(f), "given"
    else:
        facing_dir, source = seed_facing(pos, tree.parents, tree.leaves, tree.fork, up, size, th)
    left = unit(np.cross(up, facing_dir))
    return _Frame(up=up, facing=unit(np.cross(left, up)), left=left, source=source, size=size, height=height)


def _orientation(pos: np.ndarray, tree: _Structure, fr: _Frame, th: FitThresholds) -> np.ndarray:
    """Orientation: classify each joint's subtree against its parent, then inherit down."""
    anc, par, n = tree.anc, tree.par, len(pos)
    lateral = pos @ fr.left
    sub = anc.T  # sub[j, q]: q in subtree of j
    rel_lat = lateral[None, :] - lateral[par][:, None]
    sq = np.einsum("ij,ij->i", pos, pos)
    dist2 = sq[par][:, None] + sq[None, :] - 2.0 * (pos[par] @ pos.T)  # |q - parent(j)|^2
    reach = np.sqrt(np.maximum(np.where(sub, dist2, 0.0).max(axis=1), 0.0))
    tol = np.maximum(th.side_abs_tol * fr.size, th.side_rel_tol * reach)
    hi = np.where(sub, rel_lat, -np.inf).max(axis=1)
    lo = np.where(sub, rel_lat, np.inf).min(axis=1)
    cls = np.where((hi > tol) & (lo >= -tol), 1, np.where((lo < -tol) & (hi <= tol), -1, 0)).astype(np.int64)
    cls[anc[tree.fork]] = 0  # the root, any joints above the fork, and the fork are middle
    sided_anc = anc & (cls[None, :] != 0)
    has_side = sided_anc.any(axis=1)
    first = np.argmin(np.where(sided_anc, tree.depth[None, :], n + 1), axis=1)
    return np.where(has_side, cls[first], 0).astype(np.int64)


def _arcs(pos: np.ndarray, tree: _Structure) -> tuple[np.ndarray, np.ndarray]:
    """Arc length from the root, and from the fork (0 from the root down to the fork)."""
    seg = segment_lengths(pos, tree.parents)
    arc_root = tree.anc.astype(np.float64) @ seg
    arc = np.maximum(arc_root - arc_root[tree.fork], 0.0)
    arc[tree.anc[tree.fork]] = 0.0  # joints from the root down to the fork
    return arc_root, arc


def _chain_choice(pos: np.ndarray, tree: _Structure, fr: _Frame, orientation: np.ndarray, th: FitThresholds) -> np.ndarray:
    """Per joint, the chain (leaf index) that normalises its Distance: of the chains through it
    with a leaf of its own side (else all), the leaf ranked first by (straight distance from the
    fork rounded to the tie tolerance, up, front, left)."""
    leaves = tree.leaves
    through = tree.anc.T[:, leaves]  # through[j, c]: chain c passes through joint j
    same_side = through & (orientation[leaves][None, :] == orientation[:, None])
    pool = np.where(same_side.any(axis=1)[:, None], same_side, through)
    tie = th.tie_tol * fr.size
    reach_leaf = np.linalg.norm(pos[leaves] - pos[tree.fork], axis=1)
    order = np.lexsort((
        -np.round(pos[leaves] @ fr.left / tie), -np.round(pos[leaves] @ fr.facing / tie),
        -np.round(fr.height[leaves] / tie), -np.round(reach_leaf / tie),
    ))
    rank_of_leaf = np.empty(len(leaves), dtype=np.int64)
    rank_of_leaf[order] = np.arange(len(leaves))
    return np.argmin(np.where(pool, rank_of_leaf[None, :], len(leaves) + 1), axis=1).astype(np.int64)


def _distance(arc: np.ndarray, tree: _Structure, chain: np.ndarray, size: float, th: FitThresholds) -> np.ndarray:
    """Distance (eq. 1): arc length from the fork over the arc length of the joint's chain."""
    total = arc[tree.leaves][chain]
    tie = th.tie_tol * size
    return np.where(total > tie, np.clip(arc / np.where(total > 0, total, 1.0), 0.0, 1.0), 0.0)


def _geometric_rank(pos: np.ndarray, tree: _Structure, fr: _Frame, arc_root: np.ndarray) -> np.ndarray:
    """Rank of each joint by the geometric tie-break key (up, front, left, arc from the root,
    depth, subtree size, subtree centroid), free of float noise."""
    sub = tree.anc.T
    subtree_size = sub.sum(axis=1)
    centroid = (sub.astype(np.float64) @ pos) / subtree_size[:, None]  # where the subtree goes
    size, left, facing, up = fr.size, fr.left, fr.facing, fr.up
    q = lambda v: np.round(v / (1e-9 * size))  # noqa: E731  (keys free of float noise)
    geo_order = np.lexsort((
        q(centroid @ left), q(centroid @ facing), q(centroid @ up), subtree_size, tree.depth, q(arc_root),
        q(pos @ left), q(pos @ facing), q(fr.height),
    ))
    geo_rank = np.empty(len(pos), dtype=np.int64)
    geo_rank[geo_order] = np.arange(len(pos))
    return geo_rank


def _collisions(orientation: np.ndarray, degree: np.ndarray, distance: np.ndarray, magic: np.ndarray,
                geo_rank: np.ndarray, th: FitThresholds) -> tuple[np.ndarray, tuple]:
    """Theorem 1 check: each joint's rank inside its collision group, and the colliding pairs
    (each once, lower rank first)."""
    same = (
        (orientation[:, None] == orientation[None, :])
        & (degree[:, None] == degree[None, :])
        & (magic[:, None] == magic[None, :])
        & (np.abs(distance[:, None] - distance[None, :]) <= th.collision_tol)
    )
    np.fill_diagonal(same, False)
    tie_rank = (same & (geo_rank[None, :] < geo_rank[:, None])).sum(axis=1).astype(np.int64)
    ii, jj = np.nonzero(np.triu(same))
    swap = geo_rank[ii] > geo_rank[jj]
    first, second = np.where(swap, jj, ii), np.where(swap, ii, jj)
    by = np.lexsort((second, first))
    return tie_rank, tuple(zip(first[by].tolist(), second[by].tolist()))


def compute_semantics(
    positions: np.ndarray,
    parents: np.ndarray,
    up: np.ndarray | None = None,
    *,
    facing: np.ndarray | None = None,
    thresholds: FitThresholds = FIT_THRESHOLDS,
) -> JointSemantics:
    """LMSA semantics of a tree given rest positions (J, 3) and topologically ordered parents.

    `up` defaults to `skeleton_up`; `facing` (any vector with a horizontal part) skips the
    facing estimate; `thresholds` carries the side and collision tolerances."""
    pos, tree, fr = _tree_frame(positions, parents, up, facing, thresholds)
    up = fr.up
    orientation = _orientation(pos, tree, fr, thresholds)
    arc_root, arc = _arcs(pos, tree)
    chain = _chain_choice(pos, tree, fr, orientation, thresholds)
    distance = _distance(arc, tree, chain, fr.size, thresholds)
    # MagicNumber (eq. 2): degree >= 3 joints from the root to the joint, inclusive.
    magic = (tree.anc & (tree.degree >= 3)[None, :]).sum(axis=1).astype(np.int64)
    geo_rank = _geometric_rank(pos, tree, fr, arc_root)
    tie_rank, pairs = _collisions(orientation, tree.degree, distance, magic, geo_rank, thresholds)
    return JointSemantics(
        orientation=orientation, degree=tree.degree.astype(np.int64), distance=distance, magic_number=magic,
        chain=chain, chains=tuple(tuple(int(i) for i in np.flatnonzero(tree.anc[leaf])) for leaf in tree.leaves),
        up=up, facing=fr.facing, left=fr.left, collisions=pairs, tie_rank=tie_rank, fork=int(tree.fork),
        facing_source=fr.source, size=fr.size,
    )


def orientations(positions: np.ndarray, parents: np.ndarray, up: np.ndarray, facing: np.ndarray,
                 thresholds: FitThresholds = FIT_THRESHOLDS) -> np.ndarray:
    """(J,) `compute_semantics(...).orientation` alone (each joint's side: -1, 0, 1), without the
    distances, ranks and collisions `skeleton_up` does not read."""
    pos, tree, fr = _tree_frame(positions, parents, up, facing, thresholds)
    return _orientation(pos, tree, fr, thresholds)


def _tree_frame(positions: np.ndarray, parents: np.ndarray, up: np.ndarray | None, facing: np.ndarray | None,
                th: FitThresholds) -> tuple[np.ndarray, _Structure, _Frame]:
    """The checked positions, the tree's structure and the body frame (`up` None: `skeleton_up`)."""
    pos = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    parents = np.asarray(parents, dtype=np.int64).reshape(-1)
    check_tree(pos, parents)
    up = unit(np.asarray(up, dtype=np.float64)) if up is not None else skeleton_up(pos, parents)
    if np.linalg.norm(up) == 0:
        raise ValueError("up must be a non-zero vector")
    tree = _Structure.of(parents)
    return pos, tree, _frame(pos, tree, up, facing, th)


def skeleton_semantics(skeleton, up: np.ndarray | None = None, **kwargs) -> JointSemantics:
    """Semantics of a `lazyrig.model.skeleton.Skeleton` from its rest positions."""
    return compute_semantics(skeleton.rest_positions, skeleton.parents, up, **kwargs)


def skeleton_up(positions: np.ndarray, parents: np.ndarray, thresholds: FitThresholds = FIT_THRESHOLDS) -> np.ndarray:
    """Signed axis-aligned up of a skeleton whose file does not say (rest pose, T/A/V/I).

    A body is mirror-symmetric about its sagittal plane, which contains up and front. For each
    coordinate axis the best mirror plane containing it is searched (joints reflected about a
    plane through the fork); the two axes whose planes fit best are up and front, and up is the
    longer of the two (a body is taller than it is deep, in any of these poses). Its sign: the
    trunk (the middle chains, ending in the head) rises from the fork, the legs hang below."""
    pos = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    parents = np.asarray(parents, dtype=np.int64)
    n_children = np.bincount(parents[1:], minlength=len(parents))
    fork = fork_joint(parents, n_children)
    rel = pos - pos[fork]
    extent = np.ptp(pos, axis=0) if len(pos) > 1 else np.ones(3)
    size = float(extent.max()) or 1.0
    fits = best_mirrors(rel, thresholds)
    best_two = sorted(range(3), key=lambda a: (fits[a][0], -extent[a], a))[:2]
    axis = max(best_two, key=lambda a: (extent[a], -a))
    up = np.zeros(3)
    up[axis] = 1.0
    front = np.cross(up, fits[axis][1])
    orientation = orientations(pos, parents, up, front, thresholds)
    leaves = np.flatnonzero(n_children == 0)
    middle = leaves[orientation[leaves] == 0]
    rise = float(rel[middle, axis].sum()) if len(middle) else 0.0
    if abs(rise) <= 1e-9 * size:  # no trunk: most joints sit above the feet
        coord = rel[:, axis]
        rise = float(np.count_nonzero(coord > 0) - np.count_nonzero(coord < 0))
    up[axis] = 1.0 if rise >= 0 else -1.0
    return up


def semantics_pose(motion, up: np.ndarray | None = None,
                   thresholds: FitThresholds = FIT_THRESHOLDS) -> tuple[np.ndarray, np.ndarray, str]:
    """Positions semantics are computed on, the up used, and which pose: the rest pose when it
    is upright (`rest_pose_is_upright`), else the mean over (at most `mean_pose_max_frames` evenly
    spread) frames of the world positions relative to the fork joint -- for a file whose rest pose
    is not a body (Bandai Namco) that is a neutral standing pose. `up` defaults to `skeleton_up`
    of that pose. Returns (positions, up, "rest" | "mean_pose")."""
    skeleton = motion.skeleton
    parents = skeleton.parents
    rest = skeleton.rest_positions
    rest_up = skeleton_up(rest, parents) if up is None else unit(np.asarray(up, dtype=np.float64))
    if rest_pose_is_upright(rest, parents, rest_up, thresholds) or motion.n_frames == 0:
        return rest, rest_up, "rest"
    step = max(1, int(np.ceil(motion.n_frames / thresholds.mean_pose_max_frames)))
    world = motion.world_positions(slice(0, None, step))
    n_children = np.bincount(parents[1:], minlength=skeleton.n_joints)
    fork = fork_joint(parents, n_children)
    mean = (world - world[:, fork : fork + 1]).mean(axis=0)
    mean_up = skeleton_up(mean, parents) if up is None else rest_up
    return mean, mean_up, "mean_pose"


def motion_semantics(motion, up: np.ndarray | None = None, **kwargs) -> JointSemantics:
    """Semantics of a motion's skeleton on `semantics_pose` (rest pose unless it is not upright)."""
    pos, used_up, _ = semantics_pose(motion, up)
    return compute_semantics(pos, motion.skeleton.parents, used_up, **kwargs)
