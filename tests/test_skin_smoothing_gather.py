"""smoothing's gathers into `out=` take mode GATHER ("wrap", no copy through a temporary): exact only
while every index is in range, which the layout guarantees; checked here, with and without self-loops
and past 64 joints, and the wrapped gathers give the default mode's bits."""
from __future__ import annotations

import numpy as np
import pytest

from lazyrig.skin import smoothing
from lazyrig.skin.smoothing import _reach, _Slots, smoothing_step
from lazyrig.skin.weights import MAX_INFLUENCES, final_weights


def _grid(n: int) -> np.ndarray:
    """A triangulated n x n grid's faces."""
    i = np.arange(n * n).reshape(n, n)
    quads = np.stack([i[:-1, :-1].ravel(), i[:-1, 1:].ravel(), i[1:, 1:].ravel(), i[1:, :-1].ravel()], axis=1)
    return np.concatenate([quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]])


def _layout(n_joints: int, loop: bool, tail: int, monkeypatch):
    """A random skin's layout on a 20 x 20 grid (two lonely vertices; `loop`: faces naming a vertex twice)."""
    monkeypatch.setattr(smoothing, "TAIL_ENTRIES", tail)
    rng = np.random.default_rng(n_joints + 3 * loop)
    faces = _grid(20)
    if loop:
        faces = np.concatenate([faces, [[7, 7, 8], [40, 40, 40]]])
    n = 402
    step = smoothing_step(faces, n, 0.5)
    joints, weights = final_weights(rng.integers(0, n_joints, size=(n, MAX_INFLUENCES)),
                                    -np.sort(-rng.random((n, MAX_INFLUENCES)), axis=1))
    words = _reach(joints, weights > 0, n_joints, step, 4)
    return step, _Slots.of(step, words, n_joints), rng


@pytest.mark.parametrize("tail", [0, 10 ** 9])
@pytest.mark.parametrize("n_joints, loop", [(12, False), (12, True), (70, False)])
def test_every_gathered_index_is_in_range(n_joints, loop, tail, monkeypatch):
    step, slots, _ = _layout(n_joints, loop, tail, monkeypatch)
    size = len(slots.row)
    for reads in slots.reads + [slots.tail[1]]:
        assert reads.dtype.kind == "i" and (len(reads) == 0 or (reads.min() >= 0 and reads.max() <= size))  # `size`: the zero past the end
    for near in step.ring.slots:
        assert len(near) == 0 or (near.min() >= 0 and near.max() < len(step.by_size))
    assert slots.reads or tail  # the per-slot gathers were exercised (tail 0: every slot on its own)


@pytest.mark.parametrize("n_joints, loop", [(12, False), (12, True)])
def test_wrapped_gathers_are_the_default_modes_bits(n_joints, loop, monkeypatch):
    step, slots, rng = _layout(n_joints, loop, 0, monkeypatch)
    w = np.append(rng.random(len(slots.row)), 0.0)
    got = slots.apply(w, np.empty_like(w))
    monkeypatch.setattr(smoothing, "GATHER", "raise")
    want = slots.apply(w, np.empty_like(w))
    assert got.tobytes() == want.tobytes()
