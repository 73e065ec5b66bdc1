"""Re-cuts made several at once (lazyrig.mesh.recut) give every cut the loops, bit for bit, of
cutting it on its own; the lockstep generators keep the sequential order of results, stored
contours and exceptions."""
from __future__ import annotations

import numpy as np
import pymeshlab
import pytest

from conftest import shared_path
from test_mesh_recut import assert_same_loops
from lazyrig.mesh.io import read_working_mesh
from lazyrig.mesh.recut import Mesh, cut_at, cut_many, outcomes, run, side_by_side
from lazyrig.mesh.refusal import Refusal
from lazyrig.mesh.store import ContourStore


def holed_torus():
    """A torus lying in the XY plane with a few faces removed (open loops get bridged)."""
    ms = pymeshlab.MeshSet()
    ms.create_torus(hradius=3.0, vradius=1.0, hsubdiv=48, vsubdiv=24)
    m = ms.current_mesh()
    v, f = np.array(m.vertex_matrix()), np.array(m.face_matrix(), dtype=np.int64)
    return v, f[np.arange(len(f)) % 37 != 5]


def requests(v, rng, count, ball):
    """Random (point, normal, ball) cuts through the mesh's box; normals not unit length."""
    lo, hi = v.min(axis=0), v.max(axis=0)
    return [(lo + rng.random(3) * (hi - lo), rng.normal(size=3), ball * (0.5 + rng.random())) for _ in range(count)]


@pytest.mark.parametrize("order", ["F", "C"])  # pymeshlab's own column-major rows, and C rows (the pipeline's)
@pytest.mark.parametrize("seed", range(4))
def test_batched_cuts_equal_single_cuts_on_a_holed_torus(seed, order):
    v, f = holed_torus()
    v = np.asarray(v, order=order)
    mesh = Mesh.build(v, f)
    rng = np.random.default_rng(seed)
    reqs = requests(v, rng, 14, 3.0)
    reqs.append((np.array([50.0, 0.0, 0.0]), np.array([1.0, 0.0, 0.0]), 1.0))  # misses the mesh: no loops
    batch = cut_many(mesh, reqs)
    single = [cut_at(mesh, *r) for r in reqs]
    assert sum(x.n for x in single) > 8 and any(x.n >= 2 for x in single) and any(x.n == 0 for x in single)
    assert any((~x.closed).any() for x in single)  # some loop crossed a hole
    for got, ref in zip(batch, single):
        assert_same_loops(got, ref)


def test_batched_cuts_equal_single_cuts_on_a_body():
    body = read_working_mesh(shared_path("meshes", "makehuman_base", "mesh.obj"))
    v = (body.vertices - body.vertices.min(axis=0)) / np.ptp(body.vertices[:, 1])
    mesh = Mesh.build(v, body.faces)
    rng = np.random.default_rng(7)
    for _ in range(5):
        reqs = requests(v, rng, 8, 0.1)
        for got, ref in zip(cut_many(mesh, reqs), [cut_at(mesh, *r) for r in reqs]):
            assert_same_loops(got, ref)


def _asker(tag: str, steps: int, fail_at: int | None = None):
    """A cutting generator asking `steps` times for one cut (or two); fails at step `fail_at`."""
    got = []
    for k in range(steps):
        if k == fail_at:
            raise Refusal(tag)
        loops = yield [(np.zeros(3), np.array([0.0, 0.0, 1.0]), 1.0)] * (1 + k % 2)
        got.append(len(loops))
    return tag, got


def test_side_by_side_keeps_the_order_of_values_and_of_exceptions():
    v, f = holed_torus()
    mesh = Mesh.build(v, f)
    assert run(mesh, side_by_side([_asker("a", 3), _asker("b", 5)])) == [("a", [1, 2, 1]), ("b", [1, 2, 1, 2, 1])]
    # The later generator fails first, the earlier one later: the earlier one's exception wins,
    # as running them one after the other would raise it first.
    with pytest.raises(Refusal, match="first"):
        run(mesh, side_by_side([_asker("first", 6, fail_at=4), _asker("second", 6, fail_at=1)]))
    states = run(mesh, outcomes([_asker("ok", 2), _asker("bad", 3, fail_at=0)]))
    assert states[0] == ("done", ("ok", [1, 2])) and states[1][0] == "error"


