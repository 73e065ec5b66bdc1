"""skin.loose._connected (whether the input faces join every vertex into one piece: no shell
lookup at all) gives scipy's coo-matrix answer: one piece, two pieces, a lonely vertex in no
face, a face naming a vertex twice, and a mesh of more vertices than 16-bit rows hold."""
from __future__ import annotations

import numpy as np
import pytest

from lazyrig.skin.loose import _connected


def _scipy_connected(n: int, faces: np.ndarray) -> bool:
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    edges = np.concatenate([faces[:, :2], faces[:, 1:]])
    graph = coo_matrix((np.ones(len(edges)), (edges[:, 0], edges[:, 1])), shape=(n, n))
    return connected_components(graph, directed=False)[0] == 1


def _grid(side: int, offset: int = 0) -> np.ndarray:
    i = np.arange(side * side).reshape(side, side) + offset
    quads = np.stack([i[:-1, :-1].ravel(), i[:-1, 1:].ravel(), i[1:, 1:].ravel(), i[1:, :-1].ravel()], axis=1)
    return np.concatenate([quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]])


@pytest.mark.parametrize("case", ["one", "two", "lonely", "repeated", "wide"])
def test_connected_is_scipys(case):
    rng = np.random.default_rng(len(case))
    side = 260 if case == "wide" else 20  # 67,600 vertices: rows past 16 bits
    faces = _grid(side)
    n = side * side
    if case == "two":
        faces = np.concatenate([faces, _grid(side, n)])
        n *= 2
    if case == "lonely":
        n += 1
    if case == "repeated":
        faces = np.concatenate([faces, [[5, 5, 6]]])
    faces = faces[rng.permutation(len(faces))]
    assert _connected(n, faces) == _scipy_connected(n, faces) == (case in ("one", "repeated", "wide"))
