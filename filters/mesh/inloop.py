"""Which loop holds which point: the crossing-number test (one point, or many point-loop
pairs at once) and the outer/nested classification of a family's loops. Loops come from
lazyrig.mesh.contours (duck-typed here: that module imports this one)."""
from __future__ import annotations

import functools
import math
import weakref

import numpy as np

from lazyrig.mesh.thresholds import MESH_THRESHOLDS as TOL
from lazyrig.mesh.vec import norm, norm_rows

AXIS_SWITCH_COS = 0.9  # not tuning: an in-plane axis is built from the coordinate axis least aligned with the normal
BASIS_CACHE = 4096  # not tuning: plane bases remembered (the re-cuts ask for the same normals again)
FEW_LOOPS = 6  # not tuning: up to this many loops (a limb re-cut), pair by pair is cheaper than all pairs at once


def point_in_loop(loops, c: int, point: np.ndarray) -> bool:
    """Crossing-number test of `point` (projected into the loop's plane) against loop c.

    An open curve (loose ends left after bridging) has no inside; for it the test is "within
    0.9 of its radius from its centre", which, unlike a crossing count, does not depend on
    the direction of the test ray (i.e. on how the body is turned)."""
    return bool(loops_holding(loops, (c,), point))


def loops_holding(loops, ids, point: np.ndarray) -> list:
    """The ids c (in order) whose loop holds `point`: point_in_loop(loops, c, point) for each,
    the point's plane coordinates found once; several loops' segments tested in one pass
    (the same operations on the same numbers as loop by loop)."""
    u, w, au, aw, bu, bw, ends, ptr, sealed = _projections(loops)
    py, px = float(point @ w), float(point @ u)
    if len(ids) > 1:
        return _holding_at_once(loops, np.asarray(ids, dtype=np.int64), point, (au, aw, bu, bw), px, py)
    held = []
    for c in ids:
        if not sealed[c]:
            if norm(point - loops.centroid[c]) < TOL.open_loop_inside * loops.radius[c]:
                held.append(c)
            continue
        lo, hi = ptr[c], ptr[c + 1]
        crossing = ((aw[lo:hi] > py) != (bw[lo:hi] > py)).nonzero()[0]  # none crossing: no count, an even one
        # The few crossings in Python floats: the same IEEE operations as the array expression
        # ax + (py - ay) / (by - ay) * (bx - ax) (by != ay on a crossing, so no division by zero).
        count = 0
        for ax, ay, bx, by in ends[lo:hi][crossing].tolist():
            count += ax + (py - ay) / (by - ay) * (bx - ax) > px
        if count % 2 == 1:
            held.append(c)
    return held


def _holding_at_once(loops, ids: np.ndarray, point: np.ndarray, proj: tuple, px: float, py: float) -> list:
    """loops_holding for several ids: every crossing of their segments with the ray at once."""
    au, aw, bu, bw = proj
    start, stop = loops.seg_ptr[ids], loops.seg_ptr[ids + 1]
    count = stop - start
    owner = np.repeat(np.arange(len(ids)), count)
    seg = np.arange(int(count.sum())) + np.repeat(start - (count.cumsum() - count), count)
    ay, by = aw[seg], bw[seg]
    crosses = (ay > py) != (by > py)
    ay, by, owner, seg = ay[crosses], by[crosses], owner[crosses], seg[crosses]
    ax, bx = au[seg], bu[seg]
    xi = ax + (py - ay) / (by - ay) * (bx - ax)
    held = np.bincount(owner[xi > px], minlength=len(ids)) % 2 == 1
    if loops.sealed is not None and not loops.sealed[ids].all():
        for i in np.flatnonzero(~loops.sealed[ids]):  # an open curve: near its centre instead
            held[i] = norm(point - loops.centroid[ids[i]]) < TOL.open_loop_inside * loops.radius[ids[i]]
    return [c for c, h in zip(ids.tolist(), held.tolist()) if h]


_PROJECTED: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