def test_store_extend_equals_adding_in_order():
    v, f = holed_torus()
    mesh = Mesh.build(v, f)
    loops = [cut_at(mesh, *r) for r in requests(v, np.random.default_rng(2), 6, 2.0)]
    loops = [x for x in loops if x.n][:4]
    one = ContourStore()
    for x in loops:
        one.add_loops(x, 2)
    parts = ContourStore(), ContourStore()
    for i, x in enumerate(loops):
        parts[i >= 2].add_loops(x, 2)
    joined = ContourStore()
    assert joined.extend(parts[0]) == 0 and joined.extend(parts[1]) == parts[0].count
    a, b = one.to_contours(), joined.to_contours()
    for k in a.__dict__:
        assert np.array_equal(a.__dict__[k], b.__dict__[k]), k


@pytest.mark.parametrize("top", [50, 1 << 40, 1 << 60])
def test_packed_key_sort_sorts_like_argsort(top):
    from lazyrig.mesh.contours import _sorted_keys

    keys = np.random.default_rng(top % 97).integers(0, top, 20000)
    keys[::7] = keys[3]  # many equal keys
    perm, ordered = _sorted_keys(keys)
    assert np.array_equal(ordered, np.sort(keys)) and np.array_equal(keys[perm], ordered)
    assert np.array_equal(np.sort(perm), np.arange(len(keys)))


@pytest.mark.parametrize("groups", [3, 500, 70000])
def test_group_order_is_the_stable_argsort(groups):
    from lazyrig.mesh.contours import group_order

    label = np.random.default_rng(groups).integers(0, groups, 30000)
    assert np.array_equal(group_order(label, groups), np.argsort(label, kind="stable"))


def test_loops_holding_at_once_equals_loop_by_loop():
    from lazyrig.mesh.contours import join_loops
    from lazyrig.mesh.inloop import loops_holding, point_in_loop
    from lazyrig.mesh.slicing import slice_planes

    v, f = holed_torus()
    loops = join_loops(slice_planes(v, f, [0.0, 0.0, 1.0], np.linspace(-0.9, 0.9, 7)), gap_tol=0.05)
    assert not loops.sealed.all()  # open loops take the distance test
    rng = np.random.default_rng(9)
    held_any = 0
    for _ in range(300):
        ids = rng.choice(loops.n, size=int(rng.integers(2, 6)), replace=False)
        p = rng.uniform(-4.0, 4.0, 3)
        ref = [c for c in ids if point_in_loop(loops, int(c), p)]
        assert loops_holding(loops, ids, p) == [int(c) for c in ref]
        held_any += bool(ref)
    assert held_any > 20


def test_mirror_plane_reusing_the_last_pairing_equals_a_fresh_query(monkeypatch):
    import lazyrig.mesh.symmetry as symmetry

    body = read_working_mesh(shared_path("meshes", "makehuman_base", "mesh.obj"))
    v = (body.vertices - body.vertices.min(axis=0)) / np.ptp(body.vertices[:, 1])
    limbs = {"left_arm": v[v[:, 0] > 0.8][:50], "right_arm": v[v[:, 0] < 0.2][:50], "left_leg": v[v[:, 1] < 0.3][:40],
             "right_leg": v[v[:, 1] < 0.3][40:80]}
    calls = []
    real = symmetry._off_mirror
    monkeypatch.setattr(symmetry, "_off_mirror", lambda v, f, cross, tree, points, edge, known, rows: calls.append(
        known is not None and np.array_equal(points[:: known[0]], known[1])) or real(v, f, cross, tree, points, edge, known, rows))
    got = symmetry.find_mirror_plane(v, body.faces, limbs)
    # the reference: every vertex asked afresh (not only the sample and the limbs' vertices) and measured
    monkeypatch.setattr(symmetry, "_off_mirror", lambda v, f, cross, tree, points, edge, known, rows: symmetry.surface_distance(
        v, symmetry._vertex_normals(v, f, cross), tree, points, edge) > symmetry.TOL.off_mirror)
    ref = symmetry.find_mirror_plane(v, body.faces, limbs)
    assert calls == [True]  # the plane stayed: the sample's pairing was reused
    assert np.array_equal(got.normal, ref.normal) and got.offset == ref.offset
    assert got.residual == ref.residual and got.limbs == ref.limbs and got.limbs


