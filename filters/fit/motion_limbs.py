"""The landmark joints along one limb of a motion skeleton (hip, knee, ankle; shoulder, elbow,
wrist), found from bone geometry and the tree, never names; see `lazyrig.fit.motion_anatomy`."""
from __future__ import annotations

import numpy as np

from lazyrig.fit.joint_tree import JointTree
from lazyrig.fit.thresholds import FIT_THRESHOLDS, FitThresholds


def _downward_runs(t: JointTree, chain: list[int], up, size: float, th: FitThresholds) -> list[list[int]]:
    """Runs of consecutive leg segments pointing down (zero-length segments join the run)."""
    parents, pos = t.parents, t.pos
    runs, cur = [], []
    for k in chain:
        d = pos[k] - pos[parents[k]]
        ln = np.linalg.norm(d)
        if ln < th.zero_bone * size:
            if cur:
                cur.append(k)
            continue
        if -(d @ up) / ln > th.down_cos:
            cur.append(k)
        else:
            if cur:
                runs.append(cur)
            cur = []
    if cur:
        runs.append(cur)
    return runs


def leg_by_downward_run(t: JointTree, chain: list[int], fork: int, up, left, size: float,
                        thresholds: FitThresholds = FIT_THRESHOLDS):
    """Upright pose: ankle = end of the longest downward run, hip = near the leg's top with a
    hip's lateral offset, knee = halfway. Returns knee None when the pose does not show it."""
    th = thresholds
    parents, pos = t.parents, t.pos
    runs = _downward_runs(t, chain, up, size, th)
    if not runs:
        return None, None, None
    best = max(runs, key=lambda r: t.arc[r[-1]] - t.arc[parents[r[0]]])
    ankle = best[-1]
    while ankle != best[0] and t.seg[ankle] < th.zero_bone * size:
        ankle = int(parents[ankle])
    upto = chain[: chain.index(ankle)]
    leg_len = t.arc[ankle] - t.arc[fork]
    hip_cand = [k for k in upto if t.arc[k] - t.arc[fork] < th.hip_search_frac * leg_len] or chain[:1]
    lat = np.abs((pos - pos[fork]) @ left)
    hip = min(hip_cand, key=lambda k: (round(abs(lat[k] / size - th.anatomy_hip_lateral), 3), t.arc[k]))
    between = chain[chain.index(hip) + 1 : chain.index(ankle)]
    total = t.arc[ankle] - t.arc[hip]
    if not between or total < th.leg_min_length * size:
        return hip, None, ankle
    knee = min(between, key=lambda k: abs((t.arc[k] - t.arc[hip]) / total - 0.5))
    frac = (t.arc[knee] - t.arc[hip]) / total
    if not th.knee_frac_min <= frac <= th.knee_frac_max:
        return hip, None, ankle
    return hip, knee, ankle


def leg_by_bones(t: JointTree, chain: list[int], size: float, thresholds: FitThresholds = FIT_THRESHOLDS):
    """Any pose: merge nearly collinear segments into bones (twist joints do not bend); thigh
    and shin are the consecutive pair of bones that are both longest."""
    th = thresholds
    pos, parents = t.pos, t.parents
    bones: list[list[int]] = []  # each: [start joint, ..., end joint]
    prev_dir = None
    for k in chain:
        d = pos[k] - pos[parents[k]]
        ln = np.linalg.norm(d)
        if ln < th.zero_bone * size:
            if bones:
                bones[-1].append(k)
            continue
        u = d / ln
        if prev_dir is not None and u @ prev_dir > np.cos(np.radians(th.bone_merge_deg)) and bones:
            bones[-1].append(k)
        else:
            bones.append([int(parents[k]), k])
        prev_dir = u
    if len(bones) < 2:
        raise ValueError("a leg has no knee joint between hip and ankle")
    length = [t.arc[b[-1]] - t.arc[b[0]] for b in bones]
    i = max(range(len(bones) - 1), key=lambda i: min(length[i], length[i + 1]))
    if min(length[i], length[i + 1]) < th.leg_min_bone * size:
        raise ValueError("a leg has no knee joint between hip and ankle")
    return bones[i][0], bones[i][-1], bones[i + 1][-1]


def mirror_hands(t: JointTree, side_cands: dict, thresholds: FitThresholds = FIT_THRESHOLDS) -> dict | None:
    """The hand end effectors read the same way on both sides: of the (left, right) leaf pairs
    at equal tree depth, the pair whose shorter reach is longest (a thumb's end a hair longer
    than the hand's end on one side only must not make the sides differ). None if no pair."""
    digits = thresholds.reach_decimals
    best = None
    for a in side_cands.get("l", []):
        da = t.depth(a)
        for b in side_cands.get("r", []):
            if t.depth(b) != da:
                continue
            key = (round(min(t.arc[a], t.arc[b]), digits), -da, round(max(t.arc[a], t.arc[b]), digits))
            if best is None or key > best[0]:
                best = (key, a, b)
    return None if best is None else {"l": best[1], "r": best[2]}


def _wrist(t: JointTree, arm: list[int], hand: int, a0: float) -> int:
    """The first joint of the arm's far half that branches (fingers), else the end site's parent."""
    reach = t.arc[hand] - a0
    for k in arm:
        if t.arc[k] - a0 >= 0.5 * reach and len(t.children[k]) >= 2:
            return k
    return int(t.parents[hand]) if len(arm) >= 3 else hand


def arm_joints(t: JointTree, hand: int, attach: int, left, size: float,
               thresholds: FitThresholds = FIT_THRESHOLDS) -> tuple[int, int, int]:
    """(shoulder, elbow, wrist) of the arm from `attach` to `hand`: the wrist by `_wrist`, the
    elbow nearest `elbow_fraction` of the arc to it, the shoulder before the elbow whose lateral
    offset and upper-arm / forearm ratio fit best."""
    th = thresholds
    path = t.path(hand)
    arm = path[path.index(attach) + 1 :]
    a0 = t.arc[attach]
    wrist = _wrist(t, arm, hand, a0)
    arm_w = arm[: arm.index(wrist)]
    if len(arm_w) < 2:
        raise ValueError("an arm has no elbow and shoulder before the wrist")
    aw = t.arc[wrist] - a0
    elbow = min(arm_w[1:], key=lambda k: abs((t.arc[k] - a0) / aw - th.elbow_fraction))
    before = arm_w[: arm_w.index(elbow)]
    fore = max(t.arc[wrist] - t.arc[elbow], 1e-9)
    lat = np.abs((t.pos - t.pos[attach]) @ left)

    def score(k: int) -> float:
        upper = max(t.arc[elbow] - t.arc[k], 1e-9)
        return (th.shoulder_lateral_weight * abs(lat[k] / size - th.anatomy_shoulder_lateral)
                + abs(np.log(upper / fore / th.upper_to_forearm)))

    shoulder = min(before, key=lambda k: (round(score(k), th.score_decimals), t.arc[k]))
    return shoulder, elbow, wrist
