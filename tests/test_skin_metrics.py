"""Skin-weight metrics against an artist's weights (segments, leaks, deformation error) on a
synthetic stick figure: they score identical weights 0 and a swapped limb high."""
import numpy as np
import pytest

from lazyrig.model.prepared import CHAIN_ROLES
from lazyrig.skin.metrics import (SEGMENTS, Skeleton, bend_poses, deformation_error, dominant_agreement, joint_roles,
                                  joint_segments, leaking_vertices, pose_vertices, segment_flows, segment_l1,
                                  segment_ties, segment_weights)

NAMES = ["hips", "spine", "neck", "head", "l_clav", "l_shoulder", "l_elbow", "l_wrist", "r_clav", "r_shoulder", "r_elbow",
         "r_wrist", "l_hip", "l_knee", "l_ankle", "l_toe", "r_hip", "r_knee", "r_ankle", "r_toe"]
PARENT = {"hips": None, "spine": "hips", "neck": "spine", "head": "neck", "l_clav": "spine", "l_shoulder": "l_clav",
          "l_elbow": "l_shoulder", "l_wrist": "l_elbow", "r_clav": "spine", "r_shoulder": "r_clav", "r_elbow": "r_shoulder",
          "r_wrist": "r_elbow", "l_hip": "hips", "l_knee": "l_hip", "l_ankle": "l_knee", "l_toe": "l_ankle", "r_hip": "hips",
          "r_knee": "r_hip", "r_ankle": "r_knee", "r_toe": "r_ankle"}
POS = {"hips": (0, 1.0, 0), "spine": (0, 1.2, 0), "neck": (0, 1.5, 0), "head": (0, 1.6, 0), "l_clav": (0.05, 1.45, 0),
       "l_shoulder": (0.2, 1.45, 0), "l_elbow": (0.5, 1.45, 0), "l_wrist": (0.75, 1.45, 0), "l_hip": (0.1, 0.95, 0),
       "l_knee": (0.1, 0.5, 0), "l_ankle": (0.1, 0.08, 0), "l_toe": (0.1, 0.0, 0.15)}
for k, v in list(POS.items()):
    if k.startswith("l_"):
        POS["r_" + k[2:]] = (-v[0], v[1], v[2])
CANON = {k: k for k in ("hips", "neck", "head", "l_hip", "l_knee", "l_ankle", "l_shoulder", "l_elbow", "l_wrist", "r_hip",
                        "r_knee", "r_ankle", "r_shoulder", "r_elbow", "r_wrist")}


@pytest.fixture()
def figure():
    """Skeleton plus points sampled along every bone, each rigidly weighted to its bone's joint."""
    parents = np.array([NAMES.index(PARENT[n]) if PARENT[n] else -1 for n in NAMES])
    pos = np.array([POS[n] for n in NAMES], dtype=float)
    skel = Skeleton.from_names(NAMES, parents, pos, CANON)
    rng = np.random.default_rng(1)
    pts, owner = [], []
    for c in range(1, len(NAMES)):
        p = parents[c]
        t = rng.random(60)[:, None]
        pts.append(pos[p] + t * (pos[c] - pos[p]) + rng.normal(0, 0.02, (60, 3)))
        owner.append(np.full(60, p))
    joints = np.zeros((60 * (len(NAMES) - 1), 4), dtype=np.uint16)
    weights = np.zeros(joints.shape, dtype=np.float32)
    joints[:, 0] = np.concatenate(owner)
    weights[:, 0] = 1.0
    return skel, np.concatenate(pts), joints, weights


def test_segments_follow_the_nearest_canonical_ancestor(figure):
    skel = figure[0]
    seg = dict(zip(NAMES, (SEGMENTS[s] for s in joint_segments(skel.parents, skel.keys))))
    assert seg["spine"] == seg["l_clav"] == seg["head"] == "trunk"
    assert seg["l_shoulder"] == "l_upper_arm" and seg["r_wrist"] == "r_hand" and seg["l_toe"] == "l_foot"
    assert len(SEGMENTS) == 13


def test_roles_come_from_the_structure(figure):
    skel = figure[0]
    roles = dict(zip(NAMES, (CHAIN_ROLES[r] for r in joint_roles(skel.parents, skel.keys))))
    assert roles["hips"] == roles["spine"] == "spine"
    assert roles["l_clav"] == roles["l_wrist"] == "left_arm" and roles["r_elbow"] == "right_arm"
    assert roles["neck"] == roles["head"] == "head"
    assert roles["l_hip"] == "left_leg" and roles["r_toe"] == "right_leg"


def test_identical_weights_score_zero(figure):
    skel, pts, joints, weights = figure
    seg = joint_segments(skel.parents, skel.keys)
    a = segment_weights(joints, weights, seg)
    assert segment_l1(a, a) == 0.0 and dominant_agreement(a, a) == 1.0
    assert deformation_error(pts, 1.6, skel, (joints, weights), skel, (joints, weights)) == 0.0
    assert leaking_vertices(a) == 0


