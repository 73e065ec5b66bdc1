"""One k-d tree of a prepared mesh's working vertices (mesh.nearest.work_tree): prepare's own, kept
in memory and asked again by the skin, with the answers of the trees each step used to build."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from lazyrig.memo import forget, kept, remembered
from lazyrig.mesh.nearest import (WORK_TREE, kd_tree, keep_work_tree, kept_work_tree, nearest_candidates, nearest_member,
                                  nearest_rows, same_bits, work_tree)


def _members_answer(points: np.ndarray, member: np.ndarray, queries: np.ndarray) -> np.ndarray:
    """What the code used before: a tree of the member rows alone, its answer as a row of points."""
    rows = np.flatnonzero(member)
    return rows[cKDTree(points[rows]).query(queries)[1]]


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_nearest_member_is_the_members_tree_answer_wherever_it_answers(seed):
    """Where nearest_member answers (not -1), it is the members-only tree's row; on rounded points
    (exact ties, duplicates) it leaves the ties to that tree, and answers most rows."""
    rng = np.random.default_rng(seed)
    points = np.round(rng.normal(size=(4000, 3)), 1)  # a coarse grid: many equidistant members
    member = rng.random(len(points)) < 0.6
    queries = np.concatenate([points[~member][:800], np.round(rng.normal(size=(400, 3)), 1)])
    got = nearest_member(kd_tree(points), queries, member)
    want = _members_answer(points, member, queries)
    sure = got >= 0
    assert np.array_equal(got[sure], want[sure])
    assert 0.3 < sure.mean() < 1.0  # ties left to the other tree, the rest answered
    d = np.linalg.norm(points[member][None, :, :] - queries[~sure][:, None, :], axis=2)
    top2 = np.sort(d, axis=1)[:, :2]
    assert np.all(top2[:, 0] == top2[:, 1])  # every row left is a true tie (the members' two nearest equal)


def test_nearest_member_grows_its_neighbours_for_far_members():
    """Rows whose nearest member lies beyond the first MEMBER_K neighbours are still answered,
    exactly (distinct points: no ties); rows past MEMBER_K_LIMIT are left to the members' tree."""
    from lazyrig.mesh.nearest import MEMBER_K, MEMBER_K_LIMIT

    rng = np.random.default_rng(5)
    points = rng.normal(size=(3000, 3))
    member = points[:, 0] > 0.3
    queries = points[(points[:, 0] < 0.3) & (points[:, 0] > -0.6)]
    tree = kd_tree(points)
    got = nearest_member(tree, queries, member)
    want = _members_answer(points, member, queries)
    assert np.array_equal(got[got >= 0], want[got >= 0])
    rank = np.argmax(member[tree.query(queries, k=MEMBER_K_LIMIT)[1]], axis=1)
    far = rank >= MEMBER_K
    assert far.sum() > 20 and (got[far] >= 0).mean() > 0.5  # answered past the first neighbours
    beyond = ~member[tree.query(queries, k=MEMBER_K_LIMIT)[1]].any(axis=1)
    assert np.all(got[beyond] == -1)


def test_work_tree_is_the_kept_tree_only_for_the_same_bits():
    """The prepared mesh's tree for its working vertices (bit for bit), a new one for other points."""

    class Owner:
        work_vertices = np.random.default_rng(3).normal(size=(500, 3))

    owner = Owner()
    tree = work_tree(owner, owner.work_vertices.copy())
    assert kept_work_tree(owner) is tree and work_tree(owner, owner.work_vertices) is tree
    other = owner.work_vertices.copy()
    other[0, 0] = np.nextafter(other[0, 0], np.inf)
    assert work_tree(owner, other) is not tree
    signed = np.zeros((4, 3))
    assert not same_bits(signed, -signed)  # -0.0 is not 0.0's bits
    forget(owner)
    prepared = Owner()
    given = kd_tree(prepared.work_vertices)
    keep_work_tree(prepared, given)
    assert work_tree(prepared, prepared.work_vertices.copy()) is given


def test_forget_keeps_the_kinds_asked():
    class Owner:
        pass

    owner = Owner()
    remembered(owner, WORK_TREE, lambda: 1)
    remembered(owner, ("other", 1), lambda: 2)
    forget(owner, keep=(WORK_TREE,))
    assert kept(owner, WORK_TREE) == 1 and kept(owner, ("other", 1)) is None
    forget(owner)
    assert kept(owner, WORK_TREE) is None


def test_nearest_rows_answers_as_its_own_tree():
    """nearest_rows over nearest_candidates' very points (its tree asked again) gives cKDTree's answer."""
    rng = np.random.default_rng(7)
    positions = np.round(rng.normal(size=(300, 3)), 1)
    chains = [("a", 0, np.arange(0, 150)), ("b", 0, np.arange(150, 300))]
    v = np.round(rng.normal(size=(2000, 3)), 1)
    near = nearest_candidates(v, positions, chains)
    assert near.tree is not None
    d, i = nearest_rows(near, near.points.copy(), np.arange(len(near.points)), v)
    wd, wi = cKDTree(near.points).query(v)
    assert np.array_equal(d, wd) and np.array_equal(i, wi)


def test_prepare_keeps_its_tree_and_the_labels_are_the_same_without_it(sample_fit):
    """vertex_labels with prepare's tree (nearest_member) equals the touched-only tree's labels."""
    from lazyrig.mesh.prepare import prepare_mesh
    from lazyrig.skin.limits import vertex_labels

    prepared = prepare_mesh(sample_fit[0].source_path)
    assert kept_work_tree(prepared) is not None and same_bits(kept_work_tree(prepared).data, prepared.work_vertices)
    with_tree = vertex_labels(prepared)
    forget(prepared)
    without = vertex_labels(prepared)
    assert all(np.array_equal(a, b) for a, b in zip(with_tree, without))


def test_a_one_shot_rig_holds_no_tree_after(sample_fit, tmp_path):
    """keep_memo=False: the kept tree is let go with the rest once ATTACH is done."""
    from lazyrig.pipeline.rig import rig_mesh
    from lazyrig.sample import write_sample

    paths = write_sample(tmp_path, pose="A")
    run = rig_mesh(str(paths["mesh"]), str(paths["motion"]), outputs=[str(tmp_path / "r.glb")], use_cache=False,
                   keep_memo=False)
    assert kept_work_tree(run.prepared) is None
