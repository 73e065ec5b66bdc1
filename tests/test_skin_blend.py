"""The Gaussian ATTACH's blend at a joint (`lazyrig.skin.gaussian`): as wide as an artist's inside
a limb on a mesh fine enough to show it, the heel with the foot, and no narrowing where the
mesh is coarse or on loose shells (whose weights decide rigid pieces)."""
from __future__ import annotations

import numpy as np

from lazyrig.mesh.vec import mean_edge
from lazyrig.model.prepared import CHAIN_ROLES, ROLE_INDEX
from lazyrig.skin.gaussian import _joined_ends, body_bones, skin_vertices
from lazyrig.skin.thresholds import SKIN_THRESHOLDS

RADIUS = 0.04  # of the limb in these tests, body heights
ARM = ROLE_INDEX["left_arm"]


def _arm():
    """Spine root, clavicle, shoulder, elbow, wrist along +x (an arm in a T pose)."""
    joints = np.array([[0.0, 0.8, 0], [0.05, 0.8, 0], [0.15, 0.8, 0], [0.45, 0.8, 0], [0.75, 0.8, 0]])
    return joints, np.array([-1, 0, 1, 2, 3]), np.array([ROLE_INDEX["spine"], ARM, ARM, ARM, ARM])


def _share(pts, joints, parents, roles, joint, floor):
    """Weight of `joint` at unlabelled points with the width of a RADIUS-thick limb."""
    sigma = np.full(len(pts), SKIN_THRESHOLDS.sigma_per_radius * RADIUS)
    j, w = skin_vertices(pts, np.full(len(pts), CHAIN_ROLES.index("other")), sigma, joints, parents, roles,
                         floor=None if floor is None else np.full(len(pts), floor))
    return np.where(j == joint, w, 0).sum(axis=1)


def test_inside_a_limb_the_blend_spans_about_a_radius():
    """Artists blend an elbow or a knee over about 1.2 contour radii (15-85 %, makehuman_base): a
    point 0.6 of the radius past the elbow follows the forearm with at least 0.85 of its weight,
    one as far before it at most 0.15 (the full width, as before, kept 0.67: a blend of 3 radii)."""
    joints, parents, roles = _arm()
    pts = np.array([[0.45 + 0.6 * RADIUS, 0.8 + RADIUS, 0.0], [0.45 - 0.6 * RADIUS, 0.8 + RADIUS, 0.0]])
    share = _share(pts, joints, parents, roles, 3, 0.0)
    assert share[0] >= 0.85 and share[1] <= 0.15
    full = _share(pts, joints, parents, roles, 3, None)
    assert 0.5 < full[0] < 0.75  # the loose shells' (and a coarse mesh's) width


def test_a_coarse_mesh_keeps_the_full_width():
    """Where the mesh's edges are longer than the blend (a low-poly body's wrist ring), a
    sharper Gaussian only tips whole rings between bones: the width stays the full one."""
    joints, parents, roles = _arm()
    pts = np.array([[0.45 + 0.6 * RADIUS, 0.8 + RADIUS, 0.0]])
    coarse = _share(pts, joints, parents, roles, 3, 10 * RADIUS)
    np.testing.assert_allclose(coarse, _share(pts, joints, parents, roles, 3, None), atol=1e-6)


def test_the_heel_follows_the_foot():
    """A heel lies past the shin's end and before the foot's start, as far from both bones (the
    ankle): it used to split half and half; the distance past a joined end counts more, so the
    heel (farther past the shin's end than before the foot's start) follows the foot."""
    joints = np.array([[0.1, 0.5, 0], [0.1, 0.3, 0], [0.1, 0.05, 0], [0.1, 0.0, 0.12]])  # hip, knee, ankle, toe
    parents = np.array([-1, 0, 1, 2])
    leg = ROLE_INDEX["left_leg"]
    roles = np.array([leg, leg, leg, leg])
    heel = np.array([[0.1, 0.01, -0.02]])  # 0.04 below the ankle, 0.02 behind it
    assert _share(heel, joints, parents, roles, 2, 0.0)[0] > 0.9
    assert abs(_share(heel, joints, parents, roles, 2, None)[0] - 0.5) < 0.05  # before: a tie


def test_only_joined_ends_count():
    """The root's start and a leaf's tail are free: a head's top past its leaf's tail is not
    pushed off to bones it projects onto sideways (cesium_man's head took the clavicles')."""
    joints, parents, _ = _arm()
    child, owner, _, _ = body_bones(joints, parents)
    ends = _joined_ends(child, owner)
    tail = child == owner
    assert np.all(np.isinf(ends[tail, 1])) and np.all(ends[~tail, 1] == 1.0)
    assert np.isinf(ends[owner == 0, 0]).all() and np.all(ends[owner != 0, 0] == 0.0)


def test_mean_edge_lengths():
    pts = np.array([[0, 0, 0], [1, 0, 0], [0, 2, 0], [5, 5, 5]], dtype=float)
    got = mean_edge(pts, np.array([[0, 1, 2]]))
    np.testing.assert_allclose(got[:3], [1.5, (1 + 5 ** 0.5) / 2, (2 + 5 ** 0.5) / 2])
    assert np.isinf(got[3])


def test_on_a_coarse_mesh_a_tie_below_the_ankle_goes_to_the_foot():
    """A box figure's foot ring just below the ankle is as near the shin's end as the foot's start
    (a tie): where the mesh is too coarse to narrow the blend, a point past the shin's end leans
    to the foot (tie_past_end); one as far above the ankle stays the shin's, and a straight joint
    (the knee here, the elbow in `test_a_coarse_mesh_keeps_the_full_width`) is not touched."""
    joints = np.array([[0.0, 0.55, 0], [0.1, 0.5, 0], [0.1, 0.3, 0], [0.1, 0.05, 0], [0.1, 0.0, 0.12]])  # pelvis, hip, knee, ankle, toe
    parents = np.array([-1, 0, 1, 2, 3])
    leg = ROLE_INDEX["left_leg"]
    roles = np.array([ROLE_INDEX["spine"], leg, leg, leg, leg])
    below = np.array([[0.1 + RADIUS, 0.02, -0.05]])  # 0.03 past the shin's end, before the foot's start: a tie
    above = np.array([[0.1 + RADIUS, 0.07, -0.03]])
    coarse = 10 * RADIUS
    foot = _share(below, joints, parents, roles, 3, coarse)[0]
    assert 0.52 < foot < 0.9 and abs(_share(below, joints, parents, roles, 3, None)[0] - 0.5) < 0.01  # a tie broken, not a step; loose shells: a tie
    assert _share(above, joints, parents, roles, 3, coarse)[0] < 0.5
    knee = np.array([[0.1 + RADIUS, 0.29, 0.0]])
    np.testing.assert_allclose(_share(knee, joints, parents, roles, 2, coarse), _share(knee, joints, parents, roles, 2, None), atol=1e-6)
