"""Batched passes of COMPUTE_TRANS over all frames and joints at once: the motion's forward
kinematics one tree level at a time, and every joint's exported local rotations
(left_J R_J(f) right_J) as one small matrix product per joint over its frames.

Both work on rotations as entries: (9, J, F), row 3 i + j holding entry (i, j) of every
joint's matrices frame after frame, so each product is a few whole-array operations instead of
a small matrix product per frame and joint. The results equal the per-frame products within
rounding (not bit for bit: the sums are taken in another order)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lazyrig.mesh.vec import dot3
from lazyrig.model.skeleton import Motion

ENTRIES = 9  # entries of a 3 x 3 matrix: the rows of the entries layout (row 3 i + j: entry (i, j))
CHUNK = 1024  # frames per pass: the entries of that many frames' rotations (about 3 MB for 40 joints) at a time


def rotation_entries(rot: np.ndarray) -> np.ndarray:
    """Rotations (F, J, 3, 3) as entries (9, J, F), contiguous."""
    f, n = rot.shape[:2]
    return np.ascontiguousarray(rot.reshape(f, n, ENTRIES).transpose(2, 1, 0))


def tree_levels(parents: np.ndarray) -> list[np.ndarray]:
    """The non-root joints grouped by depth (1, 2, ...); parents come before their children (as
    a Motion lists them: the per-joint pass read them in that order too)."""
    parents = np.asarray(parents, dtype=np.int64)
    depth = np.zeros(len(parents), dtype=np.int64)
    for j in range(1, len(parents)):
        depth[j] = depth[parents[j]] + 1
    return [np.flatnonzero(depth == d) for d in range(1, int(depth.max(initial=0)) + 1)]


def world_positions(motion: Motion) -> np.ndarray:
    """World positions (F, J, 3) of every joint at every frame: forward kinematics a level of
    the tree at a time (CHUNK frames per pass); a leaf's own rotation is never composed."""
    parents = np.asarray(motion.skeleton.parents, dtype=np.int64)
    levels = tree_levels(parents)
    has_child = np.zeros(len(parents), dtype=bool)
    has_child[parents[parents >= 0]] = True
    out = np.empty((motion.n_frames, len(parents), 3))
    for s in range(0, motion.n_frames, CHUNK):
        sel = slice(s, s + CHUNK)
        out[sel] = _block_positions(motion, sel, levels, has_child).transpose(2, 1, 0)
    return out


