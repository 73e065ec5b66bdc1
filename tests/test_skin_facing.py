"""The flank under the armpit (`lazyrig.skin.roots.facing_factors`, `root_chain`): a surface that
faces the arm (the arm's bone outside it, as bone heat's ray to that bone would cross the arm's
skin) counts the arm's bones farther, and a torso-labelled vertex may blend into the arm's root."""
from __future__ import annotations

import numpy as np

from lazyrig.model.prepared import CHAIN_ROLES, ROLE_INDEX
from lazyrig.skin.gaussian import body_bones, segment_distance, skin_vertices
from lazyrig.skin.roots import facing_factors, root_chain
from lazyrig.skin.thresholds import SKIN_THRESHOLDS

RADIUS = 0.04  # of the arm, body heights
ARM, SPINE = ROLE_INDEX["left_arm"], ROLE_INDEX["spine"]
ROOTS = np.array([0.0, 0.0, 0.0, RADIUS, 0.0, 0.0])  # the shoulder (joint 3) is the arm's root


def _rig():
    """Hips, chest (spine), clavicle, shoulder, twist, elbow: a T-pose arm along +x at 0.8."""
    joints = np.array([[0.0, 0.5, 0], [0.0, 0.8, 0], [0.05, 0.8, 0], [0.09, 0.8, 0], [0.12, 0.8, 0], [0.39, 0.8, 0]])
    return joints, np.array([-1, 0, 1, 2, 3, 4]), np.array([SPINE, SPINE, ARM, ARM, ARM, ARM])


def _weights(pts, normals, labels=None, roots=ROOTS):
    joints, parents, roles = _rig()
    labels = np.full(len(pts), CHAIN_ROLES.index("other")) if labels is None else labels
    sigma = np.full(len(pts), SKIN_THRESHOLDS.sigma_per_radius * RADIUS)
    return skin_vertices(pts, labels, sigma, joints, parents, roles, floor=np.zeros(len(pts)), roots=roots, normals=normals)


def _share(j, w, joints):
    return np.where(np.isin(j, joints), w, 0).sum(axis=1)


def test_facing_factors_count_the_arm_farther_where_the_surface_faces_it():
    """A flank point under the arm facing sideways (cos 0 to the arm's bone above it) counts the arm
    1 + facing_gain x facing_cos farther; one facing up at the arm (cos -1) at most facing_most; the
    arm's own surface (its normal away from the bone) not at all."""
    joints, parents, _ = _rig()
    _, _, a, b = body_bones(joints, parents)
    pts = np.array([[0.2, 0.72, 0.0], [0.2, 0.72, 0.0], [0.2, 0.8 - RADIUS, 0.0]])
    normals = np.array([[1.0, 0, 0], [0, 1.0, 0], [0, -1.0, 0]])
    arm = np.flatnonzero(a[:, 0] >= 0.05)
    f = facing_factors(pts, normals, segment_distance(pts, a[arm], b[arm]).T, a[arm], b[arm])
    np.testing.assert_allclose(f, [1 + SKIN_THRESHOLDS.facing_gain * SKIN_THRESHOLDS.facing_cos,
                                   min(1 + SKIN_THRESHOLDS.facing_gain * (SKIN_THRESHOLDS.facing_cos + 1), SKIN_THRESHOLDS.facing_most), 1.0])


def test_the_flank_under_the_arm_goes_to_the_trunk():
    """0.08 below the arm's axis and 0.10 beside the spine's, the flank is nearer the arm: by distance
    alone mostly the arm's; facing the arm, the trunk's. A point on the arm's own underside keeps its weights."""
    pts = np.array([[0.10, 0.72, 0.0], [0.2, 0.8 - RADIUS, 0.0]])
    normals = np.array([[1.0, 0, 0], [0, -1.0, 0]])
    j0, w0 = _weights(pts, None)
    j1, w1 = _weights(pts, normals)
    below = [3, 4, 5]
    assert _share(j0, w0, below)[0] > 0.5 > _share(j1, w1, below)[0]
    np.testing.assert_array_equal(j1[1], j0[1])
    np.testing.assert_array_equal(w1[1], w0[1])
    j2, w2 = _weights(pts, normals, roots=None)  # no limb root found: no facing either
    np.testing.assert_array_equal(j2, _weights(pts, None, roots=None)[0])


def test_root_chain_and_torso_labels():
    """The root and its ancestors of the arm's role (clavicle, shoulder), not the spine nor the twist
    joint; a torso-labelled point just past the shoulder, on the arm's top, then follows the shoulder's
    bone (before: only the clavicle's, the torso's contour reaching over a scan's shoulder)."""
    _, parents, roles = _rig()
    assert root_chain(parents, ROOTS, roles).tolist() == [False, False, True, True, False, False]
    assert not root_chain(parents, None, roles).any()
    pts = np.array([[0.11, 0.8 + RADIUS, 0.0]])
    spine = np.array([SPINE])
    j, w = _weights(pts, None, labels=spine)
    assert _share(j, w, [3])[0] > 0.3
    j, w = _weights(pts, None, labels=spine, roots=np.zeros(6))
    assert _share(j, w, [3])[0] == 0.0