def test_mirror_plane_and_heights_from_the_meshs_shared_face_products_equal_their_own():
    from lazyrig.mesh import symmetry
    from lazyrig.mesh.skeleton import body_heights
    from lazyrig.mesh.vec import face_areas, norm_rows

    body = read_working_mesh(shared_path("meshes", "scan_dancing_girl", "mesh.obj"))  # not mirror-symmetric
    v = (body.vertices - body.vertices.min(axis=0)) / np.ptp(body.vertices[:, 1])
    v = v - np.array([np.median(v[:, 0]), 0.0, 0.0])
    mesh = Mesh.build(v, body.faces)
    limbs = {"left_arm": v[v[:, 0] > 0.3][:50], "right_arm": v[v[:, 0] < -0.3][:50], "left_leg": v[v[:, 1] < 0.3][:40],
             "right_leg": v[v[:, 1] < 0.3][40:80]}
    got = symmetry.find_mirror_plane(v, body.faces, limbs, tree=mesh.vtree, corners=mesh.corners, cross=mesh.face_cross())
    ref = symmetry.find_mirror_plane(v, body.faces, limbs)
    assert 0.0 < ref.residual < 1.0
    assert np.array_equal(got.normal, ref.normal) and got.offset == ref.offset
    assert got.residual == ref.residual and got.limbs == ref.limbs
    assert np.array_equal(symmetry._vertex_normals(v, body.faces, mesh.face_cross()), symmetry._vertex_normals(v, body.faces))
    areas = 0.5 * norm_rows(mesh.face_cross())  # as build_skeleton passes them
    assert np.array_equal(areas, face_areas(v, body.faces))
    shoulders = {1: np.array([0.1, 0.8, 0.0]), -1: np.array([-0.1, 0.82, 0.0])}
    assert body_heights(v, body.faces, 0.45, shoulders, mesh.centres, areas) == body_heights(v, body.faces, 0.45, shoulders)


def test_query_with_known_rows_equals_a_full_query():
    from scipy.spatial import cKDTree

    from lazyrig.mesh.symmetry import _query

    rng = np.random.default_rng(4)
    v = rng.random((3000, 3))
    tree = cKDTree(v)
    points = rng.random((1000, 3))
    known = (3, points[::3].copy(), tree.query(points[::3]))
    for (a, b) in zip(_query(tree, points, known), tree.query(points)):
        assert a.dtype == b.dtype and np.array_equal(a, b)
    other = (3, points[::3] + 1e-9, known[2])  # other points: not reused
    assert np.array_equal(_query(tree, points, other)[0], tree.query(points)[0])
    rows = rng.random(1000) < 0.4
    rows[::3] = True
    for k in (known, other):  # only the rows asked: their answers, (inf, 0) elsewhere
        d, i = _query(tree, points, k, rows)
        ref_d, ref_i = tree.query(points)
        assert np.array_equal(d[rows], ref_d[rows]) and np.array_equal(i[rows], ref_i[rows]) and i.dtype == ref_i.dtype
        assert np.isinf(d[~rows]).all() and (i[~rows] == 0).all()


def _follow_reference(loops, prev, ids, reach, prefer_large=False, centre=None):
    """tubes.follow as it was: the containment test on every loop of the level."""
    from lazyrig.mesh.inloop import loops_holding
    from lazyrig.mesh.thresholds import MESH_THRESHOLDS as TOL
    from lazyrig.mesh.vec import norm, norm_rows

    if len(ids) == 0:
        return None
    p = loops.centroid[prev] if centre is None else centre
    inside = loops_holding(loops, ids, p)
    if inside:
        best = min(inside, key=lambda c: norm(loops.centroid[c] - p))
        if norm(loops.centroid[best] - p) <= TOL.contain_reach * reach:
            return int(best)
    d = norm_rows(loops.centroid[ids] - p)
    if prefer_large:
        rel = np.where(d <= reach, d / (loops.radius[ids] + loops.radius[prev] + 1e-9), np.inf)
        i = int(np.argmin(rel))
        return int(ids[i]) if np.isfinite(rel[i]) else None
    i = int(np.argmin(d))
    return int(ids[i]) if d[i] <= reach else None


