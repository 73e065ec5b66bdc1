"""top_of_entries on entries laid out as smooth_weights lays them: rows in a shuffled order (each
row's entries together, by column, its first given by `starts`), rows of 1 to 12 entries, ties,
-inf (not allowed) entries, and the last rows of the layout shorter than 4; a row with no entries
at the end (its start past the entries). Equal, bit for bit, to top_of_rows' sort. And the
smoothing's position table as narrow as its entries allow changes no bit."""
from __future__ import annotations

import numpy as np
import pytest

from lazyrig.skin import smoothing_layout
from lazyrig.skin.smoothing import smooth_weights, smoothing_step
from lazyrig.skin.weights import _first_largest, final_weights, top_of_entries, top_of_rows


def _layout(seed: int, n: int, j: int):
    """(rows, cols, vals, starts) of n rows in a shuffled order, and the allowed ones as plain entries."""
    rng = np.random.default_rng(seed)
    counts = rng.integers(1, 13, n)
    counts[-3:] = [1, 2, 3]  # short rows at the end of the row order below
    order = np.r_[rng.permutation(n - 3), n - 3, n - 2, n - 1]  # the layout's row order
    rows = np.repeat(order, counts[order])
    cols = np.concatenate([np.sort(rng.choice(j, counts[r], replace=False)) for r in order])
    vals = np.round(rng.random(len(rows)) * 6) / 6 + 0.125  # many ties
    vals[rng.random(len(rows)) < 0.2] = -np.inf
    first = np.r_[0, np.cumsum(counts[order])[:-1]]
    vals[first] = np.where(np.isfinite(vals[first]), vals[first], 0.5)  # each row keeps an entry (a vertex its own joints)
    starts = np.empty(n, dtype=np.int64)
    starts[order] = first
    return rows, cols, vals, starts


def test_top_of_entries_with_starts_is_top_of_rows():
    for seed in range(3):
        rows, cols, vals, starts = _layout(seed, 2000, 40)
        ok = np.isfinite(vals)
        want = top_of_rows(rows[ok], cols[ok], vals[ok], 2000)
        got = top_of_entries(rows, cols, vals, 2000, starts)
        for g, w in zip(got, want):
            assert g.dtype == w.dtype
            np.testing.assert_array_equal(g, w)


@pytest.mark.parametrize("k", [1, 4, 9, 300])
def test_first_largest_is_argmax_down_the_columns(k):
    """The first row of each column's largest, as argmax(axis=0) picks it: ties (the first wins),
    columns of -inf only (row 0), and more rows than a uint8 rank holds."""
    rng = np.random.default_rng(k)
    value = np.round(rng.random((k, 5000)) * 4) / 4  # many ties
    value[rng.random(value.shape) < 0.3] = -np.inf
    value[:, ::17] = -np.inf  # columns out of entries
    rank = np.arange(k, 0, -1, dtype=np.uint8 if k <= 255 else np.int64)[:, None]
    out = np.empty(value.shape[1])
    got = _first_largest(value, rank, out)
    np.testing.assert_array_equal(got, value.argmax(axis=0))
    np.testing.assert_array_equal(out, value.max(axis=0))


def test_top_of_entries_rows_wider_than_a_byte_rank():
    """A row with more entries than 255 (a rig of many joints): the int64 rank, the same order."""
    rng = np.random.default_rng(3)
    counts = np.r_[300, rng.integers(1, 6, 50)]
    rows = np.repeat(np.arange(len(counts)), counts)
    cols = np.concatenate([np.sort(rng.choice(400, c, replace=False)) for c in counts])
    vals = np.round(rng.random(len(rows)) * 8) / 8 + 0.125
    got = top_of_entries(rows, cols, vals, len(counts))
    want = top_of_rows(rows, cols, vals, len(counts))
    for g, w in zip(got, want):
        np.testing.assert_array_equal(g, w)


def test_top_of_entries_empty_last_row_reads_no_joint_past_the_entries():
    rows = np.array([0, 1, 1, 1, 1, 1])  # row 2 has no entries: its start is the end of the entries
    cols = np.array([7, 0, 1, 2, 3, 4])
    vals = np.array([1.0, 0.1, 0.5, 0.2, 0.4, 0.3])
    with np.errstate(invalid="ignore", divide="ignore"):
        joints, weights = top_of_entries(rows, cols, vals, 3)
    assert joints[0].tolist() == [7, 0, 0, 0] and weights[0].tolist() == [1.0, 0.0, 0.0, 0.0]
    assert joints[1].tolist() == [1, 3, 4, 2]
    assert joints[2].tolist() == [0, 0, 0, 0]


@pytest.mark.parametrize("narrow", [0, smoothing_layout.NARROW_ENTRIES])
def test_smoothing_position_table_width_changes_no_bit(narrow, monkeypatch):
    """The (J*(V+1)) position table in uint16 (a layout of at most NARROW_ENTRIES entries) or int32:
    the same weights, bit for bit."""
    rng = np.random.default_rng(7)
    i = np.arange(400).reshape(20, 20)
    quads = np.stack([i[:-1, :-1].ravel(), i[:-1, 1:].ravel(), i[1:, 1:].ravel(), i[1:, :-1].ravel()], axis=1)
    faces = np.concatenate([quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]])
    joints = rng.integers(0, 30, size=(400, 4))
    joints, weights = final_weights(joints, -np.sort(-rng.random((400, 4)), axis=1))
    step = smoothing_step(faces, 400, 0.5)
    want = smooth_weights(joints, weights, faces, 30, step=step)
    monkeypatch.setattr(smoothing_layout, "NARROW_ENTRIES", narrow)
    flags = np.zeros((400, 30), dtype=bool)
    flags[np.arange(400)[:, None], joints] = True
    words = np.packbits(np.pad(flags, ((0, 0), (0, 64 - 30))), axis=1, bitorder="little").view(np.uint64)  # _reach's bits
    assert smoothing_layout.Entries.of(words).positions(30).dtype == (np.int32 if narrow == 0 else np.uint16)
    got = smooth_weights(joints, weights, faces, 30, step=step)
    for g, w in zip(got, want):
        assert g.dtype == w.dtype
        np.testing.assert_array_equal(g, w)
