"""MATCH's last step: a joint outside the mesh moved toward its chain (whose contour centroids are
inside) by bisection on the inside test, until it is inside (`lazyrig.fit.match`)."""
from __future__ import annotations

import numpy as np

from lazyrig.fit.landmark import MeshLandmarks
from lazyrig.fit.thresholds import FitThresholds
from lazyrig.mesh.inside import InsideTester


def pull_inside(inside_test: InsideTester, pos: np.ndarray, outside: np.ndarray, marks: MeshLandmarks,
                th: FitThresholds, targets: np.ndarray | None = None) -> np.ndarray:
    """Move each outside joint toward the nearest point of the mesh's chain polylines (their
    candidates are contour centroids, inside) until the inside test passes; `targets`: those
    nearest points when the caller has them (else found here)."""
    pos = pos.copy()
    if targets is None:
        targets, _ = marks.nearest_chain_point(pos[outside])
    idx = np.flatnonzero(outside)
    start = pos[idx].copy()
    hi, end_inside = bisect_inside(inside_test, start, targets, th.pull_bisections)
    pos[idx] = start + hi[:, None] * (targets - start)
    # A joint moved part way (hi < 1) sits on the very point a bisection step found inside; one
    # pulled all the way to its chain point is where the bisection's first test asked (fraction 1).
    still = (hi == 1.0) & ~end_inside
    if still.any():  # fall back on the nearest contour centroid that is itself inside
        pool = np.concatenate(list(marks.inner.values()))
        pool = pool[inside_test(pool)]
        if len(pool):
            near = np.argmin(np.linalg.norm(pos[idx[still]][:, None, :] - pool[None], axis=2), axis=1)
            pos[idx[still]] = pool[near]
    return pos


LEVELS_PER_TEST = 2  # not tuning: bisection levels whose midpoints one inside test asks together (3 a point)


def bisect_inside(inside_test: InsideTester, start: np.ndarray, targets: np.ndarray,
                  steps: int) -> tuple[np.ndarray, np.ndarray]:
    """(P,) the fraction `hi` of the way from `start` toward `targets` that `steps` bisection steps
    find inside (the first step tries half way; a step that is inside moves `hi` there, one that
    is not moves `lo`), and (P,) whether the point all the way there (fraction 1) is inside.
    Every midpoint of up to LEVELS_PER_TEST steps is asked in one inside test (the first with
    the points all the way) and the path read off the answers: the fractions are dyadic (exact),
    the points the same bits as one step at a time, and a point's answer does not depend on the
    others asked with it."""
    n = len(start)
    lo, hi = np.zeros(n), np.ones(n)
    rows = np.arange(n)
    end = None
    while steps > 0 or end is None:
        levels = min(steps, LEVELS_PER_TEST)
        k = 1 << levels
        frac = lo[:, None] + (hi - lo)[:, None] * (np.arange(k + 1) / k)  # (P, k + 1): lo, the midpoints, hi
        asked = frac[:, 1:] if end is None else frac[:, 1:-1]  # hi is 1 before the first step
        trial = start[:, None, :] + asked[:, :, None] * (targets - start)[:, None, :]
        ok = inside_test(trial.reshape(-1, 3)).reshape(n, asked.shape[1])
        if end is None:
            end = ok[:, -1].copy()
        a, b = np.zeros(n, dtype=np.int64), np.full(n, k, dtype=np.int64)
        for _ in range(levels):
            m = (a + b) // 2
            hit = ok[rows, m - 1]
            b, a = np.where(hit, m, b), np.where(hit, a, m)
        lo, hi = frac[rows, a], frac[rows, b]
        steps -= levels
    return hi, end