def _projections(loops) -> tuple[np.ndarray, ...]:
    """The plane basis (u, w) of `loops` and every segment end in it: u, w, seg_p0 @ u,
    seg_p0 @ w, seg_p1 @ u, seg_p1 @ w, those four as the columns of one (S, 4) array, and
    seg_ptr and sealed (True when unknown) as lists, computed once per Loops (a row's product
    does not depend on the other rows, so the bits are those of projecting one loop's rows alone)."""
    try:
        got = _PROJECTED.get(loops)
    except TypeError:  # a duck-typed loops object without weak references or a hash: not kept
        got = None
    if got is None:
        u, w = plane_basis(loops.normal)
        au, aw, bu, bw = loops.seg_p0 @ u, loops.seg_p0 @ w, loops.seg_p1 @ u, loops.seg_p1 @ w
        sealed = [True] * (len(loops.seg_ptr) - 1) if loops.sealed is None else loops.sealed.tolist()
        got = (u, w, au, aw, bu, bw, np.stack([au, aw, bu, bw], axis=1), loops.seg_ptr.tolist(), sealed)
        try:
            _PROJECTED[loops] = got
        except TypeError:
            pass
    return got


def points_in_loops(loops, ids: np.ndarray, points: np.ndarray) -> np.ndarray:
    """point_in_loop(loops, ids[i], points[i]) for every i at once (bool array)."""
    ids = np.asarray(ids, dtype=np.int64)
    out = np.zeros(len(ids), dtype=bool)
    if len(ids) == 0:
        return out
    points = np.broadcast_to(points, (len(ids), 3))
    sealed = np.ones(len(ids), dtype=bool) if loops.sealed is None else loops.sealed[ids]
    for i in np.flatnonzero(~sealed).tolist():  # an open curve: point_in_loop's test for it, without its set-up
        c = int(ids[i])
        out[i] = norm(points[i] - loops.centroid[c]) < TOL.open_loop_inside * loops.radius[c]
    rows = sealed.nonzero()[0]
    if len(rows) == 0:
        return out
    u, w = plane_basis(loops.normal)
    px = np.array([float(points[i] @ u) for i in rows])
    py = np.array([float(points[i] @ w) for i in rows])
    start, stop = loops.seg_ptr[ids[rows]], loops.seg_ptr[ids[rows] + 1]
    count = stop - start
    owner = np.repeat(np.arange(len(rows)), count)
    seg = np.arange(int(count.sum())) - np.repeat(count.cumsum() - count, count) + start.repeat(count)
    a, b = loops.seg_p0.take(seg, axis=0), loops.seg_p1.take(seg, axis=0)
    ay, by, qy = a @ w, b @ w, py[owner]
    crosses = (ay > qy) != (by > qy)
    a, b = a.compress(crosses, axis=0), b.compress(crosses, axis=0)
    owner, ay, by, qy = owner[crosses], ay[crosses], by[crosses], qy[crosses]
    t = (qy - ay) / (by - ay)
    ax = a @ u
    xi = ax + t * (b @ u - ax)
    hits = np.bincount(owner[xi > px[owner]], minlength=len(rows))
    out[rows] = hits % 2 == 1
    return out


