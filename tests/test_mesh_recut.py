"""The fast re-cut path gives the same loops, bit for bit, as the general one it replaces:
the one-plane slicer vs slice_planes, numpy components vs scipy's csgraph, gap pairs vs a k-d
tree, the batched crossing test vs the single one, cached k-line fits vs fresh ones, and the
mirror plane's bincount normals vs np.add.at."""
from __future__ import annotations

import numpy as np
import pymeshlab
import pytest
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

import lazyrig.mesh.contours as contours
import lazyrig.mesh.inloop as inloop
import lazyrig.mesh.klines as klines
from conftest import shared_path
from lazyrig.mesh.contours import join_loops, point_in_loop
from lazyrig.mesh.inloop import points_in_loops
from lazyrig.mesh.io import read_working_mesh
from lazyrig.mesh.loopgraph import components, gap_pairs
from lazyrig.mesh.recut import Mesh, cut_at
from lazyrig.mesh.slicing import slice_one_plane, slice_planes
from lazyrig.mesh.symmetry import _vertex_normals
from lazyrig.mesh.thresholds import MESH_THRESHOLDS as TOL
from lazyrig.mesh.vec import average, median, norm, norm_rows


def torus():
    """A torus lying in the XY plane (axis Z): planes across X cut it into one or two loops."""
    ms = pymeshlab.MeshSet()
    ms.create_torus(hradius=3.0, vradius=1.0, hsubdiv=48, vsubdiv=24)
    m = ms.current_mesh()
    return np.array(m.vertex_matrix()), np.array(m.face_matrix(), dtype=np.int64)


def body():
    """The shared makehuman body (skips when the shared data is absent)."""
    path = shared_path("meshes", "makehuman_base", "mesh.obj")
    return read_working_mesh(path)


def scipy_components(a, b, n):
    """The reference: scipy's undirected connected components."""
    return connected_components(coo_matrix((np.ones(len(a)), (a, b)), shape=(n, n)), directed=False)


def assert_same_loops(x, y):
    """Every array of two Loops identical (values, dtypes, shapes)."""
    for k, xa in x.__dict__.items():
        ya = y.__dict__[k]
        if xa is None or ya is None:
            assert xa is None and ya is None, k
            continue
        xa, ya = np.asarray(xa), np.asarray(ya)
        assert xa.dtype == ya.dtype and xa.shape == ya.shape and np.array_equal(xa, ya), k


def random_planes(v, rng, count):
    """Random (point, unit normal) planes through the mesh's box."""
    lo, hi = v.min(axis=0), v.max(axis=0)
    for _ in range(count):
        n = rng.normal(size=3)
        yield lo + rng.random(3) * (hi - lo), n / np.linalg.norm(n)


@pytest.mark.parametrize("seed", range(5))
def test_components_match_scipy_on_random_graphs(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 400))
    m = int(rng.integers(0, 2 * n))
    a, b = rng.integers(0, n, m), rng.integers(0, n, m)
    count, label = components(a, b, n)
    ref_count, ref_label = scipy_components(a, b, n)
    assert count == ref_count
    assert np.array_equal(label, ref_label)


def test_components_match_scipy_on_cut_graphs():
    v, f = torus()
    seg = slice_planes(v, f, [1.0, 0.0, 0.0], np.linspace(-3.9, 3.9, 40))
    start, end, n = contours._nodes(seg, None)
    count, label = components(start, end, n)
    ref_count, ref_label = scipy_components(start, end, n)
    assert count == ref_count and count > 40  # two loops on the middle planes
    assert np.array_equal(label, ref_label)


def test_gap_pairs_match_a_kd_tree():
    rng = np.random.default_rng(7)
    ends, starts = rng.random((300, 3)), rng.random((250, 3))
    got = gap_pairs(ends, starts, 0.08)
    hits = cKDTree(starts).query_ball_point(ends, r=0.08)
    ref = np.array([(i, j) for i, js in enumerate(hits) for j in sorted(js)], dtype=np.int64).reshape(-1, 2)
    assert len(ref) > 100
    assert np.array_equal(got, ref)


