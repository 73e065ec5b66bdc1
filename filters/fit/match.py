"""MATCH (seed section 2.5): every joint of the motion skeleton gets a position in the mesh.

The output skeleton is exactly the motion's (same joints, names, hierarchy). Steps:
1. Seed matching: each motion joint takes the candidate of the mesh chain with its own role
   whose Distance is nearest its own (filter by Orientation, then binary search by Distance
   along the chain, which is sorted from the attachment).
2. Settle the anatomical landmarks (hips, hip, knee, ankle, shoulder, elbow, wrist, neck; see
   `lazyrig.fit.motion_anatomy` for how they are found name-free in the motion) on the mesh's evidence
   (`lazyrig.fit.landmarks`: branch points, narrowing of contour radius, bends), keeping the
   motion's topology.
3. Every other joint is placed by its Distance between the landmarks that bracket it on its
   chain (spine joints between hips and neck, clavicles between chest and shoulder, twist
   joints inside a limb); joints beyond the mesh chain's end (fingers, toes, face bones) keep
   the motion's shape, scaled and turned onto the mesh's hand, foot or head. They have no
   fitting candidate and are listed unmatched with the reason.
4. No joint outside the mesh: an inside test (majority of three ray parities) pulls any
   outside joint back toward its chain until it is inside (`lazyrig.fit.pull_inside`); a joint
   on the attachment stretch of an arm inside a sleeve (trunk to the arm's first contour,
   `on_attachment`) stays on the arm's axis.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from lazyrig.fit.joint_tree import tree_arc_lengths
from lazyrig.fit.landmark import MeshLandmarks
from lazyrig.fit.motion_anatomy import MotionAnatomy, analyse_motion
from lazyrig.fit.polyline import arc_lengths, first_contour, nearest_on_polyline_many
from lazyrig.fit.pull_inside import pull_inside
from lazyrig.fit.thresholds import FIT_THRESHOLDS, FitThresholds
from lazyrig.mesh.inside import prepared_inside_tester
from lazyrig.memo import remembered
from lazyrig.mesh.vec import norm as vec_norm, norm_rows, unique
from lazyrig.model.prepared import CHAIN_ROLES, ROLE_INDEX, PreparedMesh
from lazyrig.rotations import rotation_between

# Landmark pairs that bound a straight stretch of a chain (in chain order); a pair whose key or
# landmark is missing is skipped (no head joint or base found: the neck to the head's top).
SEGMENTS = (
    ("hips", "neck"), ("hips", "l_hip"), ("hips", "r_hip"),
    ("neck", "head"), ("head", "head_top"), ("neck", "head_top"),
    ("l_hip", "l_knee"), ("l_knee", "l_ankle"), ("l_ankle", "l_toe"),
    ("r_hip", "r_knee"), ("r_knee", "r_ankle"), ("r_ankle", "r_toe"),
    ("l_shoulder", "l_elbow"), ("l_elbow", "l_wrist"),
    ("r_shoulder", "r_elbow"), ("r_elbow", "r_wrist"),
)
SLEEVE_NOTES = {"left_arm": "l_sleeved", "right_arm": "r_sleeved"}  # landmark notes of an arm found inside a sleeve
# Landmark joints whose mesh direction (from that landmark) turns a shaped subtree onto the mesh.
DIRECTION_ENDS = {"l_wrist": "l_hand", "r_wrist": "r_hand", "l_ankle": "l_toe", "r_ankle": "r_toe", "neck": "head_top",
                  "l_knee": "l_ankle", "r_knee": "r_ankle", "l_elbow": "l_wrist", "r_elbow": "r_wrist",
                  "l_hip": "l_knee", "r_hip": "r_knee", "l_shoulder": "l_elbow", "r_shoulder": "r_elbow", "hips": "neck"}
# How a joint was placed (`place_joints`): on a landmark, between two, by the motion's shape, above the hips.
ON_LANDMARK, BETWEEN, SHAPED, ABOVE_HIPS = 0, 1, 2, 3


@dataclass(frozen=True, eq=False)
class SkeletonFit:
    """The motion's skeleton fitted inside the mesh (positions in the working frame)."""

    names: tuple[str, ...]
    parents: np.ndarray
    positions: np.ndarray  # (J, 3) working frame (Y up, +Z front, +X left, unit = height)
    matched: np.ndarray  # (J,) bool
    candidate: np.ndarray  # (J,) int64, -1 when none
    confidence: np.ndarray  # (J,) float64 in [0, 1]
    reasons: tuple[str | None, ...]
    roles: np.ndarray  # (J,) index into CHAIN_ROLES
    anatomy: MotionAnatomy
    landmarks: MeshLandmarks
    pulled_inside: np.ndarray  # (J,) bool
    timings_s: dict = field(default_factory=dict)

    @property
    def keys(self) -> dict:
        return self.anatomy.keys

    def role_name(self, j: int) -> str:
        return CHAIN_ROLES[int(self.roles[j])]


