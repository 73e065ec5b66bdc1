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
  their Distances differ by at most `collision_tol` (0.01). Ties are broken by a geometric key
  (up, then front, then left coordinate of the joint, then arc length from the root, depth,
  subtree size and the subtree's centroid; joints equal in all of these are interchangeable); `tie_rank`
  gives the rank inside the collision group and `key(j)` appends it to the quadruple.
  `collisions` lists each colliding pair once, lower rank first.

Up and pose.  `detect_up` finds a signed axis-aligned up from the body's mirror symmetry (for
  files that do not say; MakeHuman's BVHs are Z-up). `semantics_pose` / `motion_semantics` use
  a motion's rest pose unless it is not an upright body (Bandai Namco's, whose offsets all point
  along +X), then the mean over frames of the pose relative to the fork.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

FACING_OC_MIN = 0.02
FACING_FEET_MIN = 0.01
FACING_MASS_MIN = 0.002
FEET_BAND = 0.12
FOOT_RISE = 0.03
FOOT_SLOPE = 0.5
SIDE_ABS_TOL = 0.0025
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
    """First joint, walking down from the root, with two or more children (the root itself
    for an unbranched chain)."""
    fork = 0
    while n_children[fork] == 1:
        fork = int(np.flatnonzero(parents == fork)[0])
    return fork if n_children[fork] >= 2 else 0


def _best_mirror(rel: np.ndarray, tree, axis: int) -> tuple[float, np.ndarray]:
    """Best mirror plane containing coordinate axis `axis` (through the origin): (misfit, normal).

    The misfit is the mean distance from each reflected joint to the nearest joint; the plane's
    normal is searched in the plane across `axis`, 5 degree steps then 0.5 degree steps."""
    e1, e2 = np.eye(3)[[a for a in range(3) if a != axis]]

    def misfit(theta: np.ndarray) -> np.ndarray:
        normals = np.cos(theta)[:, None] * e1 + np.sin(theta)[:, None] * e2  # (k, 3)
        dots = rel @ normals.T  # (J, k)
        mirrored = rel[None, :, :] - 2.0 * dots.T[:, :, None] * normals[:, None, :]
        d, _ = tree.query(mirrored.reshape(-1, 3))
        return d.reshape(len(theta), -1).mean(axis=1)

    coarse = np.radians(np.arange(0.0, 180.0, 5.0))
    m = misfit(coarse)
    t0 = coarse[int(np.argmin(m))]
    fine = t0 + np.radians(np.arange(-5.0, 5.01, 0.5))
    mf = misfit(fine)
    k = int(np.argmin(mf))
    theta = fine[k]
    return float(mf[k]), np.cos(theta) * e1 + np.sin(theta) * e2


def detect_up(positions: np.ndarray, parents: np.ndarray) -> np.ndarray:
    """Signed axis-aligned up for a skeleton whose file does not say (rest pose, T/A/V/I).

    A body is mirror-symmetric about its sagittal plane, which contains up and front. For each
    coordinate axis the best mirror plane containing it is searched (joints reflected about a
    plane through the fork); the two axes whose planes fit best are up and front, and up is the
    longer of the two (a body is taller than it is deep, in any of these poses). Its sign: the
    trunk (the middle chains, ending in the head) rises from the fork, the legs hang below."""
    from scipy.spatial import cKDTree

    pos = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    parents = np.asarray(parents, dtype=np.int64)
    n_children = np.bincount(parents[1:], minlength=len(parents))
    fork = _fork(parents, n_children)
    rel = pos - pos[fork]
    extent = np.ptp(pos, axis=0) if len(pos) > 1 else np.ones(3)
    size = float(extent.max()) or 1.0
    tree = cKDTree(rel)
    fits = [_best_mirror(rel, tree, a) for a in range(3)]
    best_two = sorted(range(3), key=lambda a: (fits[a][0], -extent[a], a))[:2]
    axis = max(best_two, key=lambda a: (extent[a], -a))
    up = np.zeros(3)
    up[axis] = 1.0
    front = np.cross(up, fits[axis][1])
    sem = compute_semantics(pos, parents, up, facing=front)
    leaves = np.flatnonzero(n_children == 0)
    middle = leaves[sem.orientation[leaves] == 0]
    rise = float(rel[middle, axis].sum()) if len(middle) else 0.0
    if abs(rise) <= 1e-9 * size:  # no trunk: most joints sit above the feet
        coord = rel[:, axis]
        rise = float(np.count_nonzero(coord > 0) - np.count_nonzero(coord < 0))
    up[axis] = 1.0 if rise >= 0 else -1.0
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
        v = pos[leaf] - pos[a]
        if np.linalg.norm(horizontal(v)) >= FOOT_SLOPE * abs(v @ up):  # a foot, not a shin
            feet.append(horizontal(v))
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
    rel_lat = lateral[None, :] - lateral[par][:, None]
    sq = np.einsum("ij,ij->i", pos, pos)
    dist2 = sq[par][:, None] + sq[None, :] - 2.0 * (pos[par] @ pos.T)  # |q - parent(j)|^2
    reach = np.sqrt(np.maximum(np.where(sub, dist2, 0.0).max(axis=1), 0.0))
    tol = np.maximum(SIDE_ABS_TOL * size, rel_tol * reach)
    hi = np.where(sub, rel_lat, -np.inf).max(axis=1)
    lo = np.where(sub, rel_lat, np.inf).min(axis=1)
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
    # Rank leaves once by (straight distance from the fork rounded to the tie tolerance, up,
    # front, left), best first.
    tie = TIE_TOL * size
    reach_leaf = np.linalg.norm(pos[leaves] - pos[fork], axis=1)
    order = np.lexsort((
        -np.round(pos[leaves] @ left / tie), -np.round(pos[leaves] @ facing_dir / tie), -np.round(height[leaves] / tie),
        -np.round(reach_leaf / tie),
    ))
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
    subtree_size = sub.sum(axis=1)
    centroid = (sub.astype(np.float64) @ pos) / subtree_size[:, None]  # where the subtree goes
    front = pos @ facing_dir
    q = lambda v: np.round(v / (1e-9 * size))  # noqa: E731  (keys free of float noise)
    geo_order = np.lexsort((
        q(centroid @ left), q(centroid @ facing_dir), q(centroid @ up), subtree_size, depth, q(arc_root),
        q(lateral), q(front), q(height),
    ))
    geo_rank = np.empty(n, dtype=np.int64)
    geo_rank[geo_order] = np.arange(n)
    tie_rank = (same & (geo_rank[None, :] < geo_rank[:, None])).sum(axis=1).astype(np.int64)
    ii, jj = np.nonzero(np.triu(same))
    swap = geo_rank[ii] > geo_rank[jj]
    first, second = np.where(swap, jj, ii), np.where(swap, ii, jj)
    by = np.lexsort((second, first))
    pairs = list(zip(first[by].tolist(), second[by].tolist()))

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
    """Semantics of a `lazyrig.model.skeleton.Skeleton` from its rest positions."""
    return compute_semantics(skeleton.rest_positions, skeleton.parents, up, **kwargs)


