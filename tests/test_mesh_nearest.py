"""mesh.nearest: one two-nearest query answers as each user's own k-d tree does (ties left to it)."""
from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from lazyrig.mesh import extra_limbs, symmetry
from lazyrig.mesh.nearest import nearest_candidates, nearest_rows


def _chains(rng, n_points: int = 60):
    """Candidates on a grid (ties) with a junction shared by three chains (duplicates), as the
    chains (role, side, ids) of the skeleton, and vertices around them, some on the grid too."""
    grid = np.round(rng.normal(size=(n_points, 3)) * 4.0) / 4.0
    ids = np.arange(n_points)
    chains = [("spine", 0, np.r_[0, ids[1:20]]), ("left_arm", 1, np.r_[0, ids[20:40]]), ("right_arm", -1, np.r_[0, ids[40:]])]
    v = np.concatenate([rng.normal(size=(3000, 3)) * 2.0, np.round(rng.normal(size=(500, 3)) * 8.0) / 8.0, grid + 0.125])
    return grid, chains, v


def test_nearest_rows_equal_each_trees_query():
    """Distances and rows as cKDTree(points).query(v) gives them, for the chain order and for
    another order of the same points (the mirror plane's), ties and duplicates included."""
    rng = np.random.default_rng(4)
    for _ in range(5):
        positions, chains, v = _chains(rng)
        near = nearest_candidates(v, positions, chains)
        assert (near.index < 0).any()  # the grid's ties are left to the trees
        d_ref, i_ref = cKDTree(near.points).query(v)
        d, i = nearest_rows(near, near.points, np.arange(len(near.points)), v)
        assert np.array_equal(d, d_ref) and np.array_equal(i, i_ref)
        perm = rng.permutation(len(near.points))
        other = near.points[perm]
        row_of = np.argsort(perm)
        d_ref, i_ref = cKDTree(other).query(v)
        d, i = nearest_rows(near, other, row_of, v)
        assert np.array_equal(d, d_ref) and np.array_equal(i, i_ref)


def test_users_answer_the_same_with_and_without_it():
    """unexplained and the mirror plane's limb shares are the same with the shared query as
    with their own trees; other chains than the query's fall back to their own trees."""
    rng = np.random.default_rng(6)
    positions, chains, v = _chains(rng)
    near = nearest_candidates(v, positions, chains)
    radius = rng.uniform(0.1, 0.5, size=len(positions))
    assert np.array_equal(extra_limbs.unexplained(v, positions, radius, chains, near),
                          extra_limbs.unexplained(v, positions, radius, chains))
    limbs = {"left_arm": positions[chains[1][2]], "right_arm": positions[chains[2][2]], "spine": positions[chains[0][2]]}
    faces = np.array([[0, 1, 2], [2, 3, 4], [4, 5, 6]])
    assert symmetry._rows_in(near, limbs, sorted(limbs)) is not None
    assert symmetry.find_mirror_plane(v, faces, limbs, nearest=near).limbs == symmetry.find_mirror_plane(v, faces, limbs).limbs
    fewer = {k: p for k, p in limbs.items() if k != "spine"}
    assert symmetry._rows_in(near, fewer, sorted(fewer)) is None
    moved = dict(limbs, spine=limbs["spine"] + 1e-3)
    assert symmetry._rows_in(near, moved, sorted(moved)) is None


def _mirrored_body(rng, n: int = 3000):
    """Points with their exact mirror images across x = 0 (a modelled body), a few on the plane
    and some on a grid (equidistant neighbours: ties)."""
    half = np.abs(rng.normal(size=(n, 3))) + np.array([0.05, 0.0, 0.0])
    grid = np.round(rng.normal(size=(300, 3)) * 4.0) / 4.0
    grid[:, 0] = np.abs(grid[:, 0]) + 0.25
    pts = np.concatenate([half, grid])
    return np.concatenate([pts, pts * np.array([-1.0, 1.0, 1.0]), np.c_[np.zeros(20), rng.normal(size=(20, 2))]])


def test_nearest_within_answers_as_the_plain_query():
    """nearest_within's distances and indices are tree.query's, bit for bit, for any bound: on a
    mirror-symmetric body (most rows found within the bound), with grid ties and points off the
    body (asked the plain query), and on an asymmetric one (the probe sends every row to it)."""
    from lazyrig.mesh.nearest import nearest_within

    rng = np.random.default_rng(11)
    body = _mirrored_body(rng)
    tree = cKDTree(body)
    mirror = body * np.array([-1.0, 1.0, 1.0])
    grid_ties = np.round(rng.normal(size=(400, 3)) * 4.0) / 4.0 + 0.125  # midway between grid points
    for points in (mirror, np.concatenate([mirror, grid_ties, rng.normal(size=(300, 3)) * 3.0]),
                   rng.normal(size=(2000, 3)), mirror[:100]):
        want = tree.query(points)
        for bound in (1e-9, 1e-3, 0.1, 10.0):
            got = nearest_within(tree, points, bound)
            assert got[0].dtype == want[0].dtype and got[1].dtype == want[1].dtype
            assert np.array_equal(got[0], want[0]) and np.array_equal(got[1], want[1]), bound


