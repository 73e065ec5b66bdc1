"""smoothing's gathers into `out=` take mode GATHER ("wrap", no copy through a temporary): exact only
while every index is in range, which the layout guarantees; checked here, with and without self-loops
and past 64 joints, and the wrapped gathers give the default mode's bits."""
from __future__ import annotations

import numpy as np
import pytest

from lazyrig.records import replaced
from lazyrig.skin import smoothing_layout
from lazyrig.skin.smoothing import smoothing_step
from lazyrig.skin.smoothing_layout import Entries, Terms, own_bits
from lazyrig.skin.thresholds import SKIN_THRESHOLDS
from lazyrig.skin.weights import MAX_INFLUENCES, final_weights


def _grid(n: int) -> np.ndarray:
    """A triangulated n x n grid's faces."""
    i = np.arange(n * n).reshape(n, n)
    quads = np.stack([i[:-1, :-1].ravel(), i[:-1, 1:].ravel(), i[1:, 1:].ravel(), i[1:, :-1].ravel()], axis=1)
    return np.concatenate([quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]])


def _layout(n_joints: int, loop: bool, slot_rows: float, monkeypatch):
    """A random skin's layout on a 20 x 20 grid (two lonely vertices; `loop`: faces naming a vertex twice)."""
    monkeypatch.setattr(smoothing_layout, "SKIN_THRESHOLDS", replaced(SKIN_THRESHOLDS, smoothing_slot_rows=slot_rows))
    rng = np.random.default_rng(n_joints + 3 * loop)
    faces = _grid(20)
    if loop:
        faces = np.concatenate([faces, [[7, 7, 8], [40, 40, 40]]])
    n = 402
    step = smoothing_step(faces, n, 0.5)
    joints, weights = final_weights(rng.integers(0, n_joints, size=(n, MAX_INFLUENCES)),
                                    -np.sort(-rng.random((n, MAX_INFLUENCES)), axis=1))
    neighbours = step.neighbours
    entries = Entries.of(neighbours.reach(own_bits(joints, weights > 0, n_joints), 4))
    return neighbours, entries, Terms.of(entries, neighbours, entries.positions(n_joints)), rng


@pytest.mark.parametrize("slot_rows", [0.0, 2.0])
@pytest.mark.parametrize("n_joints, loop", [(12, False), (12, True), (70, False)])
def test_every_gathered_index_is_in_range(n_joints, loop, slot_rows, monkeypatch):
    neighbours, entries, terms, _ = _layout(n_joints, loop, slot_rows, monkeypatch)
    size, n = len(entries.col), len(entries.order)
    for reads in list(terms.reads) + [terms.tail[1]]:
        assert reads.dtype.kind == "i" and (len(reads) == 0 or (reads.min() >= 0 and reads.max() <= size))  # `size`: the zero past the end
    assert neighbours.near.min(initial=0) >= 0 and neighbours.near.max(initial=0) <= n  # `n`: the vertex of nothing
    for rows, cols, _ in neighbours.tail:
        assert cols.min() >= 0 and cols.max() < n and rows.max() < n
    assert len(terms.reads) if slot_rows == 0.0 else not len(terms.reads)  # whole slots exercised, or the tail alone


@pytest.mark.parametrize("n_joints, loop", [(12, False), (12, True)])
def test_wrapped_gathers_are_the_default_modes_bits(n_joints, loop, monkeypatch):
    _, entries, terms, rng = _layout(n_joints, loop, 0.0, monkeypatch)
    w = np.append(rng.random(len(entries.col)), 0.0)
    got = terms.apply(w, np.empty_like(w))
    monkeypatch.setattr(smoothing_layout, "GATHER", "raise")
    want = terms.apply(w, np.empty_like(w))
    assert got.tobytes() == want.tobytes()
