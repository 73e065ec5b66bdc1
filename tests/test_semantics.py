"""LMSA quadruple semantics: definitions, hard cases, invariances, and side agreement on real files."""
from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import SHARED, shared_bodies_with_gt, shared_motions
from lazyrig.fit.semantics import (
    compute_semantics,
    motion_semantics,
    semantics_pose,
    skeleton_semantics,
    skeleton_up,
)
from lazyrig.fit.upright import rest_pose_is_upright
from lazyrig.model.skeleton import Motion, Skeleton

# ---------------------------------------------------------------------------------------------
# Synthetic humanoids (Y up, facing +Z, the character's left = +X, metres, height 1.75)


def humanoid(
    pose: str = "A",
    *,
    helpers: bool = False,
    floor_root: bool = False,
    toes: bool = True,
    spine_dx: float = 0.0,
    head_dz: float = 0.02,
    fingers: bool = False,
    ankle_dz: float = -0.01,
    toe_dz: float = 0.13,
) -> tuple[list[str], np.ndarray, np.ndarray, list[int]]:
    """Names, parents, rest positions and true sides of a small humanoid in a T, A or V pose."""
    names: list[str] = []
    parents: list[int] = []
    pos: list[np.ndarray] = []
    side: list[int] = []

    def add(name: str, parent: str | None, p, s: int) -> None:
        names.append(name)
        parents.append(-1 if parent is None else names.index(parent))
        pos.append(np.asarray(p, dtype=float))
        side.append(s)

    if floor_root:
        add("floor", None, (0, 0, 0), 0)
    add("pelvis", "floor" if floor_root else None, (0, 0.95, 0), 0)
    add("spine", "pelvis", (spine_dx, 1.12, -0.02), 0)
    add("chest", "spine", (spine_dx, 1.32, 0.0), 0)
    add("neck", "chest", (spine_dx, 1.50, 0.0), 0)
    add("head", "neck", (spine_dx, 1.60, head_dz), 0)
    add("head_top", "head", (spine_dx, 1.75, head_dz), 0)
    arm_angle = {"T": 0.0, "A": 45.0, "V": -72.0}[pose]
    down = np.array([np.cos(np.radians(arm_angle)), -np.sin(np.radians(arm_angle)), 0.0])
    for s, tag in ((1, "l"), (-1, "r")):
        mirror = np.array([s, 1.0, 1.0])
        chest_name = "chest"
        if helpers:  # zero-length helper at the clavicle, as MakeHuman's __Clavicle_L
            add(f"{tag}_clav_helper", "chest", np.array([0.02, 1.45, 0.03]) * mirror, s)
            chest_name = f"{tag}_clav_helper"
        add(f"{tag}_clavicle", chest_name, np.array([0.02, 1.45, 0.03]) * mirror, s)
        shoulder = np.array([0.18, 1.45, 0.0])
        add(f"{tag}_shoulder", f"{tag}_clavicle", shoulder * mirror, s)
        add(f"{tag}_elbow", f"{tag}_shoulder", (shoulder + 0.28 * down) * mirror, s)
        add(f"{tag}_wrist", f"{tag}_elbow", (shoulder + 0.53 * down) * mirror, s)
        add(f"{tag}_hand_tip", f"{tag}_wrist", (shoulder + 0.72 * down) * mirror, s)
        if fingers:  # two identical fingers on a side branch: a Theorem 1 collision
            base = shoulder + 0.60 * down
            add(f"{tag}_f1", f"{tag}_wrist", (base + [0, 0, 0.02]) * mirror, s)
            add(f"{tag}_f1_tip", f"{tag}_f1", (base + 0.05 * down + [0, 0, 0.02]) * mirror, s)
            add(f"{tag}_f2", f"{tag}_wrist", (base + [0, 0, -0.02]) * mirror, s)
            add(f"{tag}_f2_tip", f"{tag}_f2", (base + 0.05 * down + [0, 0, -0.02]) * mirror, s)
        hip_parent = "pelvis"
        if helpers:  # zero-length hip joint at the pelvis, as CMU's LHipJoint
            add(f"{tag}_hipjoint", "pelvis", (0, 0.95, 0), s)
            hip_parent = f"{tag}_hipjoint"
        add(f"{tag}_hip", hip_parent, np.array([0.09, 0.92, 0.0]) * mirror, s)
        add(f"{tag}_knee", f"{tag}_hip", np.array([0.09, 0.50, 0.01]) * mirror, s)
        add(f"{tag}_ankle", f"{tag}_knee", np.array([0.09, 0.08, ankle_dz]) * mirror, s)
        if toes:
            add(f"{tag}_toe", f"{tag}_ankle", np.array([0.09, 0.01, toe_dz]) * mirror, s)
    return names, np.array(parents), np.array(pos), side


