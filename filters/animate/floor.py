"""The skinned surface's clip floor for COMPUTE_TRANS (`floor_gap`), and the forward
kinematics of a retargeted clip (`skinned_world`) it poses the surface with."""
from __future__ import annotations

import numpy as np

from lazyrig.animate.thresholds import ANIMATE_THRESHOLDS
from lazyrig.mesh.vec import dot3, percentile
from lazyrig.rotations import quat_to_matrix

BLAS_SINGLE_THREAD = 262144  # M N K of a product OpenBLAS runs on one thread (its GEMM_MULTITHREAD_THRESHOLD 4 x 65536)


def floor_gap(surface: tuple, bind_joints: np.ndarray, quats: np.ndarray, trans: np.ndarray, parents: np.ndarray,
              up: np.ndarray) -> float:
    """How far the standing part's clip floor (floor_percentile of the per-frame lowest point
    along `up`, on floor_frames frames spread over the clip) is below the body's floor at bind:
    the root's move along `up` that stands it there.
    `surface`: (vertices, skin joints, weights, standing (J,) bool); the standing part is the
    vertices mostly on those joints (the lower legs: a hand that reaches the floor in a clip of
    other proportions does not lift the feet off it), at most floor_vertices of them (the lowest
    at bind and a spread)."""
    th = ANIMATE_THRESHOLDS
    vertices, joints, weights, standing = (np.asarray(a) for a in surface)
    height = vertices @ up
    # (the weights' float64 values, taken from the rows kept: no (V, k) copies of the whole skin)
    on_legs = np.flatnonzero(_row_sums(np.where(np.take(standing, joints), weights, 0.0).astype(np.float64)) > th.standing_share)
    if len(on_legs) == 0:
        on_legs = np.arange(len(vertices))
    half = th.floor_vertices // 2
    keep = _kept_points(on_legs, height[on_legs], half, len(vertices))
    # (floor_frames evenly spread and rounded: at least one frame apart, so already distinct and ascending)
    frames = np.linspace(0, len(quats) - 1, min(len(quats), th.floor_frames)).round().astype(np.int64)
    used, slot = _used_joints(np.take(joints, keep, axis=0).astype(np.int64), len(standing))
    share = np.zeros((len(keep), len(used)))  # (K, U): each point's weight on each of those joints
    np.add.at(share, (np.repeat(np.arange(len(keep)), joints.shape[1]), slot.reshape(-1)),
              np.take(weights, keep, axis=0).astype(np.float64).reshape(-1))
    world_r, world_p = skinned_world(quats[frames], trans[frames], parents, only=used)
    turned_up = np.einsum("fjab,a->fjb", world_r[:, used], up)  # R^T up: up . R (x - p) = (R^T up) . (x - p)
    offset = (world_p[:, used] @ up) - np.einsum("fjb,jb->fj", turned_up, bind_joints[used])
    # a point's height is linear in its joints' (R^T up, offset): blend those by its weights, then one dot
    blended = _blocked_product(share, turned_up.transpose(1, 0, 2).reshape(len(used), -1))  # (K, F * 3)
    lowest = _row_dots(blended.reshape(len(keep), -1, 3), np.take(vertices, keep, axis=0))
    lowest += _blocked_product(share, np.ascontiguousarray(offset.T))
    return float(height.min() - percentile(lowest.min(axis=0), th.floor_percentile))


