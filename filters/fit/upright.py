"""Whether a pose is a standing body along an up (semantics use a motion's rest pose only then)."""
from __future__ import annotations

import numpy as np

from lazyrig.fit.joint_tree import ancestry, unit
from lazyrig.fit.thresholds import FIT_THRESHOLDS, FitThresholds


def rest_pose_is_upright(positions: np.ndarray, parents: np.ndarray, up: np.ndarray,
                         thresholds: FitThresholds = FIT_THRESHOLDS) -> bool:
    """True when a pose looks like a standing body along `up`: its extent along up is at least
    `rest_min_upright` of its largest horizontal extent (T-poses are about 1.0), and there are two
    feet: the lowest leaf and another leaf whose chains part at least `feet_below_fork` of the
    height above both (the hips, not one foot's toes), within `feet_level` of the height of each
    other. Bandai Namco's rest pose, where every bone points along +X, is not."""
    th = thresholds
    pos = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    parents = np.asarray(parents, dtype=np.int64)
    up = unit(np.asarray(up, dtype=np.float64))
    height = pos @ up
    vertical = float(np.ptp(height)) if len(pos) > 1 else 0.0
    horizontal = pos - np.outer(height, up)
    span = float(np.max(np.linalg.norm(horizontal[:, None, :] - horizontal[None, :, :], axis=2))) if len(pos) > 1 else 0.0
    if vertical <= 0 or vertical < th.rest_min_upright * span:
        return False
    anc = ancestry(parents)
    depth = anc.sum(axis=1)
    leaves = np.flatnonzero(np.bincount(parents[1:], minlength=len(parents)) == 0)
    lowest = int(leaves[np.argmin(height[leaves])])
    # Branch point of each leaf with the lowest one: their deepest common ancestor.
    common = anc[leaves] & anc[lowest][None, :]
    meet = np.argmax(np.where(common, depth[None, :], -1), axis=1)
    apart = height[meet] - np.maximum(height[leaves], height[lowest]) >= th.feet_below_fork * vertical
    if not apart.any():
        return False
    second = int(leaves[apart][np.argmin(height[leaves[apart]])])
    below = height[meet[np.flatnonzero(leaves == second)[0]]] - max(height[lowest], height[second])
    return bool(below >= th.feet_below_fork * vertical and abs(height[lowest] - height[second]) <= th.feet_level * vertical)
