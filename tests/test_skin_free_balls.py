"""A free joint ball on a body of separate pieces (`lazyrig.skin.rigid.rigid_shells`): a round
piece centred on a joint, touching nothing (a robot's elbow socket), rides rigidly on the bone
ending at that joint, whichever side its smooth weights lean to."""
import numpy as np

from lazyrig.skin.rigid import free_pieces, rigid_shells, touching_pairs
from test_skin_balls import ARM_PARENTS, ARM_POS, ARM_ROLES, ball
from test_skin_rigid import box


def robot_arm(lean: float):
    """Chest, upper arm, forearm, hand and head boxes apart from each other and a ball on the
    elbow (joint 2) weighted `lean` on the forearm, the rest on the upper arm: (points, shell,
    joints, weights, ball mask)."""
    parts = [(box(np.array(lo), np.array(hi))[0], j) for lo, hi, j in (
        ([-0.1, 1.3, -0.05], [0.05, 1.5, 0.05], 0), ([0.12, 1.38, -0.02], [0.3, 1.42, 0.02], 1),
        ([0.4, 1.38, -0.02], [0.55, 1.42, 0.02], 2), ([0.6, 1.38, -0.02], [0.68, 1.42, 0.02], 3),
        ([-0.05, 1.6, -0.05], [0.05, 1.7, 0.05], 0))]
    pts = ball(ARM_POS[2], 0.03)
    points = np.concatenate([p for p, _ in parts] + [pts])
    owner = np.concatenate([np.full(len(p), j) for p, j in parts])
    on = np.r_[np.zeros(len(owner), dtype=bool), np.ones(len(pts), dtype=bool)]
    joints = np.zeros((len(points), 4), dtype=np.uint16)
    weights = np.zeros((len(points), 4), dtype=np.float32)
    joints[~on, 0], weights[~on, 0] = owner, 1.0
    joints[on, 0], joints[on, 1] = 2, 1
    weights[on, 0], weights[on, 1] = lean, 1.0 - lean
    return points, _by_part(parts, pts), joints, weights, on


def _by_part(parts, pts) -> np.ndarray:
    """Shell index per point: each box one shell, the ball the last."""
    return np.concatenate([np.full(len(p), k) for k, (p, _) in enumerate(parts)] + [np.full(len(pts), len(parts))])


def test_the_arm_is_a_body_of_pieces():
    points, shell, joints, weights, on = robot_arm(0.55)
    pairs = touching_pairs(points, shell)
    assert len(pairs) == 0 and free_pieces(shell, pairs).all()


def test_a_free_elbow_ball_rides_on_the_upper_arm():
    """The ball leans 0.55 to the forearm: short of rigid_share and spanning the elbow, a free
    piece, it follows the upper arm (joint 1) alone, as robot_expressive's artist rigs its elbow
    and ankle balls; the boxes keep their joints."""
    for lean in (0.55, 0.45):
        points, shell, joints, weights, on = robot_arm(lean)
        pairs = touching_pairs(points, shell)
        j, w = rigid_shells(shell, joints, weights, 4, points, ARM_POS, ARM_PARENTS, pairs, ARM_ROLES)
        assert np.all(j[on, 0] == 1) and np.all(w[on, 0] == 1.0) and np.all(w[on, 1:] == 0.0)
        assert np.array_equal(j[~on], joints[~on]) and np.array_equal(w[~on], weights[~on])
