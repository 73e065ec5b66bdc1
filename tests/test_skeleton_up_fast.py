"""skeleton_up's faster pieces give the bits of the plain ones: the three mirror planes measured in
one nearest-joint search per step size (`fit.mirror_plane.best_mirrors`) against one axis at a
time, and `orientations` against `compute_semantics(...).orientation`."""
from __future__ import annotations

import numpy as np
import pytest

from conftest import SHARED
from lazyrig.fit.mirror_plane import best_mirrors
from lazyrig.fit.semantics import compute_semantics, orientations
from lazyrig.fit.thresholds import FIT_THRESHOLDS
from lazyrig.mesh.nearest import brute_nearest_distance

BLOCK = 256  # the former search's query points per block


def one_axis(rel: np.ndarray, axis: int) -> tuple[float, np.ndarray]:
    """The former search of one axis's plane: coarse steps, then fine steps around the best."""
    e1, e2 = np.eye(3)[[a for a in range(3) if a != axis]]

    def misfit(theta: np.ndarray) -> np.ndarray:
        normals = np.cos(theta)[:, None] * e1 + np.sin(theta)[:, None] * e2
        dots = rel @ normals.T
        mirrored = rel[None, :, :] - 2.0 * dots.T[:, :, None] * normals[:, None, :]
        return brute_nearest_distance(mirrored.reshape(-1, 3), rel, BLOCK).reshape(len(theta), -1).mean(axis=1)

    coarse_step, fine_step = FIT_THRESHOLDS.mirror_coarse_step_deg, FIT_THRESHOLDS.mirror_fine_step_deg
    coarse = np.radians(np.arange(0.0, 180.0, coarse_step))
    t0 = coarse[int(np.argmin(misfit(coarse)))]
    fine = t0 + np.radians(np.arange(-coarse_step, coarse_step + 0.5 * fine_step, fine_step))
    mf = misfit(fine)
    k = int(np.argmin(mf))
    return float(mf[k]), np.cos(fine[k]) * e1 + np.sin(fine[k]) * e2


def random_tree(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    """A random tree (parents before children) and positions, some mirrored pairs among them."""
    parents = np.array([-1] + [int(rng.integers(0, j)) for j in range(1, n)])
    pos = rng.normal(size=(n, 3))
    half = n // 3
    pos[n - half:] = pos[n - 2 * half : n - half] * np.array([-1.0, 1.0, 1.0])  # twins across x
    return parents, pos


@pytest.mark.parametrize("n", [3, 12, 40, 230])
def test_best_mirrors_are_each_axis_searched_alone(n):
    rng = np.random.default_rng(n)
    for _ in range(4):
        _, pos = random_tree(rng, n)
        rel = pos - pos[0]
        got = best_mirrors(rel, FIT_THRESHOLDS)
        for axis in range(3):
            want = one_axis(rel, axis)
            assert got[axis][0] == want[0]
            assert np.array_equal(got[axis][1], want[1])


def test_best_mirrors_on_shared_skeletons():
    from lazyrig.formats.motion_io import read_motion

    files = sorted((SHARED / "motions").glob("*.bvh")) if (SHARED / "motions").is_dir() else []
    if not files:
        pytest.skip("shared motions not found")
    for path in files:
        skel = read_motion(path).motion.skeleton
        rel = skel.rest_positions - skel.rest_positions[0]
        got = best_mirrors(rel, FIT_THRESHOLDS)
        assert all(g[0] == w[0] and np.array_equal(g[1], w[1]) for g, w in zip(got, (one_axis(rel, a) for a in range(3))))


@pytest.mark.parametrize("n", [2, 9, 33, 120])
def test_orientations_are_compute_semantics_orientation(n):
    rng = np.random.default_rng(100 + n)
    for _ in range(5):
        parents, pos = random_tree(rng, n)
        up = np.eye(3)[int(rng.integers(0, 3))] * rng.choice([-1.0, 1.0])
        facing = np.cross(up, np.eye(3)[(int(np.argmax(np.abs(up))) + 1) % 3])
        want = compute_semantics(pos, parents, up, facing=facing).orientation
        assert np.array_equal(orientations(pos, parents, up, facing), want)
