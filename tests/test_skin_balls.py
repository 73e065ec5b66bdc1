"""Joint balls (`lazyrig.skin.rigid.joint_balls`): a loose ball centred on a joint blends from
the bone ending there to the joint's own, pole to pole (a mannequin's elbow ball), a ball at the
end of a link from the trunk where the limb turns away follows its own bone (a hip ball), and a
shell longer than it is wide (a sleeve) or off the joint keeps its weights."""
import numpy as np
from scipy.spatial import ConvexHull

from lazyrig.model.prepared import CHAIN_ROLES
from lazyrig.skin.balls import ball_joints, inside_trunk, turn_cos
from lazyrig.skin.rigid import rigid_shells
from test_skin_rigid import box

SPINE, ARM, LEG = (CHAIN_ROLES.index(r) for r in ("spine", "left_arm", "left_leg"))
# an arm along x: chest, shoulder, elbow, wrist
ARM_POS = np.array([[0.0, 1.4, 0.0], [0.1, 1.4, 0.0], [0.35, 1.4, 0.0], [0.6, 1.4, 0.0]])
ARM_PARENTS = np.array([-1, 0, 1, 2])
ARM_ROLES = np.array([SPINE, ARM, ARM, ARM])


def ball(centre, radius: float, n: int = 200, stretch=(1.0, 1.0, 1.0)) -> np.ndarray:
    """Points of a closed ball's surface (a Fibonacci sphere), scaled by `stretch` per axis."""
    k = np.arange(n) + 0.5
    z = 1.0 - 2.0 * k / n
    phi = np.pi * (1.0 + 5 ** 0.5) * k
    r = np.sqrt(1.0 - z * z)
    unit = np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)
    return np.asarray(centre) + radius * unit * np.asarray(stretch)


def scene(centre, radius: float, joints_ab: tuple[int, int], stretch=(1.0, 1.0, 1.0)):
    """A body box along the arm (shell 0, on joint 0) and a ball (shell 1) weighted 0.5 / 0.5 on
    `joints_ab`: (points, shell, joints, weights, ball mask)."""
    return body_with_ball(ball(centre, radius, stretch=stretch), joints_ab)


def body_with_ball(pts: np.ndarray, joints_ab: tuple[int, int]):
    """A body box along the arm (shell 0, on joint 0) and the ball points `pts` (shell 1) weighted
    0.5 / 0.5 on `joints_ab`: (points, shell, joints, weights, ball mask)."""
    body, _ = box(np.array([-0.1, 1.2, -0.1]), np.array([0.0, 1.6, 0.1]), n=12)
    points = np.concatenate([body, pts])
    shell = np.r_[np.zeros(len(body), dtype=np.int64), np.ones(len(pts), dtype=np.int64)]
    joints = np.zeros((len(points), 4), dtype=np.uint16)
    weights = np.zeros((len(points), 4), dtype=np.float32)
    weights[:, 0] = 1.0
    on = shell == 1
    joints[on, 0], joints[on, 1] = joints_ab
    weights[on, 0], weights[on, 1] = 0.5, 0.5
    return points, shell, joints, weights, on


def weight_of(joints: np.ndarray, weights: np.ndarray, j: int) -> np.ndarray:
    return np.where(joints == j, weights, 0.0).sum(axis=1)


def test_the_ball_is_round_and_closed():
    """The test's ball is a closed convex surface (its hull holds every point)."""
    pts = ball([0.0, 0.0, 0.0], 1.0)
    assert len(ConvexHull(pts).vertices) == len(pts)


def test_an_elbow_ball_blends_pole_to_pole_along_the_upper_arm():
    """A ball on the elbow blends from the upper arm (joint 1) at its near pole through 0.5 at
    the joint to the forearm (joint 2) at its far pole, rising along the bone."""
    points, shell, joints, weights, on = scene(ARM_POS[2], 0.03, (1, 2))
    j, w = rigid_shells(shell, joints, weights, 4, points, ARM_POS, ARM_PARENTS, joint_roles=ARM_ROLES)
    x = points[on, 0]
    fore = weight_of(j[on], w[on], 2)
    assert np.allclose(weight_of(j[on], w[on], 1) + fore, 1.0, atol=1e-6)
    assert fore[x.argmin()] < 0.02 and fore[x.argmax()] > 0.98
    order = np.argsort(x)
    assert np.all(np.diff(fore[order]) >= -1e-6)
    assert np.allclose(fore, np.clip(0.5 + 0.5 * (x - 0.35) / 0.03, 0.0, 1.0), atol=0.02)
    assert np.array_equal(j[~on], joints[~on]) and np.array_equal(w[~on], weights[~on])


def test_a_sleeve_or_a_ball_off_the_joint_keeps_its_weights():
    """A shell three times longer than wide centred on the elbow (a sleeve), and a ball centred
    0.6 of its radius past it, are no joint balls: their weights are unchanged."""
    for centre, stretch in ((ARM_POS[2], (3.0, 1.0, 1.0)), (ARM_POS[2] + [0.018, 0.0, 0.0], (1.0, 1.0, 1.0))):
        points, shell, joints, weights, on = scene(centre, 0.03, (1, 2), stretch)
        assert ball_joints(shell, points, ARM_POS, ARM_PARENTS)[0][1] == -1
        j, w = rigid_shells(shell, joints, weights, 4, points, ARM_POS, ARM_PARENTS, joint_roles=ARM_ROLES)
        assert np.array_equal(j, joints) and np.array_equal(w, weights)


def test_a_hip_ball_follows_the_thigh():
    """Pelvis, chest and a thigh that leaves the pelvis link at 63 degrees (cos 0.45): the ball on
    the hip follows the thigh (joint 2) alone, as the artist's hip balls do."""
    pos = np.array([[0.0, 1.0, 0.0], [0.0, 1.2, 0.0], [0.1, 0.95, 0.0], [0.1, 0.5, 0.0]])
    parents = np.array([-1, 0, 0, 2])
    roles = np.array([SPINE, SPINE, LEG, LEG])
    assert turn_cos(pos, parents)[2] < 0.5
    points, shell, joints, weights, on = scene(pos[2], 0.03, (0, 2))
    j, w = rigid_shells(shell, joints, weights, 4, points, pos, parents, joint_roles=roles)
    assert np.all(j[on, 0] == 2) and np.all(w[on, 0] == 1.0) and np.all(w[on, 1:] == 0.0)


def test_a_shoulder_ball_on_a_clavicle_from_the_spine_blends():
    """A motion capture clavicle sitting on the chest (zero length: inside the trunk) with the
    arm running straight on from its link: the shoulder ball blends, not rigid on the arm."""
    pos = np.array([[0.0, 1.4, 0.0], [0.0, 1.4, 0.0], [0.15, 1.4, 0.0], [0.4, 1.4, 0.0]])
    parents = np.array([-1, 0, 1, 2])
    roles = np.array([SPINE, ARM, ARM, ARM])
    assert inside_trunk(roles, parents, pos).tolist() == [True, True, False, False]
    points, shell, joints, weights, on = scene(pos[2], 0.03, (1, 2))
    j, w = rigid_shells(shell, joints, weights, 4, points, pos, parents, joint_roles=roles)
    arm = weight_of(j[on], w[on], 2)
    x = points[on, 0]
    assert arm[x.argmin()] < 0.02 and arm[x.argmax()] > 0.98


def test_a_skeleton_of_one_joint_has_no_balls():
    points, shell, joints, weights, on = scene([0.0, 1.4, 0.0], 0.03, (0, 0))
    assert np.all(ball_joints(shell, points, ARM_POS[:1], np.array([-1]))[0] == -1)