def motion_to_working(anatomy: MotionAnatomy) -> np.ndarray:
    """(3, 3) rotation from motion coordinates to the working frame's axes (left, up, front): made
    once per analysis (MATCH's placing and COMPUTE_TRANS both ask it; an SVD costs more than its
    3 x 3 product), a copy for each caller."""
    return remembered(anatomy, "motion_to_working", lambda: _nearest_rotation(anatomy.basis)).copy()


def _nearest_rotation(b: np.ndarray) -> np.ndarray:
    """The orthogonal matrix nearest to `b` (its SVD's u @ vt)."""
    u, _, vt = np.linalg.svd(b)
    return u @ vt


def seed_candidates(prepared: PreparedMesh, anatomy: MotionAnatomy) -> np.ndarray:
    """The seed's match: per motion joint, the mesh candidate on the chain of the same role
    with the same Orientation and the nearest Distance (binary search), or -1."""
    msem = anatomy.semantics
    out = np.full(len(anatomy.roles), -1, dtype=np.int64)
    for role_idx in unique(anatomy.roles):
        joints = np.flatnonzero(anatomy.roles == role_idx)
        for orient in unique(msem.orientation[joints]):
            found = seed_pool(prepared, int(role_idx), int(orient))
            if found is None:  # no candidates on that role's chain
                break
            cand, d_sorted = found
            sel = joints[msem.orientation[joints] == orient]
            pos = np.searchsorted(d_sorted, msem.distance[sel])
            lo = np.minimum(np.maximum(pos - 1, 0), len(cand) - 1)  # np.clip's ints, without its overhead
            hi = np.minimum(pos, len(cand) - 1)  # searchsorted gives pos >= 0
            pick = np.where(np.abs(d_sorted[lo] - msem.distance[sel]) <= np.abs(d_sorted[hi] - msem.distance[sel]), lo, hi)
            out[sel] = cand[pick]
    return out


def seed_pool(prepared: PreparedMesh, role_idx: int, orient: int) -> tuple[np.ndarray, np.ndarray] | None:
    """(candidate ids, their Distances) of the chain of role `role_idx` with Orientation `orient`
    (all of the chain's when none has it), by Distance; None without candidates. Mesh-only: made
    once per prepared mesh (`lazyrig.memo`)."""
    return remembered(prepared, ("seed_pool", role_idx, orient), lambda: _make_seed_pool(prepared, role_idx, orient))


def _make_seed_pool(prepared: PreparedMesh, role_idx: int, orient: int) -> tuple[np.ndarray, np.ndarray] | None:
    """`seed_pool` made."""
    skel = prepared.skeleton
    csem = skel.semantics
    chain = skel.chain(CHAIN_ROLES[role_idx])
    if chain is None or len(chain.candidate_ids) == 0:
        return None
    ids = np.asarray(chain.candidate_ids, dtype=np.int64)
    if csem is not None and hasattr(csem, "distance"):
        dist = np.asarray(csem.distance)[ids]
        side = np.asarray(csem.orientation)[ids]
    else:
        arc = arc_lengths(skel.positions[ids])
        dist, side = arc / max(arc[-1], 1e-12), np.full(len(ids), chain.side)
    pool = np.flatnonzero(side == orient)
    if len(pool) == 0:
        pool = np.arange(len(ids))
    order = pool[np.argsort(dist[pool], kind="stable")]
    return ids[order], dist[order]


