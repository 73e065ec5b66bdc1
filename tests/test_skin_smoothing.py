"""Skin weights are smoothed over the surface (no creases or spikes where neighbouring vertices
picked different bones), without leaking onto joints a vertex may not follow."""
import numpy as np

from lazyrig.pipeline.rig import rig_mesh
from lazyrig.sample import write_sample
from lazyrig.skin.smoothing import smooth_weights, smoothing_step
from lazyrig.skin.thresholds import SKIN_THRESHOLDS
from lazyrig.skin.weights import MAX_INFLUENCES
from test_retarget_reference import edge_stretch


def strip(n: int = 20):
    """A triangle strip along x: vertices 2k (bottom) and 2k+1 (top)."""
    faces = []
    for k in range(n - 1):
        a, b, c, d = 2 * k, 2 * k + 1, 2 * k + 2, 2 * k + 3
        faces += [(a, c, b), (b, c, d)]
    return np.array(faces)


def one_hot(joint_of_vertex: np.ndarray):
    joints = np.zeros((len(joint_of_vertex), MAX_INFLUENCES), dtype=np.uint16)
    weights = np.zeros((len(joint_of_vertex), MAX_INFLUENCES), dtype=np.float32)
    joints[:, 0] = joint_of_vertex
    weights[:, 0] = 1.0
    return joints, weights


def test_a_step_in_the_weights_becomes_a_ramp():
    n = 20
    owner = np.repeat((np.arange(n) >= n // 2).astype(np.uint16), 2)  # left half joint 0, right half 1
    joints, weights = smooth_weights(*one_hot(owner), strip(n), 2)
    dense = np.zeros((2 * n, 2))
    np.add.at(dense, (np.repeat(np.arange(2 * n), MAX_INFLUENCES), joints.ravel().astype(int)), weights.ravel())
    w1 = dense[::2, 1]
    assert np.all(np.diff(w1) >= -1e-6)  # monotone ramp from joint 0 to joint 1
    assert 0.05 < w1[n // 2 - 1] < 0.5 < w1[n // 2] < 0.95  # the boundary is blended
    assert w1[0] < 1e-3 and w1[-1] > 1 - 1e-3  # far from it nothing changes
    assert np.allclose(weights.sum(axis=1, dtype=np.float32), 1.0, atol=1e-6)
    assert np.all(joints[weights == 0] == 0)


def test_smoothing_respects_the_allowed_joints():
    n = 20
    owner = np.repeat((np.arange(n) >= n // 2).astype(np.uint16), 2)
    allowed = np.zeros((2 * n, 2), dtype=bool)
    allowed[np.arange(2 * n), owner] = True  # each side may only follow its own joint
    joints, weights = smooth_weights(*one_hot(owner), strip(n), 2, allowed)
    assert np.all(joints[weights > 0] == np.repeat(owner[:, None], MAX_INFLUENCES, axis=1)[weights > 0])


def test_posed_sample_walk_stretches_its_surface_less(tmp_path):
    # Without smoothing the walk's total edge-length change was 0.063-0.070 of the total edge
    # length at these frames; smoothed it is 0.047-0.051.
    paths = write_sample(tmp_path / "sample", pose="A")
    run = rig_mesh(str(paths["mesh"]), str(paths["motion"]), cache_dir=str(tmp_path / "cache"))
    for frame in (0, 15, 30, 45):
        assert edge_stretch(run.rigged, frame) < 0.056


def test_a_long_edge_is_not_averaged_over():
    """A coarse strip whose middle edges span 0.3 of height (a box figure's shin, knee to ankle
    in one edge): the vertices at either end keep their own joint, while a fine strip's step
    still becomes a ramp. Averaged over the long edges, the ankle took the knee's weights."""
    n = 4
    x = np.array([0.0, 0.01, 0.31, 0.32])  # two short edges at the ends, a long one between
    points = np.stack([np.repeat(x, 2), np.tile([0.0, 0.01], n), np.zeros(2 * n)], axis=1)
    assert np.ptp(x[1:3]) > SKIN_THRESHOLDS.smoothing_reach
    owner = np.repeat((np.arange(n) >= n // 2).astype(np.uint16), 2)
    step = smoothing_step(strip(n), 2 * n, SKIN_THRESHOLDS.smoothing_keep, points)
    joints, weights = smooth_weights(*one_hot(owner), strip(n), 2, step=step)
    assert np.array_equal(joints[:, 0], owner) and np.all(weights[:, 0] == 1.0)
    fine = points * [0.1, 1.0, 1.0]  # the same strip ten times finer along x: smoothed as before
    step = smoothing_step(strip(n), 2 * n, SKIN_THRESHOLDS.smoothing_keep, fine)
    assert np.allclose(smooth_weights(*one_hot(owner), strip(n), 2, step=step)[1],
                       smooth_weights(*one_hot(owner), strip(n), 2)[1])
