"""ATTACH: contour-labelled Gaussian skin weights on the input mesh."""
from __future__ import annotations

import numpy as np
import pytest

from lazyrig.formats.motion_io import read_motion
from lazyrig.fit.match import fit_skeleton
from lazyrig.mesh.prepare import prepare_cached
from lazyrig.model.prepared import CHAIN_ROLES
from lazyrig.skin.attach import skin_prepared
from lazyrig.skin.gaussian import skin_vertices
from lazyrig.skin.weights import MAX_INFLUENCES

from conftest import shared_path


def _check_weights(joints, weights, n_joints):
    assert joints.dtype == np.uint16 and weights.dtype == np.float32
    assert joints.shape[1] == MAX_INFLUENCES and weights.shape[1] == MAX_INFLUENCES
    sums = weights.sum(axis=1, dtype=np.float32)
    assert np.all(np.abs(sums - np.float32(1.0)) <= np.float32(2e-7))
    assert np.all(weights >= 0)
    assert np.all(joints[weights == 0] == 0), "unused slots must be joint 0, weight 0"
    assert np.all(joints < n_joints)
    # no joint twice with weight in one vertex
    for k in range(MAX_INFLUENCES):
        for m in range(k + 1, MAX_INFLUENCES):
            both = (weights[:, k] > 0) & (weights[:, m] > 0)
            assert not np.any(joints[both, k] == joints[both, m])
    # sorted, largest first
    assert np.all(np.diff(weights, axis=1) <= 1e-6)


def test_every_input_vertex_is_weighted(sample_fit):
    prepared, fit = sample_fit
    skin = skin_prepared(prepared, fit.positions, fit.parents, fit.roles)
    assert skin.weights.shape[0] == len(prepared.input_vertices)
    _check_weights(skin.joints, skin.weights, len(fit.names))
    assert skin.unweighted == 0
    assert 1 <= skin.max_influences <= MAX_INFLUENCES


def test_limbs_follow_their_own_bones(sample_fit):
    """A vertex on the left leg never follows a right-side or arm joint; arms likewise."""
    prepared, fit = sample_fit
    skin = skin_prepared(prepared, fit.positions, fit.parents, fit.roles)
    roles = np.array([CHAIN_ROLES[r] for r in fit.roles])
    for role, forbidden in (("left_leg", ("right_leg", "right_arm", "left_arm")), ("right_leg", ("left_leg", "left_arm", "right_arm")),
                            ("left_arm", ("right_arm", "left_leg", "right_leg"))):
        on = skin.labels == CHAIN_ROLES.index(role)
        assert on.sum() > 100
        w = skin.weights[on]
        j = skin.joints[on]
        bad = np.isin(roles[j], forbidden) & (w > 0)
        assert not bad.any(), f"{role} vertices weighted to {set(roles[j][bad])}"
    # the lowest vertices (feet) mostly follow leg joints
    pts = prepared.frame.to_working(prepared.input_vertices)
    feet = pts[:, 1] < 0.05
    main = roles[skin.joints[feet, 0]]
    assert np.mean(np.char.endswith(main.astype(str), "_leg")) > 0.95


def test_weights_are_gaussian_in_distance():
    """Two collinear bones: weight shifts smoothly from the first to the second across the joint
    (the leaf joint 2's own bone, continuing the second by leaf_bone, lies beyond y = 2; the root
    stands above the floor, where a root would be a rig handle owning no bone)."""
    joints = np.array([[0, 0, 0], [0, 1, 0], [0, 2, 0]], dtype=float) + [0, 0.5, 0]
    parents = np.array([-1, 0, 1])
    ys = np.linspace(0.05, 1.5, 40)
    pts = np.stack([np.full_like(ys, 0.1), ys + 0.5, np.zeros_like(ys)], axis=1)
    labels = np.full(len(pts), CHAIN_ROLES.index("other"))
    sigma = np.full(len(pts), 0.1)
    j, w = skin_vertices(pts, labels, sigma, joints, parents, np.zeros(3, dtype=np.int64))
    _check_weights(j, w, 3)
    w0 = np.where(j == 0, w, 0).sum(axis=1)
    w1 = np.where(j == 1, w, 0).sum(axis=1)
    assert np.all(np.diff(w0) <= 1e-6) and np.all(np.diff(w1) >= -1e-6)
    assert w0[0] == pytest.approx(1.0) and w1[-1] == pytest.approx(1.0)
    mid = np.argmin(np.abs(ys - 1.0))
    assert 0.3 < w0[mid] < 0.7


def test_a_leaf_joint_moves_the_part_beyond_it():
    """A leaf joint (a hand without fingers in its skeleton) owns a bone continuing its parent's:
    the points past it follow it, so bending it moves them (as Blender's bone tails)."""
    joints = np.array([[0, 0.5, 0], [0, 1, 0], [0, 1.5, 0]], dtype=float)
    parents = np.array([-1, 0, 1])
    pts = np.array([[0.05, 1.7, 0.0], [0.05, 1.2, 0.0]])
    j, w = skin_vertices(pts, np.full(2, CHAIN_ROLES.index("other")), np.full(2, 0.05), joints, parents, np.zeros(3, dtype=np.int64))
    assert j[0, 0] == 2 and w[0, 0] > 0.99 and j[1, 0] == 1 and w[1, 0] > 0.99