def _path_between(parents: np.ndarray, top: int, bottom: int) -> list[int] | None:
    """Joints strictly between ancestor `top` and descendant `bottom`, or None if unrelated."""
    out, k = [], int(parents[bottom]) if bottom > 0 else -1
    while k >= 0 and k != top:
        out.append(k)
        k = int(parents[k])
    return out[::-1] if k == top else None


def _place_landmarks(anatomy: MotionAnatomy, marks: MeshLandmarks, pos: np.ndarray, how: np.ndarray, reason: list) -> None:
    """Landmark joints on their mesh landmark (hands excepted: they follow the motion's shape);
    joints from the root down to the hips at the hips."""
    keys, par = anatomy.keys, anatomy.parents
    for name, j in keys.items():
        if name in marks.points and (name not in ("l_hand", "r_hand")):
            pos[j] = marks.points[name]
            how[j] = ON_LANDMARK
    k = keys["hips"]
    while par[k] >= 0:
        k = int(par[k])
        pos[k] = marks.points["hips"]
        how[k] = ABOVE_HIPS
        reason[k] = "above the hips branch point: no body part of its own; placed at the hips"


def _place_between(anatomy: MotionAnatomy, marks: MeshLandmarks, arc: np.ndarray, pos: np.ndarray, how: np.ndarray) -> None:
    """Joints on a straight stretch between two landmarks, by their arc length along it (the
    clavicles between the arm's attachment and the shoulder)."""
    keys, par = anatomy.keys, anatomy.parents
    for a, b in SEGMENTS + (("l_shoulder_attach", "l_shoulder"), ("r_shoulder_attach", "r_shoulder")):
        if a.endswith("_attach"):
            side = a[0]
            role = ROLE_INDEX["left_arm" if side == "l" else "right_arm"]
            ja = int(par[_first_of_role(anatomy, par, role, keys[f"{side}_shoulder"])])
            pa = pos[ja]
        elif a not in keys or a not in marks.points or b not in keys or b not in marks.points:
            continue
        else:
            ja = keys[a]
            pa = marks.points[a]
        jb = keys[b]
        pb = marks.points[b]
        between = _path_between(par, ja, jb)
        if between is None or np.isnan(pa).any():
            continue
        total = arc[jb] - arc[ja]
        for j in between:
            if how[j] >= 0:
                continue
            t = (arc[j] - arc[ja]) / total if total > 0 else 0.0
            pos[j] = pa + t * (pb - pa)
            how[j] = BETWEEN


def _place_shaped(anatomy: MotionAnatomy, marks: MeshLandmarks, pos: np.ndarray, how: np.ndarray, reason: list) -> None:
    """Every joint left (fingers, toes' side branches, face bones): the motion's own shape from
    its nearest placed ancestor, scaled and turned onto the mesh."""
    pose, par = anatomy.pose, anatomy.parents
    rot = motion_to_working(anatomy)
    anchors = {}  # shaped joint -> its nearest placed ancestor, in joint order
    for j in range(len(pose)):
        if how[j] >= 0:
            continue
        anchor = int(par[j])
        while how[anchor] < 0:
            anchor = int(par[anchor])
        anchors[j] = anchor
        how[j] = SHAPED
        reason[j] = "no fitting candidate (beyond the mesh chain: fingers, toes or face); placed by the motion's shape"
    if not anchors:
        return
    pairs = [_direction_pair(anatomy, marks, par, anchor, rot) for anchor in anchors.values()]
    turns = rotation_between(np.array([p[0] for p in pairs]), np.array([p[1] for p in pairs]))  # one batched call: the same bits
    for (j, anchor), (src_dir, dst_dir), r in zip(anchors.items(), pairs, turns):
        scale = vec_norm(dst_dir) / max(vec_norm(src_dir), 1e-12)  # (np.linalg.norm's bits: a dot product)
        pos[j] = pos[anchor] + scale * (r @ (rot @ (pose[j] - pose[anchor])))


