"""The inside test's bins and answers: the same as the plain construction (every triangle's
bounding-box cells, a stable sort by cell) and as testing every triangle against every ray."""
from __future__ import annotations

import numpy as np

from lazyrig.mesh import inside as ins


def _sphere(n_lat: int = 14, n_lon: int = 22) -> tuple[np.ndarray, np.ndarray]:
    """A closed UV sphere of radius 1 (vertices, faces)."""
    lat = np.linspace(0, np.pi, n_lat + 1)[1:-1]
    lon = np.linspace(0, 2 * np.pi, n_lon, endpoint=False)
    ring = np.stack([np.outer(np.sin(lat), np.cos(lon)), np.repeat(np.cos(lat)[:, None], n_lon, 1),
                     np.outer(np.sin(lat), np.sin(lon))], axis=-1).reshape(-1, 3)
    v = np.vstack([[0, 1, 0], ring, [0, -1, 0]])
    faces = []
    idx = lambda i, j: 1 + i * n_lon + j % n_lon  # noqa: E731
    for j in range(n_lon):
        faces.append([0, idx(0, j + 1), idx(0, j)])
        faces.append([len(v) - 1, idx(n_lat - 2, j), idx(n_lat - 2, j + 1)])
    for i in range(n_lat - 2):
        for j in range(n_lon):
            faces += [[idx(i, j), idx(i, j + 1), idx(i + 1, j)], [idx(i + 1, j), idx(i, j + 1), idx(i + 1, j + 1)]]
    return v, np.array(faces)


def _plain_grid(tri: np.ndarray, axis: int) -> tuple[np.ndarray, np.ndarray]:
    """(triangle ids by cell, cell starts) the straightforward way: row minima, a stable sort of
    64-bit cell ids, starts by binary search."""
    u, v = ins.AXIS_PLANES[axis]
    tu, tv = tri[:, :, u], tri[:, :, v]
    lo = np.array([tu.min(), tv.min()])
    cell = np.maximum((np.array([tu.max(), tv.max()]) - lo) / ins.GRID, 1e-12)

    def index(x, k):
        return np.clip(((x - lo[k]) / cell[k]).astype(np.int64), 0, ins.GRID - 1)

    iu0, iu1, iv0, iv1 = index(tu.min(axis=1), 0), index(tu.max(axis=1), 0), index(tv.min(axis=1), 1), index(tv.max(axis=1), 1)
    ids, cells = [], []
    for t in range(len(tri)):
        for cu in range(iu0[t], iu1[t] + 1):
            for cv in range(iv0[t], iv1[t] + 1):
                ids.append(t)
                cells.append(cu * ins.GRID + cv)
    cells = np.array(cells, dtype=np.int64)
    order = np.argsort(cells, kind="stable")
    return np.array(ids)[order], np.searchsorted(cells[order], np.arange(ins.GRID * ins.GRID + 1))


def test_bins_are_the_plain_constructions():
    rng = np.random.default_rng(4)
    v, f = _sphere()
    soup = rng.normal(size=(300, 3, 3)) * rng.uniform(0.01, 0.5, size=(300, 1, 1)) + rng.normal(size=(300, 1, 3))
    for tri in (v[f], soup):
        tester = ins.InsideTester(tri.reshape(-1, 3), np.arange(3 * len(tri)).reshape(-1, 3))
        for axis in range(3):
            ids, ptr = _plain_grid(tri, axis)
            for grid in (ins._AxisGrid(tri, axis), tester.grids[axis]):  # the tester's from its rows of lows and highs
                assert np.array_equal(grid.tri_ids, ids) and np.array_equal(grid.ptr, ptr)


