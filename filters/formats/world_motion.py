"""Turn per-frame world matrices of a joint tree (from FBX or glTF) into a BVH-convention Motion.

Scene formats store each joint's local transform in its own oriented frame (pre-rotations,
bone rolls, scales), while :class:`lazyrig.model.skeleton.Motion` expects a rest pose in which every
local rotation is the identity and offsets are world vectors. Given the world matrices of the
rest pose and of every frame, the motion is rebuilt exactly:

* ``offset_j = p_j(rest) - p_parent(rest)`` (root: its rest position), zero below ZERO_OFFSET;
* ``M_j(f) = U_j(f) @ U_j(rest)^T`` (U: the rotation part of the world matrix, by polar
  decomposition so that scales and shears drop out), local ``R_j = M_parent^T @ M_j``;
* when some non-root joint moves relative to its parent in a way ``M_parent @ offset`` does not
  explain (animated translation or scale), ``Motion.translations`` holds
  ``M_parent^T @ (p_j - p_parent)`` per frame, so world positions are reproduced on every frame.
"""
from __future__ import annotations

import numpy as np

from lazyrig.model.skeleton import Motion, Skeleton

RIGID_TOLERANCE = 1e-6  # relative to the skeleton's extent: below this a child does not move on its bone
# Rest offsets shorter than this (relative to the extent) are zero: float32 noise of the exporter
# (Blender writes 1e-6 for the zero-length CMU finger bases), and zero-length bones matter to the fit.
ZERO_OFFSET = 1e-5
ORTHONORMAL_TOLERANCE = 1e-9  # columns-normalised matrices further from orthonormal get the SVD


def polar_rotation(m: np.ndarray) -> np.ndarray:
    """Nearest rotation (..., 3, 3) to each linear part (scale and shear removed; reflections too).

    Rotation x axis scale (every real rig) only needs its columns normalised; the SVD polar
    decomposition runs only on the matrices where that is not orthonormal (shear)."""
    m = np.asarray(m, dtype=np.float64)
    shape = m.shape
    flat = m.reshape(-1, 3, 3)
    norms = np.linalg.norm(flat, axis=1, keepdims=True)
    r = flat / np.where(norms > 0, norms, 1.0)
    err = np.abs(np.swapaxes(r, 1, 2) @ r - np.eye(3)).max(axis=(1, 2))
    det = np.einsum("fi,fi->f", np.cross(r[:, :, 0], r[:, :, 1]), r[:, :, 2])
    slow = (err > ORTHONORMAL_TOLERANCE) | (det <= 0)
    if np.any(slow):
        u, _, vt = np.linalg.svd(flat[slow])
        fix = u @ vt
        flip = np.linalg.det(fix) < 0
        if np.any(flip):
            u[flip, :, 2] *= -1
            fix = u @ vt
        r[slow] = fix
    return r.reshape(shape)


def motion_from_world(names, parents, end_effector, rest_world: np.ndarray, world: np.ndarray,
                      frame_time: float) -> Motion:
    """Motion whose forward kinematics gives the world joint positions of `world` (F, J, 4, 4);
    `rest_world` (J, 4, 4) is the pose where every local rotation is the identity."""
    parents = np.asarray(parents, dtype=np.int64)
    end_effector = np.asarray(end_effector, dtype=bool)
    rest_p = rest_world[:, :3, 3]
    offsets = rest_p.copy()
    offsets[1:] -= rest_p[parents[1:]]
    extent = float(np.ptp(rest_p, axis=0).max()) if len(parents) > 1 else 0.0
    short = np.linalg.norm(offsets, axis=1) < ZERO_OFFSET * extent
    short[0] = False
    offsets[short] = 0.0
    skeleton = Skeleton(names=list(names), parents=parents, offsets=offsets, end_effector=end_effector)
    n_frames, n_joints = world.shape[0], len(parents)
    u_rest = polar_rotation(rest_world[:, :3, :3])
    u = polar_rotation(world[:, :, :3, :3]) if n_frames else np.zeros((0, n_joints, 3, 3))
    m = u @ np.swapaxes(u_rest, -1, -2)[None]
    m[:, end_effector] = m[:, parents[end_effector]]  # end sites carry no rotation of their own
    rotations = m.copy()
    rotations[:, 1:] = np.swapaxes(m[:, parents[1:]], -1, -2) @ m[:, 1:]
    pos = world[:, :, :3, 3]
    local = np.zeros_like(pos)
    local[:, 0] = pos[:, 0]
    local[:, 1:] = np.einsum("fjba,fjb->fja", m[:, parents[1:]], pos[:, 1:] - pos[:, parents[1:]])
    tol = RIGID_TOLERANCE * max(extent, 1e-12)
    translations = None
    if n_frames and n_joints > 1 and np.abs(local[:, 1:] - offsets[None, 1:]).max() > tol:
        translations = local
    return Motion(skeleton=skeleton, frame_time=float(frame_time), root_translation=pos[:, 0].copy(),
                  rotations=rotations, translations=translations)
