"""The hip joint under a pelvis link (`lazyrig.skin.hips`): the torso's labels may follow the thigh's
own bone there, as they do where the hip joint hangs from the trunk directly, so the thigh's weight
runs on over the buttock instead of stopping at the torso's contour boundary."""
from __future__ import annotations

import numpy as np

from lazyrig.model.prepared import ROLE_INDEX
from lazyrig.skin.gaussian import skin_vertices
from lazyrig.skin.hips import leg_roots
from lazyrig.skin.thresholds import SKIN_THRESHOLDS

SPINE, LEG = ROLE_INDEX["spine"], ROLE_INDEX["left_leg"]
RADIUS = 0.08  # of the thigh's top in these tests, body heights


def _cmu():
    """Hips, a pelvis link out to the hip joint (CMU's LHipJoint), thigh, knee, ankle; a spine joint above."""
    joints = np.array([[0.0, 0.52, 0], [0.0, 0.52, 0], [0.06, 0.5, 0], [0.09, 0.27, 0], [0.13, 0.05, 0], [0.0, 0.62, 0]])
    return joints, np.array([-1, 0, 1, 2, 3, 0]), np.array([SPINE, LEG, LEG, LEG, LEG, SPINE])


def _mixamo():
    """Hips, the hip joint hanging from them (Mixamo's LeftUpLeg), knee, ankle; a spine joint above."""
    joints = np.array([[0.0, 0.52, 0], [0.06, 0.5, 0], [0.09, 0.27, 0], [0.13, 0.05, 0], [0.0, 0.62, 0]])
    return joints, np.array([-1, 0, 1, 2, 0]), np.array([SPINE, LEG, LEG, LEG, SPINE])


def test_leg_roots_find_the_hip_under_a_pelvis_link():
    """The joint below the pelvis link, whose thigh turns down from it, is the hip; a rig whose hip joint
    hangs from the trunk has none (its knee runs straight on), and arms or a spine are never one."""
    assert leg_roots(*_cmu()).tolist() == [False, False, True, False, False, False]
    assert not leg_roots(*_mixamo()).any()
    joints, parents, roles = _cmu()
    straight = joints.copy()
    straight[1] = [0.03, 0.6, 0]  # a pelvis link running down the thigh's line: no turn, no hip root
    straight[2] = [0.06, 0.5, 0]
    assert not leg_roots(straight, parents, roles).any()


def _thigh_share(rig, thigh_joints, pts):
    """Weight of the thigh's joints at torso-labelled points."""
    joints, parents, roles = rig
    sigma = np.full(len(pts), SKIN_THRESHOLDS.sigma_per_radius * RADIUS)
    j, w = skin_vertices(pts, np.full(len(pts), SPINE), sigma, joints, parents, roles, floor=np.zeros(len(pts)))
    return np.where(np.isin(j, thigh_joints), w, 0).sum(axis=1)


def test_torso_points_beside_the_hip_take_the_thigh_under_a_pelvis_link():
    """A torso-labelled point on the buttock just above and behind the hip joint: under a pelvis link it
    kept no thigh weight at all (its leg-labelled neighbour below took half: a crease); now it blends as
    it does on a rig without the link."""
    pts = np.array([[0.07, 0.5 + 0.25 * RADIUS, -RADIUS], [0.07, 0.5 - 0.25 * RADIUS, -RADIUS]])
    cmu = _thigh_share(_cmu(), [2, 3, 4], pts)
    mixamo = _thigh_share(_mixamo(), [1, 2, 3], pts)
    assert 0.2 < cmu[0] < 0.8 and cmu[1] > cmu[0]
    assert 0.2 < mixamo[0] < 0.8


def test_loose_shells_torso_rows_keep_off_the_thigh():
    """A loose shell's torso-labelled vertices (a belt, a skirt) are weighted without the hip rule; the
    body's own (shell 0) and other labels are not; and with no hip under a pelvis link, none at all."""
    from lazyrig.skin.hips import loose_trunk_rows

    shell = np.array([0, 0, 1, 1, 2])
    labels = np.array([SPINE, LEG, SPINE, LEG, SPINE])
    assert loose_trunk_rows(shell, labels, *_cmu()).tolist() == [2, 4]
    assert len(loose_trunk_rows(shell, labels, *_mixamo())) == 0
    assert len(loose_trunk_rows(None, labels, *_cmu())) == 0
    pts = np.array([[0.07, 0.5 + 0.25 * RADIUS, -RADIUS]])
    joints, parents, roles = _cmu()
    sigma = np.full(1, SKIN_THRESHOLDS.sigma_per_radius * RADIUS)
    j, w = skin_vertices(pts, np.full(1, SPINE), sigma, joints, parents, roles, floor=np.zeros(1), hips=False)
    assert np.where(np.isin(j, [2, 3, 4]), w, 0).sum() == 0.0  # as before the rule


def test_a_zero_length_pelvis_link_is_measured_from_the_trunk():
    """A pelvis joint at the hip joint's own place (the link into the hip has no length): the turn is
    measured from the trunk joint above, so the hip below it is still found."""
    joints, parents, roles = _cmu()
    joints = joints.copy()
    joints[1] = joints[2]  # LHipJoint on the hip joint
    assert leg_roots(joints, parents, roles).tolist() == [False, False, True, False, False, False]