def test_pairing_of_moved_points_answers_as_the_plain_query():
    """pairing with a pairing `before` (the same rows before they moved) gives tree.query's
    distances and indices bit for bit, for small moves (partners kept unsearched), moves about
    as large as the gaps (some rows searched again) and moves onto grid ties; the rows it keeps
    are the ones whose move is small against their floor."""
    from lazyrig.mesh.nearest import pairing

    rng = np.random.default_rng(12)
    body = _mirrored_body(rng)
    tree = cKDTree(body)
    grid = np.round(rng.normal(size=(300, 3)) * 4.0) / 4.0
    tree_grid = cKDTree(np.concatenate([body, grid]))
    mirror = body * np.array([-1.0, 1.0, 1.0])
    for t, points in ((tree, mirror), (tree_grid, np.concatenate([mirror, grid + 1e-7]))):
        for bound in (1e-3, 0.1):
            before = pairing(t, points, bound)
            for scale in (1e-12, 1e-6, 1e-3, 0.05):
                moved = points + rng.normal(size=points.shape) * scale
                got = pairing(t, moved, bound, before)
                want = t.query(moved)
                assert np.array_equal(got.dist, want[0]) and np.array_equal(got.idx, want[1]), (bound, scale)
            kept = pairing(t, points + 1e-12, bound, before)
            assert (kept.floor > 0).mean() > 0.5  # most rows kept their partner
    ties = np.round(rng.normal(size=(200, 3)) * 4.0) / 4.0 + 0.125  # midway between grid points
    before = pairing(tree_grid, ties + 1e-3, 0.5)
    got = pairing(tree_grid, ties, 0.5, before)
    want = tree_grid.query(ties)
    assert np.array_equal(got.dist, want[0]) and np.array_equal(got.idx, want[1])


def test_mirror_plane_is_the_same_with_the_bounded_search(monkeypatch):
    """find_mirror_plane gives the same plane, residual and limb shares whether its queries are
    bounded (PARTNER_REACH) or plain (PARTNER_REACH 0)."""
    rng = np.random.default_rng(5)
    body = _mirrored_body(rng, 1500)
    faces = np.array([[i, i + 1, i + 2] for i in range(0, len(body) - 2, 3)])
    limbs = {"left_arm": body[:30], "right_arm": body[1800:1830], "left_leg": body[60:90], "right_leg": body[1900:1930]}
    got = symmetry.find_mirror_plane(body, faces, limbs)
    monkeypatch.setattr(symmetry, "PARTNER_REACH", 0.0)
    want = symmetry.find_mirror_plane(body, faces, limbs)
    assert np.array_equal(got.normal, want.normal) and got.offset == want.offset
    assert got.residual == want.residual and got.limbs == want.limbs and got.symmetric == want.symmetric


def test_off_mirror_flags_equal_the_measured_surface_distance():
    """symmetry._off_mirror's booleans are surface_distance(...) > TOL.off_mirror on every row
    it is asked, with and without the sample's known pairing: on a mirror-symmetric body (most
    rows told without measuring), on it with a plane off by far more than the reach (most rows
    measured) and on a noisy one."""
    from lazyrig.mesh.thresholds import MESH_THRESHOLDS as TOL

    rng = np.random.default_rng(6)
    body = _mirrored_body(rng, 1500)
    noisy = body + rng.normal(size=body.shape) * 0.02
    faces = np.array([[i, i + 1, i + 2] for i in range(0, len(body) - 2, 3)])
    for v, shift in ((body, 0.0), (body, 0.05), (noisy, 0.0), (body, -1.0)):
        tree = symmetry.PartnerSearch(cKDTree(v), 1e-3)
        normals = symmetry._vertex_normals(v, faces)
        points = v * np.array([-1.0, 1.0, 1.0]) + np.array([max(shift, 0.0), 0.0, 0.0])
        if shift < 0:  # the sample's images on their partners, every other image moved off: the partners are off
            points[np.arange(len(v)) % 3 != 0] += np.array([0.0, 0.05, 0.0])
        rows = rng.random(len(v)) < 0.5
        rows[::3] = True
        want = symmetry.surface_distance(v, normals, tree, points, 0.01, None, rows) > TOL.off_mirror
        known = (3, points[::3].copy(), tree.query(points[::3]))
        for k in (known, None):
            got = symmetry._off_mirror(v, faces, None, tree, points, 0.01, k, rows)
            assert np.array_equal(got[rows], want[rows]), (shift, k is None)
        if v is noisy:
            assert 0 < want[rows].sum() < rows.sum()  # both kinds of rows