def test_one_plane_slicer_matches_slice_planes():
    v, f = torus()
    rng = np.random.default_rng(3)
    checked = 0
    for point, normal in random_planes(v, rng, 30):
        subset = rng.permutation(len(f))[: len(f) // 2]  # unsorted, as a ball query returns
        a = slice_one_plane(v, f, normal, float(point @ normal), subset)
        b = slice_planes(v, f, normal, [float(point @ normal)], face_subset=subset)
        for k, xa in a.__dict__.items():
            assert np.array_equal(np.asarray(xa), np.asarray(b.__dict__[k])), k
        checked += a.n > 0
    assert checked > 10


def test_join_loops_same_as_with_scipy_components(monkeypatch):
    v, f = torus()
    offsets = np.linspace(-3.9, 3.9, 25)
    seg = slice_planes(v, f, [1.0, 0.0, 0.0], offsets, face_subset=np.flatnonzero(v[f].mean(axis=1)[:, 1] < 2.0))
    fast = join_loops(seg, gap_tol=0.3)
    monkeypatch.setattr(contours, "components", scipy_components)
    ref = join_loops(seg, gap_tol=0.3)
    assert fast.n > 25 and not fast.closed.all()  # open loops were bridged or left open
    assert_same_loops(fast, ref)


def test_batched_crossing_test_matches_the_single_one():
    v, f = torus()
    loops = join_loops(slice_planes(v, f, [0.0, 0.0, 1.0], np.linspace(-0.9, 0.9, 7)), gap_tol=0.1)
    rng = np.random.default_rng(5)
    ids = rng.integers(0, loops.n, 200)
    points = rng.uniform(-4.0, 4.0, (200, 3))
    got = points_in_loops(loops, ids, points)
    ref = np.array([point_in_loop(loops, int(c), p) for c, p in zip(ids, points)])
    assert 20 < ref.sum() < 180
    assert np.array_equal(got, ref)


def test_recuts_on_a_body_match_the_general_path():
    mesh = body()
    m = Mesh.build(mesh.vertices, mesh.faces)
    rng = np.random.default_rng(11)
    for point, normal in random_planes(mesh.vertices, rng, 25):
        ids = np.asarray(m.tree.query_ball_point(point, 0.15 * np.ptp(mesh.vertices[:, 1]) + m.face_reach), dtype=np.int64)
        seg = slice_planes(m.v, m.f, normal, [float(point @ normal)], face_subset=ids)
        ref = join_loops(seg, gap_tol=TOL.gap_tol * TOL.cut_gap_share)
        assert_same_loops(cut_at(m, point, normal, 0.15 * np.ptp(mesh.vertices[:, 1])), ref)


def test_cached_kline_fits_equal_fresh_fits(monkeypatch):
    rng = np.random.default_rng(2)
    t = np.linspace(0.0, 1.0, 60)
    pts = np.column_stack([t, np.abs(t - 0.5), 0.1 * t]) + rng.normal(scale=0.01, size=(60, 3))
    cached = klines.fit_klines(pts, k0=6, tol=0.02, max_steps=8)
    monkeypatch.setattr(klines, "_fit", klines._fit_points)
    fresh = klines.fit_klines(pts, k0=6, tol=0.02, max_steps=8)
    assert len(cached.segments) >= 2
    assert np.array_equal(cached.segments, fresh.segments) and cached.error == fresh.error


def test_mirror_normals_equal_add_at():
    v, f = torus()
    fn = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    n = np.zeros_like(v)
    for k in range(3):
        np.add.at(n, f[:, k], fn)
    ref = n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
    assert np.array_equal(_vertex_normals(v, f), ref)


def test_small_array_helpers_give_numpys_bits():
    rng = np.random.default_rng(4)
    for n in range(1, 40):
        x = rng.normal(size=(n, 3)) * 10.0 ** rng.integers(-3, 4)
        assert np.array_equal(norm_rows(x), np.linalg.norm(x, axis=1))
        assert norm(x[0] - x[-1]) == np.linalg.norm(x[0] - x[-1])
        assert norm(x[:, 1]) == np.linalg.norm(x[:, 1])  # a strided column
        assert median(list(x[:, 0])) == np.median(list(x[:, 0]))
        assert np.array_equal(median(x, axis=0), np.median(x, axis=0))
        w = rng.random(n) + (n % 3 == 0) * 100.0
        assert average(x[:, 2], w) == np.average(x[:, 2], weights=w)
        assert np.array_equal(average(x, w, axis=0), np.average(x, axis=0, weights=w))


def test_outer_mask_pair_by_pair_equals_all_pairs():
    v, f = torus()
    loops = join_loops(slice_planes(v, f, [1.0, 0.0, 0.0], np.linspace(-3.5, 3.5, 9)), gap_tol=0.1)
    ms = pymeshlab.MeshSet()
    ms.create_sphere(radius=1.0, subdiv=3)
    sv, sf = np.array(ms.current_mesh().vertex_matrix()), np.array(ms.current_mesh().face_matrix(), dtype=np.int64)
    shells = np.vstack([sv, 0.5 * sv, 0.3 * sv + [0.0, 0.6, 0.0]])  # a ball, one inside it, one overlapping
    nested = join_loops(slice_planes(shells, np.vstack([sf, sf + len(sv), sf + 2 * len(sv)]), [1.0, 0.0, 0.0], [0.1]))
    for lp in (loops, nested):
        assert lp.n > inloop.FEW_LOOPS or lp is nested
        few = inloop._outer_mask_few(lp, np.ones(lp.n, dtype=bool))
        many = inloop.outer_mask(lp) if lp.n > inloop.FEW_LOOPS else None
        assert many is None or np.array_equal(few, many)
        assert np.array_equal(few, lp.outer)
    assert nested.n == 3 and nested.outer.sum() == 1  # the inner shells' sections are nested


def test_batched_crossing_test_matches_the_single_one_on_open_loops():
    from test_recut_batch import holed_torus

    v, f = holed_torus()
    loops = join_loops(slice_planes(v, f, [1.0, 0.0, 0.0], np.linspace(-3.5, 3.5, 23)))  # no bridging: open curves stay open
    assert not loops.sealed.all() and loops.sealed.any()
    rng = np.random.default_rng(6)
    ids = rng.integers(0, loops.n, 300)
    points = loops.centroid[ids] + rng.normal(scale=0.6, size=(300, 3)) * loops.radius[ids][:, None]
    got = points_in_loops(loops, ids, points)
    ref = np.array([point_in_loop(loops, int(c), p) for c, p in zip(ids, points)])
    assert 0 < ref[~loops.sealed[ids]].sum() < (~loops.sealed[ids]).sum()  # open curves both holding and not
    assert np.array_equal(got, ref)
