"""Conversions into FBX conventions: eEulerXYZ angles from rotations, the axis system of an
up vector, TimeMode of a frame rate, KTime, and FBX's column-major matrices."""
from __future__ import annotations

import numpy as np

from lazyrig.rotations import quat_to_matrix

KTIME_PER_SECOND = 46186158000  # FBX time unit
# GlobalSettings TimeMode enum values for common frame rates (FBX SDK FbxTime::EMode).
TIME_MODES = ((120.0, 1), (100.0, 2), (60.0, 3), (50.0, 4), (48.0, 5), (30.0, 6), (25.0, 10),
              (24.0, 11), (96.0, 15), (72.0, 16))
TIME_MODE_CUSTOM = 14
# Below this cos(y) an eEulerXYZ triple is at gimbal lock (x and z turn about one axis).
GIMBAL_LOCK_COS = 1e-9
# A frame rate within this fraction of a standard rate is that rate.
RATE_TOLERANCE = 1e-3


def euler_xyz_to_matrix(angles_rad: np.ndarray) -> np.ndarray:
    """(..., 3) FBX eEulerXYZ angles -> matrices Rz @ Ry @ Rx (X applied first)."""
    cx, cy, cz = np.moveaxis(np.cos(angles_rad), -1, 0)
    sx, sy, sz = np.moveaxis(np.sin(angles_rad), -1, 0)
    m = np.empty(np.shape(angles_rad)[:-1] + (3, 3))
    m[..., 0, 0] = cz * cy
    m[..., 0, 1] = cz * sy * sx - sz * cx
    m[..., 0, 2] = cz * sy * cx + sz * sx
    m[..., 1, 0] = sz * cy
    m[..., 1, 1] = sz * sy * sx + cz * cx
    m[..., 1, 2] = sz * sy * cx - cz * sx
    m[..., 2, 0] = -sy
    m[..., 2, 1] = cy * sx
    m[..., 2, 2] = cy * cx
    return m


def _wrap_near(angles: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """Add multiples of 2 pi to each angle so it lies within pi of `reference`."""
    return angles + 2 * np.pi * np.round((reference - angles) / (2 * np.pi))


def matrices_to_euler_xyz(m: np.ndarray) -> np.ndarray:
    """(F, J, 3, 3) rotation matrices -> (F, J, 3) continuous eEulerXYZ angles in radians.

    Each frame takes, of the two equivalent Euler triples (and their 2 pi shifts), the one
    nearest the previous frame's, so curves never jump by a full turn; at gimbal lock the X
    angle is held at the previous frame's value."""
    cy = np.hypot(m[..., 0, 0], m[..., 1, 0])
    locked = cy < GIMBAL_LOCK_COS
    y = np.arctan2(-m[..., 2, 0], cy)
    x = np.where(locked, np.arctan2(-m[..., 1, 2], m[..., 1, 1]), np.arctan2(m[..., 2, 1], m[..., 2, 2]))
    z = np.where(locked, 0.0, np.arctan2(m[..., 1, 0], m[..., 0, 0]))
    first = np.stack([x, y, z], axis=-1)
    second = np.stack([x + np.pi, np.pi - y, z + np.pi], axis=-1)
    out = np.empty_like(first)
    prev = first[0]
    lock_sign = np.sign(-m[..., 2, 0])  # +1: depends on x - z, -1: on x + z
    for f in range(first.shape[0]):
        a = _wrap_near(first[f], prev)
        b = _wrap_near(second[f], prev)
        pick_b = ((b - prev) ** 2).sum(-1) < ((a - prev) ** 2).sum(-1)
        best = np.where(pick_b[:, None], b, a)
        lk = locked[f]
        if lk.any():
            # Only x - z (y = +90) or x + z (y = -90) is fixed: keep x, move z to match.
            x0 = first[f, lk, 0]
            xp = prev[lk, 0] if f else x0
            s = lock_sign[f, lk]
            best[lk, 0] = xp
            best[lk, 1] = first[f, lk, 1]
            best[lk, 2] = np.where(s > 0, xp - x0, x0 - xp)
            best[lk] = _wrap_near(best[lk], prev[lk])
        out[f] = best
        prev = best
    return out


def quats_to_euler_degrees(quats: np.ndarray) -> np.ndarray:
    """(F, J, 4) x y z w quaternions -> (F, J, 3) continuous eEulerXYZ degrees."""
    return np.degrees(matrices_to_euler_xyz(quat_to_matrix(quats)))


def axis_system(up_axis) -> tuple[tuple[int, int], tuple[int, int], tuple[int, int]]:
    """(up, front, coord) as (axis index, sign) pairs, right-handed, for the input's up."""
    up = np.asarray(up_axis, dtype=np.float64)
    u = int(np.argmax(np.abs(up)))
    us = 1 if up[u] >= 0 else -1
    c = 2 if u == 0 else 0
    front = np.cross(np.eye(3)[c], us * np.eye(3)[u])
    fi = int(np.argmax(np.abs(front)))
    return (u, us), (fi, int(np.sign(front[fi]))), (c, 1)


def time_mode(fps: float) -> int:
    """GlobalSettings TimeMode for a frame rate (custom when it is no standard rate)."""
    for rate, mode in TIME_MODES:
        if abs(fps - rate) <= RATE_TOLERANCE * rate:
            return mode
    return TIME_MODE_CUSTOM


def nominal_rate(fps: float) -> float:
    """The standard rate `fps` rounds to (0.0333333 s frames are 30 fps), else `fps`: keys
    then fall exactly on the readers' frame grid instead of drifting off it."""
    for rate, _ in TIME_MODES:
        if abs(fps - rate) <= RATE_TOLERANCE * rate:
            return rate
    return fps


def translation_matrix(p) -> np.ndarray:
    """4x4 FBX matrix (16 doubles, column-major, translation in elements 12..14)."""
    m = np.eye(4)
    m[3, :3] = p
    return m.ravel()
