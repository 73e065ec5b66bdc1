"""Small-array versions of numpy helpers the per-cut loops call thousands of times, giving
the same bits with less call overhead: row norms (np.linalg.norm(x, axis=-1)), vector norms
(np.linalg.norm(x) of a 1-D x), 3-vector dots (einsum's or the reduction's order), medians (np.median of a few values, or of rows), percentiles
and sorted uniques (np.percentile, np.unique: these import numpy.ma, ~15 ms of a cached command);
and the per-face centres and areas of a mesh, as v[f].mean(axis=1) and
0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1) compute them."""
from __future__ import annotations

import math

import numpy as np

FEW_ROWS = 8  # not tuning: up to this many rows, distances in Python floats cost fewer calls than array operations
FEW_VALUES = 64  # not tuning: up to this many values, a median in Python floats costs fewer calls than a numpy sort
NEXT_CORNER = np.array([1, 2, 0])  # not tuning: each face corner's next one (the edge (i, i + 1) of a triangle)
PREVIOUS_CORNER = np.array([2, 0, 1])  # not tuning: each corner's previous one


def norm_rows(x: np.ndarray) -> np.ndarray:
    """Euclidean norm along the last axis, as np.linalg.norm(x, axis=-1) computes it."""
    x = np.asarray(x, dtype=np.float64)
    sq = x * x
    if x.shape[-1:] == (3,):  # the sum in the reduction's order, ((x0 + x1) + x2), without its per-row overhead
        return np.sqrt(sq[..., 0] + sq[..., 1] + sq[..., 2])
    if x.shape[-1:] == (2,):  # (x0 + x1): a reduction over two is many times slower
        return np.sqrt(sq[..., 0] + sq[..., 1])
    return np.sqrt(np.add.reduce(sq, axis=-1))


def dot3(x, y, in_order: bool = False, out: np.ndarray | None = None) -> np.ndarray:
    """The dot products of 3-vectors given by their components x[0], x[1], x[2] (arrays, or a
    vector's numbers) against y's, in the order np.einsum sums a last axis of three,
    (x0 y0 + x2 y2) + x1 y1, or with `in_order` the reduction's, (x0 y0 + x1 y1) + x2 y2
    ((x * y).sum(-1)'s): those bits without (..., 3) rows (a buffered loop over rows of three);
    into `out` when given."""
    total = np.multiply(x[0], y[0], out=out)
    for k in (1, 2) if in_order else (2, 1):
        total += np.multiply(x[k], y[k])
    return total


def distances_to(points, p: np.ndarray) -> list[float]:
    """norm_rows(points - p) as a list of Python floats, for a few rows (an array, or its rows
    as lists of floats): the same IEEE steps in the same order ((dx * dx + dy * dy) + dz * dz,
    then a correctly rounded root) without the array calls."""
    px, py, pz = p.tolist()
    out = []
    for x, y, z in points.tolist() if isinstance(points, np.ndarray) else points:
        dx, dy, dz = x - px, y - py, z - pz
        out.append(math.sqrt(dx * dx + dy * dy + dz * dz))
    return out


def norm(x: np.ndarray) -> float:
    """Euclidean norm of a vector, as np.linalg.norm(x) computes it (a dot product)."""
    if type(x) is not np.ndarray or x.dtype != np.float64 or x.ndim != 1 or not x.flags.c_contiguous:
        x = np.asarray(x, dtype=np.float64).ravel(order="K")  # (a contiguous 1-D float64 array is its own ravel)
    return math.sqrt(float(x.dot(x)))


