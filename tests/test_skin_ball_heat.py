"""Joint balls deeper in a limb (`lazyrig.skin.balls.ball_heat`): given the mesh's faces, a wrist
ball blends by bone heat over its own surface about its joint held within `ball_trust` of the
ball's centre, steeper than the pole-to-pole ramp around it, 0 and 1 at the poles; without the
limb roots a ball at a limb's first link (an elbow after a shoulder on the chest) keeps the
ramp; given them, only a ball at the root itself differs: it pivots at its centre stepped
`root_ball_shift` along the arm, wherever its joint sits (`ball_pivots`)."""
import numpy as np
from scipy.spatial import ConvexHull

from lazyrig.skin.balls import ball_pivots
from lazyrig.skin.rigid import rigid_shells
from lazyrig.skin.thresholds import SKIN_THRESHOLDS
from test_skin_balls import ARM_PARENTS, ARM_POS, ARM_ROLES, ball, body_with_ball, weight_of

RADIUS = 0.03


def crossing(points: np.ndarray, share: np.ndarray, on: np.ndarray) -> float:
    """Where along x (the arm) a ball's share of its joint crosses 0.5: the mean x of its points
    between 0.4 and 0.6."""
    mid = (share > 0.4) & (share < 0.6)
    return float(points[on][mid, 0].mean())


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
    """A ball centred 0.2 of its radius past the wrist (joint 3, two links into the arm; its pivot
    the joint held within ball_trust of the centre): the hand's share is 0 at the near pole and 1
    at the far, rises along the arm, crosses 0.5 near the pivot and is steeper past it than the
    ramp (S-shaped)."""
    centre = ARM_POS[3] + [0.2 * RADIUS, 0.0, 0.0]
    points, faces, shell, joints, weights, on = ball_scene(centre, (2, 3))
    j, w = rigid_shells(shell, joints, weights, 4, points, ARM_POS, ARM_PARENTS, joint_roles=ARM_ROLES, faces=faces)
    hand = weight_of(j[on], w[on], 3)
    assert np.allclose(weight_of(j[on], w[on], 2) + hand, 1.0, atol=1e-6)
    pivot = ARM_POS[3, 0] + (0.2 - SKIN_THRESHOLDS.ball_trust) * RADIUS
    x = (points[on, 0] - pivot) / RADIUS
    assert hand[x.argmin()] < 0.02 and hand[x.argmax()] > 0.98
    assert abs(crossing(points, hand, on) - pivot) < 0.25 * RADIUS
    rings = [hand[(x >= lo) & (x < lo + 0.2)].mean() for lo in np.arange(-1.2, 1.0, 0.2) if ((x >= lo) & (x < lo + 0.2)).any()]
    assert np.all(np.diff(rings) > 0)
    ramp = weight_of(*rigid_shells(shell, joints, weights, 4, points, ARM_POS, ARM_PARENTS, joint_roles=ARM_ROLES), 3)[on]
    far = (x > 0.3) & (x < 0.6)
    assert hand[far].mean() > ramp[far].mean() + 0.05


def test_heat_follows_the_pivot_not_the_ramp():
    """A ball 0.4 of its radius past the joint without the faces takes the ramp (0.5 at the joint
    itself): the rule is the heat's, and it moves the blend toward the ball's centre (its pivot
    held within ball_trust of it)."""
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


def test_given_the_roots_a_ball_past_a_limbs_first_link_blends_by_heat():
    """The elbow ball after a shoulder on the chest (an artist's knee below a thigh on the pelvis):
    with the limb roots (the root at the shoulder, joint 1) it is inside the limb and blends by
    heat, steeper than the ramp it keeps without them."""
    points, faces, shell, joints, weights, on = ball_scene(ARM_POS[2], (1, 2))
    roots = np.array([0.0, RADIUS, 0.0, 0.0])
    heat = weight_of(*rigid_shells(shell, joints, weights, 4, points, ARM_POS, ARM_PARENTS, joint_roles=ARM_ROLES,
                                   faces=faces, roots=roots), 2)[on]
    ramp = weight_of(*rigid_shells(shell, joints, weights, 4, points, ARM_POS, ARM_PARENTS, joint_roles=ARM_ROLES,
                                   faces=faces), 2)[on]
    x = (points[on, 0] - ARM_POS[2, 0]) / RADIUS
    far = (x > 0.4) & (x < 0.7)
    assert heat[far].mean() > ramp[far].mean() + 0.05
    assert abs(crossing(points, heat, on) - ARM_POS[2, 0]) < 0.1 * RADIUS  # about the joint, on the ball's centre


def test_a_ball_at_a_limb_root_pivots_past_its_centre_wherever_its_joint_sits():
    """A ball at the arm's root (joint 2 after a clavicle, joint 1; `roots` > 0 there) blends by
    heat about its centre stepped root_ball_shift of its radius along the arm: the same weights
    whether the joint sits 0.25 of the radius before the centre or 0.4 past it, crossing 0.5 on
    the arm's side of the centre, where the ramp through a joint before the centre does not."""
    roots = np.array([0.0, 0.0, RADIUS, 0.0])
    shares = []
    for off in (0.25, -0.4):
        centre = ARM_POS[2] + [off * RADIUS, 0.0, 0.0]
        points, faces, shell, joints, weights, on = ball_scene(centre, (1, 2))
        share = weight_of(*rigid_shells(shell, joints, weights, 4, points, ARM_POS, ARM_PARENTS, joint_roles=ARM_ROLES,
                                        faces=faces, roots=roots), 2)[on]
        shares.append(share)
        assert crossing(points, share, on) > centre[0] + SKIN_THRESHOLDS.root_ball_shift * RADIUS
        if off > 0:  # the joint before the centre: the ramp through it crosses there
            ramp = weight_of(*rigid_shells(shell, joints, weights, 4, points, ARM_POS, ARM_PARENTS, joint_roles=ARM_ROLES,
                                           faces=faces), 2)[on]
            assert crossing(points, ramp, on) < centre[0]
    assert np.abs(shares[0] - shares[1]).max() < 1e-6


def test_ball_pivots_hold_the_joint_near_the_centre():
    """`ball_pivots`: a joint within ball_trust of the ball's radius from its centre is the pivot;
    one farther off is pulled to ball_trust of the radius, on its own side; at a root the pivot
    is the centre stepped root_ball_shift along the bone, the joint ignored."""
    pts = ball([0.0, 0.0, 0.0], 1.0, n=400)
    shell = np.zeros(len(pts), dtype=np.int64)
    radius = np.linalg.norm(pts - pts.mean(axis=0), axis=1).mean()
    joint = np.array([[0.05, 0.0, 0.0], [0.0, -0.5, 0.0], [0.3, 0.0, 0.0]])
    up = joint - [[1.0, 0.0, 0.0]]
    pivot = ball_pivots(shell, pts, joint, up, np.zeros(3, dtype=np.int64), np.array([False, False, True]))
    centre = pts.mean(axis=0)
    assert np.allclose(pivot[0], joint[0])
    towards = (joint[1] - centre) / np.linalg.norm(joint[1] - centre)
    assert np.allclose(pivot[1], centre + SKIN_THRESHOLDS.ball_trust * radius * towards)
    assert np.allclose(pivot[2], centre + [SKIN_THRESHOLDS.root_ball_shift * radius, 0.0, 0.0])
