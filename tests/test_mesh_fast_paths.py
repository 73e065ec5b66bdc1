"""The preparation's faster routines give exactly what the routines they replace give: the
planes counted per face (np.searchsorted), a few loops' centre distances in Python floats
(vec.norm_rows), and the k-line merge test remembered per point group (the same fit)."""
from __future__ import annotations

import numpy as np
import pytest

from lazyrig.mesh.slicing import SEARCH_DIRECT, count_at_or_below
from lazyrig.mesh.tubes import _distances
from lazyrig.mesh.vec import FEW_ROWS, distances_to, norm_rows


def _offset_kinds(rng: np.random.Generator, k: int) -> list[np.ndarray]:
    """Ascending offsets as the slicers use them: a family's even spacing, the up test's levels
    clustered at both ends, random ones and repeated ones."""
    return [np.arange(0.0025, 1.0, 0.005)[:k], np.sort(rng.random(k)),
            np.sort(np.concatenate([0.1 * rng.random(k // 2), 0.9 + 0.1 * rng.random(k - k // 2)])),
            np.sort(rng.choice(rng.random(3), k))]


@pytest.mark.parametrize("seed", range(4))
def test_count_at_or_below_is_searchsorted(seed):
    """Counts of offsets <= x equal np.searchsorted(side="right"), for values between, below,
    above and exactly on the offsets, and both zeros."""
    rng = np.random.default_rng(seed)
    for k in (1, 2, 3, 17, 200):
        for offsets in _offset_kinds(rng, k):
            x = 1.4 * rng.random(SEARCH_DIRECT + int(rng.integers(0, 5000))) - 0.2
            x[: len(x) // 3] = rng.choice(offsets, len(x) // 3)  # on an offset: counted (side "right")
            x[-2:] = [-0.0, 0.0]
            got, want = count_at_or_below(offsets, x), np.searchsorted(offsets, x, side="right")
            assert got.dtype == want.dtype and np.array_equal(got, want), (k, offsets[:4])


def test_count_at_or_below_leaves_odd_input_to_numpy():
    """Few values, a single offset, one repeated offset and non-finite values: numpy's answer."""
    rng = np.random.default_rng(9)
    x = rng.random(SEARCH_DIRECT + 10)
    x[3], x[5] = np.nan, np.inf
    for offsets in (np.array([0.5]), np.array([0.5, 0.5]), np.linspace(0, 1, 9)):
        for values in (x, x[:10], x[6:]):
            assert np.array_equal(count_at_or_below(offsets, values), np.searchsorted(offsets, values, side="right"))


class _Centres:
    """The one Loops field tubes._distances reads (a weak-referenceable holder, as Loops is)."""

    def __init__(self, centroid: np.ndarray):
        self.centroid = centroid


def test_few_distances_have_norm_rows_bits():
    """Centre distances in Python floats, bit for bit those of norm_rows, and an array beyond FEW_ROWS."""
    rng = np.random.default_rng(3)
    centroid = rng.normal(size=(50, 3)) * 10.0 ** rng.integers(-6, 3, size=(50, 1))
    loops = _Centres(centroid)
    for n in range(1, FEW_ROWS + 3):
        ids = rng.choice(50, n, replace=False)
        p = rng.normal(size=3) * 1e-3
        got = np.asarray(_distances(loops, ids.tolist(), p))
        assert np.array_equal(got.view(np.int64), norm_rows(centroid[ids] - p).view(np.int64))
        assert isinstance(_distances(loops, ids.tolist(), p), list) == (n <= FEW_ROWS)
        assert np.array_equal(np.array(distances_to(centroid[ids], p)).view(np.int64), norm_rows(centroid[ids] - p).view(np.int64))
        assert distances_to(centroid[ids].tolist(), p) == distances_to(centroid[ids], p)


def test_klines_merge_test_remembered_equals_fresh():
    """The merge test's fit and largest distance, remembered per point group, equal a fresh fit's."""
    from lazyrig.mesh import klines

    rng = np.random.default_rng(5)
    pts = np.cumsum(rng.normal(size=(40, 3)), axis=0)
    klines._fit_group.cache_clear()
    klines._fit_dev.cache_clear()
    for _ in range(2):  # the second round is answered from the cache
        seg, dev = klines._fit_dev(np.ascontiguousarray(pts).tobytes())
        fresh = klines._fit_points(pts.copy())
        assert np.array_equal(seg, fresh) and dev == klines._max_dev(pts, fresh)[0]
    lines = klines.fit_klines(pts, k0=4, tol=0.5, max_steps=20)
    assert len(lines.segments) >= 1


@pytest.mark.parametrize("seed", range(3))
def test_components_of_large_cut_graphs_match_scipy(seed):
    """Large cut graphs (paths and cycles: the pointer-doubling path) and large graphs with a node
    of two arcs out (the hooking path): scipy's count and labels."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    from lazyrig.mesh.loopgraph import SMALL_GRAPH, components

    rng = np.random.default_rng(seed)
    n = int(rng.integers(SMALL_GRAPH + 1, 4 * SMALL_GRAPH))
    pieces = np.split(rng.permutation(n), np.sort(rng.choice(np.arange(1, n), 40, replace=False)))
    a = np.concatenate([p[:-1] if k % 2 else np.roll(p, 1) for k, p in enumerate(pieces)])  # odd: paths, even: cycles
    b = np.concatenate([p[1:] if k % 2 else p for k, p in enumerate(pieces)])
    keep = a != b
    for arcs in ((a[keep], b[keep]), (np.append(a[keep], a[0]), np.append(b[keep], pieces[1][0]))):
        count, label = components(*arcs, n)
        ref_count, ref_label = connected_components(coo_matrix((np.ones(len(arcs[0])), arcs), shape=(n, n)), directed=False)
        assert count == ref_count > 20 and np.array_equal(label, ref_label)


def test_running_median_of_a_sorted_path_is_vec_median():
    """The torso's axis: the median of the path's x kept sorted as it grows, vec.median's bits."""
    import bisect

    from lazyrig.mesh.tubes import _sorted_median
    from lazyrig.mesh.vec import median

    rng = np.random.default_rng(11)
    values = (rng.normal(size=300) * 10.0 ** rng.integers(-8, 2, size=300)).tolist()
    xs: list = []
    for i, x in enumerate(values):
        bisect.insort(xs, x)
        assert np.float64(_sorted_median(xs)).view(np.int64) == np.float64(median(np.array(values[: i + 1]))).view(np.int64)


def test_cut_order_is_loop_orders_lexsort():
    """contours.cut_order (a stable sort along the in-plane axis) orders one plane's loops as
    _loop_order's lexsort with a constant plane key does: ties, signed zeros and NaN included."""
    from lazyrig.mesh.contours import cut_order, in_plane_axis
    from lazyrig.mesh.inloop import AXIS_SWITCH_COS
    from lazyrig.mesh.vec import cross_rows

    rng = np.random.default_rng(11)
    for trial in range(400):
        normal = rng.normal(size=3)
        normal /= np.linalg.norm(normal)
        if trial % 4 == 0:
            normal = np.eye(3)[trial % 3]
        e = np.array([[1.0, 0.0, 0.0] if abs(normal[0]) < AXIS_SWITCH_COS else [0.0, 1.0, 0.0]])
        assert in_plane_axis(normal).tobytes() == cross_rows(normal[None], e)[0].tobytes()
        n = int(rng.integers(2, 12))
        cent = np.round(rng.normal(size=(n, 3)) * 2.0) / 2.0 if trial % 2 else rng.normal(size=(n, 3))
        if trial % 7 == 0:
            cent[rng.integers(0, n)] = np.nan
        expected = np.lexsort((cent @ in_plane_axis(normal), np.zeros(n, dtype=np.int64)))
        assert np.array_equal(cut_order(normal, cent), expected)


def test_face_areas_and_centres_are_the_two_helpers():
    """vec.face_areas_and_centres (one gather of the corners) gives face_areas' and face_centres' bits."""
    from lazyrig.mesh.vec import face_areas, face_areas_and_centres, face_centres

    rng = np.random.default_rng(12)
    v = rng.normal(size=(400, 3)) * 10.0 ** rng.integers(-3, 3, size=(400, 1))
    f = rng.integers(0, 400, size=(1000, 3))
    areas, centres = face_areas_and_centres(v, f)
    assert areas.tobytes() == face_areas(v, f).tobytes() and centres.tobytes() == face_centres(v, f).tobytes()


def test_horizontal_reach_has_norm_rows_bits():
    """assembly.horizontal_reach: norm_rows((centres - point)[:, [0, 2]]) bit for bit."""
    from lazyrig.mesh.assembly import horizontal_reach

    rng = np.random.default_rng(8)
    centres = rng.normal(size=(5000, 3)) * 10.0 ** rng.integers(-5, 2, size=(5000, 1))
    for point in (rng.normal(size=3), np.zeros(3), centres[17]):
        want = norm_rows((centres - point)[:, [0, 2]])
        got = horizontal_reach(centres, point)
        assert got.dtype == want.dtype and got.tobytes() == want.tobytes()