def test_follow_tests_containment_only_near_and_finds_the_same_loop():
    from lazyrig.mesh.contours import join_loops
    from lazyrig.mesh.slicing import slice_planes
    from lazyrig.mesh.tubes import follow, level_index

    v, f = holed_torus()
    offsets = np.linspace(-3.9, 3.9, 40)
    loops = join_loops(slice_planes(v, f, [1.0, 0.0, 0.0], offsets), gap_tol=0.05)
    levels = level_index(loops, len(offsets))
    rng = np.random.default_rng(12)
    found = 0
    for _ in range(400):
        k = int(rng.integers(1, len(offsets)))
        prev = int(rng.integers(0, loops.n))
        reach = float(rng.uniform(0.05, 3.0))
        centre = rng.uniform(-4, 4, 3) if rng.random() < 0.5 else None
        large = bool(rng.random() < 0.5)
        got = follow(loops, prev, levels[k], reach, large, centre)
        assert got == _follow_reference(loops, prev, levels[k], reach, large, centre)
        found += got is not None
    assert found > 50


@pytest.mark.parametrize("collide", [False, True])
def test_duplicate_vertices_grouped_by_hash_as_by_lexsort(monkeypatch, collide):
    import lazyrig.mesh.obj_plain as obj_plain
    import lazyrig.row_hash as row_hash

    rng = np.random.default_rng(int(collide))
    v = rng.integers(-3, 4, (3000, 3)).astype(np.float64) * 0.5  # many equal positions
    v[rng.random(3000) < 0.1, 0] = -0.0  # signed zeros equal +0
    faces = rng.integers(0, len(v), (6000, 3))
    if collide:  # every row one hash: the lexsort path
        monkeypatch.setattr(row_hash, "_MIX", np.zeros(3, dtype=np.int64))
    _, got = obj_plain._merge_duplicate_vertices(v, faces)
    key = v + 0.0
    order = np.lexsort(key.T[::-1])
    ranked = key[order]
    new_group = np.concatenate([[True], (ranked[1:] != ranked[:-1]).any(axis=1)])
    target = np.empty(len(v), dtype=np.int64)
    target[order] = order[np.flatnonzero(new_group)][np.cumsum(new_group) - 1]
    ref = target[faces]
    ref = ref[(ref[:, 0] != ref[:, 1]) & (ref[:, 1] != ref[:, 2]) & (ref[:, 0] != ref[:, 2])]
    assert np.array_equal(got, ref) and len(got) < len(faces)


def test_one_loop_section_measure_equals_np_average():
    from types import SimpleNamespace

    from lazyrig.mesh.march import _measure

    rng = np.random.default_rng(21)
    for _ in range(500):
        n = 4
        loops = SimpleNamespace(centroid=rng.normal(size=(n, 3)) * 10.0 ** rng.integers(-3, 2), radius=rng.random(n),
                                perimeter=np.where(rng.random(n) < 0.2, 0.0, rng.random(n) * 3))
        loops.centroid[0, 1] = -0.0
        i, j = int(rng.integers(0, n)), int(rng.integers(0, n))
        c, r = _measure(loops, i, [j])
        w = loops.perimeter[[j]]
        c_ref = np.average(loops.centroid[[j]], axis=0, weights=w) if w.sum() > 0 else loops.centroid[i]
        r_ref = float(np.average(loops.radius[[j]], weights=w)) if w.sum() > 0 else float(loops.radius[i])
        assert np.array_equal(c, c_ref) and np.array_equal(np.signbit(c), np.signbit(c_ref)) and r == r_ref


def test_row_norms_of_two_columns_equal_numpys():
    from lazyrig.mesh.vec import norm_rows

    rng = np.random.default_rng(3)
    for scale in (1e-6, 1.0, 1e5):
        x = rng.normal(size=(20000, 3)) * scale
        x[::5, 0] = -0.0
        assert np.array_equal(norm_rows(x[:, [0, 2]]), np.linalg.norm(x[:, [0, 2]], axis=1))
        assert np.array_equal(norm_rows(x[:, :2]), np.linalg.norm(x[:, :2], axis=1))


def test_duplicate_faces_found_as_by_sorting_rows():
    from lazyrig.mesh.obj_plain import _has_duplicate_faces

    rng = np.random.default_rng(8)
    for _ in range(200):
        n = int(rng.integers(3, 60))
        faces = np.array([rng.choice(n, 3, replace=False) for _ in range(int(rng.integers(1, 40)))])
        ref = len(np.unique(np.sort(faces, axis=1), axis=0)) != len(faces)
        assert _has_duplicate_faces(faces, n) == ref
        twin = np.vstack([faces, faces[-1][::-1]])  # the same face, the other way round
        assert _has_duplicate_faces(twin, n)


