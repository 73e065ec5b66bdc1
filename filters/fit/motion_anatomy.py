"""Name-free anatomy of a motion skeleton: which branches are legs, arms, spine and head, and
which joints are the anatomical landmarks (hips, hip, knee, ankle, shoulder, elbow, wrist,
neck) that MATCH settles on mesh evidence.

Everything comes from structure and geometry (seed semantics, branch points, bone lengths),
never from joint names:
* legs: the lowest end effector on each side; the hips are their lowest common ancestor;
* arms: on each side, the end effector outside the legs farthest (arc length) from the hips;
  the arm attaches where its first sided joint leaves the middle chain;
* head: the highest middle end effector outside arms and legs; the neck is the joint after
  the higher arm attachment on the way to it;
* ankle: the end of the longest run of downward segments of the leg; hip: the joint near the
  top of the leg whose lateral offset is closest to a hip's (0.055 of body size); knee: the
  joint halfway (arc length) between them;
* wrist: the first joint of the arm's far half that branches (fingers) or carries the end
  site; elbow: the joint nearest 0.69 of the arc from the attachment to the wrist; shoulder:
  the joint before the elbow whose lateral offset (about 0.105 of body size) and upper-arm /
  forearm ratio (about 1.2) fit best.
A rest pose that does not stand upright (Bandai Namco's zero pose) is analysed on frame 0.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lazyrig.errors import RefusedError
from lazyrig.model.prepared import CHAIN_ROLES
from lazyrig.fit.semantics import JointSemantics, compute_semantics

ROLE = {r: i for i, r in enumerate(CHAIN_ROLES)}
SIDES = (("l", 1), ("r", -1))
DOWN_COS = 0.75
HIP_LATERAL = 0.055
SHOULDER_LATERAL = 0.105
ELBOW_FRACTION = 0.69
UPPER_TO_FOREARM = 1.2


@dataclass(frozen=True, eq=False)
class MotionAnatomy:
    """Roles and landmark joints of a motion skeleton, with the pose they were found in."""

    pose: np.ndarray  # (J, 3) positions analysed (rest pose or frame 0)
    pose_source: str  # "rest" | "frame0"
    semantics: JointSemantics
    roles: np.ndarray  # (J,) index into CHAIN_ROLES
    keys: dict  # landmark name -> joint index (hips, l_hip, l_knee, l_ankle, l_toe, l_shoulder, ...)
    leg_scale: float  # hip -> knee -> ankle arc length, averaged over both legs (motion units)
    parents: np.ndarray  # (J,) the skeleton's parents

    @property
    def basis(self) -> np.ndarray:
        """Rows (left, up, facing) of the motion's body frame, in motion coordinates."""
        s = self.semantics
        return np.stack([s.left, s.up, s.facing])


class _Tree:
    def __init__(self, pos: np.ndarray, parents: np.ndarray):
        self.pos = pos
        self.parents = parents
        n = len(parents)
        self.children: list[list[int]] = [[] for _ in range(n)]
        for j in range(1, n):
            self.children[parents[j]].append(j)
        seg = np.zeros(n)
        seg[1:] = np.linalg.norm(pos[1:] - pos[parents[1:]], axis=1)
        self.seg = seg
        arc = np.zeros(n)
        for j in range(1, n):
            arc[j] = arc[parents[j]] + seg[j]
        self.arc = arc

    def path(self, leaf: int) -> list[int]:
        out = [leaf]
        while self.parents[out[-1]] >= 0:
            out.append(int(self.parents[out[-1]]))
        return out[::-1]

    def subtree(self, j: int) -> np.ndarray:
        out, stack = [], [j]
        while stack:
            k = stack.pop()
            out.append(k)
            stack.extend(self.children[k])
        return np.array(sorted(out), dtype=np.int64)

    def lca(self, a: int, b: int) -> int:
        pa = self.path(a)
        pb = set(self.path(b))
        for j in reversed(pa):
            if j in pb:
                return j
        return 0


