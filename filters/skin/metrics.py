"""How far skin weights are from an artist's: body-segment agreement and deformation error.

Segments: every joint counts for its nearest canonical ancestor (itself included; canonical
keys as in the shared canon.json: hips, l_hip, l_knee, ... neck, head), which gives 13 body
segments: the trunk (hips to head, and any joint above or beside them) and per side thigh,
shin, foot, upper arm, forearm, hand. Two skins of one mesh are compared per vertex on their
segment weights (L1 / 2: 0 = the same segmentation, 1 = disjoint) and on the dominant segment.

Deformation: a fixed pose set (each canonical joint bent 45 and 90 degrees about two axes
perpendicular to its bone) applied by linear blend skinning to both skins, each on its own
skeleton (the same skeleton in the weighting-only setting); the mean vertex distance / height.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lazyrig.model.prepared import CHAIN_ROLES
from lazyrig.model.skeleton import subtree_mask, topological_order
from lazyrig.rotations import axis_angle_to_matrix
from lazyrig.skin.loose import shell_components
from lazyrig.skin.thresholds import SKIN_THRESHOLDS

SIDE_PARTS = ("hip", "knee", "ankle", "shoulder", "elbow", "wrist")
SEGMENTS = ("trunk",) + tuple(f"{s}_{p}" for s in ("l", "r") for p in ("thigh", "shin", "foot", "upper_arm", "forearm", "hand"))
SEGMENT_OF_KEY = {"hips": 0, "neck": 0, "head": 0} | {
    f"{s}_{k}": 1 + 6 * i + n for i, s in enumerate(("l", "r")) for n, k in enumerate(SIDE_PARTS)}
# Segments that touch each other (a vertex weighted across any other pair has leaked).
ADJACENT_SEGMENTS = tuple((0, 1 + 6 * i + n) for i in range(2) for n in (0, 3)) + tuple(
    (1 + 6 * i + n, 2 + 6 * i + n) for i in range(2) for n in (0, 1, 3, 4))
# Next canonical joint along each chain: the bone direction a bend is perpendicular to.
BONE_TO = {"hips": "neck", "neck": "head", "l_hip": "l_knee", "l_knee": "l_ankle", "l_shoulder": "l_elbow",
           "l_elbow": "l_wrist", "r_hip": "r_knee", "r_knee": "r_ankle", "r_shoulder": "r_elbow", "r_elbow": "r_wrist"}
BONE_FROM = {"head": "neck", "l_ankle": "l_knee", "l_wrist": "l_elbow", "r_ankle": "r_knee", "r_wrist": "r_elbow"}


@dataclass(frozen=True)
class Skeleton:
    """Joint positions (J, 3), parents (J,) and the joint index of each canonical key."""

    positions: np.ndarray
    parents: np.ndarray
    keys: dict

    @classmethod
    def from_names(cls, names, parents, positions, canon_map: dict) -> "Skeleton":
        """Skeleton with canonical keys looked up by joint name (canon.json's body/motion entry)."""
        index = {n: i for i, n in enumerate(names)}
        keys = {k: index[v] for k, v in canon_map.items() if k in SEGMENT_OF_KEY and v in index}
        return cls(np.asarray(positions, dtype=np.float64), np.asarray(parents, dtype=np.int64), keys)


def joint_segments(parents: np.ndarray, keys: dict) -> np.ndarray:
    """(J,) segment index of each joint: that of its nearest canonical ancestor, else the trunk."""
    parents = np.asarray(parents, dtype=np.int64)
    seg = np.full(len(parents), -1, dtype=np.int64)
    for k, j in keys.items():
        seg[j] = SEGMENT_OF_KEY[k]
    for j in topological_order(parents):
        if seg[j] < 0:
            seg[j] = seg[parents[j]] if parents[j] >= 0 else 0
    return seg


def joint_roles(parents: np.ndarray, keys: dict) -> np.ndarray:
    """(J,) CHAIN_ROLES index of each joint, from the skeleton's structure and canonical keys:
    a limb's chain from where it leaves the trunk (clavicle, pelvis side) down; the head from
    the neck; the rest spine. Used to skin a skeleton that lazyrig did not fit."""
    parents = np.asarray(parents, dtype=np.int64)
    n = len(parents)
    role = np.full(n, CHAIN_ROLES.index("spine"), dtype=np.int64)
    trunk = set(_ancestors(parents, keys["neck"])) | {keys["neck"]} if "neck" in keys else {0}
    for key, name in (("neck", "head"), ("l_shoulder", "left_arm"), ("r_shoulder", "right_arm"), ("l_hip", "left_leg"),
                      ("r_hip", "right_leg")):
        if key not in keys:
            continue
        start = keys[key]
        chain = [start] if key == "neck" else [start] + [a for a in _ancestors(parents, start) if a not in trunk]
        for j in chain:
            role[subtree_mask(parents, [j])] = CHAIN_ROLES.index(name)
    return role


def segment_weights(joints: np.ndarray, weights: np.ndarray, segments: np.ndarray) -> np.ndarray:
    """(V, 13) weight of each body segment per vertex; a vertex without weights is trunk."""
    v = len(joints)
    out = np.zeros((v, len(SEGMENTS)))
    rows = np.repeat(np.arange(v), joints.shape[1])
    np.add.at(out, (rows, segments[np.asarray(joints, dtype=np.int64).ravel()]), np.asarray(weights, dtype=np.float64).ravel())
    total = out.sum(axis=1)
    out[total <= 0, 0] = 1.0
    return out / np.maximum(out.sum(axis=1, keepdims=True), 1e-12)


def segment_l1(a: np.ndarray, b: np.ndarray) -> float:
    """Mean over vertices of L1/2 between two (V, 13) segment weightings (0 same, 1 disjoint)."""
    return float(np.mean(0.5 * np.abs(a - b).sum(axis=1)))


def dominant_agreement(a: np.ndarray, b: np.ndarray) -> float:
    """Share of vertices whose largest segment is the same in both weightings."""
    return float(np.mean(a.argmax(axis=1) == b.argmax(axis=1)))


def segment_flows(ref: np.ndarray, ours: np.ndarray) -> np.ndarray:
    """(V, 13, 13) where each vertex's L1 lies: [v, i, j] the weight ours puts on segment i that
    the reference puts on j, each vertex's excess shared out over its deficits in proportion
    (summed over i and j: its L1 / 2), so a bench can say which boundary carries the error
    (trunk -> upper arm at the shoulder, shin -> foot at the ankle)."""
    d = np.asarray(ref, dtype=np.float64) - np.asarray(ours, dtype=np.float64)
    excess, deficit = np.clip(-d, 0.0, None), np.clip(d, 0.0, None)
    total = np.maximum(excess.sum(axis=1), 1e-12)
    return excess[:, :, None] * deficit[:, None, :] / total[:, None, None]


def segment_ties(vertices: np.ndarray, height: float, skel: Skeleton, within: float = SKIN_THRESHOLDS.tie_height) -> np.ndarray:
    """(V,) vertices whose two nearest body segments (the distance to their bones: each joint's
    to each child, a leaf's continuing its parent's by leaf_bone) are within `within` x height of
    each other: where a seam lies on a joint (a box figure's ring at knee level) any rule of
    distance ties, and the artist's pick there is not a distance's; the bench says how much of
    the L1 and of the disagreement lies on them (`--pairs`)."""
    v = np.asarray(vertices, dtype=np.float64)
    pos, parents = skel.positions, np.asarray(skel.parents, dtype=np.int64)
    seg = joint_segments(parents, skel.keys)
    child = np.flatnonzero(parents >= 0)
    leaves = np.setdiff1d(child, parents)
    a = np.concatenate([pos[parents[child]], pos[leaves]])
    b = np.concatenate([pos[child], pos[leaves] + SKIN_THRESHOLDS.leaf_bone * (pos[leaves] - pos[parents[leaves]])])
    owner = np.concatenate([parents[child], leaves])
    near = np.full((len(v), len(SEGMENTS)), np.inf)
    for k in range(len(a)):  # a bone at a time: (V, 3) arrays, never (V, B, 3)
        ab = b[k] - a[k]
        t = np.clip((v - a[k]) @ ab / max(float(ab @ ab), 1e-24), 0.0, 1.0)
        d = np.linalg.norm(v - (a[k] + t[:, None] * ab), axis=1)
        np.minimum(near[:, seg[owner[k]]], d, out=near[:, seg[owner[k]]])
    if len(v) == 0 or np.isfinite(near).sum(axis=1).max(initial=0) < 2:
        return np.zeros(len(v), dtype=bool)
    two = np.partition(near, 1, axis=1)[:, :2]
    return two[:, 1] - two[:, 0] <= within * height


def leaking_vertices(seg_w: np.ndarray, min_weight: float = SKIN_THRESHOLDS.leak_weight) -> int:
    """Vertices weighted (> min_weight) on two segments that do not touch (e.g. both thighs)."""
    on = seg_w > min_weight
    ok = np.eye(len(SEGMENTS), dtype=bool)
    for i, j in ADJACENT_SEGMENTS:
        ok[i, j] = ok[j, i] = True
    out = np.zeros(len(seg_w), dtype=bool)
    for i, j in zip(*np.nonzero(np.triu(~ok, 1))):
        out |= on[:, i] & on[:, j]
    return int(out.sum())


@dataclass(frozen=True)
class Bend:
    """One test pose: the canonical joint `key` rotated by `angle_deg` about `axis` (world)."""

    key: str
    axis: np.ndarray
    angle_deg: float


def body_frame(skel: Skeleton) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(up, left, front) unit vectors of a skeleton: hips to neck, right to left shoulder, their cross."""
    p, k = skel.positions, skel.keys
    up = _unit(p[k["neck"]] - p[k["hips"]])
    left = _unit(p[k["l_shoulder"]] - p[k["r_shoulder"]])
    return up, left, _unit(np.cross(left, up))


def bend_poses(ref: Skeleton) -> list[Bend]:
    """The fixed pose set on a reference skeleton: every canonical joint it has, bent by each
    of the pose angles (`pose_angles_deg`) about two axes perpendicular to its bone (frame from the skeleton)."""
    p, k = ref.positions, ref.keys
    up, _, front = body_frame(ref)
    poses = []
    for key in SEGMENT_OF_KEY:
        if key not in k:
            continue
        if key in BONE_TO and BONE_TO[key] in k:
            d = _unit(p[k[BONE_TO[key]]] - p[k[key]])
        elif key in BONE_FROM and BONE_FROM[key] in k:
            d = _unit(p[k[key]] - p[k[BONE_FROM[key]]])
        else:
            continue
        ref_axis = up if abs(float(d @ front)) > SKIN_THRESHOLDS.parallel_cos else front
        a1 = _unit(np.cross(d, ref_axis))
        a2 = _unit(np.cross(d, a1))
        poses += [Bend(key, ax, ang) for ax in (a1, a2) for ang in SKIN_THRESHOLDS.pose_angles_deg]
    return poses


def pose_vertices(vertices: np.ndarray, skel: Skeleton, joints: np.ndarray, weights: np.ndarray, bend: Bend) -> np.ndarray:
    """Linear blend skinning of one bend: the joints below the canonical joint (for the hips,
    the trunk above it) rotate about it; a vertex moves by the share of weight on them."""
    j = skel.keys[bend.key]
    moving_root = j
    if bend.key == "hips":
        moving_root = _child_towards(skel.parents, j, skel.keys["neck"])
    share = moving_share(skel.parents, joints, weights, moving_root)
    r = axis_angle_to_matrix(bend.axis, np.radians(bend.angle_deg))
    c = skel.positions[j]
    rotated = (vertices - c) @ r.T + c
    return vertices + share[:, None] * (rotated - vertices)


def moving_share(parents: np.ndarray, joints: np.ndarray, weights: np.ndarray, joint: int) -> np.ndarray:
    """(V,) each vertex's share of its weight on `joint`'s subtree (0 where it has no weight)."""
    moving = np.zeros(len(parents), dtype=bool)
    moving[subtree_mask(np.asarray(parents, dtype=np.int64), [joint])] = True
    w = np.asarray(weights, dtype=np.float64)
    share = np.where(moving[np.asarray(joints, dtype=np.int64)], w, 0.0).sum(axis=1)
    total = w.sum(axis=1)
    return np.where(total > 0, share / np.where(total > 0, total, 1.0), 0.0)


def deformation_error(vertices: np.ndarray, height: float, ref: Skeleton, ref_skin: tuple, ours: Skeleton,
                      our_skin: tuple, poses: list[Bend] | None = None) -> float:
    """Mean over the pose set of the mean vertex distance / height between the reference skin
    on its skeleton and ours on our skeleton (pass the same skeleton to judge weights alone)."""
    poses = bend_poses(ref) if poses is None else poses
    errs = []
    for bend in poses:
        if bend.key not in ours.keys:
            continue
        a = pose_vertices(vertices, ref, *ref_skin, bend)
        b = pose_vertices(vertices, ours, *our_skin, bend)
        errs.append(float(np.linalg.norm(a - b, axis=1).mean()) / height)
    return float(np.mean(errs)) if errs else float("nan")


def _unit(v: np.ndarray) -> np.ndarray:
    return v / max(float(np.linalg.norm(v)), 1e-12)


def _ancestors(parents: np.ndarray, j: int) -> list[int]:
    out = []
    while parents[j] >= 0:
        j = int(parents[j])
        out.append(j)
    return out


def _child_towards(parents: np.ndarray, j: int, target: int) -> int:
    """The child of j on the path down to target (target itself if it is j's child)."""
    path = [target] + _ancestors(parents, target)
    if j not in path:
        return j
    i = path.index(j)
    return path[i - 1] if i > 0 else j


def shell_pairs(vertices: np.ndarray, faces: np.ndarray, height: float,
                touch: float = SKIN_THRESHOLDS.touch) -> np.ndarray:
    """(P, 2) vertex pairs on different shells (connected face sets, coincident vertices welded)
    closer than `touch` x height at rest: where a jacket, an eye or a belt meets the body."""
    from scipy.spatial import cKDTree

    v = np.asarray(vertices, dtype=np.float64)
    tree = cKDTree(v)
    shell = shell_components(v, faces, SKIN_THRESHOLDS.metric_weld * height, tree)
    pairs = tree.query_pairs(touch * height, output_type="ndarray")
    return pairs[shell[pairs[:, 0]] != shell[pairs[:, 1]]] if len(pairs) else pairs.reshape(0, 2)


def pair_gaps(vertices: np.ndarray, pairs: np.ndarray, height: float, skel: Skeleton, skin: tuple,
              poses: list[Bend] | None = None) -> np.ndarray:
    """(P,) largest distance / height each touching pair (`shell_pairs`) opens to over the poses."""
    worst = np.zeros(len(pairs))
    if len(pairs) == 0:
        return worst
    poses = bend_poses(skel) if poses is None else poses
    for bend in poses:
        if bend.key in skel.keys:
            x = pose_vertices(vertices, skel, *skin, bend)
            worst = np.maximum(worst, np.linalg.norm(x[pairs[:, 0]] - x[pairs[:, 1]], axis=1))
    return worst / height


def shell_gap(vertices: np.ndarray, pairs: np.ndarray, height: float, skel: Skeleton, skin: tuple,
              poses: list[Bend] | None = None) -> float:
    """Largest distance / height any touching pair opens to over the pose set (0 without pairs)."""
    gaps = pair_gaps(vertices, pairs, height, skel, skin, poses)
    return float(gaps.max()) if len(gaps) else 0.0


def skin_summary(joints: np.ndarray, weights: np.ndarray, parents: np.ndarray, keys: dict) -> dict:
    """The report's skinning section: how many vertices have 1..4 influences, and how many are
    weighted across body segments that do not touch (a leak: should be 0)."""
    keys = {k: int(v) for k, v in keys.items() if k in SEGMENT_OF_KEY}
    count = (np.asarray(weights) > 0).sum(axis=1)
    seg = segment_weights(joints, weights, joint_segments(parents, keys))
    return {
        "influences": {str(k): int((count == k).sum()) for k in range(1, joints.shape[1] + 1)},
        "leaking_vertices": leaking_vertices(seg),
    }
