"""Small-array versions of numpy helpers the per-cut loops call thousands of times, giving
the same bits with less call overhead: row norms (np.linalg.norm(x, axis=-1)), vector norms
(np.linalg.norm(x) of a 1-D x) and medians (np.median of a few values, or of rows)."""
from __future__ import annotations

import math

import numpy as np


def norm_rows(x: np.ndarray) -> np.ndarray:
    """Euclidean norm along the last axis, as np.linalg.norm(x, axis=-1) computes it."""
    x = np.asarray(x, dtype=np.float64)
    return np.sqrt(np.add.reduce(x * x, axis=-1))


def norm(x: np.ndarray) -> float:
    """Euclidean norm of a vector, as np.linalg.norm(x) computes it (a dot product)."""
    x = np.asarray(x, dtype=np.float64).ravel(order="K")
    return math.sqrt(float(x.dot(x)))


def median(values, axis: int | None = None):
    """np.median of a short 1-D sequence (a float), or of an array along axis 0 (per column)."""
    a = np.sort(np.asarray(values, dtype=np.float64), axis=0 if axis == 0 else None)
    n = a.shape[0]
    mid = a[n // 2] if n % 2 else (a[n // 2 - 1] + a[n // 2]) / 2.0
    return mid if axis == 0 else float(mid)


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
