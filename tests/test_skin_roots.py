"""The shoulder's blend (`lazyrig.skin.roots`): found from the mesh where a rig has clavicle,
shoulder-blade and twist joints, and as wide as the arm's own contour there, not narrowed as
inside a limb nor capped by the rig's short bones."""
from __future__ import annotations

import numpy as np
import pytest

from conftest import SHARED
from lazyrig.model.prepared import CHAIN_ROLES, ROLE_INDEX
from lazyrig.skin.gaussian import _joined_ends, body_bones, skin_vertices
from lazyrig.skin.roots import root_pairs
from lazyrig.skin.thresholds import SKIN_THRESHOLDS
from mesh_eval import artist_rig

RADIUS = 0.04  # of the arm in these tests, body heights
ARM = ROLE_INDEX["left_arm"]


def _rig():
    """Spine root, clavicle, shoulder, twist, elbow along +x: short clavicle and twist bones (a
    MakeHuman rig's shoulder01 and upperarm01 / 02)."""
    joints = np.array([[0.0, 0.8, 0], [0.05, 0.8, 0], [0.09, 0.8, 0], [0.12, 0.8, 0], [0.39, 0.8, 0]])
    return joints, np.array([-1, 0, 1, 2, 3]), np.array([ROLE_INDEX["spine"], ARM, ARM, ARM, ARM])


def _arm_share(pts, roots):
    """Weight of the arm below the shoulder (joints 2, 3) at points of a RADIUS-thick arm."""
    joints, parents, roles = _rig()
    sigma = np.full(len(pts), SKIN_THRESHOLDS.sigma_per_radius * RADIUS)
    j, w = skin_vertices(pts, np.full(len(pts), CHAIN_ROLES.index("other")), sigma, joints, parents, roles,
                         floor=np.zeros(len(pts)), roots=roots)
    return np.where(j >= 2, w, 0).sum(axis=1)


def test_the_shoulder_blends_at_the_arms_width():
    """Capped by the clavicle's 0.04 bone (blend_per_bone) and narrowed (blend_share), the blend
    at the shoulder was a tenth of the arm's radius wide: a point half a radius before the joint
    was all trunk, one half a radius past it all arm. At the arm's own width both share."""
    pts = np.array([[0.09 - 0.5 * RADIUS, 0.8 + RADIUS, 0.0], [0.09 + 0.5 * RADIUS, 0.8 + RADIUS, 0.0]])
    before = _arm_share(pts, None)
    assert before[0] < 0.02 and before[1] > 0.98
    roots = np.array([0.0, 0.0, RADIUS, 0.0, 0.0])
    after = _arm_share(pts, roots)
    assert 0.05 < after[0] < 0.45 and 0.55 < after[1] < 0.95
    np.testing.assert_array_equal(_arm_share(pts, np.zeros(5)), before)  # no root: the weights as before


def test_root_pairs_span_the_joint():
    """The pairs across a limb root: its ancestors against its subtree (the twist joint below
    against the clavicle above too), both ways, carrying the limb's radius; nothing else."""
    _, parents, _ = _rig()
    pairs = root_pairs(parents, np.array([0.0, 0.0, RADIUS, 0.0, 0.0]))
    above, below = [0, 1], [2, 3, 4]
    assert np.all(pairs[np.ix_(above, below)] == RADIUS) and np.all(pairs[np.ix_(below, above)] == RADIUS)
    pairs[np.ix_(above, below)] = pairs[np.ix_(below, above)] = 0
    assert not pairs.any()
    assert root_pairs(parents, np.zeros(5)) is None and root_pairs(parents, None) is None


def test_the_clavicle_end_is_free_at_the_shoulder():
    """past_end counts a point's distance past a joined end more (a heel to the foot); the
    clavicle's end at the shoulder is free, or the armpit's side went to the arm."""
    joints, parents, _ = _rig()
    child, owner, _, _ = body_bones(joints, parents)
    ends = _joined_ends(child, owner, np.array([0.0, 0.0, RADIUS, 0.0, 0.0]))
    into_root = (child == 2) & (owner == 1)
    assert np.isinf(ends[into_root, 1]).all()
    assert np.array_equal(ends[~into_root], _joined_ends(child, owner)[~into_root])


@pytest.mark.skipif(not (SHARED / "meshes" / "makehuman_base" / "skeleton_gt.json").exists(), reason="shared data absent")
def test_makehuman_shoulder_found_on_the_mesh():
    """MakeHuman's arm runs clavicle, shoulder01, upperarm01 (the artist's shoulder), upperarm02
    (twist): the root is upperarm01, on each side, from where the mesh's arm tube begins."""
    from lazyrig.skin.roots import limb_roots

    prepared, names, parents, keys, pos, roles = artist_rig(SHARED / "meshes" / "makehuman_base", SHARED / "canon.json")
    roots = limb_roots(prepared, pos, roles)
    assert sorted(names[i] for i in np.flatnonzero(roots > 0)) == ["upperarm01.L", "upperarm01.R"]
    assert np.all((roots[roots > 0] > 0.02) & (roots[roots > 0] < 0.04))  # the arm's radius there
