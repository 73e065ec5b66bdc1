"""The smoothing's layouts (`skin.smoothing_layout`): the operator by slots made once per mesh and
reused gives the bits of one made afresh; a skin's entries by rounds are its reach bits; the
top 4 of a rounds table is top_of_entries'; the shut entries are those outside the open bits."""
from __future__ import annotations

import numpy as np
import pytest

from lazyrig.records import replaced
from lazyrig.skin import smoothing_layout
from lazyrig.skin.smoothing import SmoothingStep, smooth_weights, smoothing_step
from lazyrig.skin.smoothing_layout import Entries, Neighbours, packed, shut_entries, top_of_rounds
from lazyrig.skin.thresholds import SKIN_THRESHOLDS
from lazyrig.skin.weights import MAX_INFLUENCES, final_weights, top_of_entries
from surfaces import uv_sphere


def _skin(rng, n: int, n_joints: int):
    """Random top-4 weights over n_joints (some rows of one joint)."""
    raw = -np.sort(-rng.random((n, MAX_INFLUENCES)), axis=1)
    raw[::4, 1:] = 0.0
    return final_weights(rng.integers(0, n_joints, size=(n, MAX_INFLUENCES)), raw)


@pytest.mark.parametrize("n_joints", [12, 70])
def test_operator_layout_reused_gives_the_bits_of_one_made_afresh(n_joints):
    verts, faces = uv_sphere(12)
    n = len(verts)
    rng = np.random.default_rng(n_joints)
    skins = [_skin(rng, n, n_joints) for _ in range(3)]
    table, labels = rng.random((4, n_joints)) < 0.6, rng.integers(0, 4, size=n)
    kept = smoothing_step(faces, n, 0.5)
    first = [smooth_weights(j, w, faces, n_joints, step=kept, allowed_by=(table, labels)) for j, w in skins]
    assert "neighbours" in kept.__dict__  # made once, kept on the step (the prepared mesh's memo)
    made = kept.neighbours
    for (j, w), was in zip(skins[::-1], first[::-1]):  # again, other skins between
        fresh = SmoothingStep(kept.indptr.copy(), kept.indices.astype(np.int32), kept.data.copy(), kept.by_size.copy(), kept.own_first)  # (narrowed ints too)
        again = smooth_weights(j, w, faces, n_joints, step=kept, allowed_by=(table, labels))
        anew = smooth_weights(j, w, faces, n_joints, step=fresh, allowed_by=(table, labels))
        for a, b, c in zip(was, again, anew):
            assert a.dtype == b.dtype == c.dtype and a.tobytes() == b.tobytes() == c.tobytes()
    assert kept.neighbours is made


@pytest.mark.parametrize("loop", [False, True])
@pytest.mark.parametrize("slot_rows", [0.0, 0.5, 2.0])
def test_neighbours_hold_each_csr_row_in_order(loop, slot_rows, monkeypatch):
    """The whole slots, then the tail's, give back each row's (column, factor) entries in csr order."""
    monkeypatch.setattr(smoothing_layout, "SKIN_THRESHOLDS", replaced(SKIN_THRESHOLDS, smoothing_slot_rows=slot_rows))
    verts, faces = uv_sphere(10)
    n = len(verts) + 1  # a lonely vertex
    if loop:
        faces = np.concatenate([faces, [[3, 3, 4]]])
    step = smoothing_step(faces, n, 0.5)
    got = Neighbours.of(step.indptr, step.indices, step.data, step.own_first)
    rows = [[] for _ in range(n)]
    first = 1 if step.own_first else 0
    for r in range(n):
        if first:
            rows[r].append((r, got.own[r]))
        for t in range(len(got.near)):
            if got.near[t, r] < n:
                rows[r].append((int(got.near[t, r]), got.share[r] if got.factor is None else got.factor[t, r]))
    for cols, near, factor in got.tail:
        for k, r in enumerate(cols):
            rows[r].append((int(near[k]), got.share[r] if factor is None else factor[k]))
    for r in range(n):
        lo, hi = step.indptr[r], step.indptr[r + 1]
        assert [c for c, _ in rows[r]] == step.indices[lo:hi].tolist()
        assert np.array_equal([f for _, f in rows[r]], step.data[lo:hi])
    assert (len(got.near) == 0) is (slot_rows > 1.0) and bool(got.tail) is (slot_rows > 0.0)  # the poles' rows: a tail


