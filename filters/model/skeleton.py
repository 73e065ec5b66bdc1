"""Skeleton and motion models shared by every format, step and exporter.

A skeleton is a rooted tree of joints stored as flat arrays in topological order (a parent
always comes before its children), so that forward kinematics is one pass over the joints
with numpy doing the per-frame work. Local transforms follow the BVH convention:
``world_j = world_parent @ T(offset_j) @ R_j``.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np


@dataclass(frozen=True, eq=False)
class Skeleton:
    """Joint names, parent indices (-1 for the root) and rest offsets from the parent.

    `end_effector[j]` marks joints that come from an end site (BVH ``End Site``, ASF leaf bone
    tip); they have no channels of their own. The root's offset is its rest position.
    """

    names: tuple[str, ...]
    parents: np.ndarray  # (J,) int64, -1 for the root
    offsets: np.ndarray  # (J, 3) float64
    end_effector: np.ndarray  # (J,) bool

    def __post_init__(self) -> None:
        parents = np.asarray(self.parents, dtype=np.int64)
        offsets = np.asarray(self.offsets, dtype=np.float64).reshape(-1, 3)
        flags = np.asarray(self.end_effector, dtype=bool)
        object.__setattr__(self, "names", tuple(self.names))
        object.__setattr__(self, "parents", parents)
        object.__setattr__(self, "offsets", offsets)
        object.__setattr__(self, "end_effector", flags)
        n = len(self.names)
        if not (parents.shape == (n,) and offsets.shape == (n, 3) and flags.shape == (n,)):
            raise ValueError("names, parents, offsets and end_effector must have one row per joint")
        if n == 0:
            raise ValueError("a skeleton needs at least one joint")
        if parents[0] != -1 or np.any(parents[1:] < 0) or np.any(parents[1:] >= np.arange(1, n)):
            raise ValueError("joints must be in topological order with a single root at index 0")
        if len(set(self.names)) != n:
            raise ValueError("joint names must be unique")

    @property
    def n_joints(self) -> int:
        return len(self.names)

    def index(self, name: str) -> int:
        """Index of the joint called `name`."""
        return self.names.index(name)

    @cached_property
    def children(self) -> tuple[tuple[int, ...], ...]:
        """Children of each joint, in file order."""
        kids: list[list[int]] = [[] for _ in self.names]
        for j, p in enumerate(self.parents[1:], start=1):
            kids[p].append(j)
        return tuple(tuple(k) for k in kids)

    @cached_property
    def degree(self) -> np.ndarray:
        """Number of neighbours in the tree: parent (0 or 1) plus children."""
        deg = np.bincount(self.parents[1:], minlength=self.n_joints)
        deg[1:] += 1
        return deg.astype(np.int64)

    @cached_property
    def leaves(self) -> np.ndarray:
        """Indices of joints without children (the chain ends)."""
        return np.flatnonzero(np.bincount(self.parents[1:], minlength=self.n_joints) == 0)

    @cached_property
    def rest_positions(self) -> np.ndarray:
        """World positions in the rest pose (all local rotations identity)."""
        pos = self.offsets.copy()
        for j in range(1, self.n_joints):
            pos[j] += pos[self.parents[j]]
        return pos

    @cached_property
    def chains(self) -> tuple[tuple[int, ...], ...]:
        """Every root-to-leaf path, in leaf order."""
        out = []
        for leaf in self.leaves:
            path = [int(leaf)]
            while self.parents[path[-1]] >= 0:
                path.append(int(self.parents[path[-1]]))
            out.append(tuple(reversed(path)))
        return tuple(out)

    def depth_order(self) -> np.ndarray:
        """Joint indices sorted by tree depth (stable)."""
        depth = np.zeros(self.n_joints, dtype=np.int64)
        for j in range(1, self.n_joints):
            depth[j] = depth[self.parents[j]] + 1
        return np.argsort(depth, kind="stable")


@dataclass(frozen=True, eq=False)
class Motion:
    """Frames of a skeleton: root translation and local rotations, float64.

    `rotations[f, j]` is joint j's local rotation matrix at frame f (identity for end
    effectors). `root_translation[f]` is the root's world position at frame f.
    `translations`, when not None, holds per-frame local translations for every joint
    (joints without position channels repeat their offset); it exists for files that animate
    non-root positions.
    """

    skeleton: Skeleton
    frame_time: float
    root_translation: np.ndarray  # (F, 3)
    rotations: np.ndarray  # (F, J, 3, 3)
    translations: np.ndarray | None = None  # (F, J, 3) or None

    @property
    def n_frames(self) -> int:
        return int(self.rotations.shape[0])

    def local_translations(self) -> np.ndarray:
        """(F, J, 3) local translation of every joint at every frame."""
        if self.translations is not None:
            return self.translations
        t = np.broadcast_to(self.skeleton.offsets, (self.n_frames, self.skeleton.n_joints, 3)).copy()
        t[:, 0] = self.root_translation
        return t

    def _block_translations(self, sel) -> np.ndarray:
        """`local_translations()[sel]`, made for the selected frames only (a block of forward
        kinematics does not copy every frame's offsets)."""
        if self.translations is not None:
            return self.translations[sel]
        root = self.root_translation[sel]
        t = np.broadcast_to(self.skeleton.offsets, (len(root), self.skeleton.n_joints, 3)).copy()
        t[:, 0] = root
        return t

    def world_transforms(self, frames: slice | np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """World rotations (F, J, 3, 3) and positions (F, J, 3) for the chosen frames."""
        return self._forward(frames, leaf_rotations=True)

    def _forward(self, frames, leaf_rotations: bool) -> tuple[np.ndarray, np.ndarray]:
        """Forward kinematics; without `leaf_rotations` a joint without children has no world
        rotation computed (its rows are left unset): only its position is needed."""
        sel = slice(None) if frames is None else frames
        rot = self.rotations[sel]
        trans = self._block_translations(sel)
        world_r = np.empty_like(rot)
        world_p = np.empty_like(trans)
        world_r[:, 0] = rot[:, 0]
        world_p[:, 0] = trans[:, 0]
        parents = self.skeleton.parents
        has_child = np.zeros(self.skeleton.n_joints, dtype=bool)
        has_child[parents[parents >= 0]] = True
        for j in range(1, self.skeleton.n_joints):
            p = parents[j]
            if leaf_rotations or has_child[j]:
                world_r[:, j] = world_r[:, p] @ rot[:, j]
            world_p[:, j] = world_p[:, p] + np.einsum("fab,fb->fa", world_r[:, p], trans[:, j])
        return world_r, world_p

    def world_positions(self, frames: slice | np.ndarray | None = None) -> np.ndarray:
        """World joint positions (F, J, 3) for the chosen frames (the leaves' own rotations,
        which no position depends on, are not computed)."""
        return self._forward(frames, leaf_rotations=False)[1]


def topological_order(parents: np.ndarray) -> list[int]:
    """Joint indices with every parent before its children."""
    depth = np.zeros(len(parents), dtype=np.int64)
    for j in range(len(parents)):
        k, d = j, 0
        while parents[k] >= 0:
            k, d = parents[k], d + 1
        depth[j] = d
    return list(np.argsort(depth, kind="stable"))


def subtree_mask(parents: np.ndarray, roots) -> np.ndarray:
    """(J,) bool: `roots` and every joint below them (parents before children by index, as a
    BVH lists them, in one pass; any other order by `topological_order`)."""
    parents = np.asarray(parents, dtype=np.int64)
    inside = np.zeros(len(parents), dtype=bool)
    inside[np.asarray(roots, dtype=np.int64)] = True
    ordered = bool(np.all(parents < np.arange(len(parents))))
    for j in range(len(parents)) if ordered else topological_order(parents):
        if parents[j] >= 0 and inside[parents[j]]:
            inside[j] = True
    return inside
