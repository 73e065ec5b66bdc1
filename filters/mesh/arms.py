"""Arms, coarse: either as tubes of family-0 loops beside the torso (V and A poses) or, with
family 1 (planes across the left-right axis), as the tube followed inwards from each lateral
extreme (T and A poses). The family whose tubes are longer relative to their radius wins (a
limb cut across is long and thin; a limb cut along its length is short and fat)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lazyrig.mesh.contours import Loops, point_in_loop
from lazyrig.mesh.nearest import kd_tree
from lazyrig.mesh.refusal import Refusal
from lazyrig.mesh.thresholds import MESH_THRESHOLDS as TOL
from lazyrig.mesh.torso import Family0
from lazyrig.mesh.tubes import follow, level_index, slice_family
from lazyrig.mesh.vec import median, norm


@dataclass
class ArmTube:
    """One arm's coarse centres, median radius and quality (length over radius)."""

    points: np.ndarray  # coarse centres (n, 3)
    radius: float
    quality: float
    family: int


def _tube_quality(points: np.ndarray, radii: np.ndarray) -> float:
    """Length over radius of a tube (long and thin = a limb cut across); 0 for finger-thin tubes."""
    if len(points) < 3:
        return 0.0
    r = float(np.median(radii))
    if r < TOL.min_limb_radius:
        return 0.0
    span = float(np.linalg.norm(points[-1] - points[0]))  # end to end: zigzags do not count
    return span / r


def _side_beside_body(fam: Family0, k: int, c: int, cen: int | None, used: set) -> int | None:
    """Which side (+1 left, -1 right) family-0 loop c of level k lies on beside the torso (or,
    below the crotch, outside the legs); None when it is part of the body or between the legs."""
    L = fam.loops
    if cen is not None:
        if point_in_loop(L, cen, L.centroid[c]):
            return None
        dx = L.centroid[c][0] - L.centroid[cen][0]
        if abs(dx) < TOL.beside_torso * L.radius[cen]:
            return None  # in front of or behind the torso, not beside it
        return 1 if dx > 0 else -1
    legs_here = [q for q in fam.by_level[k] if q in used]
    if any(point_in_loop(L, q, L.centroid[c]) for q in legs_here):
        return None
    # Beside the legs, not between them: outside the outermost leg on its side.
    xs = L.centroid[c][0]
    side = 1 if xs > 0 else -1
    if any(side * xs < side * L.centroid[q][0] + L.radius[q] for q in legs_here):
        return None
    return side


def _extend_tubes(L: Loops, active: list, tubes: list, k: int, c: int, plane: list, radius: list) -> None:
    """Append loop c (level k) to the nearest recent tube of its side, or start a new tube
    (`plane`, `radius`: L's, as Python numbers)."""
    best, bd = None, None
    for t in active:
        last = t[-1]
        if k - plane[last] > TOL.arm_tube_gap:
            continue
        dd = norm(L.centroid[c] - L.centroid[last])  # np.linalg.norm's bits (a dot product), without its overhead
        if dd <= TOL.arm_tube_link * max(radius[c], radius[last]) and (bd is None or dd < bd):
            best, bd = t, dd
    if best is None:
        t = [c]
        active.append(t)
        tubes.append(t)
    elif plane[best[-1]] != k:
        best.append(c)


def _family0_tubes(fam: Family0) -> dict:
    """Per side, the tubes of family-0 loops beside the body (lists of loop ids, bottom up)."""
    L = fam.loops
    used = set(fam.central) | {c for p in fam.leg_paths.values() for c in p} | {c for p in fam.leg_up.values() for c in p}
    central_at = {int(L.plane[c]): c for c in fam.central}
    crotch_y = fam.offsets[fam.crotch_level]
    tubes: dict[int, list] = {1: [], -1: []}
    active: dict[int, list] = {1: [], -1: []}
    plane, radius, low = L.plane.tolist(), L.radius.tolist(), crotch_y - TOL.arm_tube_below_crotch  # read once
    for k, offset in enumerate(fam.offsets.tolist()):
        if offset < low:
            continue
        cen = central_at.get(k)
        for c in fam.by_level[k].tolist():
            if c in used or radius[c] < TOL.arm_loop_min_radius:
                continue
            side = _side_beside_body(fam, k, c, cen, used)
            if side is not None:
                _extend_tubes(L, active[side], tubes[side], k, c, plane, radius)
    return tubes


