"""Joint balls deeper in a limb (`lazyrig.skin.balls.ball_heat`): given the mesh's faces, a wrist
ball blends by bone heat over its own surface about a pivot between the joint and the ball's
centre (`ball_pivot`), steeper than the pole-to-pole ramp around it, 0 and 1 at the poles; a
ball at a limb's first link (an elbow after a shoulder on the chest) keeps the ramp."""
import numpy as np
from scipy.spatial import ConvexHull

from lazyrig.skin.rigid import rigid_shells
from lazyrig.skin.thresholds import SKIN_THRESHOLDS
from test_skin_balls import ARM_PARENTS, ARM_POS, ARM_ROLES, ball, body_with_ball, weight_of

RADIUS = 0.03


def closed_ball(centre, radius: float, n: int = 400) -> tuple[np.ndarray, np.ndarray]:
    """A triangulated ball's points and outward-facing faces (its convex hull)."""
    pts = ball(centre, radius, n=n)
    faces = ConvexHull(pts).simplices.copy()
    normal = np.cross(pts[faces[:, 1]] - pts[faces[:, 0]], pts[faces[:, 2]] - pts[faces[:, 0]])
    inward = np.einsum("ij,ij->i", normal, pts[faces].mean(axis=1) - np.asarray(centre)) < 0
    faces[inward] = faces[inward][:, ::-1]
    return pts, faces


def ball_scene(centre, joints_ab: tuple[int, int]):
    """A body box (shell 0, on joint 0) and a triangulated ball (shell 1) weighted 0.5 / 0.5 on
    `joints_ab`: (points, faces, shell, joints, weights, ball mask)."""
    pts, faces = closed_ball(centre, RADIUS)
    points, shell, joints, weights, on = body_with_ball(pts, joints_ab)
    return points, faces + (len(points) - len(pts)), shell, joints, weights, on


def test_a_wrist_ball_blends_by_heat_about_its_pivot():
    """A ball centred 0.2 of its radius past the wrist (joint 3, two links into the arm): the hand's
    share is 0 at the near pole and 1 at the far, rises along the arm, crosses 0.5 at the pivot
    (ball_pivot of the way to the centre) and is steeper there than the ramp (S-shaped)."""
    centre = ARM_POS[3] + [0.2 * RADIUS, 0.0, 0.0]
    points, faces, shell, joints, weights, on = ball_scene(centre, (2, 3))
    j, w = rigid_shells(shell, joints, weights, 4, points, ARM_POS, ARM_PARENTS, joint_roles=ARM_ROLES, faces=faces)
    hand = weight_of(j[on], w[on], 3)
    assert np.allclose(weight_of(j[on], w[on], 2) + hand, 1.0, atol=1e-6)
    x = (points[on, 0] - (ARM_POS[3, 0] + SKIN_THRESHOLDS.ball_pivot * 0.2 * RADIUS)) / RADIUS
    assert hand[x.argmin()] < 0.02 and hand[x.argmax()] > 0.98
    assert abs(hand[np.abs(x) < 0.1].mean() - 0.5) < 0.1
    rings = [hand[(x >= lo) & (x < lo + 0.2)].mean() for lo in np.arange(-1.2, 1.0, 0.2) if ((x >= lo) & (x < lo + 0.2)).any()]
    assert np.all(np.diff(rings) > 0)
    ramp = weight_of(*rigid_shells(shell, joints, weights, 4, points, ARM_POS, ARM_PARENTS, joint_roles=ARM_ROLES), 3)[on]
    far, near = (x > 0.4) & (x < 0.7), (x < -0.4) & (x > -0.7)
    assert hand[far].mean() > ramp[far].mean() + 0.05 and hand[near].mean() < ramp[near].mean() - 0.05


def test_heat_follows_the_pivot_not_the_ramp():
    """The same ball without the faces takes the ramp (0.5 at the joint itself): the rule is the
    heat's, and it moves the blend toward the ball's centre (here 0.4 of its radius past the joint)."""
    centre = ARM_POS[3] + [0.4 * RADIUS, 0.0, 0.0]
    points, faces, shell, joints, weights, on = ball_scene(centre, (2, 3))
    heat = weight_of(*rigid_shells(shell, joints, weights, 4, points, ARM_POS, ARM_PARENTS, joint_roles=ARM_ROLES,
                                   faces=faces), 3)[on]
    ramp = weight_of(*rigid_shells(shell, joints, weights, 4, points, ARM_POS, ARM_PARENTS, joint_roles=ARM_ROLES), 3)[on]
    at_joint = np.abs(points[on, 0] - ARM_POS[3, 0]) < 0.05 * RADIUS
    assert abs(ramp[at_joint].mean() - 0.5) < 0.05
    assert heat[at_joint].mean() < 0.45  # the pivot lies past the joint, toward the centre


def test_a_ball_at_a_limbs_first_link_keeps_the_ramp():
    """An elbow ball whose upper arm starts at the shoulder on the chest (a limb's first joint,
    as a shoulder ball after its clavicle) blends pole to pole even given the faces."""
    points, faces, shell, joints, weights, on = ball_scene(ARM_POS[2], (1, 2))
    j, w = rigid_shells(shell, joints, weights, 4, points, ARM_POS, ARM_PARENTS, joint_roles=ARM_ROLES, faces=faces)
    x = points[on, 0]
    assert np.allclose(weight_of(j[on], w[on], 2), np.clip(0.5 + 0.5 * (x - 0.35) / RADIUS, 0.0, 1.0), atol=0.02)