REST_MIN_UPRIGHT = 0.6
FEET_BELOW_FORK = 0.3
FEET_LEVEL = 0.15
MEAN_POSE_MAX_FRAMES = 240


def rest_pose_is_upright(positions: np.ndarray, parents: np.ndarray, up: np.ndarray) -> bool:
    """True when a pose looks like a standing body along `up`: its extent along up is at least
    0.6 of its largest horizontal extent (T-poses are about 1.0), and there are two feet: the
    lowest leaf and another leaf whose chains part at least 0.3 of the height above both
    (the hips, not one foot's toes), within 0.15 of the height of each other. Bandai Namco's rest
    pose, where every bone points along +X, is not."""
    pos = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    parents = np.asarray(parents, dtype=np.int64)
    up = _unit(np.asarray(up, dtype=np.float64))
    height = pos @ up
    vertical = float(np.ptp(height)) if len(pos) > 1 else 0.0
    horizontal = pos - np.outer(height, up)
    span = float(np.max(np.linalg.norm(horizontal[:, None, :] - horizontal[None, :, :], axis=2))) if len(pos) > 1 else 0.0
    if vertical <= 0 or vertical < REST_MIN_UPRIGHT * span:
        return False
    anc = _ancestry(parents)
    depth = anc.sum(axis=1)
    leaves = np.flatnonzero(np.bincount(parents[1:], minlength=len(parents)) == 0)
    lowest = int(leaves[np.argmin(height[leaves])])
    # Branch point of each leaf with the lowest one: their deepest common ancestor.
    common = anc[leaves] & anc[lowest][None, :]
    meet = np.argmax(np.where(common, depth[None, :], -1), axis=1)
    apart = height[meet] - np.maximum(height[leaves], height[lowest]) >= FEET_BELOW_FORK * vertical
    if not apart.any():
        return False
    second = int(leaves[apart][np.argmin(height[leaves[apart]])])
    below = height[meet[np.flatnonzero(leaves == second)[0]]] - max(height[lowest], height[second])
    return bool(below >= FEET_BELOW_FORK * vertical and abs(height[lowest] - height[second]) <= FEET_LEVEL * vertical)


def semantics_pose(motion, up: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, str]:
    """Positions semantics are computed on, the up used, and which pose: the rest pose when it
    is upright (`rest_pose_is_upright`), else the mean over (at most 240 evenly spread) frames of
    the world positions relative to the fork joint -- for a file whose rest pose is not a body
    (Bandai Namco) that is a neutral standing pose. `up` defaults to `detect_up` of that pose.
    Returns (positions, up, "rest" | "mean_pose")."""
    skeleton = motion.skeleton
    parents = skeleton.parents
    rest = skeleton.rest_positions
    rest_up = detect_up(rest, parents) if up is None else _unit(np.asarray(up, dtype=np.float64))
    if rest_pose_is_upright(rest, parents, rest_up) or motion.n_frames == 0:
        return rest, rest_up, "rest"
    step = max(1, int(np.ceil(motion.n_frames / MEAN_POSE_MAX_FRAMES)))
    world = motion.world_positions(slice(0, None, step))
    n_children = np.bincount(parents[1:], minlength=skeleton.n_joints)
    fork = _fork(parents, n_children)
    mean = (world - world[:, fork : fork + 1]).mean(axis=0)
    mean_up = detect_up(mean, parents) if up is None else rest_up
    return mean, mean_up, "mean_pose"


def motion_semantics(motion, up: np.ndarray | None = None, **kwargs) -> JointSemantics:
    """Semantics of a motion's skeleton on `semantics_pose` (rest pose unless it is not upright)."""
    pos, used_up, _ = semantics_pose(motion, up)
    return compute_semantics(pos, motion.skeleton.parents, used_up, **kwargs)
