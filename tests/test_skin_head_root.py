"""Head-labelled points near an arm's root (`lazyrig.skin.roots.head_near_roots`): a neck contour that
spills over the shoulder (a box figure's chest top) is the torso's and follows the arm's root chain as
the torso's points do, so the shoulder blends there as its artist paints it; the head itself never does."""
from __future__ import annotations

import numpy as np
import pytest

from conftest import SHARED
from lazyrig.model.prepared import ROLE_INDEX
from lazyrig.model.skeleton import subtree_mask
from lazyrig.skin.gaussian import skin_vertices
from lazyrig.skin.roots import head_near_roots, near_roots
from lazyrig.skin.thresholds import SKIN_THRESHOLDS
from mesh_eval import artist_rig

RADIUS = 0.033  # of the arm in these tests, body heights (riggedfigure's)
HEAD, SPINE, ARM = ROLE_INDEX["head"], ROLE_INDEX["spine"], ROLE_INDEX["left_arm"]


def _rig():
    """Chest, neck, shoulder straight off the chest's side (no clavicle: riggedfigure's), elbow."""
    joints = np.array([[0.0, 0.74, 0], [0.0, 0.78, 0], [0.061, 0.74, 0], [0.21, 0.665, 0]])
    return joints, np.array([-1, 0, 0, 2]), np.array([SPINE, HEAD, ARM, ARM])


def _arm_share(pts, labels, roots):
    """Weight of the arm (joints 2, 3) at the points."""
    joints, parents, roles = _rig()
    sigma = np.full(len(pts), SKIN_THRESHOLDS.sigma_per_radius * RADIUS)
    j, w = skin_vertices(pts, labels, sigma, joints, parents, roles, roots=roots)
    return np.where(j >= 2, w, 0).sum(axis=1)


def test_head_points_near_the_shoulder_blend_into_the_arm():
    """A chest-top corner over the shoulder labelled head (the neck's contour) took no arm weight,
    a torso point there a third or more; relabelled torso, it blends so. A head point four radii
    away stays head, off the arm."""
    joints, _, _ = _rig()
    roots = np.array([0.0, 0.0, RADIUS, 0.0])
    pts = np.array([[0.063, 0.777, 0.0], [0.0, 0.74 + 4.5 * RADIUS, 0.0]])
    head = np.full(2, HEAD)
    assert np.all(_arm_share(pts, head, roots) < 0.01)
    assert _arm_share(pts[:1], np.array([SPINE]), roots)[0] > 0.3
    labels = head_near_roots(head, pts, joints, roots)
    assert labels.tolist() == [SPINE, HEAD]
    share = _arm_share(pts, labels, roots)
    assert share[0] > 0.3 and share[1] < 0.01
    np.testing.assert_array_equal(head_near_roots(head, pts, joints, None), head)  # no roots: nothing relabelled


def test_near_roots_reach():
    """Within head_root_reach of the arm's radius from the root joint, not beyond."""
    joints, _, _ = _rig()
    roots = np.array([0.0, 0.0, RADIUS, 0.0])
    reach = SKIN_THRESHOLDS.head_root_reach * RADIUS
    pts = joints[2] + np.array([[0.0, 0.99 * reach, 0.0], [0.0, 1.01 * reach, 0.0]])
    assert near_roots(pts, joints, roots).tolist() == [True, False]
    assert not near_roots(pts, joints, None).any()


@pytest.mark.skipif(not (SHARED / "meshes_to_fit" / "riggedfigure" / "skeleton_gt.json").exists(), reason="shared data absent")
def test_riggedfigure_chest_top_follows_the_upper_arms():
    """riggedfigure's chest-top corners over the shoulders are labelled head (the neck's box sits
    on the chest): on the artist's skeleton they now carry the upper arm's weight as the artist's do
    (0.5 there; before, none)."""
    from lazyrig.skin.attach import skin_prepared
    from lazyrig.skin.gaussian import _mesh_labels

    prepared, names, parents, keys, pos, roles = artist_rig(SHARED / "meshes_to_fit" / "riggedfigure", SHARED / "canon.json")
    skin = skin_prepared(prepared, pos, parents, roles, method="gaussian")
    pts, labels, _ = _mesh_labels(prepared)  # the mesh's own labels, before the rule
    for side in ("l", "r"):
        shoulder = keys[f"{side}_shoulder"]
        arm = subtree_mask(parents, [shoulder])
        outside = np.abs(pts[:, 0]) >= np.abs(pos[shoulder, 0])  # over the shoulder, not the neck's base beside it
        corner = (labels == HEAD) & outside & (np.linalg.norm(pts - pos[shoulder], axis=1) < 3 * RADIUS)
        assert corner.sum() >= 2
        share = np.where(arm[skin.joints.astype(np.int64)], skin.weights, 0).sum(axis=1)
        assert share[corner].min() > 0.25