@pytest.mark.parametrize("n_joints", [12, 64, 70, 130])
def test_entries_are_the_reach_bits_by_rounds(n_joints):
    rng = np.random.default_rng(n_joints)
    flags = rng.random((500, n_joints)) < rng.random((500, 1)) * 0.3
    flags[7] = False
    flags[11] = True  # every joint: the widest row
    got = Entries.of(packed(flags))
    counts = flags.sum(axis=1)
    assert np.array_equal(got.counts, counts)
    assert np.array_equal(got.order, np.argsort(-counts, kind="stable"))
    assert np.array_equal(got.place[got.order], np.arange(500))
    for i in range(len(got.ends) - 1):
        rows = got.order[: got.ends[i + 1] - got.ends[i]]
        assert np.all(counts[rows] > i) and np.sum(counts > i) == len(rows)
        assert np.array_equal(got.vert[got.ends[i]:got.ends[i + 1]], rows)
        want = [np.flatnonzero(flags[r])[i] for r in rows]  # each row's i-th lowest joint
        assert np.array_equal(got.col[got.ends[i]:got.ends[i + 1]], want)
    lookup = got.positions(n_joints)
    assert np.array_equal(lookup[got.col * 501 + got.vert], np.arange(len(got.col)))
    assert np.sum(lookup != len(got.col)) == len(got.col)


@pytest.mark.parametrize("most", [3, 6, 12, 300])
def test_top_of_rounds_is_top_of_entries(most):
    """Values with ties (one joint's value again in its row) and -inf (shut), rows of 0 to `most` entries."""
    rng = np.random.default_rng(most)
    n, n_joints = 400, max(most, 20)
    flags = rng.random((n, n_joints)) < rng.random((n, 1)) * most / n_joints
    flags[5] = False
    flags[9, :most] = True
    entries = Entries.of(packed(flags))
    w = rng.choice([0.5, 0.25, 0.125, -np.inf], size=len(entries.col)) if most > 3 else rng.random(len(entries.col))
    w[::7] = rng.random(len(w[::7]))
    by_vertex = np.lexsort((entries.col, entries.vert))  # the same entries, each row's together by joint
    with np.errstate(invalid="ignore"):  # the empty row: final_weights' 0 / 0, in both
        got = top_of_rounds(entries, w, n)
        want = top_of_entries(entries.vert[by_vertex], entries.col[by_vertex], w[by_vertex], n)
    for g, x in zip(got, want):
        assert g.dtype == x.dtype and g.tobytes() == x.tobytes()


@pytest.mark.parametrize("n_joints", [12, 70])
def test_shut_entries_are_those_outside_the_open_bits(n_joints):
    rng = np.random.default_rng(n_joints)
    flags = rng.random((300, n_joints)) < 0.2
    open_flags = rng.random((300, n_joints)) < 0.9
    entries = Entries.of(packed(flags))
    lookup = entries.positions(n_joints)
    got = shut_entries(packed(flags), packed(open_flags), lookup, n_joints)
    want = np.flatnonzero(~open_flags[entries.vert, entries.col])
    assert np.array_equal(np.sort(got), want)


@pytest.mark.parametrize("n_joints", [12, 70])
def test_smoothing_without_numpys_bitwise_count_gives_the_same_bits(n_joints, monkeypatch):
    """numpy 1.26 (pyproject's floor) has no bitwise_count: the layouts' bit counts by the SWAR count
    (`lazyrig.bit_count`'s fallback, one word and many words a vertex) give the same weights."""
    from lazyrig import bit_count as counting

    verts, faces = uv_sphere(12)
    n = len(verts)
    rng = np.random.default_rng(7 + n_joints)
    j, w = _skin(rng, n, n_joints)
    table, labels = rng.random((4, n_joints)) < 0.6, rng.integers(0, 4, size=n)
    want = smooth_weights(j, w, faces, n_joints, step=smoothing_step(faces, n, 0.5), allowed_by=(table, labels))
    monkeypatch.delattr(counting.np, "bitwise_count", raising=False)
    assert not hasattr(np, "bitwise_count")
    got = smooth_weights(j, w, faces, n_joints, step=smoothing_step(faces, n, 0.5), allowed_by=(table, labels))
    for a, b in zip(want, got):
        assert a.dtype == b.dtype and a.tobytes() == b.tobytes()
