"""Which way a joint tree faces (seed eq. 5 with fallbacks: OC, the feet, the mass, the file's
convention), for SEMANTICS; see `lazyrig.fit.semantics` for the rules."""
from __future__ import annotations

import numpy as np

from lazyrig.fit.joint_tree import unit
from lazyrig.fit.thresholds import FIT_THRESHOLDS, FitThresholds


def _horizontal(v: np.ndarray, up: np.ndarray) -> np.ndarray:
    """The part of a vector (or of each row) across `up`."""
    return v - np.outer(v @ up, up) if v.ndim == 2 else v - (v @ up) * up


def _feet_direction(pos: np.ndarray, parents: np.ndarray, leaves: np.ndarray, up: np.ndarray, size: float,
                    th: FitThresholds) -> np.ndarray | None:
    """Mean horizontal direction of the low chain ends' last segments that run like a foot (toes
    point forward), or None when no low end has a foot."""
    height = pos @ up
    low = leaves[height[leaves] <= height.min() + th.feet_band * size]
    feet = []
    for leaf in low:
        a = int(leaf)
        while parents[a] >= 0 and height[a] < height[leaf] + th.foot_rise * size:
            a = int(parents[a])
        v = pos[leaf] - pos[a]
        if np.linalg.norm(_horizontal(v, up)) >= th.foot_slope * abs(v @ up):  # a foot, not a shin
            feet.append(_horizontal(v, up))
    return np.mean(feet, axis=0) if feet else None


def _convention(up: np.ndarray, th: FitThresholds) -> np.ndarray:
    """The file's convention: +Z projected off up (-Y when up is along Z)."""
    conv = np.array([0.0, -1.0, 0.0]) if abs(up[2]) > th.z_up_cos else np.array([0.0, 0.0, 1.0])
    conv = _horizontal(conv, up)
    if np.linalg.norm(conv) < 1e-9:
        conv = _horizontal(np.array([1.0, 0.0, 0.0]), up)
    return unit(conv)


def seed_facing(pos: np.ndarray, parents: np.ndarray, leaves: np.ndarray, fork: int, up: np.ndarray, size: float,
                thresholds: FitThresholds = FIT_THRESHOLDS) -> tuple[np.ndarray, str]:
    """Facing from the seed's eq. 5 with the documented fallbacks, and which cue gave it."""
    th = thresholds
    o = pos[fork]
    oc = _horizontal(pos[leaves].mean(axis=0) - o, up)
    if np.linalg.norm(oc) >= th.facing_oc_min * size:
        return unit(oc), "oc"
    f = _feet_direction(pos, parents, leaves, up, size, th)
    if f is not None and np.linalg.norm(f) >= th.facing_feet_min * size:
        return unit(f), "feet"
    m = _horizontal(pos.mean(axis=0) - o, up)
    if np.linalg.norm(m) >= th.facing_mass_min * size:
        return unit(m), "mass"
    return _convention(up, th), "convention"
