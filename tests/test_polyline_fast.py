"""`polyline.nearest_on_polylines` (every chain's segments in one pass) against one
`nearest_on_polyline_many` call per chain, the form it replaces: the same bits."""
from __future__ import annotations

import numpy as np
import pytest

from lazyrig.fit.polyline import nearest_on_polyline_many, nearest_on_polylines


def _same(a, b) -> bool:
    return all(x.tobytes() == y.tobytes() for x, y in zip(a, b))


@pytest.mark.parametrize("seed", range(12))
def test_one_pass_over_all_chains_has_the_per_chain_bits(seed):
    rng = np.random.default_rng(seed)
    lengths = rng.integers(1, 60, size=rng.integers(1, 8))
    polys = [np.cumsum(rng.normal(size=(n, 3)), axis=0) for n in lengths]
    radii = [rng.random(n) for n in lengths]
    polys[0] = np.repeat(polys[0][:1], len(polys[0]), axis=0)  # a chain of equal points: zero-length segments
    points = np.concatenate([rng.normal(size=(int(rng.integers(0, 300)), 3)) * 5, polys[-1][:3],
                             [[np.nan, 0.0, 0.0]]])  # points on a chain's vertices (ties), a NaN point
    got = nearest_on_polylines(polys, radii, points)
    for poly, rad, g in zip(polys, radii, got):
        assert _same(g, nearest_on_polyline_many(poly, points, rad))


def _random_chain(rng, m: int, th):
    """A random contour chain of m contours for forearm_piece: arc lengths (repeats, i.e. ties of arc,
    included), radii (a few 0, some spread) and bends."""
    length = th.forearm_piece_length
    arc = np.r_[0.0, np.cumsum(rng.choice([0.0, 0.05, 0.1, 0.2, 0.3], size=m - 1) * length)]
    rad = 0.1 * length * (1 + rng.choice([0, 0.01, 0.05, 0.3], size=m) * rng.standard_normal(m))
    rad[rng.random(m) < 0.05] = 0
    return arc, rad, np.abs(rng.normal(0, np.radians(th.piece_max_bend_deg), m))


def test_rigid_tube_windows_by_searchsorted_are_the_masks():
    """forearm_piece's windows found on the sorted arc (`_tube_bounds`, slices) are the contours
    the masks pick: the same tube, median and bends for every start contour, ties of arc included."""
    from lazyrig.fit import forearm_piece as al
    from lazyrig.fit.thresholds import FIT_THRESHOLDS as th

    rng = np.random.default_rng(3)
    found = 0
    for _ in range(400):
        m = int(rng.integers(3, 60))
        arc, rad, bends = _random_chain(rng, m, th)
        bounds = al._tube_bounds(arc, np.arange(m), th)
        for j in range(m):
            a = al._rigid_tube(rad, arc, bends, j, th)
            b = al._rigid_tube(rad, arc, bends, j, th, tuple(bounds[:, j].tolist()))
            assert (a is None) == (b is None)
            if a is not None:
                found += 1
                assert np.array_equal(a[0], b[0]) and a[1] == b[1]
    assert found > 50
    assert al._tube_bounds(np.array([0.0, 2.0, 1.0]), np.arange(3), th) is None  # unsorted: the masks


def test_starts_surely_without_a_tube_are_those_rigid_tube_refuses():
    """`_surely_none` (forearm_piece's segment reductions before any median) marks only starts
    whose `_rigid_tube` is None, and most of those: forearm_piece answers as asking every start."""
    from lazyrig.fit import forearm_piece as al
    from lazyrig.fit.thresholds import FIT_THRESHOLDS as th

    rng = np.random.default_rng(5)
    marked, refused = 0, 0
    for _ in range(400):
        m = int(rng.integers(1, 60))
        arc, rad, bends = _random_chain(rng, m, th)
        js = np.arange(m)
        bounds = al._tube_bounds(arc, js, th)
        sure = al._surely_none(rad, arc, bends, js, bounds, th)
        asked = np.array([al._rigid_tube(rad, arc, bends, j, th, tuple(bounds[:, j].tolist())) is None for j in js])
        assert not (sure & ~asked).any()
        marked, refused = marked + int(sure.sum()), refused + int(asked.sum())
        saved = al._surely_none
        try:
            al._surely_none = lambda rad, arc, bends, js, bounds, th: np.zeros(len(js), dtype=bool)
            every = al.forearm_piece(rad, arc, bends, 0.0, float(arc[-1]) + 1.0)
        finally:
            al._surely_none = saved
        assert al.forearm_piece(rad, arc, bends, 0.0, float(arc[-1]) + 1.0) == every
    assert marked > 0.8 * refused
