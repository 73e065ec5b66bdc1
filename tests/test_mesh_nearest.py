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