def rotate_about_y(points: np.ndarray, degrees: float) -> np.ndarray:
    a = np.radians(degrees)
    r = np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])
    return points @ r.T


def assert_same_semantics(a, b, mapping: np.ndarray | None = None) -> None:
    """Joint j of `a` has the same quadruple as joint mapping[j] of `b`."""
    m = np.arange(a.n_joints) if mapping is None else mapping
    np.testing.assert_array_equal(a.orientation, b.orientation[m])
    np.testing.assert_array_equal(a.degree, b.degree[m])
    np.testing.assert_array_equal(a.magic_number, b.magic_number[m])
    np.testing.assert_allclose(a.distance, b.distance[m], atol=1e-9)


# ---------------------------------------------------------------------------------------------
# Definitions


def test_quadruples_follow_the_seed_definitions():
    names, parents, pos, side = humanoid("A")
    s = compute_semantics(pos, parents, [0, 1, 0])
    idx = {n: i for i, n in enumerate(names)}
    np.testing.assert_array_equal(s.orientation, side)
    assert s.facing_source == "oc"
    np.testing.assert_allclose(s.facing, [0, 0, 1], atol=0.05)
    np.testing.assert_allclose(s.left, np.cross(s.up, s.facing))
    # Degree: parent + children; pelvis carries spine and two legs, chest carries neck + 2 arms.
    assert s.degree[idx["pelvis"]] == 3 and s.degree[idx["chest"]] == 4
    assert s.degree[idx["l_knee"]] == 2 and s.degree[idx["l_toe"]] == 1
    # MagicNumber: pelvis (3) and chest (4) are the degree >= 3 joints.
    assert s.magic_number[idx["pelvis"]] == 1 and s.magic_number[idx["spine"]] == 1
    assert s.magic_number[idx["chest"]] == 2 and s.magic_number[idx["l_wrist"]] == 2
    assert s.magic_number[idx["l_ankle"]] == 1
    # Distance, eq. (1), along the leg: arc length from the pelvis / the leg's total length.
    leg = [idx[n] for n in ("pelvis", "l_hip", "l_knee", "l_ankle", "l_toe")]
    seg = np.linalg.norm(np.diff(pos[leg], axis=0), axis=1)
    expected = np.concatenate([[0], np.cumsum(seg)]) / seg.sum()
    np.testing.assert_allclose(s.distance[leg], expected, atol=1e-12)
    assert s.distance[idx["head_top"]] == 1.0 and s.distance[idx["pelvis"]] == 0.0
    assert s.quadruple(idx["l_knee"]) == (1, 2, pytest.approx(expected[2]), 1)
    assert s.fork == idx["pelvis"]
    assert s.collisions == ()


def test_trunk_joints_take_the_head_chain_and_limbs_their_own():
    names, parents, pos, _ = humanoid("T")
    s = compute_semantics(pos, parents, [0, 1, 0])
    idx = {n: i for i, n in enumerate(names)}
    leaf_of = lambda j: names[s.chains[s.chain[j]][-1]]  # noqa: E731
    for trunk in ("pelvis", "spine", "chest", "neck", "head"):
        assert leaf_of(idx[trunk]) == "head_top"  # not the (longer) arm chains
    assert leaf_of(idx["l_elbow"]) == "l_hand_tip" and leaf_of(idx["r_knee"]) == "r_toe"
    # The spine's Distance is normalised by the trunk: pelvis -> head top.
    trunk = [idx[n] for n in ("pelvis", "spine", "chest", "neck", "head", "head_top")]
    total = np.linalg.norm(np.diff(pos[trunk], axis=0), axis=1).sum()
    assert s.distance[idx["chest"]] == pytest.approx(np.linalg.norm(np.diff(pos[trunk[:3]], axis=0), axis=1).sum() / total)
    for c in s.chains:  # chains are root-to-leaf paths
        assert c[0] == 0 and all(parents[c[k + 1]] == c[k] for k in range(len(c) - 1))