def _leg_by_downward_run(t: "_Tree", chain: list[int], fork: int, up, left, size: float):
    """Upright pose: ankle = end of the longest downward run, hip = near the leg's top with a
    hip's lateral offset, knee = halfway. Returns knee None when the pose does not show it."""
    parents, pos = t.parents, t.pos
    runs, cur = [], []
    for k in chain:
        d = pos[k] - pos[parents[k]]
        ln = np.linalg.norm(d)
        if ln < 1e-6 * size:
            if cur:
                cur.append(k)
            continue
        if -(d @ up) / ln > DOWN_COS:
            cur.append(k)
        else:
            if cur:
                runs.append(cur)
            cur = []
    if cur:
        runs.append(cur)
    if not runs:
        return None, None, None
    best = max(runs, key=lambda r: t.arc[r[-1]] - t.arc[parents[r[0]]])
    ankle = best[-1]
    while ankle != best[0] and t.seg[ankle] < 1e-6 * size:
        ankle = int(parents[ankle])
    upto = chain[: chain.index(ankle)]
    leg_len = t.arc[ankle] - t.arc[fork]
    hip_cand = [k for k in upto if t.arc[k] - t.arc[fork] < 0.3 * leg_len] or chain[:1]
    lat = np.abs((pos - pos[fork]) @ left)
    hip = min(hip_cand, key=lambda k: (round(abs(lat[k] / size - HIP_LATERAL), 3), t.arc[k]))
    between = chain[chain.index(hip) + 1 : chain.index(ankle)]
    total = t.arc[ankle] - t.arc[hip]
    if not between or total < 0.25 * size:
        return hip, None, ankle
    knee = min(between, key=lambda k: abs((t.arc[k] - t.arc[hip]) / total - 0.5))
    frac = (t.arc[knee] - t.arc[hip]) / total
    if not 0.3 <= frac <= 0.7:
        return hip, None, ankle
    return hip, knee, ankle


def _leg_by_bones(t: "_Tree", chain: list[int], size: float):
    """Any pose: merge nearly collinear segments into bones (twist joints do not bend); thigh
    and shin are the consecutive pair of bones that are both longest."""
    pos, parents = t.pos, t.parents
    bones: list[list[int]] = []  # each: [start joint, ..., end joint]
    prev_dir = None
    for k in chain:
        d = pos[k] - pos[parents[k]]
        ln = np.linalg.norm(d)
        if ln < 1e-6 * size:
            if bones:
                bones[-1].append(k)
            continue
        u = d / ln
        if prev_dir is not None and u @ prev_dir > np.cos(np.radians(12.0)) and bones:
            bones[-1].append(k)
        else:
            bones.append([int(parents[k]), k])
        prev_dir = u
    if len(bones) < 2:
        raise ValueError("a leg has no knee joint between hip and ankle")
    length = [t.arc[b[-1]] - t.arc[b[0]] for b in bones]
    i = max(range(len(bones) - 1), key=lambda i: min(length[i], length[i + 1]))
    if min(length[i], length[i + 1]) < 0.1 * size:
        raise ValueError("a leg has no knee joint between hip and ankle")
    return bones[i][0], bones[i][-1], bones[i + 1][-1]


def _depth(t: "_Tree", j: int) -> int:
    d = 0
    while t.parents[j] >= 0:
        j = int(t.parents[j])
        d += 1
    return d


def _mirror_hands(t: "_Tree", side_cands: dict) -> dict | None:
    """The hand end effectors read the same way on both sides: of the (left, right) leaf pairs
    at equal tree depth, the pair whose shorter reach is longest (a thumb's end a hair longer
    than the hand's end on one side only must not make the sides differ). None if no pair."""
    best = None
    for a in side_cands.get("l", []):
        da = _depth(t, a)
        for b in side_cands.get("r", []):
            if _depth(t, b) != da:
                continue
            key = (round(min(t.arc[a], t.arc[b]), 9), -da, round(max(t.arc[a], t.arc[b]), 9))
            if best is None or key > best[0]:
                best = (key, a, b)
    return None if best is None else {"l": best[1], "r": best[2]}