def fork_floor(motion: Motion, fork: int, up: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(world positions (F, 3) of joint `fork`, each frame's lowest joint height along `up` (F,)):
    what COMPUTE_TRANS takes of the motion's forward kinematics, without every joint's world
    positions. The fork's chain is `world_positions`' (the same bits); the heights are carried
    down the tree as h_C = h_J + (W_J^T up) . t_C with W_C^T up = R_C^T (W_J^T up): 3 entries per
    joint instead of a world rotation's 9 (within rounding of (world_positions @ up))."""
    parents = np.asarray(motion.skeleton.parents, dtype=np.int64)
    up = np.asarray(up, dtype=np.float64)
    chain = [int(fork)]
    while parents[chain[-1]] >= 0:
        chain.append(int(parents[chain[-1]]))
    on_chain = [np.array([j]) for j in list(reversed(chain))[1:]]  # root to fork, one level each (none: the fork is the root)
    inner = np.zeros(len(parents), dtype=bool)
    inner[chain[1:]] = True
    has_child = np.zeros(len(parents), dtype=bool)
    has_child[parents[parents >= 0]] = True
    plan = HeightPlan.of(parents, has_child)
    track, lowest = np.empty((motion.n_frames, 3)), np.empty(motion.n_frames)
    for s in range(0, motion.n_frames, CHUNK):
        sel = slice(s, s + CHUNK)
        track[sel] = _block_positions(motion, sel, on_chain, inner)[:, fork].T if on_chain else \
            _root_positions(motion, sel).T
        lowest[sel] = _block_heights(motion, sel, plan, up).min(axis=0)
    return track, lowest


def fork_floor_key(fork: int, up: np.ndarray) -> tuple:
    """The memo key under which `fork_floor`'s result for this fork and up (its bits) is remembered
    on a motion (`animate.retarget.motion_fork_floor`; the motion cache seeds it: here, so that a
    cached rig reads it back without loading the retarget)."""
    return ("fork_floor", int(fork), np.asarray(up, dtype=np.float64).tobytes())


def _root_positions(motion: Motion, sel: slice) -> np.ndarray:
    """(3, F) the root's world positions of the frames `sel`."""
    return (motion.root_translation if motion.translations is None else motion.translations[:, 0])[sel].T


@dataclass(frozen=True)
class HeightPlan:
    """`_block_heights`' layout of a tree, made once per `fork_floor`: the joints by depth, each
    level's inner joints (those with children) before its leaves, so a level is a slice of the
    heights and its inner joints a slice of the turned ups and of the rotations (only inner
    joints' rotations are read: a leaf's never turns anything)."""

    order: np.ndarray  # (J,) the joints in the heights' layout (the root first)
    inner: np.ndarray  # (I,) the inner joints in the turned ups' and rotations' layout (the root first)
    levels: tuple  # per depth 1, 2, ...: (start, end, inner_end) of its slice of `order`, and its inner joints' start in `inner`
    parent_height: tuple  # per depth: (k,) each joint's parent's place in `order`
    parent_turned: tuple  # per depth: (k,) each joint's parent's place in `inner`

    @classmethod
    def of(cls, parents: np.ndarray, has_child: np.ndarray) -> "HeightPlan":
        """The plan of the tree `parents` (topological order) whose inner joints are `has_child`."""
        parents = np.asarray(parents, dtype=np.int64)
        order, inner, levels, up_h, up_t = [np.array([0])], [np.array([0])], [], [], []
        at_h, at_t = np.zeros(len(parents), dtype=np.int64), np.zeros(len(parents), dtype=np.int64)
        start, start_t = 1, 1
        for joints in tree_levels(parents):
            kids = joints[has_child[joints]]
            level = np.concatenate((kids, joints[~has_child[joints]]))
            up_h.append(at_h[parents[level]])
            up_t.append(at_t[parents[level]])
            at_h[level] = np.arange(start, start + len(level))
            at_t[kids] = np.arange(start_t, start_t + len(kids))
            levels.append((start, start + len(level), start + len(kids), start_t))
            order.append(level)
            inner.append(kids)
            start, start_t = start + len(level), start_t + len(kids)
        return cls(np.concatenate(order), np.concatenate(inner), tuple(levels), tuple(up_h), tuple(up_t))


def _block_heights(motion: Motion, sel: slice, plan: HeightPlan, up: np.ndarray) -> np.ndarray:
    """(J, F) every joint's world height along `up` at the frames `sel` (`fork_floor`), its rows in
    `plan.order`: per level, slices of the heights, turned ups and rotations (`HeightPlan`), one
    gather of the parents' turned ups."""
    local = rotation_entries(np.take(motion.rotations[sel], plan.inner, axis=1)).reshape(3, 3, len(plan.inner), -1)
    f = local.shape[-1]
    offsets = np.take(_local_offsets(motion, sel), plan.order, axis=1)
    turned = np.empty((3, len(plan.inner), f))  # W_J^T up of the inner joints
    height = np.empty((len(plan.order), f))
    height[0] = up @ _root_positions(motion, sel)
    for c in range(3):
        dot3(local[:, c, 0], up, in_order=True, out=turned[c, 0])
    for (a, b, kids_end, t), up_h, up_t in zip(plan.levels, plan.parent_height, plan.parent_turned):
        vp = np.take(turned, up_t, axis=1)  # (3, k, F)
        np.add(np.take(height, up_h, axis=0), dot3(vp, offsets[:, a:b], in_order=True), out=height[a:b])
        if kids_end > a:
            r = local[:, :, t : t + kids_end - a]  # (3, 3, k, F): column c of R_C is r[:, c]
            v = vp[:, : kids_end - a]
            for c in range(3):
                dot3(r[:, c], v, in_order=True, out=turned[c, t : t + kids_end - a])
    return height


def _local_offsets(motion: Motion, sel: slice) -> np.ndarray:
    """Local translations of the selected frames as (3, J, F) (or (3, J, 1): the offsets, when
    the file animates no joint but the root's position)."""
    if motion.translations is not None:
        return np.ascontiguousarray(motion.translations[sel].transpose(2, 1, 0))
    return np.ascontiguousarray(motion.skeleton.offsets.T[:, :, None])


def _block_positions(motion: Motion, sel: slice, levels: list, has_child: np.ndarray) -> np.ndarray:
    """(3, J, F) world positions of the frames `sel` (`world_positions`): per level, the parents'
    world rotations gathered once, for the positions and for the inner joints' rotations."""
    parents = motion.skeleton.parents
    local = rotation_entries(motion.rotations[sel]).reshape(3, 3, len(has_child), -1)
    f = local.shape[-1]
    offsets = _local_offsets(motion, sel)
    world_r = np.empty_like(local)
    world_p = np.empty((3, len(has_child), f))
    world_r[:, :, 0] = local[:, :, 0]
    world_p[:, 0] = _root_positions(motion, sel)
    for joints in levels:
        wp = world_r[:, :, parents[joints]]  # (3, 3, k, F)
        world_p[:, joints] = _moved(world_p[:, parents[joints]], wp, offsets[:, joints])
        inner = has_child[joints]
        if inner.any():
            world_r[:, :, joints[inner]] = _composed(wp if inner.all() else wp[:, :, inner], local[:, :, joints[inner]])
    return world_p


def _moved(start: np.ndarray, rot: np.ndarray, t: np.ndarray) -> np.ndarray:
    """start + rot[:, 0] t[0] + rot[:, 1] t[1] + rot[:, 2] t[2] (positions (3, k, F), rotation
    entries (3, 3, k, F), offsets (3, k, F or 1)), summed left to right into `start` (a fresh
    copy): the bits of the sum written out, one temporary instead of one per operation."""
    term = np.multiply(rot[:, 0], t[0])
    start += term
    for c in (1, 2):
        start += np.multiply(rot[:, c], t[c], out=term)
    return start


def _composed(wq: np.ndarray, r: np.ndarray) -> np.ndarray:
    """The products wq r as entries (3, 3, k, F), summed left to right in one buffer (the bits of
    wq[:, 0, None] r[None, 0] + wq[:, 1, None] r[None, 1] + wq[:, 2, None] r[None, 2])."""
    total = np.multiply(wq[:, 0, None], r[None, 0])
    term = np.empty_like(total)
    for c in (1, 2):
        total += np.multiply(wq[:, c, None], r[None, c], out=term)
    return total


def entries_map(left: np.ndarray, right: np.ndarray) -> np.ndarray:
    """(J, 9, 9) per joint kron(left_J, right_J^T): the matrix taking R's row-major entries to
    those of left_J @ R @ right_J (`local_entries`; made once for all frames' chunks)."""
    n = len(left)
    return np.einsum("jia,jkb->jikab", left, np.swapaxes(right, 1, 2)).reshape(n, ENTRIES, ENTRIES)


def local_entries(left: np.ndarray, rot: np.ndarray, right: np.ndarray, sel: slice,
                  kron: np.ndarray | None = None) -> np.ndarray:
    """(left_J @ R_J(f)) @ right_J of the frames `sel` as entries (9, J, F): per joint one
    (9, 9) x (9, F) product, the matrix kron(left_J, right_J^T) (`entries_map`, or `kron` when
    the caller made it already) taking R's row-major entries to the product's. The product
    reads R's entries where they are (each joint's (9, F) block a column-major matrix to BLAS)
    and writes each joint's rows straight into the (9, J, F) layout: the bits of the product on
    contiguous copies, without the two transposed copies."""
    f, n = rot[sel].shape[:2]
    if kron is None:
        kron = entries_map(left, right)
    out = np.empty((ENTRIES, n, f))
    np.matmul(kron, rot[sel].reshape(f, n, ENTRIES).transpose(1, 2, 0), out=out.transpose(1, 0, 2))
    return out
