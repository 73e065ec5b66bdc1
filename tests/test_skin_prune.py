"""Fewer (bone, point) pairs (`lazyrig.skin.prune`): a label's cells measure only the owners whose
Gaussian can matter there, and the weights are the bits of every owner measured, ties, past_end,
tie_past_end, the facing flank and the mislabelled refit included; a bound that left out an owner
that matters would show."""
from __future__ import annotations

import numpy as np
import pytest

from skin_calls import captured_skin_calls
import lazyrig.skin.prune as prune
from lazyrig.model.prepared import ROLE_INDEX
from lazyrig.records import replaced
from lazyrig.skin.gaussian import skin_vertices
from lazyrig.skin.prune import spatial_order
from lazyrig.skin.thresholds import SKIN_THRESHOLDS

OTHER, SPINE = ROLE_INDEX["other"], ROLE_INDEX["spine"]


def _body():
    """A figure of 37 joints: spine to head, two arms with three fingers each (a clavicle, the shoulder
    a limb root), two legs to the toes; roles, and each limb root's radius."""
    pos, parents, roles = [(0, 0.5, 0), (0, 0.65, 0), (0, 0.8, 0), (0, 0.9, 0), (0, 1.0, 0)], [-1, 0, 1, 2, 3], [SPINE] * 4 + [ROLE_INDEX["head"]]
    roots = [0.0] * 5
    for side, arm, leg in ((1, "left_arm", "left_leg"), (-1, "right_arm", "right_leg")):
        base = len(pos)
        pos += [(0.05 * side, 0.82, 0), (0.1 * side, 0.82, 0), (0.35 * side, 0.82, 0), (0.6 * side, 0.82, 0)]
        parents += [2, base, base + 1, base + 2]
        for k in (-1, 0, 1):
            pos += [(0.66 * side, 0.82 + 0.01 * k, 0), (0.7 * side, 0.82 + 0.01 * k, 0)]
            parents += [base + 3, len(pos) - 2]
        roles += [ROLE_INDEX[arm]] * 10
        roots += [0.0, 0.04] + [0.0] * 8
        hip = len(pos)
        pos += [(0.08 * side, 0.5, 0), (0.08 * side, 0.27, 0), (0.08 * side, 0.05, 0), (0.08 * side, 0.02, 0.1)]
        parents += [0, hip, hip + 1, hip + 2]
        roles += [ROLE_INDEX[leg]] * 4
        roots += [0.05, 0.0, 0.0, 0.0]
    return np.array(pos, dtype=np.float64), np.array(parents), np.array(roles), np.array(roots)


def _points(pos, parents, n, rng):
    """n points 0.01-0.09 off random bones, on an axis-aligned grid of 2 mm where a few coincide."""
    child = rng.choice(np.flatnonzero(parents >= 0), n)
    t = rng.random(n)[:, None] * 1.2 - 0.1
    pts = pos[parents[child]] + t * (pos[child] - pos[parents[child]]) + rng.normal(size=(n, 3)) * 0.04
    return np.round(pts / 0.002) * 0.002


def _skin(pts, labels, sigma, pos, parents, roles, roots, floor, normals, **changes):
    """skin_vertices with prune's thresholds changed."""
    saved = prune.SKIN_THRESHOLDS
    prune.SKIN_THRESHOLDS = replaced(saved, **changes)
    try:
        return skin_vertices(pts, labels, sigma, pos, parents, roles, floor=floor, roots=roots, normals=normals)
    finally:
        prune.SKIN_THRESHOLDS = saved


def _case(seed, n=3000):
    rng = np.random.default_rng(seed)
    pos, parents, roles, roots = _body()
    pts = _points(pos, parents, n, rng)
    labels = np.where(rng.random(n) < 0.8, OTHER, rng.integers(0, 6, n))
    sigma = rng.uniform(0.01, 0.06, n)
    floor = np.where(rng.random(n) < 0.7, rng.uniform(0.0, 0.03, n), np.inf)  # narrowed (past_end), kept (tie_past_end), loose
    normals = rng.normal(size=(n, 3))
    normals /= np.linalg.norm(normals, axis=1)[:, None]
    return pts, labels, sigma, pos, parents, roles, roots, floor, normals


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_pruned_cells_give_the_bits_of_every_owner(seed):
    """Small cells and blocks (many runs, many owners left out) against no pruning: the same joints
    and weights, bit for bit, and the pruned path did leave owners out."""
    case = _case(seed)
    plain = _skin(*case, prune_owners=10 ** 6)
    measured = []
    kept = prune._kept_owners
    prune._kept_owners = lambda *a: measured.append(kept(*a)) or measured[-1]
    try:
        got = _skin(*case, prune_pairs=0, prune_cell=16, prune_call_pairs=500)
    finally:
        prune._kept_owners = kept
    assert measured and min(k.mean() for k in measured) < 0.6  # owners were left out
    np.testing.assert_array_equal(got[0], plain[0])
    np.testing.assert_array_equal(got[1], plain[1])


def test_an_owner_that_matters_left_out_would_show():
    """Cells keeping only their MAX_INFLUENCES + 1 least far owners (no bound): the weights move, so
    the test above fails where a bound leaves out an owner that matters."""
    case = _case(0)
    plain = _skin(*case, prune_owners=10 ** 6)
    kept = prune._kept_owners

    def least_only(pts, sigma, starts, bones, facing, reach):
        low = kept(pts, sigma, starts, bones, facing, reach)  # (the bound's own, then narrowed)
        dist = np.linalg.norm(np.add.reduceat(pts, starts, axis=0)[None] / np.diff(np.append(starts, len(pts)))[None, :, None]
                              - bones.a[bones.starts][:, None], axis=2)
        return low & (dist <= np.partition(dist, 4, axis=0)[4])
    prune._kept_owners = least_only
    try:
        got = _skin(*case, prune_pairs=0, prune_cell=16, prune_call_pairs=500)
    finally:
        prune._kept_owners = kept
    assert not np.array_equal(got[1], plain[1])


def test_spatial_order_is_a_permutation_of_compact_runs():
    """Every point once; runs of 64 consecutive points span half the cloud or less (unordered: all of it)."""
    pts = np.random.default_rng(3).random((4096, 3))
    order = spatial_order(pts)
    assert np.array_equal(np.sort(order), np.arange(len(pts)))
    runs = pts[order].reshape(-1, 64, 3)
    assert np.median(np.ptp(runs, axis=1).max(axis=1)) < 0.6
    assert len(spatial_order(np.zeros((0, 3)))) == 0


def test_a_shared_body_gives_the_same_bits_pruned():
    """makehuman_base on a fitted CMU skeleton: the skin with every label pruned (small cells) and
    with none, bit for bit."""
    calls = captured_skin_calls()
    a, k = calls[0]
    saved = prune.SKIN_THRESHOLDS
    try:
        prune.SKIN_THRESHOLDS = replaced(saved, prune_owners=10 ** 6)
        plain = skin_vertices(*a, **k)
        prune.SKIN_THRESHOLDS = replaced(saved, prune_pairs=0, prune_cell=32, prune_call_pairs=2000)
        got = skin_vertices(*a, **k)
    finally:
        prune.SKIN_THRESHOLDS = saved
    np.testing.assert_array_equal(got[0], plain[0])
    np.testing.assert_array_equal(got[1], plain[1])