def _child_share(pts: np.ndarray, joints: np.ndarray, sigma: float, child: int) -> np.ndarray:
    """Weight of joint `child` at points skinned to a chain of joints (no labels, no smoothing)."""
    parents = np.arange(len(joints)) - 1
    j, w = skin_vertices(pts, np.full(len(pts), CHAIN_ROLES.index("other")), np.full(len(pts), sigma), joints, parents,
                         np.zeros(len(joints), dtype=np.int64))
    return np.where(j == child, w, 0).sum(axis=1)


def test_the_blend_runs_along_the_bone_at_any_distance_from_it():
    """Points the same way past a joint blend the same, near the bone or far from it (a thin
    arm and a thick thigh alike): the Gaussian is of d^2 - d_min^2, x^2 past the joint; the
    plain distance difference blended the far point over five times longer."""
    joints = np.array([[0, 0.5, 0], [0, 1.5, 0], [0, 2.5, 0]], dtype=float)
    pts = np.array([[0.02, 1.55, 0.0], [0.2, 1.55, 0.0]])
    share = _child_share(pts, joints, 0.1, 1)
    assert share[0] == pytest.approx(share[1], abs=1e-6) and 0.5 < share[0] < 0.7


def test_a_head_past_a_short_leaf_follows_it():
    """A head joint that is a leaf above a short neck bone: the whole head beyond it follows
    the head, not half the neck (the distance difference saturates at the leaf's bone length)."""
    joints = np.array([[0, 0.5, 0], [0, 1.0, 0], [0, 1.05, 0]], dtype=float)
    pts = np.array([[0.05, 1.3, 0.0], [0.02, 1.2, 0.0]])
    assert np.all(_child_share(pts, joints, 0.05, 2) > 0.99)


def test_a_joint_between_short_bones_blends_within_them():
    """Where two short bones meet (a neck in two links, a finger) the blend is at most
    blend_per_bone of the longer one, however thick the part: a point 0.4 of the bone past the
    joint follows the next bone."""
    joints = np.array([[0, 0.5, 0], [0, 0.55, 0], [0, 0.6, 0], [0, 0.65, 0]], dtype=float)
    share = _child_share(np.array([[0.05, 0.57, 0.0]]), joints, 0.05, 1)
    assert share[0] > 0.9


def test_a_root_on_the_floor_owns_no_bone():
    """A rig handle at the floor whose bones run up to the hips and out to the feet (an IK rig)
    moves no vertex: the legs follow their own bones."""
    joints = np.array([[0, 0.0, 0], [0, 0.5, 0], [0, 0.5, 0], [0, 0.02, 0.1]], dtype=float)  # handle, hips, knee..., foot target
    joints[2] = [0.1, 0.3, 0.0]
    parents = np.array([-1, 0, 1, 0])
    pts = np.array([[0.1, 0.4, 0.0], [0.0, 0.25, 0.0]])
    j, w = skin_vertices(pts, np.full(2, CHAIN_ROLES.index("other")), np.full(2, 0.05), joints, parents, np.zeros(4, dtype=np.int64))
    assert not np.any((j == 0) & (w > 0)) and not np.any((j == 3) & (w > 0))


def test_skinning_a_shared_body_transfers_to_input_vertices():
    mesh = shared_path("meshes", "makehuman_noisy", "mesh.obj")
    motion = shared_path("motions", "mocapbank_19j.bvh")
    prepared = prepare_cached(mesh)
    lm = read_motion(motion)
    fit = fit_skeleton(prepared, lm.motion.skeleton, lm.motion, lm.path)
    skin = skin_prepared(prepared, fit.positions, fit.parents, fit.roles)
    assert len(skin.weights) == len(prepared.input_vertices)
    _check_weights(skin.joints, skin.weights, len(fit.names))


def test_t_pose_hands_do_not_follow_the_chest():
    """sintel stands in a T pose: torso sections cut level with the arms run out along them,
    and once labelled the hands torso, so hand vertices took thorax and clavicle weights and
    tore into spikes. Every vertex beyond the wrists follows arm joints only."""
    prepared = prepare_cached(shared_path("meshes_to_fit", "sintel", "mesh.obj"))
    lm = read_motion(shared_path("motions", "cmu_cgspeed_01_01.bvh"))
    fit = fit_skeleton(prepared, lm.motion.skeleton, lm.motion, lm.path)
    skin = skin_prepared(prepared, fit.positions, fit.parents, fit.roles)
    work = prepared.frame.to_working(prepared.input_vertices)
    roles = np.array([CHAIN_ROLES[r] for r in fit.roles])
    for tag, role, side in (("l", "left_arm", 1.0), ("r", "right_arm", -1.0)):
        hand = side * (work[:, 0] - fit.landmarks.points[f"{tag}_wrist"][0]) > 0
        assert hand.sum() > 100
        used = roles[skin.joints[hand][skin.weights[hand] > 0]]
        assert set(used) <= {role}, sorted(set(used))