def median(values, axis: int | None = None):
    """np.median of a short 1-D sequence (a float), or of an array along axis 0 (per column), its
    bits even with signed zeros (numpy's mean gives 0.0 for -0.0) and NaN for NaN or no values."""
    a = np.asarray(values, dtype=np.float64)
    if 0 < (a.size if axis is None else a.shape[0]) <= FEW_VALUES and (axis is None or a.ndim == 2):
        if axis is None:
            return _few_median(a.ravel().tolist())
        return np.array([_few_median(column) for column in a.T.tolist()])
    a = np.sort(a, axis=0 if axis == 0 else None)
    n = a.shape[0]
    if n == 0:  # numpy's mean of an empty slice (it warns)
        return np.full(a.shape[1:], np.nan) if axis == 0 else math.nan
    mid = a[n // 2] if n % 2 else (a[n // 2 - 1] + a[n // 2]) / 2.0
    mid = np.where(np.isnan(a[-1]), np.nan, mid + 0.0)  # as numpy: NaN (sorted last) gives NaN; its mean, -0.0 as 0.0
    return mid if axis == 0 else float(mid)


def _few_median(xs: list) -> float:
    """median of a few Python floats by the same IEEE steps: NaN if any is NaN, else the middle of
    the sorted values, or the two middle ones summed and halved, plus 0.0. A sort may order -0.0
    and 0.0 otherwise than numpy's, which changes no result: the two have the same sum with
    anything else, and the + 0.0 makes a zero's sign positive."""
    if any(x != x for x in xs):
        return math.nan
    xs = sorted(xs)
    n = len(xs)
    return (xs[n // 2] if n % 2 else (xs[n // 2 - 1] + xs[n // 2]) / 2.0) + 0.0


def percentile(values, q: float) -> float:
    """np.percentile(values, q) (method linear) of a 1-D float sequence by numpy's own steps."""
    a = np.sort(np.asarray(values, dtype=np.float64).ravel())
    n = a.shape[0]
    at = (n - 1) * (q / 100)
    if np.isnan(a[-1]):  # numpy: a NaN anywhere (sorted last) gives NaN
        return float(a[-1])
    lo = math.floor(at)
    hi = lo + 1
    if at >= n - 1:  # numpy takes the last value for both ends, its floor index -1 in the weight
        lo = hi = -1
    t = at - lo
    d = a[hi] - a[lo]
    return float(a[hi] - d * (1 - t) if t >= 0.5 else a[lo] + d * t)


def unique(values) -> np.ndarray:
    """np.unique(values) (sorted, flattened) by numpy's sorting steps, NaNs kept as one."""
    a = np.sort(np.asarray(values).ravel())
    keep = np.empty(a.shape, dtype=bool)
    keep[:1] = True
    end = len(a)
    if end and a.dtype.kind in "fc" and np.isnan(a[-1]):  # numpy: equal_nan, the first NaN stays
        end = int(np.searchsorted(np.isnan(a), True)) if a.dtype.kind == "c" else int(np.searchsorted(a, a[-1]))
        keep[end:] = False
        keep[end] = True
    keep[1:end] = a[1:end] != a[: end - 1] if end > 0 else keep[1:end]
    return a[keep]


def setdiff(values, remove) -> np.ndarray:
    """np.setdiff1d(values, remove) by numpy's steps: the sorted uniques of values not in remove."""
    kept = unique(values)
    return kept[np.isin(kept, unique(remove), assume_unique=True, invert=True)]


def average(a, weights, axis: int | None = None):
    """np.average(a, axis, weights) for a 1-D a (axis None) or rows averaged (axis 0), by
    numpy's own steps (weights summed the same way) without its argument checks."""
    a = np.asarray(a, dtype=np.float64)
    w = np.asarray(weights, dtype=np.float64)
    if axis is not None:
        w = w.reshape(w.shape + (1,) * (a.ndim - 1))  # numpy broadcasts 1-D weights along axis 0 so
    scl = w.sum(axis=axis)
    if np.any(scl == 0.0):
        raise ZeroDivisionError("Weights sum to zero, can't be normalized")
    return np.multiply(a, w).sum(axis) / scl


def face_centres(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    """v[f].mean(axis=1): the corners summed in order, then divided by 3 (the same bits)."""
    return (np.take(v, f[:, 0], axis=0) + np.take(v, f[:, 1], axis=0) + np.take(v, f[:, 2], axis=0)) / 3.0


def cross_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross product of (S, 3) arrays, the same bits as np.cross with less overhead."""
    a0, a1, a2 = a[:, 0], a[:, 1], a[:, 2]
    b0, b1, b2 = b[:, 0], b[:, 1], b[:, 2]
    out = np.empty(a.shape)
    out[:, 0] = a1 * b2 - a2 * b1
    out[:, 1] = a2 * b0 - a0 * b2
    out[:, 2] = a0 * b1 - a1 * b0
    return out


def face_areas(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Area of each triangle (the same bits as half the norm of np.cross of two edges)."""
    a = np.take(v, f[:, 0], axis=0)
    return 0.5 * norm_rows(cross_rows(np.take(v, f[:, 1], axis=0) - a, np.take(v, f[:, 2], axis=0) - a))


def face_areas_and_centres(v: np.ndarray, f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(face_areas(v, f), face_centres(v, f)) from one gather of the corners (the same bits)."""
    a, b, c = (np.take(v, f[:, k], axis=0) for k in range(3))
    return 0.5 * norm_rows(cross_rows(b - a, c - a)), (a + b + c) / 3.0


def edge_squares(points: np.ndarray, faces: np.ndarray, dtype=np.float64) -> np.ndarray:
    """(F, 3) squared lengths of each face's edges (0, 1), (1, 2), (2, 0) in `dtype`, summed an
    axis at a time in x, y, z order ((F, 3) arrays, no (F, 3, 3) stack)."""
    f = np.asarray(faces, dtype=np.int64)
    square = None
    for k in range(3):
        c = np.take(np.ascontiguousarray(np.asarray(points)[:, k], dtype=dtype), f)  # (F, 3) (np.take: a plain gather, faster than [f])
        d = np.take(c, NEXT_CORNER, axis=1)
        d -= c
        d *= d
        if square is None:
            square = d
        else:
            square += d
    return square


def mean_edge(points: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(V,) mean length of the edges at each vertex, over its faces' two edges at it (an edge
    counts once per face); inf for a vertex in no face. An axis at a time, (F, 3) arrays."""
    f = np.asarray(faces, dtype=np.int64)
    n = len(points)
    if len(f) == 0:
        return np.full(n, np.inf)
    length = np.sqrt(edge_squares(points, f))  # (F, 3): the edges (0, 1), (1, 2), (2, 0)
    total = np.bincount(f.ravel(), (length + np.take(length, PREVIOUS_CORNER, axis=1)).ravel(), minlength=n)  # corner i: edges (i, i+1), (i-1, i)
    count = 2 * np.bincount(f.ravel(), minlength=n)
    return np.where(count > 0, total / np.maximum(count, 1), np.inf)
