"""Joint-tree bookkeeping shared by SEMANTICS and the motion's anatomy: checks, ancestry, the
fork, segment and arc lengths (topologically ordered parents, root at index 0)."""
from __future__ import annotations

import numpy as np


def unit(v: np.ndarray) -> np.ndarray:
    """`v` scaled to length 1 (a zero vector stays zero)."""
    n = float(np.linalg.norm(v))
    return v / n if n > 0 else v


def check_tree(positions: np.ndarray, parents: np.ndarray) -> None:
    """Raise ValueError unless positions are (J, 3), finite, and parents a rooted topological order."""
    n = parents.shape[0]
    if positions.shape != (n, 3):
        raise ValueError("positions must be (J, 3) with one row per parent entry")
    if n == 0 or parents[0] != -1 or np.any(parents[1:] < 0) or np.any(parents[1:] >= np.arange(1, n)):
        raise ValueError("parents must be topologically ordered with a single root at index 0")
    if not np.all(np.isfinite(positions)):
        raise ValueError("joint positions must be finite")


def ancestry(parents: np.ndarray) -> np.ndarray:
    """anc[j, i] is True when i is j itself or one of its ancestors."""
    n = parents.shape[0]
    anc = np.zeros((n, n), dtype=bool)
    anc[0, 0] = True
    for j in range(1, n):
        anc[j] = anc[parents[j]]
        anc[j, j] = True
    return anc


def fork_joint(parents: np.ndarray, n_children: np.ndarray) -> int:
    """First joint, walking down from the root, with two or more children (the root itself
    for an unbranched chain)."""
    fork = 0
    while n_children[fork] == 1:
        fork = int(np.flatnonzero(parents == fork)[0])
    return fork if n_children[fork] >= 2 else 0


def segment_lengths(pos: np.ndarray, parents: np.ndarray) -> np.ndarray:
    """(J,) length of each joint's bone from its parent (0 for the root)."""
    seg = np.zeros(len(parents))
    seg[1:] = np.linalg.norm(pos[1:] - pos[parents[1:]], axis=1)
    return seg


def tree_arc_lengths(pos: np.ndarray, parents: np.ndarray) -> np.ndarray:
    """(J,) arc length from the root to each joint along the tree (the one arc of a joint tree)."""
    seg = segment_lengths(pos, parents)
    arc = np.zeros(len(parents))
    for j in range(1, len(parents)):
        arc[j] = arc[parents[j]] + seg[j]
    return arc


class JointTree:
    """A posed joint tree with children, bone lengths and arc lengths, for walking limbs."""

    def __init__(self, pos: np.ndarray, parents: np.ndarray):
        self.pos = pos
        self.parents = parents
        self.children: list[list[int]] = [[] for _ in range(len(parents))]
        for j in range(1, len(parents)):
            self.children[parents[j]].append(j)
        self.seg = segment_lengths(pos, parents)
        self.arc = tree_arc_lengths(pos, parents)
        self._up = [int(p) for p in parents]  # the parents as Python ints: walked joint by joint below

    def path(self, leaf: int) -> list[int]:
        """Joints from the root down to `leaf`."""
        up = self._up
        out = [int(leaf)]
        while up[out[-1]] >= 0:
            out.append(up[out[-1]])
        return out[::-1]

    def subtree(self, j: int) -> np.ndarray:
        """Sorted joints of j's subtree, j included."""
        out, stack = [], [j]
        while stack:
            k = stack.pop()
            out.append(k)
            stack.extend(self.children[k])
        return np.array(sorted(out), dtype=np.int64)

    def lca(self, a: int, b: int) -> int:
        """Lowest common ancestor of a and b."""
        pa = self.path(a)
        pb = set(self.path(b))
        for j in reversed(pa):
            if j in pb:
                return j
        return 0

    def depth(self, j: int) -> int:
        """Number of bones from the root to j."""
        d, up = 0, self._up
        while up[j] >= 0:
            j = up[j]
            d += 1
        return d
