"""Small procedural surfaces shared by the tests."""
from __future__ import annotations

import numpy as np


def uv_sphere(n: int) -> tuple[np.ndarray, np.ndarray]:
    """A closed, consistently turned UV sphere of radius 1 (n rings of 2n points and two poles): its points and faces."""
    th, ph = np.meshgrid(np.linspace(0.2, np.pi - 0.2, n), np.linspace(0, 2 * np.pi, 2 * n, endpoint=False), indexing="ij")
    pts = np.stack([np.sin(th) * np.cos(ph), np.cos(th), np.sin(th) * np.sin(ph)], axis=-1).reshape(-1, 3)
    pts = np.concatenate([pts, [[0, 1, 0], [0, -1, 0]]])
    i = np.arange(n * 2 * n).reshape(n, 2 * n)
    j = np.roll(i, -1, axis=1)
    quads = [[i[:-1].ravel(), j[:-1].ravel(), j[1:].ravel()], [i[:-1].ravel(), j[1:].ravel(), i[1:].ravel()]]
    faces = np.concatenate([np.stack(q, axis=1) for q in quads])
    top, bottom = len(pts) - 2, len(pts) - 1
    caps = [np.stack([np.full(2 * n, top), j[0], i[0]], axis=1), np.stack([np.full(2 * n, bottom), i[-1], j[-1]], axis=1)]
    return pts, np.concatenate([faces] + caps)