# ---------------------------------------------------------------------------------------------
# Hard cases


@pytest.mark.parametrize("pose", ["T", "A", "V"])
def test_orientation_robust_to_off_centre_trunk_and_limb_starts(pose):
    # Spine 1 cm off-centre, head chain leaning: still middle. The clavicles start 2 cm from
    # the midline (the seed's oj . Left would be nearly 0 there): still sided.
    names, parents, pos, side = humanoid(pose, spine_dx=0.01)
    s = compute_semantics(pos, parents, [0, 1, 0])
    np.testing.assert_array_equal(s.orientation, side)


def test_zero_length_helpers_get_the_limb_side_and_do_not_skew_distance():
    base_names, base_parents, base_pos, _ = humanoid("A")
    names, parents, pos, side = humanoid("A", helpers=True)
    s = compute_semantics(pos, parents, [0, 1, 0])
    base = compute_semantics(base_pos, base_parents, [0, 1, 0])
    np.testing.assert_array_equal(s.orientation, side)  # l_hipjoint at the pelvis is left
    idx = {n: i for i, n in enumerate(names)}
    mapping = np.array([base_names.index(n) for n in names if n in base_names])
    kept = np.array([idx[n] for n in names if n in base_names])
    np.testing.assert_allclose(s.distance[kept], base.distance[mapping], atol=1e-12)
    np.testing.assert_array_equal(s.orientation[kept], base.orientation[mapping])
    # A zero-length helper sits at the distance of the joint it coincides with.
    assert s.distance[idx["l_hipjoint"]] == 0.0
    assert s.distance[idx["l_clav_helper"]] == pytest.approx(s.distance[idx["l_clavicle"]])


def test_floor_root_is_skipped_by_distance_and_facing():
    # Bandai Namco style: a root on the floor below the hips. Distances are measured from the
    # fork (the hips), so they equal those of the hips-rooted skeleton.
    names, parents, pos, side = humanoid("A", floor_root=True)
    base_names, base_parents, base_pos, _ = humanoid("A")
    s = compute_semantics(pos, parents, [0, 1, 0])
    base = compute_semantics(base_pos, base_parents, [0, 1, 0])
    assert names[s.fork] == "pelvis"
    np.testing.assert_array_equal(s.orientation, side)
    np.testing.assert_allclose(s.distance[1:], base.distance, atol=1e-12)
    np.testing.assert_array_equal(s.orientation[1:], base.orientation)
    assert s.distance[0] == 0.0 and s.degree[0] == 1


def test_facing_fallbacks_on_degenerate_t_pose():
    # Symmetric T-pose, head above the pelvis, short feet under the ankles: OC lies almost on
    # the up axis (|OC_h| = 1.1 % of height, below the 2 % threshold).
    names, parents, pos, side = humanoid("T", head_dz=0.0, ankle_dz=-0.05, toe_dz=0.05)
    s0 = compute_semantics(pos, parents, [0, 1, 0])
    leaves = np.flatnonzero(np.bincount(parents[1:], minlength=len(names)) == 0)
    assert np.linalg.norm((pos[leaves].mean(axis=0) - pos[0])[[0, 2]]) < 0.02 * s0.size
    s = compute_semantics(pos, parents, [0, 1, 0])
    assert s.facing_source == "feet"  # the toes point forward
    np.testing.assert_allclose(s.facing, [0, 0, 1], atol=1e-9)
    np.testing.assert_array_equal(s.orientation, side)
    # Without toes (chains end at the ankles, the shins say nothing): the front/back mass
    # asymmetry (head and clavicles forward of the spine) decides.
    names, parents, pos, side = humanoid("T", head_dz=0.02, toes=False, ankle_dz=-0.01)
    s = compute_semantics(pos, parents, [0, 1, 0])
    assert s.facing_source == "mass"
    np.testing.assert_array_equal(s.orientation, side)
    # A perfectly front/back symmetric stick figure: the file's convention (+Z) is used.
    flat = pos.copy()
    flat[:, 2] = 0.0
    s = compute_semantics(flat, parents, [0, 1, 0])
    assert s.facing_source == "convention"
    np.testing.assert_array_equal(s.orientation, side)
    # A caller who knows the facing passes it.
    s = compute_semantics(flat, parents, [0, 1, 0], facing=[0, 0, -1])
    assert s.facing_source == "given"
    np.testing.assert_array_equal(s.orientation, -np.asarray(side))