def _structure(pos: np.ndarray, parents: np.ndarray, sem: JointSemantics) -> tuple[dict, np.ndarray]:
    """Landmark joints and roles, or raise ValueError with the reason it is not humanoid."""
    t = _Tree(pos, parents)
    n = len(parents)
    up, left = sem.up, sem.left
    size = sem.size
    h = pos @ up
    leaves = [j for j in range(n) if not t.children[j]]
    orient = sem.orientation
    keys: dict[str, int] = {}
    if n < 8:
        raise ValueError(f"only {n} joints: a humanoid needs two legs, two arms and a spine")

    feet = {}
    for tag, side in SIDES:
        cand = [j for j in leaves if orient[j] == side and h[j] - h.min() < 0.2 * size]
        if not cand:
            raise ValueError("no two leg-like branches (a low end effector on each side)")
        feet[tag] = min(cand, key=lambda j: (h[j], -t.arc[j]))
    fork = t.lca(feet["l"], feet["r"])
    if h[fork] - max(h[feet["l"]], h[feet["r"]]) < 0.25 * size:
        raise ValueError("the two low branches do not hang from a common hip joint")
    keys["hips"] = fork
    leg_sub = {}
    for tag, side in SIDES:
        path = t.path(feet[tag])
        start = path[path.index(fork) + 1]
        leg_sub[tag] = t.subtree(start)
    in_leg = np.zeros(n, dtype=bool)
    for s in leg_sub.values():
        in_leg[s] = True
    if np.intersect1d(leg_sub["l"], leg_sub["r"]).size:
        raise ValueError("the two legs share joints")

    hands, attach, arm_sub = {}, {}, {}
    side_cands = {tag: [j for j in leaves if orient[j] == side and not in_leg[j]] for tag, side in SIDES}
    mirrored = _mirror_hands(t, side_cands)
    for tag, side in SIDES:
        cand = side_cands[tag]
        if not cand:
            raise ValueError("no two arm-like branches (a side end effector above the hips on each side)")
        hand = mirrored[tag] if mirrored else max(cand, key=lambda j: (t.arc[j], h[j]))
        path = t.path(hand)
        sided = [k for k in path if orient[k] == side]
        first = sided[0]
        att = int(parents[first])
        if att < 0 or h[att] < h[fork] + 0.08 * size or t.arc[hand] - t.arc[att] < 0.15 * size:
            raise ValueError("no two arm-like branches (long side branches leaving the spine above the hips)")
        hands[tag], attach[tag], arm_sub[tag] = hand, att, t.subtree(first)
    in_arm = np.zeros(n, dtype=bool)
    for s in arm_sub.values():
        in_arm[s] = True

    middle = [j for j in leaves if orient[j] == 0 and not in_leg[j] and not in_arm[j]]
    head_leaf = max(middle, key=lambda j: (h[j], t.arc[j])) if middle else None
    top_attach = max(attach.values(), key=lambda j: t.arc[j])
    if head_leaf is not None and top_attach in t.path(head_leaf):
        hp = t.path(head_leaf)
        i = hp.index(top_attach)
        neck = hp[i + 1] if i + 1 < len(hp) else top_attach
    else:
        head_leaf, neck = top_attach, top_attach
    keys["neck"] = int(neck)
    keys["head_top"] = int(head_leaf)

    for tag, side in SIDES:
        path = t.path(feet[tag])
        chain = path[path.index(fork) + 1 :]
        hip, knee, ankle = _leg_by_downward_run(t, chain, fork, up, left, size)
        if knee is None:
            hip, knee, ankle = _leg_by_bones(t, chain, size)
        keys[f"{tag}_hip"], keys[f"{tag}_knee"], keys[f"{tag}_ankle"] = int(hip), int(knee), int(ankle)
        keys[f"{tag}_toe"] = int(feet[tag])

        path = t.path(hands[tag])
        arm = path[path.index(attach[tag]) + 1 :]
        a0 = t.arc[attach[tag]]
        reach = t.arc[hands[tag]] - a0
        wrist = None
        for k in arm:
            if t.arc[k] - a0 >= 0.5 * reach and len(t.children[k]) >= 2:
                wrist = k
                break
        if wrist is None:
            wrist = int(parents[hands[tag]]) if len(arm) >= 3 else hands[tag]
        arm_w = arm[: arm.index(wrist)]
        if len(arm_w) < 2:
            raise ValueError("an arm has no elbow and shoulder before the wrist")
        aw = t.arc[wrist] - a0
        elbow = min(arm_w[1:], key=lambda k: abs((t.arc[k] - a0) / aw - ELBOW_FRACTION))
        before = arm_w[: arm_w.index(elbow)]
        fore = max(t.arc[wrist] - t.arc[elbow], 1e-9)
        lat = np.abs((pos - pos[attach[tag]]) @ left)

        def score(k: int) -> float:
            upper = max(t.arc[elbow] - t.arc[k], 1e-9)
            return 10.0 * abs(lat[k] / size - SHOULDER_LATERAL) + abs(np.log(upper / fore / UPPER_TO_FOREARM))

        shoulder = min(before, key=lambda k: (round(score(k), 6), t.arc[k]))
        keys[f"{tag}_shoulder"], keys[f"{tag}_elbow"], keys[f"{tag}_wrist"] = int(shoulder), int(elbow), int(wrist)
        keys[f"{tag}_hand"] = int(hands[tag])

    roles = np.full(n, -1, dtype=np.int64)
    for tag, side in SIDES:
        roles[leg_sub[tag]] = ROLE["left_leg" if side > 0 else "right_leg"]
        roles[arm_sub[tag]] = ROLE["left_arm" if side > 0 else "right_arm"]
    head_sub = t.subtree(keys["neck"]) if keys["neck"] != top_attach else np.array([keys["neck"]])
    free = head_sub[roles[head_sub] < 0]
    roles[free] = ROLE["head"]
    roles[0] = ROLE["spine"] if roles[0] < 0 else roles[0]
    for j in range(1, n):
        if roles[j] < 0:
            roles[j] = roles[parents[j]]
    return keys, roles


