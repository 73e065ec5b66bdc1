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
   outside joint back toward its chain until it is inside.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from lazyrig.fit.motion_anatomy import ROLE, MotionAnatomy, analyse_motion
from lazyrig.mesh.inside import InsideTester
from lazyrig.fit.landmarks import MeshLandmarks, find_landmarks
from lazyrig.model.prepared import CHAIN_ROLES, PreparedMesh
from lazyrig.rotations import rotation_between

CONTOUR_INSIDE = 0.6
# Landmark pairs that bound a straight stretch of a chain (in chain order).
SEGMENTS = (
    ("hips", "neck"), ("hips", "l_hip"), ("hips", "r_hip"),
    ("neck", "head_top"),
    ("l_hip", "l_knee"), ("l_knee", "l_ankle"), ("l_ankle", "l_toe"),
    ("r_hip", "r_knee"), ("r_knee", "r_ankle"), ("r_ankle", "r_toe"),
    ("l_shoulder", "l_elbow"), ("l_elbow", "l_wrist"),
    ("r_shoulder", "r_elbow"), ("r_elbow", "r_wrist"),
)
# Subtrees that keep the motion's own shape, anchored at a landmark and turned onto the mesh.
SHAPED = (("l_wrist", "l_hand"), ("r_wrist", "r_hand"))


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
    """(3, 3) rotation from motion coordinates to the working frame's axes (left, up, front)."""
    b = anatomy.basis
    u, _, vt = np.linalg.svd(b)
    return u @ vt


def seed_candidates(prepared: PreparedMesh, anatomy: MotionAnatomy) -> np.ndarray:
    """The seed's match: per motion joint, the mesh candidate on the chain of the same role
    with the same Orientation and the nearest Distance (binary search), or -1."""
    msem = anatomy.semantics
    skel = prepared.skeleton
    csem = skel.semantics
    out = np.full(len(anatomy.roles), -1, dtype=np.int64)
    for role_idx in np.unique(anatomy.roles):
        chain = skel.chain(CHAIN_ROLES[role_idx])
        if chain is None or len(chain.candidate_ids) == 0:
            continue
        ids = np.asarray(chain.candidate_ids, dtype=np.int64)
        joints = np.flatnonzero(anatomy.roles == role_idx)
        if csem is not None and hasattr(csem, "distance"):
            dist = np.asarray(csem.distance)[ids]
            side = np.asarray(csem.orientation)[ids]
        else:
            seg = np.linalg.norm(np.diff(skel.positions[ids], axis=0), axis=1)
            arc = np.r_[0.0, np.cumsum(seg)]
            dist, side = arc / max(arc[-1], 1e-12), np.full(len(ids), chain.side)
        for orient in np.unique(msem.orientation[joints]):
            sel = joints[msem.orientation[joints] == orient]
            pool = np.flatnonzero(side == orient)
            if len(pool) == 0:
                pool = np.arange(len(ids))
            order = pool[np.argsort(dist[pool], kind="stable")]
            d_sorted = dist[order]
            pos = np.searchsorted(d_sorted, msem.distance[sel])
            lo = np.clip(pos - 1, 0, len(order) - 1)
            hi = np.clip(pos, 0, len(order) - 1)
            pick = np.where(np.abs(d_sorted[lo] - msem.distance[sel]) <= np.abs(d_sorted[hi] - msem.distance[sel]), lo, hi)
            out[sel] = ids[order[pick]]
    return out


def _arc(pos: np.ndarray, parents: np.ndarray) -> np.ndarray:
    arc = np.zeros(len(parents))
    for j in range(1, len(parents)):
        arc[j] = arc[parents[j]] + np.linalg.norm(pos[j] - pos[parents[j]])
    return arc


def _path_between(parents: np.ndarray, top: int, bottom: int) -> list[int] | None:
    """Joints strictly between ancestor `top` and descendant `bottom`, or None if unrelated."""
    out, k = [], int(parents[bottom]) if bottom > 0 else -1
    while k >= 0 and k != top:
        out.append(k)
        k = int(parents[k])
    return out[::-1] if k == top else None


