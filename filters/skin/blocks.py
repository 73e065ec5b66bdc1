"""Per-skin bookkeeping of the Gaussian ATTACH's blocks (`gaussian.skin_vertices`), done once a skin rather
than once a block: the blocks' top-4 rows gathered into the point tables in one pass at the end, and a label's
bone set taken from every bone's (`BoneSet.of_owners`) where it holds whole owners."""
from __future__ import annotations

from typing import Callable

import numpy as np

from lazyrig.skin.weights import MAX_INFLUENCES


class Blocks:
    """The (rows, joints, weights) of each block of one `skin_vertices` call, kept until `tables`: one gather
    of all of them (a scatter per block cost two index tables and two fancy writes a block)."""

    def __init__(self, n: int) -> None:
        self.n = n
        self.rows: list[np.ndarray] = []
        self.joints: list[np.ndarray] = []
        self.weights: list[np.ndarray] = []
        self.again: list[bool] = []

    def add(self, rows: np.ndarray, joints: np.ndarray, weights: np.ndarray, again: bool = False) -> None:
        """A block's rows (unique within it) and their (rows, 4) joints and weights; `again`: rows weighed a
        second time (a pruned label's tie rows), whose second weighing wins over their first."""
        self.rows.append(rows)
        self.joints.append(joints)
        self.weights.append(weights)
        self.again.append(again)

    def tables(self) -> tuple[np.ndarray, np.ndarray]:
        """(n, 4) joints int64 and weights float64 of every point: its block's row (its last weighing);
        a point in no block joint 0 weight 0 (the zero row appended last)."""
        zero = [np.zeros((1, MAX_INFLUENCES), dtype=np.int64)], [np.zeros((1, MAX_INFLUENCES))]
        joints, weights = np.concatenate(self.joints + zero[0]), np.concatenate(self.weights + zero[1])
        at = np.full(self.n, len(joints) - 1, dtype=np.int64)
        first = np.cumsum([0] + [len(r) for r in self.rows])
        for later in (False, True):  # each pass's rows unique: the first weighings, then the tie rows' second
            mine = [k for k, again in enumerate(self.again) if again == later]
            if mine:
                at[np.concatenate([self.rows[k] for k in mine])] = np.concatenate([np.arange(first[k], first[k + 1]) for k in mine])
        return joints.take(at, axis=0), weights.take(at, axis=0)


def label_set(every, bones: np.ndarray, made: Callable[[], object]):
    """The BoneSet of a label's `bones` (B,) bool of `every`'s columns: `every.of_owners` where they hold each
    owner whole (its entries are those of `of` on the same bones: the same bits), else `made()` (`BoneSet.of`:
    an owner's longest bone among those kept)."""
    some = np.logical_or.reduceat(bones, every.starts)
    if np.array_equal(some, np.logical_and.reduceat(bones, every.starts)):
        return every.of_owners(some)
    return made()