def test_theorem1_collisions_listed_and_broken_deterministically():
    names, parents, pos, _ = humanoid("T", fingers=True)
    s = compute_semantics(pos, parents, [0, 1, 0])
    idx = {n: i for i, n in enumerate(names)}
    named = {(names[a], names[b]) for a, b in s.collisions}
    # Two identical fingers per hand collide (same side, degree, magic number, distance).
    assert {("l_f2", "l_f1"), ("l_f2_tip", "l_f1_tip"), ("r_f2", "r_f1"), ("r_f2_tip", "r_f1_tip")} <= named
    # Every leaf has Distance 1, so the hand's own tip collides with the finger tips too.
    assert {("l_f2_tip", "l_hand_tip"), ("l_hand_tip", "l_f1_tip")} <= named
    assert len(named) == 8
    # Tie-break by geometry: the finger further back (lower front coordinate) ranks first.
    assert s.tie_rank[idx["l_f2"]] == 0 and s.tie_rank[idx["l_f1"]] == 1
    keys = [s.key(j) for j in range(len(names))]
    assert len(set(keys)) == len(keys)


def test_skeleton_up_on_rotated_synthetic_skeletons():
    names, parents, pos, side = humanoid("T", toes=True)
    assert list(skeleton_up(pos, parents)) == [0, 1, 0]
    to_z = np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]])  # Y up -> Z up (facing -Y)
    assert list(skeleton_up(pos @ to_z.T, parents)) == [0, 0, 1]
    assert list(skeleton_up(-pos, parents)) == [0, -1, 0]
    a_names, a_parents, a_pos, _ = humanoid("A")
    assert list(skeleton_up(rotate_about_y(a_pos, 30), a_parents)) == [0, 1, 0]
    s = compute_semantics(pos @ to_z.T, parents)  # up detected
    np.testing.assert_array_equal(s.orientation, side)


def test_rest_pose_upright_and_mean_pose_fallback():
    names, parents, pos, side = humanoid("A")
    n, frames = len(names), 6
    assert rest_pose_is_upright(pos, parents, [0, 1, 0])
    ends = np.bincount(parents[1:], minlength=n) == 0
    true_offsets = np.vstack([pos[:1], pos[1:] - pos[parents[1:]]])
    # An upright rest pose is used as it is.
    still = Motion(Skeleton(tuple(names), parents, true_offsets, ends), 1 / 30, np.tile(pos[0], (frames, 1)), np.tile(np.eye(3), (frames, n, 1, 1)))
    _, up, kind = semantics_pose(still)
    assert kind == "rest" and list(up) == [0, 1, 0]
    np.testing.assert_array_equal(motion_semantics(still).orientation, side)
    # Bandai Namco style: every rest offset points along +X (not a body), while the frames'
    # per-joint translations pose the real, walking body. The mean pose is used instead.
    broken = np.zeros_like(true_offsets)
    broken[1:, 0] = np.linalg.norm(true_offsets[1:], axis=1)
    skel = Skeleton(tuple(names), parents, broken, ends)
    assert not rest_pose_is_upright(skel.rest_positions, parents, skeleton_up(skel.rest_positions, parents))
    walk = np.linspace(0, 2.0, frames)
    trans = np.tile(true_offsets, (frames, 1, 1))
    trans[:, 0] = pos[0] + np.outer(walk, [0, 0, 1])  # travelling forward
    swing = 0.1 * np.sin(np.linspace(0, 2 * np.pi, frames, endpoint=False))
    for tag, sign in (("l", 1), ("r", -1)):  # legs swing front/back in opposition
        k = names.index(f"{tag}_knee")
        trans[:, k, 2] += sign * swing
    motion = Motion(skel, 1 / 30, trans[:, 0], np.tile(np.eye(3), (frames, n, 1, 1)), trans)
    mean, up, kind = semantics_pose(motion)
    assert kind == "mean_pose" and list(up) == [0, 1, 0]
    np.testing.assert_allclose(mean, pos - pos[0], atol=1e-9)
    np.testing.assert_array_equal(motion_semantics(motion).orientation, side)