def place_joints(anatomy: MotionAnatomy, marks: MeshLandmarks, names: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray, list]:
    """Working-frame positions (J, 3), how each was placed (0 landmark, 1 between landmarks,
    2 shaped subtree, 3 above the hips) and a reason for the unmatched ones."""
    pose = anatomy.pose
    n = len(pose)
    par = anatomy.parents
    arc = _arc(pose, par)
    rot = motion_to_working(anatomy)
    keys = anatomy.keys
    pos = np.full((n, 3), np.nan)
    how = np.full(n, -1, dtype=np.int64)
    reason: list[str | None] = [None] * n
    for name, j in keys.items():
        if name in marks.points and (name not in ("l_hand", "r_hand")):
            pos[j] = marks.points[name]
            how[j] = 0
    # joints from the root down to the hips sit at the hips
    k = keys["hips"]
    while par[k] >= 0:
        k = int(par[k])
        pos[k] = marks.points["hips"]
        how[k] = 3
        reason[k] = "above the hips branch point: no body part of its own; placed at the hips"
    # straight stretches between landmarks
    for a, b in SEGMENTS + (("l_shoulder_attach", "l_shoulder"), ("r_shoulder_attach", "r_shoulder")):
        if a.endswith("_attach"):
            side = a[0]
            ja = int(par[_first_of_role(anatomy, par, ROLE["left_arm" if side == "l" else "right_arm"], keys[f"{side}_shoulder"])])
            pa = pos[ja]
        else:
            ja = keys[a]
            pa = marks.points[a]
        jb = keys[b]
        pb = marks.points[b]
        between = _path_between(par, ja, jb)
        if between is None or np.any(np.isnan(pa)):
            continue
        total = arc[jb] - arc[ja]
        for j in between:
            if how[j] >= 0:
                continue
            t = (arc[j] - arc[ja]) / total if total > 0 else 0.0
            pos[j] = pa + t * (pb - pa)
            how[j] = 1
    # shaped subtrees: hands (fingers) and anything left hanging (toes' side branches, face bones)
    for j in range(n):
        if how[j] >= 0:
            continue
        anchor = int(par[j])
        while how[anchor] < 0:
            anchor = int(par[anchor])
        src_dir, dst_dir = _direction_pair(anatomy, marks, par, anchor, rot)
        scale = np.linalg.norm(dst_dir) / max(np.linalg.norm(src_dir), 1e-12)
        r = rotation_between(src_dir, dst_dir)
        pos[j] = pos[anchor] + scale * (r @ (rot @ (pose[j] - pose[anchor])))
        how[j] = 2
        reason[j] = "no fitting candidate (beyond the mesh chain: fingers, toes or face); placed by the motion's shape"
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
    ends = {"l_wrist": "l_hand", "r_wrist": "r_hand", "l_ankle": "l_toe", "r_ankle": "r_toe", "neck": "head_top",
            "l_knee": "l_ankle", "r_knee": "r_ankle", "l_elbow": "l_wrist", "r_elbow": "r_wrist",
            "l_hip": "l_knee", "r_hip": "r_knee", "l_shoulder": "l_elbow", "r_shoulder": "r_elbow", "hips": "neck"}
    if name in ends:
        tgt = ends[name]
        src = rot @ (pose[keys[tgt]] - pose[anchor])
        dst = marks.points[tgt] - marks.points[name]
        return src, dst
    # an interpolated joint: use its parent-to-it direction, at unit scale of the body
    p = int(par[anchor]) if par[anchor] >= 0 else anchor
    src = rot @ (pose[anchor] - pose[p])
    return src, src * marks.scale_to_mesh


MATCH_MODES = ("default", "seed")  # seed: the paper's own match, kept as a measured baseline


def fit_skeleton(prepared: PreparedMesh, skeleton, motion=None, path: str | None = None, match: str = "default", anatomy=None) -> SkeletonFit:
    """MATCH: the motion's skeleton fitted inside `prepared` (see module docstring). With
    match="seed" every joint that has a candidate of its own role sits at the candidate of equal
    or nearest quadruple semantics (seed section 2.5; no landmark snapping)."""
    if match not in MATCH_MODES:
        raise ValueError(f"match must be one of {MATCH_MODES}, not {match!r}")
    import time

    t0 = time.perf_counter()
    anatomy = anatomy if anatomy is not None else analyse_motion(skeleton, motion, path)  # made once per motion
    t1 = time.perf_counter()
    marks = find_landmarks(prepared, anatomy)
    t2 = time.perf_counter()
    pos, how, reason = place_joints(anatomy, marks, skeleton.names)
    cand = seed_candidates(prepared, anatomy)
    if match == "seed":
        has = cand >= 0
        pos[has] = prepared.skeleton.positions[cand[has]]
    inside_test = InsideTester(prepared.work_vertices, prepared.work_faces)
    # inside by ray parity, or within a contour's cross-section (open or multi-part meshes)
    _, near_d, near_r = _near_contour(marks, pos)
    pulled = ~(inside_test(pos) | near_d)
    if pulled.any():
        pos = _pull_inside(inside_test, pos, pulled, marks, anatomy)
    n = len(pos)
    conf = np.empty(n)
    key_conf = {j: marks.confidence.get(k, 0.6) for k, j in anatomy.keys.items()}
    for j in range(n):
        if how[j] == 0:
            conf[j] = key_conf.get(j, 0.6)
        elif how[j] == 1:
            conf[j] = 0.6
        elif how[j] == 2:
            conf[j] = 0.3
        else:
            conf[j] = 0.2
    conf[pulled] *= 0.7
    matched = (how <= 1) & (cand >= 0)
    for j in np.flatnonzero((how <= 1) & (cand < 0)):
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


def _near_contour(marks: MeshLandmarks, pos: np.ndarray):
    """Nearest contour-centroid point of any chain, and whether `pos` lies within 0.6 of that
    contour's mean radius (well inside the body's cross-section there)."""
    q, r = marks.nearest_chain_point(pos)
    d = np.linalg.norm(pos - q, axis=1)
    return q, d < CONTOUR_INSIDE * r, r


def _pull_inside(inside_test: InsideTester, pos: np.ndarray, outside: np.ndarray, marks: MeshLandmarks, anatomy: MotionAnatomy) -> np.ndarray:
    """Move each outside joint toward the nearest point of the mesh's chain polylines (their
    candidates are contour centroids, inside) until the inside test passes."""
    pos = pos.copy()
    targets, _ = marks.nearest_chain_point(pos[outside])
    idx = np.flatnonzero(outside)
    lo = np.zeros(len(idx))
    hi = np.ones(len(idx))
    start = pos[idx].copy()
    for _ in range(8):  # bisection on the fraction moved toward the chain
        mid = 0.5 * (lo + hi)
        trial = start + mid[:, None] * (targets - start)
        ok = inside_test(trial)
        hi = np.where(ok, mid, hi)
        lo = np.where(ok, lo, mid)
    pos[idx] = start + hi[:, None] * (targets - start)
    still = ~inside_test(pos[idx])
    if still.any():  # fall back on the nearest contour centroid that is itself inside
        pool = np.concatenate(list(marks.inner.values()))
        pool = pool[inside_test(pool)]
        if len(pool):
            near = np.argmin(np.linalg.norm(pos[idx[still]][:, None, :] - pool[None], axis=2), axis=1)
            pos[idx[still]] = pool[near]
    return pos