def place_joints(anatomy: MotionAnatomy, marks: MeshLandmarks) -> tuple[np.ndarray, np.ndarray, list]:
    """Working-frame positions (J, 3), how each was placed (ON_LANDMARK, BETWEEN, SHAPED,
    ABOVE_HIPS) and a reason for the unmatched ones."""
    n = len(anatomy.pose)
    pos = np.full((n, 3), np.nan)
    how = np.full(n, -1, dtype=np.int64)
    reason: list[str | None] = [None] * n
    _place_landmarks(anatomy, marks, pos, how, reason)
    _place_between(anatomy, marks, tree_arc_lengths(anatomy.pose, anatomy.parents), pos, how)
    _place_shaped(anatomy, marks, pos, how, reason)
    return pos, how, reason


def _first_of_role(anatomy: MotionAnatomy, par: np.ndarray, role: int, j: int) -> int:
    """Walk up from j to the first joint of its limb (whose parent has another role)."""
    while par[j] >= 0 and anatomy.roles[par[j]] == role:
        j = int(par[j])
    return j


def _direction_pair(anatomy: MotionAnatomy, marks: MeshLandmarks, par: np.ndarray, anchor: int, rot: np.ndarray):
    """(motion direction in working axes, mesh direction) that orient a shaped subtree."""
    keys = anatomy.keys
    pose = anatomy.pose
    inv = {v: k for k, v in keys.items()}
    name = inv.get(anchor)
    if name in DIRECTION_ENDS:
        tgt = DIRECTION_ENDS[name]
        src = rot @ (pose[keys[tgt]] - pose[anchor])
        dst = marks.points[tgt] - marks.points[name]
        return src, dst
    # an interpolated joint: use its parent-to-it direction, at unit scale of the body
    p = int(par[anchor]) if par[anchor] >= 0 else anchor
    src = rot @ (pose[anchor] - pose[p])
    return src, src * marks.scale_to_mesh


MATCH_MODES = ("default", "seed")  # seed: the paper's own match, kept as a measured baseline


def _confidence(how: np.ndarray, pulled: np.ndarray, anatomy: MotionAnatomy, marks: MeshLandmarks,
                th: FitThresholds) -> np.ndarray:
    """Per joint: its landmark's confidence, else a fixed one by how it was placed; lower when pulled inside."""
    n = len(how)
    conf = np.empty(n)
    key_conf = {j: marks.confidence.get(k, th.c_joint_default) for k, j in anatomy.keys.items()}
    for j in range(n):
        if how[j] == ON_LANDMARK:
            conf[j] = key_conf.get(j, th.c_joint_default)
        elif how[j] == BETWEEN:
            conf[j] = th.c_joint_between
        elif how[j] == SHAPED:
            conf[j] = th.c_joint_shaped
        else:
            conf[j] = th.c_joint_above_hips
    conf[pulled] *= th.pulled_conf
    return conf


def _keep_inside(prepared: PreparedMesh, marks: MeshLandmarks, pos: np.ndarray, th: FitThresholds):
    """(positions, which were pulled): joints outside the mesh (by ray parity, and not within a
    contour's cross-section: open or multi-part meshes; nor on a sleeved arm's attachment stretch)
    pulled back toward their chain."""
    inside_test = prepared_inside_tester(prepared)
    near_q, near_d, _ = _near_contour(marks, pos, th)
    pulled = ~(near_d | on_attachment(marks, pos, th))
    pulled[pulled] = ~inside_test(pos[pulled])  # only joints not already within a contour need the ray test
    if pulled.any():  # each point's nearest chain point is its own (row by row): those found above
        pos = pull_inside(inside_test, pos, pulled, marks, th, near_q[pulled])
    return pos, pulled


