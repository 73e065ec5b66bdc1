"""Where a leg's own segment starts under a pelvis link (`leg_roots`): the hip joint whose bone (the
thigh) turns down from a rig's pelvis-side link (a CMU skeleton's LHipJoint, MakeHuman's pelvis.L).
The torso's labels may follow its bone, as they follow a leg whose hip joint hangs from the trunk
directly (a Mixamo rig's LeftUpLeg): without it the torso's contours over the hip and buttock kept
no thigh weight at all while the leg's contours below them took half, a step of 0.3-0.5 across one
contour boundary that folded into a crease across the buttock when the thigh was raised. Not on loose
shells (`loose_trunk_rows`): a belt or a skirt hangs from the trunk, and where it lies on the body it is
bound to the body's surface instead (`bind_loose_parts`); a loose piece hanging from the head (`head_pieces`)
follows the head."""
from __future__ import annotations

import numpy as np

from lazyrig.model.prepared import ROLE_INDEX
from lazyrig.skin.limits import OTHER, TRUNK_OTHER
from lazyrig.skin.thresholds import SKIN_THRESHOLDS

LEG_ROLES = (ROLE_INDEX["left_leg"], ROLE_INDEX["right_leg"])


def leg_roots(positions: np.ndarray, parents: np.ndarray, joint_roles: np.ndarray) -> np.ndarray:
    """(J,) bool: each leg joint whose parent is its leg's first joint (a pelvis-side link from the
    trunk) and whose bone turns from that link by more than 60 degrees (cosine below hip_turn: the
    thigh leaving the pelvis link, cos 0.10-0.42 on the fitted skeletons); a link shorter than
    min_bone_length (a pelvis joint at the hip joint's own place) is measured from the trunk joint
    above it instead. A knee below a hip joint hanging from the trunk runs straight on and is none."""
    parents = np.asarray(parents, dtype=np.int64)
    positions = np.asarray(positions, dtype=np.float64)
    roles = np.asarray(joint_roles, dtype=np.int64)
    up = np.maximum(parents, 0)
    first = np.isin(roles, LEG_ROLES) & (parents >= 0) & ~np.isin(roles[up], LEG_ROLES)  # the leg's first joint
    below = np.isin(roles, LEG_ROLES) & (parents >= 0) & first[up] & (roles[up] == roles)
    out = np.zeros(len(parents), dtype=bool)
    for j in np.flatnonzero(below):  # a few joints (two legs)
        into = positions[j] - positions[parents[j]]
        if np.linalg.norm(into) < SKIN_THRESHOLDS.min_bone_length:
            into = positions[j] - positions[parents[parents[j]]]
        kids = np.flatnonzero(parents == j)
        if not len(kids):
            continue
        bones = positions[kids] - positions[j]
        bone = bones[np.argmax(np.linalg.norm(bones, axis=1))]  # its longest bone (the thigh)
        size = np.linalg.norm(into) * np.linalg.norm(bone)
        out[j] = size > 0 and float(into @ bone) < SKIN_THRESHOLDS.hip_turn * size
    return out


def loose_trunk_rows(shell: np.ndarray | None, labels: np.ndarray, positions: np.ndarray, parents: np.ndarray,
                     joint_roles: np.ndarray) -> np.ndarray:
    """Torso-labelled vertices of loose shells (not the largest: a belt, a skirt, a jacket's hem), to be
    weighted without `leg_roots` (sintel's belt and pouches over the hips took thigh weight apart from
    the body under them: (b) L1 0.0820 -> 0.0826; kept off: 0.0819); none when no hip is under a pelvis link."""
    if shell is None or not leg_roots(positions, parents, joint_roles).any():
        return np.zeros(0, dtype=np.int64)
    return np.flatnonzero((np.asarray(shell) > 0) & (np.asarray(labels) == ROLE_INDEX["spine"]))


def head_pieces(shell: np.ndarray, labels: np.ndarray, joints: np.ndarray, weights: np.ndarray,
                joint_roles: np.ndarray) -> np.ndarray:
    """(V,) the unlabelled vertices (no chain's contour) of each loose shell, not the largest,
    with at least head_piece_share of its weight on the head's joints: a piece that hangs from
    the head (hair, a ribbon, a hat), whose tips the nearest bone gave to the hand beside them."""
    if len(shell) == 0 or shell.max() == 0:
        return np.zeros(len(shell), dtype=bool)
    n_shells = int(shell.max()) + 1
    on_head = np.asarray(joint_roles, dtype=np.int64)[joints.astype(np.int64)] == ROLE_INDEX["head"]
    head = np.bincount(shell, (weights * on_head).sum(axis=1), minlength=n_shells)
    total = np.bincount(shell, weights.sum(axis=1), minlength=n_shells)
    piece = head >= SKIN_THRESHOLDS.head_piece_share * total
    piece[0] = False
    return piece[shell] & np.isin(labels, (OTHER, TRUNK_OTHER))