def arms_family0(fam: Family0) -> dict:
    """Tubes of family-0 loops beside the torso (V and A poses), per side (+1 left, -1 right)."""
    L = fam.loops
    tubes = _family0_tubes(fam)
    out = {}
    pools = {}
    for side in (1, -1):
        # Hanging arms end below the head: tubes reaching the top of the figure are hair,
        # ears or head parts.
        cands = [t for t in tubes[side] if len(t) >= 3 and L.centroid[t][:, 1].max() < TOL.arm_top_max]
        if not cands:
            continue
        pts = [L.centroid[t] for t in cands]
        q = [_tube_quality(p, L.radius[t]) for p, t in zip(pts, cands)]
        # Prefer the longest tube; hair hangs higher than hands, so break near-ties downwards.
        score = [qq - TOL.hair_height_weight * p[:, 1].min() for qq, p in zip(q, pts)]
        pools[side] = (cands, pts, q, score)
        i = int(np.argmax(score))
        out[side] = ArmTube(pts[i], float(np.median(L.radius[cands[i]])), q[i], 0)
    if len(pools) == 2:
        pair = _mirror_pair(pools[1][1], pools[-1][1], float(np.median(L.centroid[fam.central][:, 0])), pools[1][3], pools[-1][3])
        if pair is not None:  # a mirror-symmetric body: its arms are mirror images of each other
            for side, i in zip((1, -1), pair):
                cands, pts, q, _ = pools[side]
                out[side] = ArmTube(pts[i], float(np.median(L.radius[cands[i]])), q[i], 0)
    return out


def _mirror_pair(left: list, right: list, mid_x: float, s_left: list, s_right: list) -> tuple[int, int] | None:
    """Best-scoring (left, right) tube pair that mirror each other across x = mid_x (mean
    distance of each tube's mirrored points to the other tube within arm_mirror_tol), or None."""
    best = None
    for i, a in enumerate(left):
        tree = kd_tree(a)
        for j, b in enumerate(right):
            m = b * np.array([-1.0, 1.0, 1.0]) + np.array([2.0 * mid_x, 0.0, 0.0])
            d1 = float(tree.query(m)[0].mean())
            d2 = float(kd_tree(m).query(a)[0].mean())
            if max(d1, d2) <= TOL.arm_mirror_tol and (best is None or s_left[i] + s_right[j] > best[0]):
                best = (s_left[i] + s_right[j], i, j)
    return None if best is None else (best[1], best[2])


def _family1_path(loops: Loops, by_level: list, offsets: np.ndarray, side: int, crotch_y: float) -> list[int]:
    """Loop ids of one arm followed inwards from the lateral extreme of `side`."""
    order = range(len(offsets) - 1, -1, -1) if side > 0 else range(len(offsets))
    path: list[int] = []
    misses = 0
    heights, low = loops.centroid[:, 1].tolist(), crotch_y + TOL.f1_min_above_crotch  # each loop's height read once
    for k in order:
        ids = [c for c in by_level[k] if heights[c] > low]
        if not path:
            if ids:
                path.append(int(max(ids, key=lambda c: loops.area[c])))
            continue
        if side * offsets[k] < 0:
            break
        reach = max(TOL.f1_reach * loops.radius[path[-1]], TOL.f1_min_reach)
        nxt = follow(loops, path[-1], np.array(ids, dtype=np.int64), reach)
        if nxt is None:
            misses += 1  # a gap between separately modelled parts
            if misses > TOL.f1_max_misses:
                break
            continue
        misses = 0
        # Fingers widen into the palm; only a much wider section (the torso) ends the arm.
        widest = max(TOL.f1_widen_factor * median(loops.radius[path[-TOL.f1_widen_window:]]), TOL.f1_torso_radius)
        if len(path) >= TOL.f1_widen_window and loops.radius[nxt] > widest:
            break
        path.append(nxt)
    return path


def arms_family1(v, f, fam: Family0) -> tuple[dict, Loops]:
    """Per side, the tube followed inwards from the lateral extreme with planes across X."""
    x = v[:, 0]
    crotch_y = fam.offsets[fam.crotch_level]
    loops, offsets = slice_family(v, f, np.array([1.0, 0.0, 0.0]), float(x.min()), float(x.max()), TOL.family_spacing)
    by_level = level_index(loops, len(offsets))
    out = {}
    for side in (1, -1):
        path = _family1_path(loops, by_level, offsets, side, crotch_y)
        if len(path) >= 3:
            pts = loops.centroid[path]
            out[side] = ArmTube(pts, float(np.median(loops.radius[path])), _tube_quality(pts, loops.radius[path]), 1)
    return out, loops


def choose_arms(v, f, fam: Family0) -> tuple[dict, int, Loops]:
    """The arm tubes of the family whose tubes are longer relative to their radius."""
    a0 = arms_family0(fam)
    a1, loops1 = arms_family1(v, f, fam)
    q0 = sum(a0[s].quality for s in (1, -1)) if all(s in a0 for s in (1, -1)) else 0.0
    q1 = sum(a1[s].quality for s in (1, -1)) if all(s in a1 for s in (1, -1)) else 0.0
    if max(q0, q1) < TOL.min_arm_quality:
        raise Refusal("could not find two arms (no long, thin lateral limbs on both sides)")
    return (a0, 0, loops1) if q0 >= q1 else (a1, 1, loops1)
