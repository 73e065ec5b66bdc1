"""Finishing a retargeted clip as the clip options ask: the root's ground travel removed
(`--in-place`), frames resampled to another rate (`--fps`, slerp)."""
from __future__ import annotations

import numpy as np

from lazyrig.animate.retarget import continuous_quaternions
from lazyrig.animate.thresholds import ANIMATE_THRESHOLDS


def remove_ground_motion(root_translations: np.ndarray, up: np.ndarray) -> np.ndarray:
    """In place: the root's track (F, 3) with its displacement on the ground plane (normal
    `up`) removed, so it stays over its first-frame position; the vertical part is kept."""
    track = np.asarray(root_translations, dtype=np.float64)
    u = np.asarray(up, dtype=np.float64)
    u = u / np.linalg.norm(u)
    moved = track - track[:1]
    return track - (moved - np.outer(moved @ u, u))


def slerp_quaternions(q0: np.ndarray, q1: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Spherical interpolation of unit quaternions (..., 4) at fractions `t` (broadcast over the
    leading axes), the short way; nearly equal pairs fall back to normalised lerp."""
    q0 = np.asarray(q0, dtype=np.float64)
    q1 = np.asarray(q1, dtype=np.float64)
    t = np.asarray(t, dtype=np.float64)[..., None]
    dot = np.einsum("...k,...k->...", q0, q1)[..., None]
    q1 = np.where(dot < 0, -q1, q1)
    dot = np.abs(dot).clip(max=1.0)
    theta = np.arccos(dot)
    sin = np.sin(theta)
    near = sin < ANIMATE_THRESHOLDS.slerp_linear_below
    safe = np.where(near, 1.0, sin)
    w0 = np.where(near, 1.0 - t, np.sin((1.0 - t) * theta) / safe)
    w1 = np.where(near, t, np.sin(t * theta) / safe)
    out = w0 * q0 + w1 * q1
    return out / np.linalg.norm(out, axis=-1, keepdims=True)


def resample_clip(rotations: np.ndarray, translations: np.ndarray, frame_time: float,
                  fps: float) -> tuple[np.ndarray, np.ndarray, float]:
    """The clip resampled at `fps` over the same duration: rotations (F, J, 4) by slerp,
    translations (F, J, 3) by lerp, both between the two source frames around each new time.
    Returns (rotations, translations, new frame time)."""
    rot = np.asarray(rotations, dtype=np.float64)
    trans = np.asarray(translations, dtype=np.float64)
    n = rot.shape[0]
    step = 1.0 / float(fps)
    duration = (n - 1) * float(frame_time)
    count = int(np.floor(duration / step + ANIMATE_THRESHOLDS.resample_eps)) + 1
    src = np.arange(count) * (step / float(frame_time))  # new times in source frames
    i0 = np.minimum(np.floor(src + ANIMATE_THRESHOLDS.resample_eps).astype(np.int64), n - 1)
    i1 = np.minimum(i0 + 1, n - 1)
    frac = np.clip(src - i0, 0.0, 1.0)
    frac[i0 == i1] = 0.0
    t = np.broadcast_to(frac[:, None], (count, rot.shape[1]))
    new_rot = continuous_quaternions(slerp_quaternions(rot[i0], rot[i1], t))
    new_trans = trans[i0] + frac[:, None, None] * (trans[i1] - trans[i0])
    return new_rot, new_trans, step
