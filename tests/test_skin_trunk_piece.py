"""Trunk pieces of a body of pieces (`lazyrig.skin.rigid.trunk_piece_heat`): a loose piece on the
trunk and the limbs' first joints (a mannequin's pelvis piece) is weighted again by bone heat over
its own surface among the joints it carries, so its split between pelvis and hips is smooth and
sided; a body with a dominant shell (clothes on a body) keeps its weights."""
import numpy as np

from lazyrig.model.prepared import CHAIN_ROLES
from lazyrig.skin.rigid import trunk_piece_heat
from test_skin_ball_heat import closed_ball

SPINE, LEFT, RIGHT = (CHAIN_ROLES.index(r) for r in ("spine", "left_leg", "right_leg"))
# pelvis, spine, left hip, left knee, right hip, right knee
POS = np.array([[0.0, 1.0, 0.0], [0.0, 1.25, 0.0], [0.1, 0.95, 0.0], [0.1, 0.5, 0.0], [-0.1, 0.95, 0.0], [-0.1, 0.5, 0.0]])
PARENTS = np.array([-1, 0, 0, 2, 0, 4])
ROLES = np.array([SPINE, SPINE, LEFT, LEFT, RIGHT, RIGHT])
PIECE = 400


def body(others: int, big: bool = False):
    """A pelvis piece (shell 0: a closed ball on the pelvis, split hard at its equator: spine
    above, pelvis below, 0.2 of each side's hip on the lower sides) and `others` pieces of its
    size on the knees (or one large body shell when `big`): (points, faces, shell, joints, weights)."""
    pts, faces = closed_ball([0.0, 1.0, 0.0], 0.12, n=PIECE)
    parts, fs, shell = [pts], [faces], [np.zeros(len(pts), dtype=np.int64)]
    sizes = [PIECE * 6] if big else [PIECE + 20] * others  # (a little larger: the piece is not the largest shell)
    for k, n in enumerate(sizes):
        p, f = closed_ball([0.4 + 0.4 * k, 0.5, 0.0], 0.05, n=n)
        fs.append(f + sum(len(q) for q in parts))
        parts.append(p)
        shell.append(np.full(len(p), k + 1))
    points, faces, shell = np.concatenate(parts), np.concatenate(fs), np.concatenate(shell)
    joints = np.zeros((len(points), 4), dtype=np.uint16)
    weights = np.zeros((len(points), 4), dtype=np.float32)
    joints[:, 0], weights[:, 0] = 3, 1.0  # the other pieces on the left knee
    top = (shell == 0) & (points[:, 1] >= 1.0)
    low = (shell == 0) & ~top
    joints[top, 0] = 1
    joints[low, 0] = 0
    side = low & (np.abs(points[:, 0]) > 0.06)
    joints[side, 1] = np.where(points[side, 0] > 0, 2, 4)
    weights[side, 0], weights[side, 1] = 0.8, 0.2
    return points, faces, shell, joints, weights


def share(joints, weights, rows, j):
    return np.where(joints[rows] == j, weights[rows], 0.0).sum(axis=1)


def test_a_pelvis_piece_blends_by_heat_over_its_surface():
    """On a body of pieces, the pelvis piece's weights sum to 1 over the joints it carried (spine,
    pelvis, hips), and its hips' shares, given hard-edged on its lower sides, spread smoothly and
    sided: a left point just inside the hard edge now carries the left hip too, a left point more
    of it than a right one; the other pieces are untouched."""
    points, faces, shell, joints, weights = body(others=6)
    j, w = trunk_piece_heat(shell, points, faces, joints, weights, POS, PARENTS, ROLES)
    piece = np.flatnonzero(shell == 0)
    assert np.allclose(w[piece].sum(axis=1), 1.0, atol=1e-5)
    assert set(np.unique(j[piece][w[piece] > 0])) <= {0, 1, 2, 4}
    x, y = points[piece, 0], points[piece, 1]
    left_hip = share(j, w, piece, 2)
    inside = (x > 0.02) & (x < 0.06) & (y < 1.0)
    assert share(joints, weights, piece, 2)[inside].max() == 0.0 and left_hip[inside].mean() > 0.02
    low = y < 1.0
    assert left_hip[low & (x > 0.06)].mean() > left_hip[low & (x < -0.06)].mean() + 0.05
    rest = shell != 0
    assert (j[rest] == joints[rest]).all() and np.allclose(w[rest], weights[rest])


def test_a_body_with_a_dominant_shell_keeps_its_weights():
    """A body whose largest shell holds more than pieces_largest of the vertices (a body under
    clothes) is not a body of pieces: the same piece keeps its weights."""
    points, faces, shell, joints, weights = body(others=0, big=True)
    j, w = trunk_piece_heat(shell, points, faces, joints, weights, POS, PARENTS, ROLES)
    assert (j == joints).all() and np.allclose(w, weights)