def _up_candidates(pos: np.ndarray, parents: np.ndarray) -> list[np.ndarray]:
    """The detected up first, then the six signed axes (+Y, +Z first: the common conventions)."""
    from lazyrig.fit.semantics import detect_up

    out = [detect_up(pos, parents)]
    for axis in ((0, 1, 0), (0, 0, 1), (0, -1, 0), (0, 0, -1), (1, 0, 0), (-1, 0, 0)):
        a = np.array(axis, dtype=np.float64)
        if all(np.dot(a, o) < 0.999 for o in out):
            out.append(a)
    return out


def _feet_facing(pos: np.ndarray, parents: np.ndarray, up: np.ndarray) -> np.ndarray | None:
    """Facing from the feet: toes point forward. Mean horizontal direction from a point about
    0.06 body sizes up each of the two lowest chain ends to the end itself (None if unclear)."""
    t = _Tree(pos, parents)
    h = pos @ up
    size = float(np.ptp(h)) or 1.0
    leaves = [j for j in range(len(parents)) if not t.children[j]]
    low = sorted(leaves, key=lambda j: h[j])[:2]
    total = np.zeros(3)
    for leaf in low:
        k = leaf
        while parents[k] >= 0 and t.arc[leaf] - t.arc[k] < 0.06 * size:
            k = int(parents[k])
        v = pos[leaf] - pos[k]
        total += v - (v @ up) * up
    if np.linalg.norm(total) < 0.01 * size:
        return None
    return total / np.linalg.norm(total)


def analyse_motion(skeleton, motion=None, path: str | None = None) -> MotionAnatomy:
    """Find the limbs and landmarks of `skeleton` (its rest pose, else the motion's frame 0).
    Raises RefusedError when neither pose shows two legs, two arms and a spine."""
    parents = skeleton.parents
    tries = [("rest", skeleton.rest_positions)]
    if motion is not None and motion.n_frames > 0:
        tries.append(("frame0", motion.world_positions(slice(0, 1))[0]))
    reasons = []
    n_children = np.bincount(parents[1:], minlength=len(parents))
    top = [0]
    while n_children[top[-1]] == 1:
        top.append(int(np.flatnonzero(parents == top[-1])[0]))
    for source, pos in tries:
        pos = pos.copy()
        pos[top[:-1]] = pos[top[-1]]  # joints above the first branch point (a floor root) sit at it
        found = None
        for up in _up_candidates(pos, parents):
            try:
                sem = compute_semantics(pos, parents, up, facing=_feet_facing(pos, parents, up))
                keys, roles = _structure(pos, parents, sem)
            except ValueError as exc:
                if not found:
                    found = str(exc)
                continue
            break
        else:
            reasons.append(f"{source} pose: {found}")
            continue
        t = _Tree(pos, parents)
        legs = [t.arc[keys[f"{s}_ankle"]] - t.arc[keys[f"{s}_hip"]] for s, _ in SIDES]
        return MotionAnatomy(pose=pos, pose_source=source, semantics=sem, roles=roles, keys=keys, leg_scale=float(np.mean(legs)), parents=np.asarray(parents, dtype=np.int64))
    raise RefusedError(path, "motion skeleton is not humanoid: " + "; ".join(reasons))