# ---------------------------------------------------------------------------------------------
# Invariances


@st.composite
def relabelled(draw):
    """A random T/A/V humanoid (optionally with helpers, fingers) plus a random topological
    re-ordering that also permutes every joint's children."""
    pose = draw(st.sampled_from(["T", "A", "V"]))
    names, parents, pos, _ = humanoid(
        pose, helpers=draw(st.booleans()), floor_root=draw(st.booleans()), fingers=draw(st.booleans())
    )
    n = len(names)
    priority = draw(st.permutations(list(range(n))))
    kids = [[] for _ in range(n)]
    for j in range(1, n):
        kids[parents[j]].append(j)
    order, stack = [], [0]
    while stack:  # depth-first with children in random priority order
        j = stack.pop()
        order.append(j)
        stack.extend(sorted(kids[j], key=lambda c: priority[c]))
    new_index = np.empty(n, dtype=np.int64)
    new_index[order] = np.arange(n)
    new_parents = np.array([-1 if parents[o] < 0 else new_index[parents[o]] for o in order])
    salt = draw(st.integers(0, 10**6))
    new_names = tuple(f"j{salt}_{k}" for k in range(n))  # every name changes
    return (names, parents, pos), (new_names, new_parents, pos[order]), new_index


@settings(max_examples=60, deadline=None)
@given(relabelled())
def test_semantics_do_not_depend_on_names_or_sibling_order(case):
    (names, parents, pos), (new_names, new_parents, new_pos), new_index = case
    ends = np.bincount(parents[1:], minlength=len(names)) == 0
    a = skeleton_semantics(Skeleton(tuple(names), parents, np.vstack([pos[:1], pos[1:] - pos[parents[1:]]]), ends), [0, 1, 0])
    new_ends = np.bincount(new_parents[1:], minlength=len(names)) == 0
    b = skeleton_semantics(
        Skeleton(new_names, new_parents, np.vstack([new_pos[:1], new_pos[1:] - new_pos[new_parents[1:]]]), new_ends), [0, 1, 0]
    )
    assert_same_semantics(a, b, new_index)
    np.testing.assert_array_equal(a.tie_rank, b.tie_rank[new_index])
    assert {(int(new_index[x]), int(new_index[y])) for x, y in a.collisions} == set(b.collisions)
    leaf_a = np.array([a.chains[c][-1] for c in a.chain])
    leaf_b = np.array([b.chains[c][-1] for c in b.chain])
    np.testing.assert_array_equal(new_index[leaf_a], leaf_b[new_index])
    np.testing.assert_allclose(a.facing, b.facing, atol=1e-12)


@settings(max_examples=30, deadline=None)
@given(
    st.sampled_from(["T", "A", "V"]),
    st.floats(-180, 180),
    st.floats(0.01, 100),
    st.tuples(st.floats(-5, 5), st.floats(-5, 5), st.floats(-5, 5)),
)
def test_semantics_invariant_to_rotation_about_up_scale_and_translation(pose, angle, scale, shift):
    names, parents, pos, side = humanoid(pose, helpers=True, fingers=True)
    a = compute_semantics(pos, parents, [0, 1, 0])
    moved = rotate_about_y(pos, angle) * scale + np.array(shift)
    b = compute_semantics(moved, parents, [0, 1, 0])
    assert_same_semantics(a, b)
    np.testing.assert_allclose(b.facing, rotate_about_y(a.facing[None], angle)[0], atol=1e-9)
    np.testing.assert_array_equal(b.orientation, side)


# ---------------------------------------------------------------------------------------------
# Real skeletons: the computed Orientation agrees with the side each name states

_ASF_SIDED = re.compile(r"^([lr])(hipjoint|femur|tibia|foot|toes|clavicle|humerus|radius|wrist|hand|fingers|thumb)", re.I)


