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
