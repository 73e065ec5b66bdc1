"""k-means over lines (seed, section 2.4, eq. 7): fit k straight segments to candidate points.

Repeat: assign every point to its nearest segment; refit each segment to its points (principal
axis, clipped to the points' extent). Then merge two segments when one line fits their union
within the tolerance, and split a segment whose worst point is farther than the tolerance (at
that point's projection, or at the median when it is an end point). Stop when nothing merges or splits, or after `max_steps` rounds
(the seed's N_step). The tolerance is absolute in the points' units (callers pass a fraction
of body height).
"""
from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from lazyrig.mesh.thresholds import MESH_THRESHOLDS as TOL
from lazyrig.mesh.vec import dot3, norm, norm_rows

FIT_CACHE = 1024  # not tuning: distinct point groups whose fitted segment is remembered


@dataclass(frozen=True, eq=False)
class KLines:
    """Fitted segments, the segment of each point, the fit's error and the rounds it took."""

    segments: np.ndarray  # (k, 2, 3) endpoints, ordered along the principal direction
    labels: np.ndarray  # (n,) segment of each point
    error: float  # eq. (7): sum of point-to-segment distances
    steps: int


def _fit(points: np.ndarray) -> np.ndarray:
    """Segment along the points' principal axis, clipped to their extent (the rounds refit
    the same point groups again and again: each distinct group is fitted once)."""
    points = np.ascontiguousarray(points, dtype=np.float64)
    return _fit_group(points.tobytes()).copy()  # the caller may change its copy


@functools.lru_cache(maxsize=FIT_CACHE)
def _fit_group(raw: bytes) -> np.ndarray:
    """_fit of the (n, 3) float64 points held in `raw` (read-only result: it is shared)."""
    points = np.frombuffer(raw, dtype=np.float64).reshape(-1, 3).copy()  # a fresh aligned array, as the caller had
    seg = _fit_points(points)
    seg.setflags(write=False)
    return seg


@functools.lru_cache(maxsize=FIT_CACHE)
def _fit_dev(raw: bytes) -> tuple[np.ndarray, float]:
    """(_fit, the largest distance of the points to it) of the points held in `raw`: the merge
    test of a pair of segments, asked again each round for the pairs that did not change."""
    seg = _fit_group(raw)
    dev, _ = _max_dev(np.frombuffer(raw, dtype=np.float64).reshape(-1, 3).copy(), seg)
    return seg, dev


def _fit_points(points: np.ndarray) -> np.ndarray:
    """Segment along the points' principal axis, clipped to their extent."""
    c = np.add.reduce(points, axis=0) / len(points)  # points.mean(axis=0): its sum and division, without its wrapper
    if len(points) < 2:
        return np.stack([c, c])
    _, _, vt = np.linalg.svd(points - c, full_matrices=False)
    d = vt[0]
    t = (points - c) @ d
    return np.array([c + t.min() * d, c + t.max() * d])


def segment_distance(points: np.ndarray, segments: np.ndarray) -> np.ndarray:
    """(n, k) distances from points to segments (k, 2, 3)."""
    a = segments[:, 0][None]
    ab = (segments[:, 1] - segments[:, 0])[None]
    ap = points[:, None, :] - a
    den = np.maximum(dot3(np.moveaxis(ab, -1, 0), np.moveaxis(ab, -1, 0), in_order=True), 1e-300)
    t = np.minimum(np.maximum(dot3(np.moveaxis(ap, -1, 0), np.moveaxis(ab, -1, 0), in_order=True) / den, 0.0), 1.0)  # np.clip's values (a zero's sign aside, which the norm squares away)
    return norm_rows(ap - t[..., None] * ab)


def _max_dev(points: np.ndarray, seg: np.ndarray) -> tuple[float, int]:
    """Largest distance of the points to one segment, and which point."""
    d = segment_distance(points, seg[None])[:, 0]
    i = int(np.argmax(d))
    return float(d[i]), i


