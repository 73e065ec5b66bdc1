"""A loose shell across both sides of the body (shorts, a belt) is never taken for one side's
piece (a shoe), whatever its weights lean to; a shell on one side still is."""
import numpy as np

from lazyrig.model.prepared import CHAIN_ROLES
from lazyrig.skin.rigid import one_sided_shells, side_reach

LEGS = np.array([[0.0, 0.5, 0.0], [0.05, 0.48, 0.0], [0.05, 0.27, 0.0], [0.05, 0.04, 0.0]])
JOINTS = np.concatenate([LEGS, LEGS[1:] * [-1.0, 1.0, 1.0]])  # +x: the left leg, as the working frame
PARENTS = np.array([-1, 0, 1, 2, 0, 4, 5])
ROLES = np.array([CHAIN_ROLES.index(r) for r in ["spine"] + ["left_leg"] * 3 + ["right_leg"] * 3])


def ring(x0: float, x1: float, y: float, n: int = 40) -> np.ndarray:
    """n points on a horizontal band from x0 to x1 at height y."""
    t = np.linspace(0.0, 1.0, n)
    return np.stack([x0 + (x1 - x0) * t, np.full(n, y), 0.05 * np.sin(7.0 * t)], axis=1)


def two_shells(piece: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A body shell (shell 0) and `piece` (shell 1); each point on its hip by side, except that a
    share of the right's points lean to the left hip (0.78 of the limb weight on the left, as
    sintel's shorts): joints (N, 2), weights (N, 2)."""
    body = ring(-0.12, 0.12, 0.8)
    pts = np.concatenate([body, piece])
    shell = np.repeat([0, 1], [len(body), len(piece)])
    right = pts[:, 0] < 0.0
    lean = right & (np.arange(len(pts)) % 9 < 5)
    joints = np.stack([np.where(right & ~lean, 4, 1), np.zeros(len(pts), dtype=np.int64)], axis=1)
    weights = np.stack([np.full(len(pts), 0.9), np.full(len(pts), 0.1)], axis=1)
    return shell, pts, joints, weights


def test_shorts_across_the_body_keep_both_legs():
    """Shorts whose weights lean 0.78 to the left leg but whose points lie half on each side of
    the mid-plane keep the right leg's joints (by weight alone they lost them: sintel's shorts
    tore at the hip when a thigh rose)."""
    shell, pts, joints, weights = two_shells(ring(-0.12, 0.12, 0.45))
    shorts = shell == 1
    on_left = np.where(joints == 1, weights, 0).sum() / np.where((joints == 1) | (joints == 4), weights, 0).sum()
    assert on_left > 0.7  # the weights alone make it a one-sided piece
    j0, w0 = one_sided_shells(shell, joints, weights, ROLES)  # without the geometry: the old rule
    assert not ((j0 == 4) & (w0 > 0))[shorts].any()
    j, w = one_sided_shells(shell, joints, weights, ROLES, pts, JOINTS, PARENTS)
    keep = ((j == 4) & (w > 0)).any(axis=1)
    assert np.array_equal(keep[shorts], ((joints == 4) & (weights > 0)).any(axis=1)[shorts])
    assert np.array_equal(j, joints) and np.allclose(w, weights)
    assert side_reach(shell, pts, JOINTS, PARENTS, np.array([1]))[0] > 0.1


def test_a_shoe_on_one_side_still_drops_the_other_leg():
    """A left shoe (all its points left of the mid-plane but its inner edge) whose inner points
    follow the right leg still drops the right leg's joints."""
    shell, pts, joints, weights = two_shells(ring(-0.015, 0.1, 0.02))
    shoe = shell == 1
    assert ((joints == 4) & (weights > 0))[shoe].any()
    j, w = one_sided_shells(shell, joints, weights, ROLES, pts, JOINTS, PARENTS)
    assert not ((j == 4) & (w > 0))[shoe].any()
    assert np.allclose(w.sum(axis=1), 1.0, atol=1e-6)


def test_a_garment_across_the_body_is_smoothed_over_its_own_faces():
    """The shells spared as garments across the body (not the largest) have their weights
    averaged over their own faces: a jump between neighbouring points shrinks; the body and
    other shells keep theirs."""
    from lazyrig.skin.rigid import smooth_garments

    shell, pts, joints, weights = two_shells(ring(-0.12, 0.12, 0.45))
    joints, weights = np.pad(joints, ((0, 0), (0, 2))), np.pad(weights, ((0, 0), (0, 2)))  # four influences, as ATTACH's
    j, w, across = one_sided_shells(shell, joints, weights, ROLES, pts, JOINTS, PARENTS, True)
    assert 1 in across  # (the body ring too: it is the largest shell, never smoothed here)
    rows = np.flatnonzero(shell == 1)
    faces = np.stack([rows[:-2], rows[1:-1], rows[2:]], axis=1)  # a strip along the band
    js, ws = smooth_garments(shell, across, faces, j, w, len(PARENTS))
    right_leg = lambda jj, ww: np.where(jj == 4, ww, 0.0).sum(axis=1)[rows]
    assert np.abs(np.diff(right_leg(js, ws))).max() < 0.5 * np.abs(np.diff(right_leg(j, w))).max()
    body = shell == 0
    assert np.array_equal(js[body], j[body]) and np.array_equal(ws[body], w[body])
    assert np.allclose(ws.sum(axis=1), 1.0, atol=1e-6)
