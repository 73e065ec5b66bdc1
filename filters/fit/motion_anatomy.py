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
  top of the leg whose lateral offset is closest to a hip's (`anatomy_hip_lateral`, 0.055 of body size); knee: the
  joint halfway (arc length) between them;
* wrist: the first joint of the arm's far half that branches (fingers) or carries the end
  site; elbow: the joint nearest 0.69 of the arc from the attachment to the wrist; shoulder:
  the joint before the elbow whose lateral offset (`anatomy_shoulder_lateral`, about 0.105 of body size) and upper-arm /
  forearm ratio (about 1.2) fit best.
A rest pose that does not stand upright (Bandai Namco's zero pose) is analysed on frame 0.
Tuning: `lazyrig.fit.thresholds.FitThresholds` (fractions of the skeleton's size).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lazyrig.errors import RefusedError
from lazyrig.fit.joint_tree import JointTree
from lazyrig.fit.motion_limbs import arm_joints, leg_by_bones, leg_by_downward_run, mirror_hands
from lazyrig.fit.semantics import JointSemantics, compute_semantics, skeleton_up
from lazyrig.fit.thresholds import FIT_THRESHOLDS, FitThresholds
from lazyrig.fit.upright import rest_pose_is_upright, tilt_note
from lazyrig.model.prepared import ROLE_INDEX
from lazyrig.ufunc_buffer import in_small_buffers

SIDES = (("l", 1), ("r", -1))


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


@dataclass(frozen=True, eq=False)
class _Branches:
    """The limbs found so far: feet, hips, leg and arm subtrees, hands and arm attachments."""

    feet: dict
    fork: int
    leg_sub: dict
    in_leg: np.ndarray
    hands: dict
    attach: dict
    arm_sub: dict
    in_arm: np.ndarray


def _feet(t: JointTree, leaves: list[int], sem: JointSemantics, h: np.ndarray, th: FitThresholds) -> dict:
    """Per side, the lowest end effector (the foot)."""
    feet = {}
    for tag, side in SIDES:
        cand = [j for j in leaves if sem.orientation[j] == side and h[j] - h.min() < th.foot_height_max * sem.size]
        if not cand:
            raise ValueError("no two leg-like branches (a low end effector on each side)")
        feet[tag] = min(cand, key=lambda j: (h[j], -t.arc[j]))
    return feet


def _legs(t: JointTree, feet: dict, h: np.ndarray, size: float, th: FitThresholds) -> tuple[int, dict, np.ndarray]:
    """The hips (the feet's lowest common ancestor), each leg's subtree and the leg mask."""
    fork = t.lca(feet["l"], feet["r"])
    if h[fork] - max(h[feet["l"]], h[feet["r"]]) < th.hips_above_feet * size:
        raise ValueError("the two low branches do not hang from a common hip joint")
    leg_sub = {}
    for tag, _ in SIDES:
        path = t.path(feet[tag])
        leg_sub[tag] = t.subtree(path[path.index(fork) + 1])
    in_leg = np.zeros(len(t.parents), dtype=bool)
    for s in leg_sub.values():
        in_leg[s] = True
    if set(leg_sub["l"].tolist()) & set(leg_sub["r"].tolist()):  # not np.intersect1d: it imports numpy.ma
        raise ValueError("the two legs share joints")
    return fork, leg_sub, in_leg


def _arms(t: JointTree, leaves: list[int], sem: JointSemantics, h: np.ndarray, fork: int, in_leg: np.ndarray,
          th: FitThresholds) -> tuple[dict, dict, dict, np.ndarray]:
    """Per side the hand end effector, the arm's attachment on the middle chain and its subtree."""
    orient, size = sem.orientation, sem.size
    hands, attach, arm_sub = {}, {}, {}
    side_cands = {tag: [j for j in leaves if orient[j] == side and not in_leg[j]] for tag, side in SIDES}
    mirrored = mirror_hands(t, side_cands, th)
    for tag, side in SIDES:
        cand = side_cands[tag]
        if not cand:
            raise ValueError("no two arm-like branches (a side end effector above the hips on each side)")
        hand = mirrored[tag] if mirrored else max(cand, key=lambda j: (t.arc[j], h[j]))
        first = [k for k in t.path(hand) if orient[k] == side][0]
        att = int(t.parents[first])
        if att < 0 or h[att] < h[fork] + th.arm_above_hips * size or t.arc[hand] - t.arc[att] < th.arm_min_reach * size:
            raise ValueError("no two arm-like branches (long side branches leaving the spine above the hips)")
        hands[tag], attach[tag], arm_sub[tag] = hand, att, t.subtree(first)
    in_arm = np.zeros(len(t.parents), dtype=bool)
    for s in arm_sub.values():
        in_arm[s] = True
    return hands, attach, arm_sub, in_arm


def _branches(t: JointTree, sem: JointSemantics, th: FitThresholds) -> _Branches:
    """Legs and arms of the tree, or ValueError with the reason it is not humanoid."""
    n = len(t.parents)
    h = t.pos @ sem.up
    leaves = [j for j in range(n) if not t.children[j]]
    if n < th.min_humanoid_joints:
        raise ValueError(f"only {n} joints: a humanoid needs two legs, two arms and a spine")
    feet = _feet(t, leaves, sem, h, th)
    fork, leg_sub, in_leg = _legs(t, feet, h, sem.size, th)
    hands, attach, arm_sub, in_arm = _arms(t, leaves, sem, h, fork, in_leg, th)
    return _Branches(feet=feet, fork=fork, leg_sub=leg_sub, in_leg=in_leg, hands=hands, attach=attach, arm_sub=arm_sub,
                     in_arm=in_arm)


def _neck_and_head(t: JointTree, sem: JointSemantics, b: _Branches) -> tuple[int, int, int]:
    """(neck, head top, higher arm attachment): the head is the highest middle end effector
    outside arms and legs; the neck the joint after the higher arm attachment on its way."""
    h = t.pos @ sem.up
    middle = [j for j in range(len(t.parents)) if not t.children[j] and sem.orientation[j] == 0
              and not b.in_leg[j] and not b.in_arm[j]]
    head_leaf = max(middle, key=lambda j: (h[j], t.arc[j])) if middle else None
    top_attach = max(b.attach.values(), key=lambda j: t.arc[j])
    if head_leaf is not None and top_attach in t.path(head_leaf):
        hp = t.path(head_leaf)
        i = hp.index(top_attach)
        neck = hp[i + 1] if i + 1 < len(hp) else top_attach
    else:
        head_leaf, neck = top_attach, top_attach
    return int(neck), int(head_leaf), top_attach


def _head_joint(t: JointTree, neck: int, head_leaf: int) -> int | None:
    """The head joint (the skull's base) on the way from the neck to the head's end: the first
    joint there with two or more children (face bones, a head-top marker beside them), else the
    end's parent; None when no joint lies between the neck and the end."""
    path = t.path(head_leaf)
    if neck not in path:
        return None
    above = path[path.index(neck) + 1 : -1]
    forks = [j for j in above if len(t.children[j]) >= 2]
    if forks:
        return int(forks[0])
    return int(above[-1]) if above else None


def _limb_keys(t: JointTree, sem: JointSemantics, b: _Branches, th: FitThresholds) -> dict:
    """hip, knee, ankle, toe, shoulder, elbow, wrist and hand of each side."""
    keys = {}
    for tag, _ in SIDES:
        path = t.path(b.feet[tag])
        chain = path[path.index(b.fork) + 1 :]
        hip, knee, ankle = leg_by_downward_run(t, chain, b.fork, sem.up, sem.left, sem.size, th)
        if knee is None:
            hip, knee, ankle = leg_by_bones(t, chain, sem.size, th)
        keys[f"{tag}_hip"], keys[f"{tag}_knee"], keys[f"{tag}_ankle"] = int(hip), int(knee), int(ankle)
        keys[f"{tag}_toe"] = int(b.feet[tag])
        shoulder, elbow, wrist = arm_joints(t, b.hands[tag], b.attach[tag], sem.left, sem.size, th)
        keys[f"{tag}_shoulder"], keys[f"{tag}_elbow"], keys[f"{tag}_wrist"] = int(shoulder), int(elbow), int(wrist)
        keys[f"{tag}_hand"] = int(b.hands[tag])
    return keys


def _roles(t: JointTree, b: _Branches, neck: int, top_attach: int) -> np.ndarray:
    """(J,) role of each joint: legs and arms by subtree, the head above the neck, the rest inherited."""
    n = len(t.parents)
    roles = np.full(n, -1, dtype=np.int64)
    for tag, side in SIDES:
        roles[b.leg_sub[tag]] = ROLE_INDEX["left_leg" if side > 0 else "right_leg"]
        roles[b.arm_sub[tag]] = ROLE_INDEX["left_arm" if side > 0 else "right_arm"]
    head_sub = t.subtree(neck) if neck != top_attach else np.array([neck])
    free = head_sub[roles[head_sub] < 0]
    roles[free] = ROLE_INDEX["head"]
    roles[0] = ROLE_INDEX["spine"] if roles[0] < 0 else roles[0]
    for j in range(1, n):
        if roles[j] < 0:
            roles[j] = roles[t.parents[j]]
    return roles


def _structure(pos: np.ndarray, parents: np.ndarray, sem: JointSemantics,
               th: FitThresholds = FIT_THRESHOLDS, tree: JointTree | None = None) -> tuple[dict, np.ndarray]:
    """Landmark joints and roles, or raise ValueError with the reason it is not humanoid
    (`tree`: the pose's JointTree when made already)."""
    t = tree if tree is not None else JointTree(pos, parents)
    b = _branches(t, sem, th)
    neck, head_top, top_attach = _neck_and_head(t, sem, b)
    keys = {"hips": b.fork, "neck": neck, "head_top": head_top, **_limb_keys(t, sem, b, th)}
    head = _head_joint(t, neck, head_top)
    if head is not None:
        keys["head"] = head
    return keys, _roles(t, b, neck, top_attach)


def _up_candidates(pos: np.ndarray, parents: np.ndarray, th: FitThresholds) -> list[np.ndarray]:
    """The detected up first, then the six signed axes (+Y, +Z first: the common conventions)."""
    out = [skeleton_up(pos, parents, th)]
    for axis in ((0, 1, 0), (0, 0, 1), (0, -1, 0), (0, 0, -1), (1, 0, 0), (-1, 0, 0)):
        a = np.array(axis, dtype=np.float64)
        if all(np.dot(a, o) < th.same_axis_cos for o in out):
            out.append(a)
    return out


def _feet_facing(pos: np.ndarray, parents: np.ndarray, up: np.ndarray, th: FitThresholds,
                 tree: JointTree | None = None) -> np.ndarray | None:
    """Facing from the feet: toes point forward. Mean horizontal direction from a point about
    `feet_facing_reach` body sizes up each of the two lowest chain ends to the end itself (None if unclear)."""
    t = tree if tree is not None else JointTree(pos, parents)
    h = pos @ up
    size = float(np.ptp(h)) or 1.0
    leaves = [j for j in range(len(parents)) if not t.children[j]]
    low = sorted(leaves, key=lambda j: h[j])[:2]
    total = np.zeros(3)
    for leaf in low:
        k = leaf
        while parents[k] >= 0 and t.arc[leaf] - t.arc[k] < th.feet_facing_reach * size:
            k = int(parents[k])
        v = pos[leaf] - pos[k]
        total += v - (v @ up) * up
    if np.linalg.norm(total) < th.feet_facing_min * size:
        return None
    return total / np.linalg.norm(total)


def _analyse_pose(pos: np.ndarray, parents: np.ndarray, th: FitThresholds):
    """(semantics, keys, roles, upright, the pose's JointTree) on the first up candidate that shows
    a humanoid standing along it (`rest_pose_is_upright`), else on the first that shows one at all,
    or the first reason none does. A tilted skeleton reads as a humanoid only lying along some axis.
    One JointTree serves every up candidate (it does not depend on up)."""
    found = None
    lying = None
    tree = None
    for up in _up_candidates(pos, parents, th):
        try:
            tree = tree if tree is not None else JointTree(pos, parents)
            sem = compute_semantics(pos, parents, up, facing=_feet_facing(pos, parents, up, th, tree), thresholds=th)
            keys, roles = _structure(pos, parents, sem, th, tree)
        except ValueError as exc:
            if not found:
                found = str(exc)
            continue
        if rest_pose_is_upright(pos, parents, up, th):
            return sem, keys, roles, True, tree
        lying = lying or (sem, keys, roles, False, tree)
    return lying or found


@in_small_buffers
def analyse_motion(skeleton, motion=None, path: str | None = None, *,
                   thresholds: FitThresholds = FIT_THRESHOLDS) -> MotionAnatomy:
    """Find the limbs and landmarks of `skeleton` (its rest pose, else the motion's frame 0).
    Raises RefusedError when neither pose shows two legs, two arms and a spine."""
    parents = skeleton.parents
    tries = [("rest", lambda: skeleton.rest_positions)]  # frame 0's positions made only when asked
    if motion is not None and motion.n_frames > 0:
        tries.append(("frame0", lambda: motion.world_positions(slice(0, 1))[0]))
    reasons = []
    n_children = np.bincount(parents[1:], minlength=len(parents))
    top = [0]
    while n_children[top[-1]] == 1:
        top.append(int(np.flatnonzero(parents == top[-1])[0]))
    readings = []
    for source, make in tries:
        pos = make().copy()
        pos[top[:-1]] = pos[top[-1]]  # joints above the first branch point (a floor root) sit at it
        got = _analyse_pose(pos, parents, thresholds)
        if not isinstance(got, tuple):
            reasons.append(f"{source} pose: {got}")
            continue
        readings.append((source, pos, got))
        if got[3]:
            break
    if not readings:
        raise RefusedError(path, "motion skeleton is not humanoid: " + "; ".join(reasons)
                           + _tilted(skeleton.rest_positions, parents, thresholds))
    source, pos, (sem, keys, roles, upright, t) = next((r for r in readings if r[2][3]), readings[0])
    if not upright and source == "rest":
        raise RefusedError(path, f"motion skeleton stands along no coordinate axis: its rest pose reads as "
                           f"a body only lying along {_axis_name(sem.up)}"
                           + _tilted(skeleton.rest_positions, parents, thresholds))
    legs = [t.arc[keys[f"{s}_ankle"]] - t.arc[keys[f"{s}_hip"]] for s, _ in SIDES]
    return MotionAnatomy(pose=pos, pose_source=source, semantics=sem, roles=roles, keys=keys,
                         leg_scale=float(np.mean(legs)), parents=np.asarray(parents, dtype=np.int64))


def _tilted(rest: np.ndarray, parents: np.ndarray, th: FitThresholds) -> str:
    """'; ' and `tilt_note` when the rest pose is tilted (why the file is refused), else ''."""
    note = tilt_note(rest, parents, th)
    return "; " + note if note else ""


def _axis_name(up: np.ndarray) -> str:
    """'+Y', '-Z', ... for a signed coordinate axis."""
    axis = int(np.argmax(np.abs(up)))
    return ("+" if up[axis] > 0 else "-") + "XYZ"[axis]
