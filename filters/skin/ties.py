"""Ties on a coarse mesh (`lazyrig.skin.gaussian`): where the mesh is too coarse for the blend to
narrow (no past_end), a point as near a bent limb joint's two bones (a box figure's foot ring below
the ankle, as near the shin's end as the foot's start) is a tie that a Gaussian splits half and half;
past the shin's end it leans to the foot, as the artists of most shared bodies paint it (their ankle
ties go to the foot on 5 of 7 bodies; elsewhere their picks at ties are half child, half parent,
`metrics.segment_ties`)."""
from __future__ import annotations

import numpy as np

from lazyrig.skin.thresholds import SKIN_THRESHOLDS


def bent_ends(child: np.ndarray, owner: np.ndarray, a: np.ndarray, b: np.ndarray, parents: np.ndarray,
              inner: np.ndarray) -> np.ndarray:
    """(B, 2) of each bone owner -> child (`body_bones`), the projections past which a point of a coarse
    mesh (no narrowed blend, no past_end) counts tie_past_end farther: the end (1) of a bone into a joint
    of `inner` (the caller's: leg joints inside the leg) below another, not a hip below a pelvis joint,
    that bends by more than acos(bend_cos) into a bone going on from it (the ankle); every start and every
    other end free (-inf / inf). A box figure's foot ring below the ankle, as near the shin's end as the
    foot's start (a tie), then goes to the foot as its artist paints it. (At the elbow and wrist the
    artists' ties go either way: `metrics.segment_ties`; there it moved only makehuman (a) agreement
    +0.1 and raised kenney_zombie's stretch p99 in the T pose 0.210 -> 0.227.)"""
    ab = b - a
    length = np.linalg.norm(ab, axis=1)
    u = ab / np.maximum(length, 1e-12)[:, None]
    joint_bone = child != owner  # not a leaf's tail
    inner = np.asarray(inner, dtype=bool)
    below = joint_bone & inner[child] & inner[np.maximum(parents[child], 0)] & (length >= SKIN_THRESHOLDS.min_bone_length)
    on = np.flatnonzero(below)
    out = np.tile([-np.inf, np.inf], (len(child), 1))
    if not len(on):
        return out
    goes_on = (owner[None, :] == child[on, None]) & (length[None, :] >= SKIN_THRESHOLDS.min_bone_length)  # (on, B): a zero-length bone has no direction
    cos = np.where(goes_on, u[on] @ u.T, np.inf).min(axis=1)
    out[on[cos < SKIN_THRESHOLDS.bend_cos], 1] = 1.0
    return out


def lean_ties(d: np.ndarray, pts: np.ndarray, bones, floor: np.ndarray | None, past: np.ndarray | None) -> None:
    """`tie_past_end` on the bones of `bones` with a bent end, for the points whose blend keeps its
    width (`floor` finite, no past_end: a coarse mesh's); nothing without a floor (full widths)."""
    bent = np.isfinite(bones.ties[:, 1]).nonzero()[0]
    if floor is not None and len(bent):
        tie_past_end(d, pts, bones, bent, (np.isfinite(floor) & (past == 0)).nonzero()[0])


def tie_past_end(d: np.ndarray, pts: np.ndarray, bones, rows: np.ndarray, cols: np.ndarray) -> None:
    """The (B, P) squared distances `d` (`bone_distances(squared=True)`) of the points `cols` (plain
    distances: no past_end there) to the bones `rows` of `bones` (a `gaussian.BoneSet`; each with a bent
    end, `bent_ends`) with tie_past_end x the square of the distance beyond that end added, in place: a
    few bones' rows, not all again (the square of the distance's root, so the root is the bits it was)."""
    if not len(cols):
        return
    a, ab = bones.a[rows], bones.b[rows] - bones.a[rows]
    ll = np.einsum("bk,bk->b", ab, ab)
    t = (pts.take(cols, axis=0) @ ab.T - np.einsum("bk,bk->b", a, ab)).T / np.where(ll > 0, ll, 1.0)[:, None]  # (rows, cols) projections
    beyond = np.maximum(t - bones.ties[rows, 1][:, None], 0.0)
    beyond *= beyond
    beyond *= (SKIN_THRESHOLDS.tie_past_end * ll)[:, None]
    at = rows[:, None], cols  # (np.ix_'s outer index, without its call)
    sub = np.sqrt(d[at])
    d[at] = sub * sub + beyond