def _lloyd(p: np.ndarray, segs: np.ndarray, min_points: int) -> tuple[np.ndarray, np.ndarray]:
    """Lloyd rounds (assign every point to its nearest segment, refit), then the final labels."""
    n = len(p)
    for _ in range(TOL.kline_lloyd_rounds):
        labels = np.argmin(segment_distance(p, segs), axis=1)
        counts = np.bincount(labels, minlength=len(segs))  # each segment's points, counted at once
        ends = counts.cumsum().tolist()
        counts = counts.tolist()
        grouped = p[labels.argsort(kind="stable")]  # each segment's points in a block, in their order (p[labels == i])
        keep = [i for i in range(len(segs)) if counts[i] >= min(min_points, n)]
        refit = np.stack([_fit(grouped[ends[i] - counts[i] : ends[i]]) for i in keep]) if keep else _fit(p)[None]
        if refit.shape == segs.shape and np.array_equal(refit, segs):
            return segs, labels  # a fixed point: every further round would assign and refit exactly the same
        segs = refit
    return segs, np.argmin(segment_distance(p, segs), axis=1)


def _merged(p: np.ndarray, segs: np.ndarray, labels: np.ndarray, tol: float) -> np.ndarray | None:
    """Segments with the pair whose union one line fits best (within tol) merged; None if no pair fits."""
    best = None
    # Every pair's nearest endpoints and allowed gap at once (the same numbers pair by pair).
    gap = norm_rows(segs[:, None, :, None] - segs[None, :, None, :]).min(axis=(2, 3))
    length = np.array([norm(s[1] - s[0]) for s in segs])
    allowed = TOL.kline_merge_gap_tols * tol + TOL.kline_merge_gap_share * np.minimum(length[:, None], length[None, :])
    for i in range(len(segs)):
        for j in range(i + 1, len(segs)):
            if gap[i, j] > allowed[i, j]:
                continue  # far apart: cannot be one straight piece
            union = p[(labels == i) | (labels == j)]
            if len(union) == 0:
                continue
            s, dev = _fit_dev(np.ascontiguousarray(union).tobytes())
            if dev <= tol and (best is None or dev < best[0]):
                best = (dev, i, j, s)
    if best is None:
        return None
    _, i, j, s = best
    return np.concatenate([np.delete(segs, [i, j], axis=0), s[None]])


def _split(p: np.ndarray, segs: np.ndarray, labels: np.ndarray, tol: float, min_points: int) -> np.ndarray | None:
    """Segments with the worst one beyond tol split at its worst point's projection (or its
    median when that point is an end); None if nothing splits."""
    worst = None
    for i in range(len(segs)):
        pts = p[labels == i]
        if len(pts) < 2 * min_points:
            continue
        dev, at = _max_dev(pts, segs[i])
        if dev > tol and (worst is None or dev > worst[0]):
            worst = (dev, i, pts, at)
    if worst is None:
        return None
    _, i, pts, at = worst
    d = segs[i][1] - segs[i][0]
    t = (pts - segs[i][0]) @ d
    cut = t[at]
    if min((t <= cut).sum(), (t > cut).sum()) < min_points:
        cut = float(np.median(t))  # worst point at an end: halve instead
    a, b = pts[t <= cut], pts[t > cut]
    if len(a) >= min_points and len(b) >= min_points:
        return np.concatenate([np.delete(segs, i, axis=0), _fit(a)[None], _fit(b)[None]])
    return None


def fit_klines(points: np.ndarray, *, k0: int, tol: float, max_steps: int, min_points: int = 3) -> KLines:
    """Fit segments to points (n, 3) starting from k0 contiguous groups (points are taken in
    the given order, e.g. along a chain; any order works, only convergence is slower)."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    n = len(p)
    _fit_group.cache_clear()  # remembered within one fit only
    _fit_dev.cache_clear()
    if n == 0:
        return KLines(np.zeros((0, 2, 3)), np.zeros(0, np.int64), 0.0, 0)
    k0 = int(max(1, min(k0, n // max(min_points, 1) or 1)))
    labels = np.minimum((np.arange(n) * k0) // n, k0 - 1)
    segs = np.stack([_fit(p[labels == i]) for i in range(k0)])
    steps = 0
    for steps in range(1, max_steps + 1):
        segs, labels = _lloyd(p, segs, min_points)
        changed = _merged(p, segs, labels, tol)
        if changed is None:
            changed = _split(p, segs, labels, tol, min_points)
        if changed is None:
            break
        segs = changed
    dist = segment_distance(p, segs)  # once for the labels and the error (the same numbers twice)
    labels = np.argmin(dist, axis=1)
    err = float(dist[np.arange(n), labels].sum())
    return KLines(segs, labels, err, steps)