def _plain_inside(tri: np.ndarray, jitter: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Majority of the three rays' parities, every triangle tested against every point."""
    votes = np.zeros(len(points), dtype=np.int64)
    q = points + jitter
    for axis, (u, v) in enumerate(ins.AXIS_PLANES):
        a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
        qu, qv = q[:, None, u], q[:, None, v]

        def edge(p0, p1):
            return (p1[:, u] - p0[:, u]) * (qv - p0[:, v]) - (p1[:, v] - p0[:, v]) * (qu - p0[:, u])

        e0, e1, e2 = edge(a, b), edge(b, c), edge(c, a)
        inside2d = ((e0 > 0) & (e1 > 0) & (e2 > 0)) | ((e0 < 0) & (e1 < 0) & (e2 < 0))
        area = e0 + e1 + e2
        ok = inside2d & (np.abs(area) > 0)
        depth = (e1 * a[:, axis] + e2 * b[:, axis] + e0 * c[:, axis]) / np.where(ok, area, 1.0)
        votes += ((ok & (depth > q[:, None, axis])).sum(axis=1) % 2 == 1)
    return votes >= 2


def test_answers_are_every_triangle_tested():
    rng = np.random.default_rng(8)
    v, f = _sphere()
    tester = ins.InsideTester(v, f)
    points = np.vstack([rng.uniform(-1.3, 1.3, size=(4000, 3)), v[:50] * 0.999, v[:50] * 1.001])
    got = tester(points)
    assert np.array_equal(got, _plain_inside(tester.tri, tester.jitter, points))
    radius = np.linalg.norm(points, axis=1)
    assert got[radius < 0.9].all() and not got[radius > 1.01].any()  # the sphere's inside, from both sides
    assert np.array_equal(ins.inside_mesh(v, f, points[:7]), got[:7])
    assert ins.InsideTester(v, f)(np.zeros((0, 3))).shape == (0,)


def test_joined_grids_answer_as_each_point_alone():
    """The three axes' grids joined into one cell list (tri_ids views of it, corners kept as one
    coordinate array): the triangles are the mesh's, the bins a fresh build's, a tester restored
    from its arrays answers the same, and a batch answers as each point asked alone."""
    rng = np.random.default_rng(11)
    v, f = _sphere()
    v = v * np.array([1.0, 1.7, 0.6]) + 0.2  # unequal spans: each axis's grid its own cells
    tester = ins.InsideTester(v, f)
    assert np.array_equal(tester.tri, v[f])
    for axis, grid in enumerate(tester.grids):
        fresh = ins._AxisGrid(v[f], axis)
        assert np.array_equal(grid.tri_ids, fresh.tri_ids) and np.array_equal(grid.ptr, fresh.ptr)
    points = np.vstack([rng.uniform(-1.5, 2.0, size=(300, 3)), v[:40] * 0.98 + 0.004])
    got = tester(points)
    assert np.array_equal(got, _plain_inside(v[f], tester.jitter, points))
    assert np.array_equal(got, np.array([tester(p[None])[0] for p in points]))
    restored = ins.InsideTester(v, f, bins=tester.arrays())
    assert np.array_equal(restored(points), got) and got.any() and not got.all()


def test_tester_coords_are_the_corner_gathers_and_jitter_the_largest_extent():
    """InsideTester.coords (row 3 k + c: corner k's coordinate c; then each coordinate's low and
    high) are the plain gathers v[f[:, k], c] and their min / max, and the jitter scales with the
    largest extent of the vertices (np.ptp over axis 0), whatever the arrays' layout."""
    from lazyrig.mesh.inside import InsideTester

    rng = np.random.default_rng(17)
    v = rng.normal(size=(60, 3)) * np.array([1.0, 3.0, 0.5])
    f = rng.integers(0, 60, size=(90, 3))
    for verts, faces in ((v, f), (np.asfortranarray(v), np.asfortranarray(f)), (v[::-1][::-1], f.astype(np.int32))):
        t = InsideTester(verts, faces)
        for k in range(3):
            for c in range(3):
                assert np.array_equal(t.coords[3 * k + c], v[f[:, k], c])
        assert np.array_equal(t.coords[9:12], v[f].min(axis=1).T)
        assert np.array_equal(t.coords[12:], v[f].max(axis=1).T)
        assert np.array_equal(t.jitter, np.array([0.7071e-7, 0.3183e-7, 0.5772e-7]) * np.ptp(v, axis=0).max())


def test_third_ray_only_where_the_first_two_disagree_is_the_majority():
    """A point's two rays with the fewest candidate triangles are cast first and its third only
    where they disagree: on an open (holed) sphere, where the rays do disagree, the answers are
    still every triangle's majority of three, and the second round does run."""
    rng = np.random.default_rng(23)
    v, f = _sphere(18, 26)
    centre = v[f].mean(axis=1)
    f = f[~((np.abs(centre[:, 0]) > 0.8) | (centre[:, 1] > 0.85))]  # holes facing +-X and +Y
    tester = ins.InsideTester(v, f)
    points = rng.uniform(-0.95, 0.95, size=(3000, 3))
    asked = []
    cast = tester._odd
    tester._odd = lambda q, c, rays, odd: (asked.append(len(rays)), cast(q, c, rays, odd))[1]
    got = tester(points)
    assert np.array_equal(got, _plain_inside(v[f], tester.jitter, points))
    assert len(asked) == 2 and asked[0] == 2 * len(points) and 0 < asked[1] < len(points)
    assert got.any() and not got.all()


def test_grids_made_when_first_needed_answer_as_the_full_build():
    """A tester bins an axis only when a ray along it is cast (the FIRST_AXES' first, the third
    only where those two disagree) or its bins are asked for: every batch answers as a tester
    with all three grids made; points the first two rays agree on leave the third unmade, and
    `cell_members` lists a cell's triangles as the made grid does, without making it."""
    rng = np.random.default_rng(29)
    v, f = _sphere(18, 26)
    v = v * np.array([1.0, 1.6, 0.7])
    full = ins.InsideTester(v, f)
    full.grids  # noqa: B018 (all three made)
    clear = np.vstack([rng.normal(size=(40, 3)) * 0.2, rng.normal(size=(40, 3)) * 0.1 + 3.0])
    lazy = ins.InsideTester(v, f)
    assert sum(g is not None for g in lazy._grids) == 0
    assert np.array_equal(lazy(clear), full(clear))
    third = next(a for a in range(3) if a not in ins.FIRST_AXES)
    assert lazy._grids[third] is None and all(lazy._grids[a] is not None for a in ins.FIRST_AXES)
    for q in np.vstack([clear, rng.uniform(-1.2, 1.2, size=(60, 3))]):
        assert np.array_equal(lazy.cell_members(third, q), full.grids[third].candidates(q[None])[1])
    holed = f[np.ones(len(f), dtype=bool) & (np.arange(len(f)) % 7 != 3)]  # rays through a hole disagree
    points = rng.uniform(-1.3, 1.3, size=(2000, 3))
    want = ins.InsideTester(v, holed)
    want.grids  # noqa: B018
    got = ins.InsideTester(v, holed)
    assert np.array_equal(got(points), want(points)) and all(g is not None for g in got._grids)
    assert np.array_equal(got(points[:5]), want(points[:5]))  # all made: the load's order, the same answers
    restored = ins.InsideTester(v, f, bins=lazy.arrays())  # the arrays make every grid first
    assert all(g is not None for g in lazy._grids) and np.array_equal(restored(clear), full(clear))