def plane_basis(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors spanning the plane with normal n."""
    return _plane_basis_cached(float(n[0]), float(n[1]), float(n[2]))


@functools.lru_cache(maxsize=BASIS_CACHE)
def _plane_basis_cached(x: float, y: float, z: float) -> tuple[np.ndarray, np.ndarray]:
    # u = n x e, with e the coordinate axis least aligned with n; w = n x u.
    """plane_basis for one normal, remembered (the re-cuts ask for the same normals again)."""
    if abs(x) < AXIS_SWITCH_COS:
        u = np.array([0.0, z, -y])
    else:
        u = np.array([-z, 0.0, x])
    u /= math.sqrt(float(u @ u))
    w = np.array([y * u[2] - z * u[1], z * u[0] - x * u[2], x * u[1] - y * u[0]])
    return u, w


def _same_plane_pairs(plane: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Every ordered pair (c, other) of distinct loops on one plane (loops sorted by plane)."""
    n = len(plane)
    starts = np.flatnonzero(np.r_[True, plane[1:] != plane[:-1]])
    size = np.diff(np.r_[starts, n])
    group = np.repeat(np.arange(len(starts)), size)
    per = size[group]  # loops on each loop's plane
    c = np.repeat(np.arange(n), per)
    first = per.cumsum() - per
    other = starts[group][c] + (np.arange(len(c)) - first[c])
    keep = c != other
    return c[keep], other[keep]


def outer_mask(loops) -> np.ndarray:
    """Loops whose centre is neither inside a larger loop of the same plane nor within 0.9 of
    its radius from that loop's centre (separately modelled shells nested in or overlapping
    the body -- boots over legs, a head tucked into a neck, a sleeve -- count once)."""
    outer = np.ones(loops.n, dtype=bool)
    if loops.n < 2:
        return outer
    if loops.n <= FEW_LOOPS:
        return _outer_mask_few(loops, outer)
    c, big = _same_plane_pairs(loops.plane)
    larger = loops.area[big] > loops.area[c]
    c, big = c[larger], big[larger]
    if len(c) == 0:
        return outer
    near = norm_rows(loops.centroid.take(c, axis=0) - loops.centroid.take(big, axis=0)) < TOL.nested_loop * loops.radius[big]
    outer[c[near]] = False
    u, w = plane_basis(loops.normal)
    cu, cw = loops.centroid @ u, loops.centroid @ w
    pu, pw = loops.seg_p0 @ u, loops.seg_p0 @ w
    at = loops.seg_ptr[:-1]
    lo_u, hi_u = np.minimum.reduceat(pu, at), np.maximum.reduceat(pu, at)
    lo_w, hi_w = np.minimum.reduceat(pw, at), np.maximum.reduceat(pw, at)
    # The bounding box of the larger loop holding the centre is a cheap necessary condition
    # for the crossing test.
    boxed = (lo_u[big] <= cu[c]) & (cu[c] <= hi_u[big]) & (lo_w[big] <= cw[c]) & (cw[c] <= hi_w[big])
    test = boxed & ~near
    inside = points_in_loops(loops, big[test], loops.centroid[c[test]])
    outer[c[test][inside]] = False
    return outer


def _outer_mask_few(loops, outer: np.ndarray) -> np.ndarray:
    """outer_mask pair by pair (few loops: fewer array calls than forming every pair); each
    loop's bounding box in the plane found once, from the same row products as loop by loop."""
    u, w = plane_basis(loops.normal)
    cu, cw = (loops.centroid @ u).tolist(), (loops.centroid @ w).tolist()
    plane, area, radius = loops.plane.tolist(), loops.area.tolist(), loops.radius.tolist()
    box = None
    for c in range(loops.n):
        for big in [b for b in range(loops.n) if plane[b] == plane[c] and area[b] > area[c]]:
            if norm(loops.centroid[c] - loops.centroid[big]) < TOL.nested_loop * radius[big]:
                outer[c] = False
                break
            box = _boxes(loops, u, w) if box is None else box
            lo_u, hi_u, lo_w, hi_w = box
            if not (lo_u[big] <= cu[c] <= hi_u[big] and lo_w[big] <= cw[c] <= hi_w[big]):
                continue  # cheap necessary condition for the crossing test
            if point_in_loop(loops, int(big), loops.centroid[c]):
                outer[c] = False
                break
    return outer


def _boxes(loops, u: np.ndarray, w: np.ndarray) -> tuple[list, list, list, list]:
    """Per loop, the min and max of its segments' starts along u and along w."""
    at = loops.seg_ptr[:-1]
    pu, pw = loops.seg_p0 @ u, loops.seg_p0 @ w
    return (np.minimum.reduceat(pu, at).tolist(), np.maximum.reduceat(pu, at).tolist(),
            np.minimum.reduceat(pw, at).tolist(), np.maximum.reduceat(pw, at).tolist())
