"""Whether a pose is a standing body along an up (semantics use a motion's rest pose only then)."""
from __future__ import annotations

import math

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
    span = _largest_distance(horizontal) if len(pos) > 1 else 0.0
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


def _largest_distance(points: np.ndarray) -> float:
    """The largest distance between two of `points` (n, 3): the bits of the largest
    np.linalg.norm of their differences (the squares summed (x + y) + z, as its reduction does; the
    root of the largest sum, since a correctly rounded sqrt keeps the order), one root instead of n^2."""
    d = points[:, None, :] - points[None, :, :]
    d *= d
    return math.sqrt(float((d[..., 0] + d[..., 1] + d[..., 2]).max()))


def _shapes(children: list[list[int]]) -> list[int]:
    """Each joint's subtree shape as an id (equal ids: the same shape, its children's shapes
    alike), made from the leaves up without recursion: joints are in topological order, and a
    chain of thousands of joints is a skeleton too."""
    ids: dict = {}
    shape = [0] * len(children)
    for j in reversed(range(len(children))):
        shape[j] = ids.setdefault(tuple(sorted(shape[c] for c in children[j])), len(ids))
    return shape


def _walk(children: list[list[int]], j: int, shape: list[int]) -> list[int]:
    """Joints of j's subtree depth first, children in the order of their shapes (mirror twins alike)."""
    order, stack = [], [j]
    while stack:
        k = stack.pop()
        order.append(k)
        stack += sorted(children[k], key=lambda c: (shape[c], c), reverse=True)
    return order


def mirror_pairs(parents: np.ndarray) -> np.ndarray:
    """(K, 2) joints paired by structure alone: below each joint, the two children (and not
    three or more, as fingers are) whose subtrees have the same shape, joint for joint."""
    parents = np.asarray(parents, dtype=np.int64)
    children: list[list[int]] = [[] for _ in parents]
    for j in range(1, len(parents)):
        children[int(parents[j])].append(j)
    shape = _shapes(children)
    pairs = []
    for j in range(len(parents)):
        for c in children[j]:
            twins = [d for d in children[j] if shape[d] == shape[c]]
            if len(twins) == 2 and c == twins[0]:
                pairs += zip(_walk(children, twins[0], shape), _walk(children, twins[1], shape))
    return np.array(pairs, dtype=np.int64).reshape(-1, 2)


def tilt_degrees(positions: np.ndarray, parents: np.ndarray) -> float | None:
    """How far a pose's left-right axis is from the nearest coordinate axis, in degrees: the
    main direction between structural twins (`mirror_pairs`), the mirror plane's normal; None
    when fewer than `tilt_min_twins` twins stand apart (a rest pose that is not a body, a toy tree). Names a tilt in a refusal."""
    pos = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    pairs = mirror_pairs(parents)
    apart = pos[pairs[:, 0]] - pos[pairs[:, 1]] if len(pairs) else np.zeros((0, 3))
    size = float(np.ptp(pos, axis=0).max()) if len(pos) > 1 else 0.0
    apart = apart[np.linalg.norm(apart, axis=1) > FIT_THRESHOLDS.tilt_twin_apart * size] if size > 0 else apart[:0]
    if len(apart) < FIT_THRESHOLDS.tilt_min_twins:
        return None
    normal = np.linalg.svd(apart, full_matrices=False)[2][0]
    return float(np.degrees(np.arccos(min(1.0, float(np.abs(normal).max())))))


def tilt_note(rest: np.ndarray, parents: np.ndarray, thresholds: FitThresholds = FIT_THRESHOLDS) -> str:
    """A sentence naming the tilt when the rest pose's left-right axis is `tilt_named` degrees or
    more off every coordinate axis (such a file reads lying along an axis, or not at all), else ''."""
    tilt = tilt_degrees(rest, parents)
    if tilt is None or tilt < thresholds.tilt_named:
        return ""
    return (f"its rest pose is tilted {tilt:.0f} degrees off the coordinate axes (the line between its left "
            "and right limbs): lazyrig reads skeletons upright along X, Y or Z, so export it so")