def name_side(name: str) -> int:
    """+1 / -1 when a joint's name states the character's left / right side, else 0 (TEST ONLY).

    Handles Left/Right words (LeftUpLeg, mixamorig:RightHand), L/R prefixes before a capital
    (LHipJoint, RThumb), L/R tokens between separators (_L, .L, .L.001, _L__4_, -L, .l, l_knee),
    and the ASF bone names (lfemur, rhumerus). End sites are named after their parent."""
    n = name.split(":")[-1]
    for prefix in ("EndSite_",):
        if n.startswith(prefix):
            n = n[len(prefix):]
    n = re.sub(r"(_end|_tail|_\d+)$", "", n) if re.search(r"[._\-][LRlr](_end|_tail)$", n) else n
    if re.match(r"^(Left|left)(?=[A-Z_.\-]|$)", n) or re.match(r"^L(?=[A-Z])", n):
        return 1
    if re.match(r"^(Right|right)(?=[A-Z_.\-]|$)", n) or re.match(r"^R(?=[A-Z])", n):
        return -1
    m = _ASF_SIDED.match(n)
    if m:
        return 1 if m.group(1).lower() == "l" else -1
    tokens = [t for t in re.split(r"[._\-\s]+", n) if t]
    if any(t in ("L", "l") for t in tokens[1:]) or (tokens and tokens[0] in ("l",) and len(tokens) > 1):
        return 1
    if any(t in ("R", "r") for t in tokens[1:]) or (tokens and tokens[0] in ("r",) and len(tokens) > 1):
        return -1
    return 0


def test_name_side_parser():
    cases = {
        "LeftUpLeg": 1, "mixamorig:RightHandIndex1": -1, "LHipJoint": 1, "RThumb": -1, "LowerBack": 0,
        "Root": 0, "RightShoulder": -1, "upperarm01.L": 1, "toe1-2.R": -1, "DEF-thigh.L.001": 1,
        "Skeleton_arm_joint_L__4_": 1, "leg_joint_R_1": -1, "__Clavicle_L": 1, "Hand_R": -1,
        "thigh.l": 1, "calf.r": -1, "lfemur": 1, "rhumerus": -1, "lowerback": 0, "root": 0,
        "EndSite_Hand_L": 1, "EndSite_Head": 0, "foot_IK.L.001": 1, "l_knee": 1, "r_hip": -1,
        "pelvis": 0, "Hips": 0, "head": 0, "lfemur_end": 1, "breast.L_tail": 1, "Spine1": 0,
        "DEF-side_bang.001.R": -1, "rwrist": -1, "LeftCollar": 1, "RightHip": -1, "Neck1": 0,
    }
    for name, expected in cases.items():
        assert name_side(name) == expected, name


def _load_motion(path: Path):
    """The project's motion readers (motion_io when it exists, else the format modules)."""
    try:
        from lazyrig.formats.motion_io import read_motion
    except ImportError:
        read_motion = None
    if path.suffix.lower() == ".asf":
        amc = path.with_suffix(".amc")
        if read_motion is not None:
            return read_motion(path, amc=amc if amc.exists() else None).motion
        asf = pytest.importorskip("lazyrig.formats.amc")
        return asf.read_asf_amc(path, amc if amc.exists() else None)
    if read_motion is not None:
        return read_motion(path).motion
    from lazyrig.formats.bvh import read_bvh

    return read_bvh(path)


def _load_gt(path: Path) -> tuple[list[str], np.ndarray, np.ndarray, np.ndarray, list[str]]:
    """Names, topologically sorted parents, positions and up of a skeleton_gt.json; for a
    forest the largest tree is kept (the others are listed). Leaf joints that carry a `tail`
    (MakeHuman) get an end joint there, as BVH end sites do."""
    data = json.loads(path.read_text())
    joints = data["joints"]
    index = {j["name"]: i for i, j in enumerate(joints)}
    parent = [index[j["parent"]] if j["parent"] is not None else -1 for j in joints]
    kids: list[list[int]] = [[] for _ in joints]
    for i, p in enumerate(parent):
        if p >= 0:
            kids[p].append(i)

    def subtree(r: int) -> list[int]:
        out = [r]
        k = 0
        while k < len(out):
            out += kids[out[k]]
            k += 1
        return out

    roots = [i for i, p in enumerate(parent) if p < 0]
    trees = sorted((subtree(r) for r in roots), key=len, reverse=True)
    order = trees[0]
    dropped = [joints[i]["name"] for t in trees[1:] for i in t]
    new = {o: k for k, o in enumerate(order)}
    names = [joints[o]["name"] for o in order]
    parents = [new[parent[o]] if parent[o] >= 0 else -1 for o in order]
    pos = [joints[o]["position"] for o in order]
    for o in order:
        if not kids[o] and "tail" in joints[o]:
            names.append(joints[o]["name"] + "_tail")
            parents.append(new[o])
            pos.append(joints[o]["tail"])
    up = {"X": [1, 0, 0], "Y": [0, 1, 0], "Z": [0, 0, 1]}[data["up_axis"].upper()]
    return names, np.array(parents), np.array(pos, float), np.array(up, float), dropped