def test_lloyd_stopping_at_a_fixed_point_fits_the_same_klines(monkeypatch):
    import lazyrig.mesh.klines as klines
    from lazyrig.mesh.thresholds import MESH_THRESHOLDS as TOL

    def every_round(p, segs, min_points):
        """_lloyd as it was: every round run."""
        n = len(p)
        for _ in range(TOL.kline_lloyd_rounds):
            labels = np.argmin(klines.segment_distance(p, segs), axis=1)
            keep = [i for i in range(len(segs)) if (labels == i).sum() >= min(min_points, n)]
            segs = np.stack([klines._fit(p[labels == i]) for i in keep]) if keep else klines._fit(p)[None]
        return segs, np.argmin(klines.segment_distance(p, segs), axis=1)

    rng = np.random.default_rng(30)
    chains = []
    for _ in range(40):  # bent polylines with noise, as limb candidates are
        turns = np.cumsum(rng.normal(size=(int(rng.integers(2, 5)), 3)), axis=0)
        t = np.linspace(0, 1, int(rng.integers(12, 70)))[:, None]
        idx = np.minimum((t[:, 0] * (len(turns) - 1)).astype(int), len(turns) - 2)
        frac = t[:, 0] * (len(turns) - 1) - idx
        chains.append(turns[idx] + frac[:, None] * (turns[idx + 1] - turns[idx]) + rng.normal(scale=0.01, size=(len(t), 3)))
    fast = [klines.fit_klines(c, k0=max(1, len(c) // 8), tol=0.03, max_steps=20) for c in chains]
    monkeypatch.setattr(klines, "_lloyd", every_round)
    ref = [klines.fit_klines(c, k0=max(1, len(c) // 8), tol=0.03, max_steps=20) for c in chains]
    for a, b in zip(fast, ref):
        assert np.array_equal(a.segments, b.segments) and np.array_equal(a.labels, b.labels)
        assert a.error == b.error and a.steps == b.steps
    assert len({len(a.segments) for a in fast}) > 1


def test_level_index_lists_each_planes_outer_loops():
    from lazyrig.mesh.contours import join_loops
    from lazyrig.mesh.slicing import slice_planes
    from lazyrig.mesh.tubes import level_index

    v, f = holed_torus()
    offsets = np.linspace(-5.0, 5.0, 41)  # the outer planes miss the torus: levels without loops
    loops = join_loops(slice_planes(v, f, [1.0, 0.0, 0.0], offsets), gap_tol=0.05)
    loops.__dict__["outer"] = np.arange(loops.n) % 3 != 1  # some loops nested (dropped), as outer_mask may mark them
    starts = loops.plane.searchsorted(np.arange(len(offsets) + 1))
    ref = [np.arange(starts[k], starts[k + 1])[loops.outer[starts[k] : starts[k + 1]]] for k in range(len(offsets))]
    got = level_index(loops, len(offsets))
    assert len(got) == len(ref) and any(len(r) == 0 for r in ref) and any(len(r) >= 2 for r in ref)
    assert all(g.dtype == r.dtype and np.array_equal(g, r) for g, r in zip(got, ref))


def test_a_batch_of_one_loop_cuts_skips_the_regrouping_and_equals_single_cuts(monkeypatch):
    import lazyrig.mesh.contours as contours
    from test_mesh_recut import torus

    v, f = torus()  # closed: no bridge
    mesh = Mesh.build(v, f)
    angles = np.linspace(0.0, 2 * np.pi, 9)[:-1] + 0.1
    reqs = [(3.0 * np.array([np.cos(a), np.sin(a), 0.0]), np.array([-np.sin(a), np.cos(a), 0.0]), 1.5) for a in angles]
    single = [cut_at(mesh, *r) for r in reqs]
    assert all(x.n == 1 for x in single)  # each plane across the tube: one loop
    calls = []
    real = contours.group_order
    monkeypatch.setattr(contours, "group_order", lambda *a: calls.append(1) or real(*a))
    batch = cut_many(mesh, reqs)
    for got, ref in zip(batch, single):
        assert_same_loops(got, ref)
    assert all(x.closed.all() for x in single) and not calls  # no bridge: the segments are grouped by loop already
    mixed = cut_many(mesh, reqs[:3] + [(np.zeros(3), np.array([0.0, 0.0, 1.0]), 4.0)])  # one cut with two loops
    for got, ref in zip(mixed, [cut_at(mesh, *r) for r in reqs[:3]] + [cut_at(mesh, np.zeros(3), np.array([0.0, 0.0, 1.0]), 4.0)]):
        assert_same_loops(got, ref)
    assert mixed[-1].n == 2
