"""Per-skin bookkeeping and call trims of `gaussian.skin_vertices` (`lazyrig.skin.blocks`, `weights.top_of_exponent_columns`,
the (P,) planes of `prune._most_distance` / `_kept_owners` and `roots.facing_factors`): each gives the bits of the per-block
form it replaces (a scatter per block, `BoneSet.of` per label, argmax over a transposed copy, (P, 3) rows), on random
tables, on the procedural figure and on a shared body."""
from __future__ import annotations

import numpy as np
import pytest

import lazyrig.skin.gaussian as gaussian
import lazyrig.skin.prune as prune
from skin_calls import captured_skin_calls
from lazyrig.skin.blocks import Blocks, label_set
from lazyrig.skin.roots import facing_factors
from lazyrig.skin.thresholds import SKIN_THRESHOLDS
from lazyrig.skin.weights import top_of_exponent_columns, top_of_exponents
from test_skin_prune import _case


class _Scatter:
    """The per-block form: each block's rows written into zeroed tables as it comes."""

    def __init__(self, n):
        self.j, self.w = np.zeros((n, 4), dtype=np.int64), np.zeros((n, 4))

    def add(self, rows, joints, weights, again=False):
        self.j[rows], self.w[rows] = joints, weights

    def tables(self):
        return self.j, self.w


def _per_block(args, kwargs):
    """skin_vertices with a scatter per block, BoneSet.of for every label and top_of_exponents on the transposed copy."""
    saved = gaussian.Blocks, gaussian.label_set, gaussian.top_of_exponent_columns
    gaussian.Blocks = _Scatter
    gaussian.label_set = lambda every, bones, made: made()
    gaussian.top_of_exponent_columns = lambda q, first=None, ties=None, whole=True: top_of_exponents(np.ascontiguousarray(q.T), first=first,
                                                                                         consume=True, ties=ties)
    try:
        return gaussian.skin_vertices(*args, **kwargs)
    finally:
        gaussian.Blocks, gaussian.label_set, gaussian.top_of_exponent_columns = saved


def _same(args, kwargs):
    got, want = gaussian.skin_vertices(*args, **kwargs), _per_block(args, kwargs)
    np.testing.assert_array_equal(got[0], want[0])
    np.testing.assert_array_equal(got[1], want[1])


@pytest.mark.parametrize("seed", [0, 1])
def test_the_procedural_figure_gives_the_per_block_bits(seed):
    """past_end, tie_past_end, the facing flank, pruned labels with tie rows, refits: bit for bit."""
    pts, labels, sigma, pos, parents, roles, roots, floor, normals = _case(seed)
    _same((pts, labels, sigma, pos, parents, roles), dict(floor=floor, roots=roots, normals=normals))
    _same((pts, labels, sigma, pos, parents, roles), {})  # no floor: full widths


def test_a_shared_body_gives_the_per_block_bits():
    """makehuman_base on a fitted CMU skeleton: every skin_vertices call of its skin, bit for bit."""
    calls = captured_skin_calls()
    assert calls
    for a, k in calls:
        _same(a, k)


def test_blocks_take_each_point_s_last_weighing():
    """Rows in any order, a second weighing of some rows winning over their first, a point in no block: joint 0 weight 0."""
    rng = np.random.default_rng(0)
    n, blocks, ref = 50, Blocks(50), _Scatter(50)
    order = rng.permutation(n - 3)  # the last 3 points in no block
    for part in np.array_split(order, 4):
        j, w = rng.integers(0, 9, (len(part), 4)), rng.random((len(part), 4))
        blocks.add(part, j, w)
        ref.add(part, j, w)
    again = np.sort(rng.choice(n - 3, 7, replace=False))
    j, w = rng.integers(0, 9, (7, 4)), rng.random((7, 4))
    blocks.add(again, j, w, again=True)
    ref.add(again, j, w)
    got = blocks.tables()
    np.testing.assert_array_equal(got[0], ref.j)
    np.testing.assert_array_equal(got[1], ref.w)
    assert not got[1][-3:].any()


def test_a_label_set_of_whole_owners_is_of_s_and_a_split_owner_falls_back():
    """label_set equals BoneSet.of field by field (bits, dtypes) on whole owners; an owner with only some of its bones is of's."""
    pos, parents = _case(0)[3], _case(0)[4]
    child, owner, a, b = gaussian.body_bones(pos, parents)
    order = np.argsort(owner, kind="stable")
    of = lambda cols: gaussian.BoneSet.of(a[order], b[order], owner[order], cols)
    every = of(np.arange(len(order)))
    rng = np.random.default_rng(1)
    whole = np.repeat(rng.random(len(every.owners)) < 0.5, every.widths)
    split = whole.copy()
    wide = (every.widths > 1).nonzero()[0][0]
    split[every.starts[wide]], split[every.starts[wide] + 1] = True, False
    for mask, fell in ((whole, False), (split, True)):
        made = []
        got = label_set(every, mask, lambda: made.append(1) or of(mask.nonzero()[0]))
        want = of(mask.nonzero()[0])
        assert bool(made) == fell
        for field in ("cols", "a", "b", "starts", "owners", "length", "cap", "share", "ends", "limb", "ties", "widths"):
            g, w = getattr(got, field), getattr(want, field)
            assert g.dtype == w.dtype, field
            np.testing.assert_array_equal(g, w, err_msg=field)


