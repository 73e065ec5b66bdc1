"""Plausibility: a result that is not a standing T/A/V humanoid (hands on the floor, feet off
it, unequal sides, arms fused with the torso) is refused with the reason rather than returned."""
from __future__ import annotations

import numpy as np

from lazyrig.mesh.march import chain_length
from lazyrig.mesh.refusal import Refusal
from lazyrig.mesh.thresholds import MESH_THRESHOLDS as TOL


def check_plausible(arms: dict, legs: dict, shoulders: dict, angles: list) -> None:
    """Refuse instead of returning a wrong skeleton: a standing humanoid in a T, A or V pose
    has hands well above the floor, feet on it, left and right limbs of similar length, arms
    not much shorter than legs and shoulders at similar heights. (Statues with props, arms
    fused with the torso, animals, furniture fail here.)"""
    for side, (cuts, _) in arms.items():
        if cuts[-1].centroid[1] < TOL.hand_min_height:
            raise Refusal("an arm reaches the floor: not a standing humanoid in a T, A or V pose")
    for side, (cuts, _) in legs.items():
        if cuts[-1].centroid[1] > TOL.foot_max_height:
            raise Refusal("a leg does not reach the floor")
    la, ra = chain_length(arms[1][0]), chain_length(arms[-1][0])
    ll, rl = chain_length(legs[1][0]), chain_length(legs[-1][0])
    if min(la, ra) < TOL.limb_ratio_min * max(la, ra) or min(ll, rl) < TOL.limb_ratio_min * max(ll, rl):
        raise Refusal(f"left and right limbs differ too much in length (arms {la:.2f}/{ra:.2f}, legs {ll:.2f}/{rl:.2f} of the height)")
    if min(la, ra) < TOL.arm_leg_ratio_min * max(ll, rl):
        raise Refusal("the arms are too short next to the legs: arms hanging against the body are fused "
                      "with it and cannot be separated by cross-sections (pose the arms away from the body)")
    if abs(shoulders[1][1] - shoulders[-1][1]) > TOL.shoulder_dy_max:
        raise Refusal("the two shoulders are at very different heights")
    if abs(angles[0] - angles[1]) > TOL.arm_angle_diff_max:
        raise Refusal(f"the arms are not posed alike ({angles[0]:.0f} and {angles[1]:.0f} degrees below the horizontal)")


def _still_descending(cuts: list) -> bool:
    """Whether an arm's distal third still runs down (it ended where it merged into something),
    rather than reaching out (a forearm held forward ends in the air, its hand found)."""
    tail = np.array([c.centroid for c in cuts[-max(3, len(cuts) // 3):]])
    d = tail[-1] - tail[0]
    return bool(-d[1] > TOL.hanging_distal_descent * np.linalg.norm(d))


def check_hands_found(arms: dict, angles: list, crotch_y: float) -> None:
    """Hanging arms end near the crotch; ending much higher while still running down, the hand
    was not found (an arm fused with the hips, for instance)."""
    if np.mean(angles) <= TOL.a_pose_max_deg:
        return
    for side in (1, -1):
        cuts = arms[side][0]
        if cuts[-1].centroid[1] > crotch_y + TOL.hanging_hand_above_crotch and _still_descending(cuts):
            raise Refusal("a hanging arm ends far above the crotch: the hand could not be separated from the body")


def _fold_cos(points: np.ndarray, window: float) -> float:
    """Least cosine, over a chain's points, between its direction over `window` of arc before
    a point and over `window` after it (1.0 for a chain shorter than two windows)."""
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])
    inner = (arc >= window) & (arc <= arc[-1] - window)
    if not inner.any():
        return 1.0
    s = arc[inner]
    before = np.stack([np.interp(s - window, arc, points[:, k]) for k in range(3)], axis=1)
    after = np.stack([np.interp(s + window, arc, points[:, k]) for k in range(3)], axis=1)
    a, b = points[inner] - before, after - points[inner]
    den = np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1)
    ok = den > 0
    return float(np.min(np.einsum("ij,ij->i", a[ok], b[ok]) / den[ok])) if ok.any() else 1.0


def check_arms_not_folded(arms: dict) -> None:
    """An arm's sections follow it, turning at most axis_turn_cos per step; a chain that turns
    back on itself over arm_fold_window of arc each way ran into another part (a hand resting
    on the head) and out again: refused with that reason rather than fitted on a chain that is
    not the arm. (Rigid parts zigzag at their joints over a shorter arc.)"""
    for side, (cuts, _) in arms.items():
        if _fold_cos(np.array([c.centroid for c in cuts]), TOL.arm_fold_window) < TOL.arm_fold_cos:
            name = "left" if side > 0 else "right"
            raise Refusal(f"the {name} arm folds back on itself: its cross-sections run into another part and out "
                          "again (a hand resting on the head or the body, a forearm bent back over the head), so the "
                          "arm cannot be followed")