def test_a_swapped_limb_scores_high(figure):
    skel, pts, joints, weights = figure
    seg = joint_segments(skel.parents, skel.keys)
    swap = {NAMES.index("l_" + n): NAMES.index("r_" + n) for n in ("shoulder", "elbow", "wrist")}
    swapped = joints.copy()
    for a, b in swap.items():
        swapped[joints == a], swapped[joints == b] = b, a
    ref, bad = segment_weights(joints, weights, seg), segment_weights(swapped, weights, seg)
    arm = np.isin(joints[:, 0], list(swap) + list(swap.values()))
    assert segment_l1(ref[arm], bad[arm]) == 1.0 and dominant_agreement(ref[arm], bad[arm]) == 0.0
    assert 0.2 < segment_l1(ref, bad) < 0.4
    err = deformation_error(pts, 1.6, skel, (joints, weights), skel, (swapped, weights))
    assert err > 0.01  # a quarter of the poses move an arm
    elbow = [b for b in bend_poses(skel) if b.key == "l_elbow"]
    assert deformation_error(pts, 1.6, skel, (joints, weights), skel, (swapped, weights), elbow) > 0.02
    blended = weights.copy()
    blended[:, 0], blended[:, 1] = 0.5, 0.5
    both = joints.copy()
    both[:, 1] = NAMES.index("r_knee")
    leaks = leaking_vertices(segment_weights(both, blended, seg))
    assert leaks == np.sum(~np.isin(joints[:, 0], [NAMES.index("r_knee"), NAMES.index("r_hip"), NAMES.index("r_ankle")]))


def test_bends_rotate_the_subtree_about_the_joint(figure):
    skel, pts, joints, weights = figure
    poses = bend_poses(skel)
    assert len(poses) == 15 * 2 * 2
    knee = [b for b in poses if b.key == "l_knee" and b.angle_deg == 90.0]
    assert all(abs(b.axis @ np.array([0, 1.0, 0])) < 1e-9 for b in knee)  # perpendicular to the shin
    moved = pose_vertices(pts, skel, joints, weights, knee[0])
    shin = joints[:, 0] == NAMES.index("l_knee")
    thigh = joints[:, 0] == NAMES.index("l_hip")
    assert np.allclose(moved[thigh], pts[thigh])
    c = skel.positions[NAMES.index("l_knee")]
    assert np.allclose(np.linalg.norm(moved[shin] - c, axis=1), np.linalg.norm(pts[shin] - c, axis=1))
    assert np.linalg.norm(moved[shin] - pts[shin], axis=1).mean() > 0.1


def test_setting_a_skins_the_artist_s_deforming_skeleton_only():
    """The bench's setting (a) keeps the joints the artist's weights use, their ancestors and an
    end-site leaf, and drops branches no weight uses (an IK copy of a leg beside the root, a
    tongue chain): the weighting is judged on the skeleton the artist deformed with."""
    import sys

    from conftest import REPO

    sys.path.insert(0, str(REPO / "bench"))
    from bench_skinning import deforming_tree

    # root, hips, thigh, shin, shin's end site, foot_IK (on the root), its child, jaw, tongue0, tongue1
    parents = np.array([-1, 0, 1, 2, 3, 0, 5, 1, 7, 8])
    used = np.zeros(len(parents), dtype=bool)
    used[[1, 2, 3, 7]] = True
    assert deforming_tree(parents, np.arange(len(parents)), used).tolist() == [0, 1, 2, 3, 4, 7]


def test_segment_flows_say_which_boundary_carries_the_l1():
    """Ours puts 0.3 of a vertex on the trunk where the reference has the left upper arm, and a
    second vertex wholly on the left foot where the reference has the shin: the flows hold
    exactly those two pairs, and they sum to the segment L1."""
    trunk, uarm, shin, foot = (SEGMENTS.index(n) for n in ("trunk", "l_upper_arm", "l_shin", "l_foot"))
    ref, ours = np.zeros((3, len(SEGMENTS))), np.zeros((3, len(SEGMENTS)))
    ref[0, uarm], ours[0, uarm], ours[0, trunk] = 1.0, 0.7, 0.3
    ref[1, shin], ours[1, foot] = 1.0, 1.0
    ref[2, trunk] = ours[2, trunk] = 1.0
    flow = segment_flows(ref, ours)
    assert np.isclose(flow[0, trunk, uarm], 0.3) and np.isclose(flow[1, foot, shin], 1.0)
    assert np.isclose(flow.sum(), 1.3) and np.isclose(flow.sum() / 3, segment_l1(ref, ours))
    assert np.allclose(segment_flows(ref, ref), 0.0)


def test_segment_ties_are_the_points_on_a_joint_s_plane(figure):
    """A ring at knee level is as near the thigh as the shin (a tie); points along either bone's
    middle, or at the ankle's side of the foot, are not; an unknown tie width moves the count."""
    skel = figure[0]
    knee, hip, ankle = (skel.positions[skel.keys[k]] for k in ("l_knee", "l_hip", "l_ankle"))
    ring = knee + 0.06 * np.array([[1, 0, 0], [-1, 0, 0], [0, 0, 1], [0, 0, -1]], dtype=float)
    mid_thigh = (hip + knee) / 2 + [0.06, 0.0, 0.0]
    mid_shin = (knee + ankle) / 2 + [0.0, 0.0, 0.06]
    pts = np.vstack([ring, mid_thigh, mid_shin])
    tie = segment_ties(pts, 1.6, skel)
    assert tie[:4].all() and not tie[4:].any()
    # a point 0.06 above the knee's plane (shin 0.025 farther than thigh): no tie at 0.005 of height, a tie at 0.05
    above = knee + [0.06, 0.06, 0.0]
    assert not segment_ties(above[None], 1.6, skel)[0] and segment_ties(above[None], 1.6, skel, within=0.05)[0]