def fit_skeleton(prepared: PreparedMesh, skeleton, motion=None, path: str | None = None, match: str = "default",
                 anatomy: MotionAnatomy | None = None, *, thresholds: FitThresholds = FIT_THRESHOLDS) -> SkeletonFit:
    """MATCH: the motion's skeleton fitted inside `prepared` (see module docstring). With
    match="seed" every joint that has a candidate of its own role sits at the candidate of equal
    or nearest quadruple semantics (seed section 2.5; no landmark snapping)."""
    if match not in MATCH_MODES:
        raise ValueError(f"match must be one of {MATCH_MODES}, not {match!r}")
    th = thresholds
    t0 = time.perf_counter()
    if anatomy is None:  # the caller may pass the motion's analysis, made once per motion
        anatomy = analyse_motion(skeleton, motion, path, thresholds=th)
    t1 = time.perf_counter()
    from lazyrig.fit.landmarks import find_landmarks  # here: a fit-cache hit builds a SkeletonFit without them

    marks = find_landmarks(prepared, anatomy, thresholds=th)
    t2 = time.perf_counter()
    pos, how, reason = place_joints(anatomy, marks)
    cand = seed_candidates(prepared, anatomy)
    if match == "seed":
        has = cand >= 0
        pos[has] = prepared.skeleton.positions[cand[has]]
    pos, pulled = _keep_inside(prepared, marks, pos, th)
    conf = _confidence(how, pulled, anatomy, marks, th)
    matched = (how <= BETWEEN) & (cand >= 0)
    for j in np.flatnonzero((how <= BETWEEN) & (cand < 0)):
        reason[j] = f"no candidate on a mesh chain of role {CHAIN_ROLES[int(anatomy.roles[j])]}; placed between landmarks"
    cand = np.where(matched, cand, -1)
    t3 = time.perf_counter()
    return SkeletonFit(
        names=tuple(skeleton.names),
        parents=np.asarray(skeleton.parents, dtype=np.int64),
        positions=pos,
        matched=matched,
        candidate=cand,
        confidence=np.clip(conf, 0.0, 1.0),
        reasons=tuple(None if m else r for m, r in zip(matched, reason)),
        roles=anatomy.roles.copy(),
        anatomy=anatomy,
        landmarks=marks,
        pulled_inside=pulled,
        timings_s={"anatomy": t1 - t0, "landmarks": t2 - t1, "place": t3 - t2},
    )


def _near_contour(marks: MeshLandmarks, pos: np.ndarray, thresholds: FitThresholds = FIT_THRESHOLDS):
    """Nearest contour-centroid point of any chain, whether `pos` lies within `contour_inside` of
    that contour's mean radius (well inside the body's cross-section there), and that radius."""
    q, r = marks.nearest_chain_point(pos)
    d = norm_rows(pos - q)  # (np.linalg.norm(axis=1)'s bits)
    return q, d < thresholds.contour_inside * r, r


def on_attachment(marks: MeshLandmarks, pos: np.ndarray, thresholds: FitThresholds = FIT_THRESHOLDS) -> np.ndarray:
    """(J,) whether each joint lies on the attachment stretch (trunk to the first chain contour) of an
    arm found inside a sleeve (`arm_landmarks.arm_start_inward`, noted `{side}_sleeved`), within
    `contour_inside` x that contour's radius: on the arm's own axis, where the ray parity is no
    inside test (the arm inside its sleeve: two shells, even parity) and the pull toward a contour
    moved sophia's shoulders out toward her elbows."""
    pos = np.asarray(pos, dtype=np.float64)
    out = np.zeros(len(pos), dtype=bool)
    for role, note in SLEEVE_NOTES.items():
        if not marks.notes.get(note) or role not in marks.chains:
            continue
        poly, rad = marks.chains[role], marks.radii[role]
        first = first_contour(rad)
        if first < 1:
            continue
        _, d, _ = nearest_on_polyline_many(poly[:first + 1], pos, np.zeros(first + 1))
        out |= d < thresholds.contour_inside * float(rad[first])
    return out