def _kept_points(on_legs: np.ndarray, height: np.ndarray, half: int, n: int) -> np.ndarray:
    """The points floor_gap poses, ascending: the `half` lowest of `on_legs` (by height, then by
    place: a stable sort's first `half`, chosen by a partition) and every (len / half)-th of them,
    as a mask over the `n` points (np.unique of the two lists: the same array)."""
    mark = np.zeros(n, dtype=bool)
    mark[on_legs[:: max(1, len(on_legs) // half)]] = True
    if len(on_legs) <= half:
        mark[on_legs] = True
        return np.flatnonzero(mark)
    tie = np.partition(height, half - 1)[half - 1]  # the half-th lowest height
    if np.isnan(tie):  # (NaN heights: the stable sort's own order)
        mark[on_legs[np.argsort(height, kind="stable")[:half]]] = True
        return np.flatnonzero(mark)
    mark[on_legs[height < tie]] = True
    mark[on_legs[np.flatnonzero(height == tie)[: half - np.count_nonzero(height < tie)]]] = True
    return np.flatnonzero(mark)


def _row_dots(a: np.ndarray, v: np.ndarray) -> np.ndarray:
    """(K, F) each a[k, f] (3,) dotted with v[k] (K, 3) in np.einsum("kfc,kc->kf", a, v)'s order on this
    numpy, (x + z) + y (`mesh.vec.dot3`), in whole-array passes instead of K F calls of its two-lane loop."""
    return dot3(np.moveaxis(a, -1, 0), v.T[:, :, None])


def _used_joints(joints: np.ndarray, n_joints: int) -> tuple[np.ndarray, np.ndarray]:
    """np.unique(joints, return_inverse=True) of joint ids in 0..n_joints - 1 (the few joints these
    points hang on, ascending, and each entry's place among them) by a count: the same arrays."""
    used = np.flatnonzero(np.bincount(joints.reshape(-1), minlength=n_joints))
    place = np.zeros(max(n_joints, len(used) and int(used[-1]) + 1), dtype=np.int64)
    place[used] = np.arange(len(used))
    return used, np.take(place, joints)


def _blocked_product(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a @ b (M, K) x (K, N) in blocks of rows whose M N K stays below BLAS_SINGLE_THREAD (OpenBLAS
    wakes its worker threads above it: on a few busy cores they spin and cost more CPU than the product)."""
    rows = max(1, BLAS_SINGLE_THREAD // max(1, b.shape[0] * b.shape[1]))
    out = np.empty((a.shape[0], b.shape[1]))
    for s in range(0, a.shape[0], rows):
        np.matmul(a[s : s + rows], b, out=out[s : s + rows])
    return out


def _row_sums(x: np.ndarray) -> np.ndarray:
    """Per row of (N, C) the sum of its entries, left to right (the bits of x.sum(axis=1) but for
    the sign of a zero sum), column by column: numpy's reduction over a few columns is slow."""
    out = x[:, 0].copy()
    for c in range(1, x.shape[1]):
        out += x[:, c]
    return out


def skinned_world(rotations_q: np.ndarray, translations: np.ndarray, parents: np.ndarray,
                  only: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """World rotations (F, J, 3, 3) and positions (F, J, 3) from local quaternions and
    translations (forward kinematics; used by tests and the report); with `only` (joint
    indices), just those joints and the chains above them (the other rows left unset)."""
    f, n = rotations_q.shape[:2]
    wanted = np.ones(n, dtype=bool) if only is None else _with_ancestors(parents, only)
    r = np.empty((f, n, 3, 3))
    r[:, wanted] = quat_to_matrix(rotations_q[:, wanted])
    wr, wp = np.empty_like(r), np.empty((f, n, 3))
    wr[:, 0], wp[:, 0] = r[:, 0], translations[:, 0]
    for j in np.flatnonzero(wanted[1:]) + 1:
        p = parents[j]
        wr[:, j] = wr[:, p] @ r[:, j]
        wp[:, j] = wp[:, p] + np.einsum("fab,fb->fa", wr[:, p], translations[:, j])
    return wr, wp


def _with_ancestors(parents: np.ndarray, joints: np.ndarray) -> np.ndarray:
    """(J,) bool: `joints` and every joint above them (the root included)."""
    wanted = np.zeros(len(parents), dtype=bool)
    for j in np.asarray(joints, dtype=np.int64):
        while j >= 0 and not wanted[j]:
            wanted[j], j = True, parents[j]
    wanted[0] = True
    return wanted
