"""The shoulder crease measure (`lazyrig.skin.crease`): identical skins fold alike (0), a skin that
steps where the reference blends folds (> 0), the arm over the head moves the clavicle's subtree, and
the region is the reference's blend grown over the faces."""
from __future__ import annotations

import numpy as np

from lazyrig.model.prepared import ROLE_INDEX
from lazyrig.skin.crease import blend_region, clavicle_of, pose_skin, shoulder_crease, shoulder_parts, shoulder_poses
from lazyrig.skin.metrics import Skeleton, moving_share

SPINE, LARM, RARM = ROLE_INDEX["spine"], ROLE_INDEX["left_arm"], ROLE_INDEX["right_arm"]
NAMES = ["hips", "neck", "clav_l", "sho_l", "elb_l", "clav_r", "sho_r", "elb_r"]


def _skeleton(clavicles: bool = True) -> tuple[Skeleton, np.ndarray]:
    """A T pose: hips, neck above; per side a clavicle from the neck's base out to the shoulder, the elbow beyond
    (without clavicles the shoulders hang from the hips directly)."""
    pos = np.array([[0, 0.0, 0], [0, 0.5, 0], [0.02, 0.45, 0], [0.12, 0.45, 0], [0.32, 0.45, 0],
                    [-0.02, 0.45, 0], [-0.12, 0.45, 0], [-0.32, 0.45, 0]], dtype=float)
    parents = np.array([-1, 0, 0, 2, 3, 0, 5, 6]) if clavicles else np.array([-1, 0, 0, 0, 3, 0, 0, 6])
    roles = np.array([SPINE, SPINE, LARM, LARM, LARM, RARM, RARM, RARM]) if clavicles else \
        np.array([SPINE, SPINE, SPINE, LARM, LARM, SPINE, RARM, RARM])
    keys = {"hips": 0, "neck": 1, "l_shoulder": 3, "l_elbow": 4, "r_shoulder": 6, "r_elbow": 7}
    return Skeleton(pos, parents, keys), roles


def _tube(n_along: int = 41, n_round: int = 12, radius: float = 0.04):
    """A tube along x through both shoulders (y 0.45): vertices and faces."""
    xs = np.linspace(-0.4, 0.4, n_along)
    ang = np.linspace(0, 2 * np.pi, n_round, endpoint=False)
    v = np.array([[x, 0.45 + radius * np.cos(a), radius * np.sin(a)] for x in xs for a in ang])
    f = []
    for i in range(n_along - 1):
        for k in range(n_round):
            a, b = i * n_round + k, i * n_round + (k + 1) % n_round
            f += [[a, b, a + n_round], [b, b + n_round, a + n_round]]
    return v, np.array(f)


def _skin(verts: np.ndarray, width: float) -> tuple[np.ndarray, np.ndarray]:
    """Each side's shoulder (3 / 6) blending into its clavicle (2 / 5) over `width` of x about the joint
    (0: a step at the joint), the clavicle into the hips (0) over the middle."""
    x = np.abs(verts[:, 0])
    arm = np.clip((x - 0.12) / width + 0.5, 0.0, 1.0) if width > 0 else (x > 0.12).astype(float)
    clav = (1.0 - arm) * np.clip((x - 0.02) / 0.06, 0.0, 1.0)
    left = verts[:, 0] >= 0
    joints = np.stack([np.where(left, 3, 6), np.where(left, 2, 5), np.zeros(len(x), dtype=np.int64)], axis=1)
    return joints, np.stack([arm, clav, 1.0 - arm - clav], axis=1)


def test_identical_skins_do_not_fold():
    """The same weights on the same skeleton bend alike in every pose: fold 0 in both groups."""
    skel, roles = _skeleton()
    verts, faces = _tube()
    skin = _skin(verts, 0.08)
    out = shoulder_crease(verts, faces, skel, skin, roles, skel, skin, roles)
    assert out["arm"]["all"] < 1e-12 and out["girdle"]["all"] < 1e-12


def test_a_step_where_the_reference_blends_folds():
    """Weights that step at the joint where the reference blends over 0.08 fold under the arm's bends (the
    crease this measures); a nearer blend (0.06) folds less than the step."""
    skel, roles = _skeleton()
    verts, faces = _tube()
    ref = _skin(verts, 0.08)
    step = shoulder_crease(verts, faces, skel, ref, roles, skel, _skin(verts, 0.0), roles)
    near = shoulder_crease(verts, faces, skel, ref, roles, skel, _skin(verts, 0.06), roles)
    assert step["arm"]["all"] > 0.01
    assert 0 < near["arm"]["all"] < step["arm"]["all"]


def test_poses_raise_the_arm_over_the_head_with_the_clavicle():
    """The overhead pose turns the clavicle and then the shoulder about the front axis: a vertex wholly on
    the arm ends above the shoulder; a rig without clavicles has the arm's bends only."""
    skel, roles = _skeleton()
    verts, _ = _tube()
    over = [p for p in shoulder_poses(skel, skel, roles, "l") if p.name == "overhead"][0]
    tip = np.array([[0.3, 0.45, 0.0]])
    moved = pose_skin(tip, skel.positions, skel.parents, np.array([[3]]), np.array([[1.0]]), over.rotations)
    assert moved[0, 1] > 0.55 and moved[0, 0] < 0.0  # 150 degrees up from the T pose: over the head
    bare, bare_roles = _skeleton(clavicles=False)
    groups = {p.group for p in shoulder_poses(bare, bare, bare_roles, "l")}
    assert groups == {"arm"}
    assert clavicle_of(skel.parents, roles, 3) == 2 and clavicle_of(bare.parents, bare_roles, 3) == -1


def test_region_is_the_reference_blend_grown_over_the_faces():
    """Only vertices strictly inside the reference's blend, then each ring of faces around them; the
    trunk side's quadrants and the arm side are told apart about the joint."""
    skel, roles = _skeleton()
    verts, faces = _tube()
    share = moving_share(skel.parents, *_skin(verts, 0.08), 3)
    inner = blend_region(share, faces, rings=0)
    grown = blend_region(share, faces, rings=2)
    assert inner.any() and np.all(np.abs(verts[inner, 0] - 0.12) <= 0.04 + 1e-9)
    assert grown.sum() > inner.sum() and np.all(grown[inner])
    part = shoulder_parts(np.array([[0.05, 0.5, 0.0], [0.05, 0.45, -0.04], [0.2, 0.45, 0.0]]), skel, "l")
    assert part.tolist() == [0, 1, 4]


def test_the_girdle_sees_what_the_arm_bends_cannot():
    """Weights that move the clavicle's share onto the hips (the trunk's blend stepped) leave every arm bend
    as it was (clavicle and hips hold still there) but fold when the clavicle moves."""
    skel, roles = _skeleton()
    verts, faces = _tube()
    ref = _skin(verts, 0.08)
    j, w = ref
    stepped = w.copy()
    x = np.abs(verts[:, 0])
    moved = (x < 0.09) & (w[:, 1] > 0)
    stepped[moved, 2] += stepped[moved, 1]
    stepped[moved, 1] = 0.0
    out = shoulder_crease(verts, faces, skel, ref, roles, skel, (j, stepped), roles)
    assert out["arm"]["all"] < 1e-12
    assert out["girdle"]["all"] > 0.005