def _agreement(names, parents, pos, sem) -> dict:
    """Count name-sided joints and how many the computed Orientation agrees with. Joints that
    carry no geometry of their own (a subtree that coincides with a middle parent, e.g.
    Rigify's zero-length DEF-pelvis.L on the root) are reported apart, as undecidable."""
    size = sem.size
    n = len(names)
    sub = [[j] for j in range(n)]
    for j in range(n - 1, 0, -1):
        sub[parents[j]].extend(sub[j])
    stated = np.array([name_side(x) for x in names])
    undecidable, disagree = [], []
    agreed = 0
    for j in np.flatnonzero(stated):
        p = parents[j]
        flat = p >= 0 and sem.orientation[p] == 0 and np.all(np.linalg.norm(pos[sub[j]] - pos[p], axis=1) <= 1e-6 * size)
        if flat:
            undecidable.append(names[j])
        elif sem.orientation[j] == stated[j]:
            agreed += 1
        else:
            disagree.append(names[j])
    sided = int(np.count_nonzero(stated)) - len(undecidable)
    middle_named_sided = [names[j] for j in np.flatnonzero(stated == 0) if sem.orientation[j] != 0]
    return {
        "sided": sided, "agreed": agreed, "undecidable": undecidable, "disagree": disagree,
        "unsided_names_with_side": middle_named_sided,
    }


_TABLE: list[str] = []


def _report(label: str, n_joints: int, stats: dict, extra: str) -> None:
    pct = 100.0 * stats["agreed"] / stats["sided"] if stats["sided"] else 100.0
    line = f"{label:40s} {n_joints:5d} {stats['sided']:6d} {stats['agreed']:7d} {pct:7.1f}%  {extra}"
    if stats["undecidable"]:
        line += f"  undecidable: {', '.join(stats['undecidable'])}"
    _TABLE.append(line)
    print("\n" + line)


@pytest.mark.shared
@pytest.mark.parametrize("name", shared_motions() or ["<none>"])
def test_orientation_agrees_with_names_on_shared_motions(name):
    path = SHARED / "motions" / name
    if not path.exists():
        pytest.skip("shared motions not available")
    motion = _load_motion(path)
    skel = motion.skeleton
    pos, up, kind = semantics_pose(motion)
    sem = compute_semantics(pos, skel.parents, up)
    stats = _agreement(list(skel.names), skel.parents, pos, sem)
    _report(name, skel.n_joints, stats, f"pose={kind} up={up.astype(int).tolist()} facing={sem.facing_source} collisions={len(sem.collisions)}")
    assert stats["sided"] > 0
    assert stats["disagree"] == [], stats["disagree"]
    assert stats["agreed"] == stats["sided"]
    assert not stats["undecidable"]
    assert stats["unsided_names_with_side"] == []  # trunk joints (Hips, Neck, Head...) stay middle
    # Distances in range; the fork (where Distance starts) is where the chains part.
    assert np.all((sem.distance >= 0) & (sem.distance <= 1))
    assert np.count_nonzero(skel.parents == sem.fork) >= 2


@pytest.mark.shared
@pytest.mark.parametrize("body", shared_bodies_with_gt() or ["<none>"])
def test_orientation_agrees_with_names_on_shared_ground_truth(body):
    path = SHARED / "meshes" / body / "skeleton_gt.json"
    if not path.exists():
        pytest.skip("shared bodies not available")
    names, parents, pos, up, dropped = _load_gt(path)
    sem = compute_semantics(pos, parents, up)
    stats = _agreement(names, parents, pos, sem)
    extra = f"facing={sem.facing_source} collisions={len(sem.collisions)}"
    if dropped:
        extra += f" other-trees={','.join(dropped)}"
    _report(f"{body}/skeleton_gt.json", len(names), stats, extra)
    assert stats["sided"] > 0
    assert stats["disagree"] == [], stats["disagree"]
    assert stats["unsided_names_with_side"] == []
    assert list(skeleton_up(pos, parents)) == list(up)  # the file's up is found without being told
    np.testing.assert_allclose(sem.facing @ sem.up, 0, atol=1e-12)