@pytest.mark.parametrize("u", [3, 5, 9, 38])
def test_top_of_exponent_columns_is_top_of_exponents_of_the_transpose(u):
    """Exponents with exact ties (equal values, 0 and -0, a fourth equal to a fifth), a given first pick, tie rows
    collected or done, whole-table passes or argmax(axis=0): the same columns, weights and tie rows."""
    rng = np.random.default_rng(u)
    n = 4000
    q = -np.round(rng.random((u, n)) * 8, 1)  # many equal exponents
    first = rng.integers(0, u, n)
    q[first, np.arange(n)] = np.where(rng.random(n) < 0.5, 0.0, -0.0)
    for ties, whole in ((None, True), ([], True), (None, False), ([], False)):
        want_ties = None if ties is None else []
        want = top_of_exponents(np.ascontiguousarray(q.T), first=first, consume=True, ties=want_ties)
        got = top_of_exponent_columns(q.copy(), first=first, ties=ties, whole=whole)
        np.testing.assert_array_equal(got[0], want[0])
        np.testing.assert_array_equal(got[1], want[1])
        if ties is not None and u > 4:
            assert len(ties) == len(want_ties) and all(np.array_equal(x, y) for x, y in zip(ties, want_ties))
            assert sum(len(t) for t in ties) > 0  # fourth-place ties were found


def _most_distance_rows(pts, a, b, count, reach):
    """prune._most_distance on (P, 3) rows, as it was."""
    a, ab = np.repeat(a, count, axis=0), np.repeat(b - a, count, axis=0)
    ll = np.einsum("pk,pk->p", ab, ab)
    t = np.einsum("pk,pk->p", pts - a, ab) / np.where(ll > 0, ll, 1.0)
    inside = np.clip(t, 0.0, 1.0)
    e2 = ((pts - a - inside[:, None] * ab) ** 2).sum(axis=1) + reach * (t - inside) ** 2 * ll
    return np.sqrt(np.maximum.reduceat(e2, np.cumsum(count) - count))


def _facing_rows(pts, normals, dist, a, b):
    """roots.facing_factors on (P, 3) rows, as it was."""
    near = np.argmin(dist, axis=0)
    ab = b[near] - a[near]
    ll = np.einsum("pk,pk->p", ab, ab)
    t = np.clip(np.einsum("pk,pk->p", pts - a[near], ab) / np.where(ll > 0, ll, 1.0), 0.0, 1.0)
    out = pts - (a[near] + t[:, None] * ab)
    cos = np.einsum("pk,pk->p", out, normals) / np.maximum(np.linalg.norm(out, axis=1), SKIN_THRESHOLDS.facing_min_distance)
    return np.minimum(1.0 + SKIN_THRESHOLDS.facing_gain * np.maximum(SKIN_THRESHOLDS.facing_cos - cos, 0.0), SKIN_THRESHOLDS.facing_most)


def test_planes_give_the_bits_of_rows():
    """_most_distance, _kept_owners' centres and radii, _centre_distances and facing_factors an axis at a time: the (P, 3) forms' bits."""
    rng = np.random.default_rng(5)
    for trial in range(60):
        cells = int(rng.integers(1, 40))
        count = rng.integers(1, 130, cells)
        starts = np.cumsum(count) - count
        pts = rng.normal(size=(count.sum(), 3)) * rng.uniform(0.01, 3)
        a = rng.normal(size=(cells, 3))
        b = a + rng.normal(size=(cells, 3)) * (trial % 5 != 0)  # every fifth: zero-length bones
        reach = (0.0, 3.0)[trial % 2]
        np.testing.assert_array_equal(prune._most_distance(pts, a, b, count, reach), _most_distance_rows(pts, a, b, count, reach))
        centre = np.add.reduceat(pts, starts, axis=0) / count[:, None]
        radius = np.sqrt(np.maximum.reduceat(((pts - np.repeat(centre, count, axis=0)) ** 2).sum(axis=1), starts))
        got_centre, got_radius = prune._cells(pts, starts, count)
        np.testing.assert_array_equal(got_centre, centre)
        np.testing.assert_array_equal(got_radius, radius)
        normals = rng.normal(size=pts.shape)
        normals /= np.linalg.norm(normals, axis=1)[:, None]
        ab = b - a
        t = ((centre @ ab.T) - np.einsum("bk,bk->b", a, ab)).T / np.where(np.einsum("bk,bk->b", ab, ab) > 0, np.einsum("bk,bk->b", ab, ab), 1.0)[:, None]
        closest = a[:, None, :] + np.clip(t, 0.0, 1.0)[:, :, None] * ab[:, None, :]
        np.testing.assert_array_equal(prune._centre_distances(centre, a, b)[0], np.sqrt(((centre[None, :, :] - closest) ** 2).sum(axis=2)))
        dist = rng.random((cells, len(pts)))
        np.testing.assert_array_equal(facing_factors(pts, normals, dist, a, b), _facing_rows(pts, normals, dist, a, b))
