"""Mesh-only pieces of the joint balls' and trunk pieces' heat kept per prepared mesh
(`lazyrig.skin.heat.piece_surface`, `lazyrig.skin.balls.shell_shape`, via `lazyrig.memo`): a new
skeleton on the same mesh reuses them and gets the very weights made without them."""
import numpy as np

from lazyrig.memo import forget, kept
from lazyrig.skin.rigid import rigid_shells, trunk_piece_heat
from test_skin_ball_heat import ARM_PARENTS, ARM_POS, ARM_ROLES, RADIUS, ball_scene
from test_skin_trunk_piece import PARENTS, POS, ROLES, body


class Mesh:
    """A stand-in prepared mesh: an owner the memo can keep pieces for."""


def moved(pos: np.ndarray, k: int) -> np.ndarray:
    """The skeleton `pos` with every joint but the root nudged (another fit on the same mesh)."""
    out = pos.copy()
    out[1:] += 0.004 * k * np.array([1.0, -0.5, 0.25])
    return out


def test_trunk_piece_heat_with_a_memo_gives_the_same_bits_for_each_skeleton():
    """Three skeletons in turn on one mesh: the weights with the memo equal those made fresh (bit
    for bit), the piece's surface is made once and kept for the mesh, and forgetting it drops it."""
    points, faces, shell, joints, weights = body(others=6)
    mesh = Mesh()
    for k in range(3):
        fresh = trunk_piece_heat(shell, points, faces, joints, weights, moved(POS, k), PARENTS, ROLES)
        memo = trunk_piece_heat(shell, points, faces, joints, weights, moved(POS, k), PARENTS, ROLES, memo=mesh)
        assert (fresh[0] == memo[0]).all() and fresh[1].tobytes() == memo[1].tobytes()
        assert not (memo[1] == weights).all()  # the rule ran: the piece was weighted again
        surface = kept(mesh, ("piece_surface", (0,)))
        assert surface is not None and (k == 0 or surface is first)
        first = surface
    forget(mesh, "piece_surface")
    assert kept(mesh, ("piece_surface", (0,))) is None


def test_joint_balls_with_a_memo_give_the_same_bits_for_each_skeleton():
    """A wrist ball blended by heat on three skeletons in turn: with the memo the same bits as
    without, its welded surface and the shells' shapes made once for the mesh."""
    centre = ARM_POS[3] + [0.2 * RADIUS, 0.0, 0.0]
    points, faces, shell, joints, weights, on = ball_scene(centre, (2, 3))
    mesh = Mesh()
    for k in range(3):
        pos = ARM_POS + 0.002 * k * np.array([0.0, 1.0, 0.5])
        fresh = rigid_shells(shell, joints, weights, 4, points, pos, ARM_PARENTS, joint_roles=ARM_ROLES, faces=faces)
        memo = rigid_shells(shell, joints, weights, 4, points, pos, ARM_PARENTS, joint_roles=ARM_ROLES, faces=faces, memo=mesh)
        assert (fresh[0] == memo[0]).all() and fresh[1].tobytes() == memo[1].tobytes()
        shape, surface = kept(mesh, "shell_shape"), kept(mesh, ("piece_surface", tuple(np.unique(shell[on]).tolist())))
        assert shape is not None and surface is not None
        assert k == 0 or (shape is first_shape and surface is first_surface)
        first_shape, first_surface = shape, surface
