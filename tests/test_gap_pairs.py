"""Loose ends bridged on their own plane (loopgraph.gap_pairs_on_planes) give the pairs, in the
order, of all pairs measured and then kept on one plane, boundary distances included."""
from __future__ import annotations

import numpy as np
import pytest

import lazyrig.mesh.loopgraph as loopgraph
from lazyrig.mesh.loopgraph import gap_pairs, gap_pairs_on_planes


def all_pairs_on_planes(ends, end_plane, starts, start_plane, tol):
    """The reference: every end x start pair measured, then those of one plane kept."""
    cand = gap_pairs(ends, starts, tol)
    return cand[end_plane[cand[:, 0]] == start_plane[cand[:, 1]]]


@pytest.mark.parametrize("seed", range(6))
def test_same_pairs_in_the_same_order(seed, monkeypatch):
    rng = np.random.default_rng(seed)
    n_end, n_start, planes = rng.integers(1, 400, size=2).tolist() + [int(rng.integers(1, 30))]
    ends, starts = rng.random((n_end, 3)), rng.random((n_start, 3))
    starts[: n_start // 3] = ends[rng.integers(0, n_end, n_start // 3)] + rng.normal(scale=0.02, size=(n_start // 3, 3))
    end_plane, start_plane = rng.integers(0, planes, n_end), rng.integers(0, planes, n_start)
    tol = 0.05
    # Pairs right at the tolerance: a start moved to exactly tol from an end along an axis.
    starts[-1] = ends[0] + np.array([tol, 0.0, 0.0])
    start_plane[-1] = end_plane[0]
    if seed % 2:
        monkeypatch.setattr(loopgraph, "PAIR_BLOCK", 7)  # many small blocks
    got = gap_pairs_on_planes(ends, end_plane, starts, start_plane, tol)
    ref = all_pairs_on_planes(ends, end_plane, starts, start_plane, tol)
    assert got.dtype == ref.dtype and np.array_equal(got, ref)
    assert len(ref) > 0


def test_squared_distances_have_the_full_products_bits():
    rng = np.random.default_rng(9)
    ends, starts = rng.normal(size=(300, 3)), rng.normal(size=(200, 3))
    diff = ends[:, None, :] - starts[None, :, :]
    full = np.einsum("ijk,ijk->ij", diff, diff)
    tol = float(np.sqrt(np.median(full)))
    plane_e, plane_s = np.zeros(300, dtype=np.int64), np.zeros(200, dtype=np.int64)
    got = gap_pairs_on_planes(ends, plane_e, starts, plane_s, tol)
    assert np.array_equal(got, np.argwhere(full <= tol * tol))


def test_no_ends_or_no_starts():
    z = np.zeros((0, 3))
    assert gap_pairs_on_planes(z, np.zeros(0, np.int64), np.ones((2, 3)), np.zeros(2, np.int64), 1.0).shape == (0, 2)
    assert gap_pairs_on_planes(np.ones((2, 3)), np.zeros(2, np.int64), z, np.zeros(0, np.int64), 1.0).shape == (0, 2)
