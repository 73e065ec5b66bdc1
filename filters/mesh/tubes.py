"""Tubes through a family of parallel cuts: slice a family, index its outer loops per plane, and
follow one tube (a leg, the torso, an arm) from plane to plane."""
from __future__ import annotations

import bisect
import weakref

import numpy as np

from lazyrig.mesh.contours import Loops, join_loops
from lazyrig.mesh.inloop import loops_holding
from lazyrig.mesh.slicing import slice_planes
from lazyrig.mesh.thresholds import MESH_THRESHOLDS as TOL
from lazyrig.mesh.vec import FEW_ROWS, distances_to, median, norm, norm_rows

NEAR_MARGIN = 1.0 + 1e-9  # not tuning: covers the last-bit difference between two ways of computing a norm


def slice_family(v, f, normal, lo, hi, spacing) -> tuple[Loops, np.ndarray]:
    """Loops of the planes n . x = lo + spacing/2, ... below hi (holes bridged), and their offsets."""
    offsets = np.arange(lo + spacing / 2, hi, spacing)
    return join_loops(slice_planes(v, f, normal, offsets), gap_tol=TOL.gap_tol), offsets


def level_index(loops: Loops, n_planes: int) -> list[np.ndarray]:
    """Outer loops of each plane (nested shells dropped): the outer ids (loops are sorted by
    plane) cut at each plane's start, one slice per plane."""
    outer = loops.outer.nonzero()[0]
    starts = loops.plane.take(outer).searchsorted(np.arange(n_planes + 1)).tolist()
    return [outer[starts[k] : starts[k + 1]] for k in range(n_planes)]


def tube_reach(loops: Loops, c: int) -> float:
    """How far the next loop of a tube may lie from loop c."""
    return max(TOL.tube_reach * loops.radius[c], TOL.tube_min_reach)


_CENTRES: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


def _centre_rows(loops: Loops) -> list:
    """loops.centroid as lists of Python floats, converted once per Loops (tubes follow one
    family's loops level after level)."""
    rows = _CENTRES.get(loops)
    if rows is None:
        rows = _CENTRES[loops] = loops.centroid.tolist()
    return rows


def _distances(loops: Loops, ids: list, p: np.ndarray) -> np.ndarray | list:
    """norm_rows(loops.centroid[ids] - p): for a few ids a list of Python floats (vec.distances_to,
    the same bits without the array calls), else an array."""
    if len(ids) > FEW_ROWS:
        return norm_rows(loops.centroid.take(ids, axis=0) - p)
    rows = _centre_rows(loops)
    return distances_to([rows[c] for c in ids], p)


def follow(loops: Loops, prev: int, ids: np.ndarray, reach: float,
           prefer_large: bool = False, centre: np.ndarray | None = None) -> int | None:
    """Next loop of a tube: the loop containing the previous centre (nearest centre first, and
    not farther than 3 x reach: a sprawling loop that happens to enclose it is not the tube),
    else the nearest centre within `reach`. `centre` replaces the previous loop's centroid."""
    if len(ids) == 0:
        return None
    p = loops.centroid[prev] if centre is None else centre
    id_list = np.asarray(ids).tolist()
    d = _distances(loops, id_list, p)
    # Only loops about within contain_reach x reach can be the one returned: the containment
    # test runs on those (a margin over the row norms, the decision by norm as before).
    limit = TOL.contain_reach * reach * NEAR_MARGIN
    if isinstance(d, list):
        near = [c for c, x in zip(id_list, d) if x <= limit]
    else:
        near = np.compress(d <= limit, ids).tolist()
    # The nearest loop holding p (ties: the first in `ids`, as min() takes it): nearest first.
    ranked = [(norm(loops.centroid[c] - p), k) for k, c in enumerate(near)]
    for dist, k in sorted(ranked) if len(ranked) > 1 else ranked:
        if loops_holding(loops, (near[k],), p):
            if dist <= TOL.contain_reach * reach:
                return near[k]
            break
    d = np.asarray(d, dtype=np.float64)
    if prefer_large:  # the torso: relative distance, so a small part nearby does not win
        rel = np.where(d <= reach, d / (loops.radius[ids] + loops.radius[prev] + 1e-9), np.inf)
        i = int(np.argmin(rel))
        return int(ids[i]) if np.isfinite(rel[i]) else None
    i = int(np.argmin(d))
    return int(ids[i]) if d[i] <= reach else None


def track_tube(loops: Loops, by_level: list, start: int, step: int, max_gap: int = 2, jump: float | None = None,
               prefer_large: bool = False):
    """Follow a tube level by level from loop `start` in direction step (+1 up, -1 down)."""
    path = [start]
    xs = [float(loops.centroid[start][0])]  # the path's x, kept sorted: its median without a sort per level
    k = int(loops.plane[start])
    gaps = 0
    while True:
        k += step
        if k < 0 or k >= len(by_level):
            break
        # The torso: follow from the median of the last three centres, so one section where the
        # neck merges with a shoulder (a coarse mesh cut right at the shoulder tops) does not
        # lead the path off into that shoulder instead of the neck.
        centre = median(loops.centroid[path[-TOL.torso_follow_window:]], axis=0) if prefer_large else None
        if centre is not None:
            # ... nor a level or raised arm on one side, merged with its shoulder, into that arm:
            # the torso's axis stays near the path's median across the body
            axis_x = _sorted_median(xs)
            if abs(centre[0] - axis_x) > TOL.trunk_off_centre:
                centre[0] = axis_x
        nxt = follow(loops, path[-1], by_level[k], tube_reach(loops, path[-1]), prefer_large, centre)
        if nxt is None:
            gaps += 1
            if gaps > max_gap:
                break
            continue
        if jump is not None and len(path) >= 3:
            ref = median(loops.area[path[-TOL.tube_area_window:]])
            if loops.area[nxt] > jump * max(ref, 1e-12):
                break
        gaps = 0
        path.append(nxt)
        bisect.insort(xs, float(loops.centroid[nxt][0]))
    return path


def _sorted_median(xs: list) -> float:
    """vec.median of floats already sorted: the same middle value, or the same mean of the two
    (plus 0.0, as vec.median adds it: numpy's mean never gives -0.0)."""
    n = len(xs)
    return (xs[n // 2] if n % 2 else (xs[n // 2 - 1] + xs[n // 2]) / 2.0) + 0.0
