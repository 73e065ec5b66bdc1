"""`MeshLandmarks.nearest_chain_point` over all chains' segments laid out once
(`polyline.nearest_on_segments`) against its earlier form, one `nearest_on_polyline_many` per
chain then the nearest chain: the same bits, ties, one-point chains and NaN points included."""
from __future__ import annotations

import numpy as np
import pytest

from lazyrig.fit.landmark import MeshLandmarks, chain_segments
from lazyrig.fit.polyline import nearest_on_polyline_many, nearest_on_segments


def _per_chain(chains: dict, radii: dict, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The earlier nearest_chain_point: each chain's contour centroids apart, then the nearest chain."""
    out, rad = points.copy(), np.zeros(len(points))
    inner = {r: (chains[r][radii[r] > 0], radii[r][radii[r] > 0]) for r in chains if (radii[r] > 0).any()}
    if not inner or len(points) == 0:
        return out, rad
    found = [nearest_on_polyline_many(p, points, r) for p, r in inner.values()]
    dist = np.stack([np.where(np.isnan(d), np.inf, d) for _, d, _ in found])
    best = np.argmin(dist, axis=0)
    cols = np.arange(len(points))
    hit = dist[best, cols] < np.inf
    out[hit] = np.stack([q for q, _, _ in found])[best, cols][hit]
    rad[hit] = np.stack([r for _, _, r in found])[best, cols][hit]
    return out, rad


def _marks(chains: dict, radii: dict, with_segments: bool) -> MeshLandmarks:
    return MeshLandmarks(points={}, confidence={}, chains=chains, radii=radii, scale_to_mesh=1.0,
                         segments=chain_segments(chains, radii) if with_segments else None)


@pytest.mark.parametrize("seed", range(16))
def test_segments_in_one_pass_have_the_per_chain_bits(seed):
    rng = np.random.default_rng(seed)
    roles = ("spine", "head", "left_arm", "right_arm", "left_leg", "right_leg")[: int(rng.integers(1, 7))]
    chains, radii = {}, {}
    for k, role in enumerate(roles):
        n = int(rng.integers(2, 50))
        chains[role] = np.cumsum(rng.normal(size=(n, 3)), axis=0)
        radii[role] = np.where(rng.random(n) < 0.2, 0.0, rng.random(n))
        if k == 1:
            radii[role][:] = 0.0
            radii[role][int(rng.integers(0, n))] = 0.5  # one contour: a one-point inner chain
    first = chains[roles[0]]
    chains[roles[0]][: len(first) // 2] = first[0]  # repeated points: zero-length segments
    points = np.concatenate([rng.normal(size=(int(rng.integers(0, 200)), 3)) * 5, first[:4],
                             chains[roles[-1]][radii[roles[-1]] > 0][:2]])  # points on chain vertices: ties
    if seed % 2:
        points = np.concatenate([points, [[np.nan, 0.0, 0.0]]])  # a NaN point: the per-chain rule
    want = _per_chain(chains, radii, points)
    for with_segments in (True, False):
        got = _marks(chains, radii, with_segments).nearest_chain_point(points)
        assert all(g.tobytes() == w.tobytes() for g, w in zip(got, want))


def test_nan_distance_is_left_to_the_caller():
    chains = {"spine": np.array([[0.0, 0.0, 0.0], [0.0, 1.0, 0.0]])}
    seg = chain_segments(chains, {"spine": np.ones(2)})
    assert nearest_on_segments(seg, np.array([[0.0, 0.5, 0.1]])) is not None
    assert nearest_on_segments(seg, np.array([[np.nan, 0.5, 0.1]])) is None
    assert chain_segments(chains, {"spine": np.zeros(2)}) is None