def test_print_agreement_table(capsys):
    """Prints the per-file table gathered by the two tests above (run with -s to see it)."""
    if _TABLE:
        header = f"{'file':40s} {'J':>5s} {'sided':>6s} {'agreed':>7s} {'%':>8s}"
        with capsys.disabled():
            print("\n" + header + "\n" + "\n".join(_TABLE))


def test_unbranched_chain_and_mesh_candidate_like_tree():
    # An unbranched chain: Distance from the root, ends at 1.
    s = compute_semantics(np.array([[0, 0, 0], [0, 1, 0], [0, 3, 0]], float), [-1, 0, 1], [0, 1, 0])
    np.testing.assert_allclose(s.distance, [0, 1 / 3, 1])
    # The seed's candidate skeleton: root near the pelvis, arms joined at the neck, no
    # clavicles, legs from the root; the facing comes from the mesh's body frame.
    pos = np.array([
        [0, 0.53, 0], [0, 0.7, 0], [0, 0.82, 0], [0, 1.0, 0],  # root, spine, neck, head top
        [0.2, 0.8, 0], [0.35, 0.62, 0], [0.45, 0.5, 0],  # left arm from the neck
        [-0.2, 0.8, 0], [-0.35, 0.62, 0], [-0.45, 0.5, 0],
        [0.09, 0.28, 0], [0.09, 0.04, 0],  # left leg from the root
        [-0.09, 0.28, 0], [-0.09, 0.04, 0],
    ])
    parents = np.array([-1, 0, 1, 2, 2, 4, 5, 2, 7, 8, 0, 10, 0, 12])
    s = compute_semantics(pos, parents, [0, 1, 0], facing=[0, 0, 1])
    np.testing.assert_array_equal(s.orientation, [0, 0, 0, 0, 1, 1, 1, -1, -1, -1, 1, 1, -1, -1])
    assert s.quadruple(10)[:2] == (1, 2) and s.magic_number[10] == 1  # left knee
    assert s.magic_number[5] == 2 and s.degree[2] == 4  # left elbow after the neck branch
    assert s.collisions == ()


def _permuted(parents: np.ndarray, priority: list[int]) -> np.ndarray:
    """A topological order visiting children in `priority` order (depth first)."""
    n = len(parents)
    kids = [[] for _ in range(n)]
    for j in range(1, n):
        kids[parents[j]].append(j)
    order, stack = [], [0]
    while stack:
        j = stack.pop()
        order.append(j)
        stack.extend(sorted(kids[j], key=lambda c: priority[c]))
    return np.array(order)


_REAL_FOR_PERMUTATION = [m for m in shared_motions() if m.endswith(".bvh")][:7]


@pytest.mark.shared
@pytest.mark.parametrize("name", _REAL_FOR_PERMUTATION or ["<none>"])
def test_real_skeleton_semantics_survive_relabelling(name):
    path = SHARED / "motions" / name
    if not path.exists():
        pytest.skip("shared motions not available")
    motion = _load_motion(path)
    parents = motion.skeleton.parents
    pos, up, _ = semantics_pose(motion)
    base = compute_semantics(pos, parents, up)
    n = len(parents)

    @settings(max_examples=15, deadline=None)
    @given(st.permutations(list(range(n))))
    def check(priority):
        order = _permuted(parents, priority)
        new_index = np.empty(n, dtype=np.int64)
        new_index[order] = np.arange(n)
        new_parents = np.array([-1 if parents[o] < 0 else new_index[parents[o]] for o in order])
        other = compute_semantics(pos[order], new_parents, up)
        assert_same_semantics(base, other, new_index)
        assert {(int(new_index[a]), int(new_index[b])) for a, b in base.collisions} == set(other.collisions)
        np.testing.assert_array_equal(base.tie_rank, other.tie_rank[new_index])

    check()
