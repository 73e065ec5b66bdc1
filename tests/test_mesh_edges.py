"""mesh.edges: the faces' directed edge keys sorted once serve the trunk graph, the smoothing
operator and the one-piece test with the bits each made on its own: closed, open, flipped,
repeated and self-looped meshes, and one past 16-bit keys."""
from __future__ import annotations

import types

import numpy as np
import pytest

from lazyrig.memo import kept
from lazyrig.mesh.edges import WORK_EDGES, edge_keys, input_edges, work_edges
from lazyrig.skin.limits import _edge_graph, _pair_lengths
from lazyrig.skin.loose import _connected
from lazyrig.skin.smoothing import smoothing_step
from lazyrig.skin.thresholds import SKIN_THRESHOLDS
from surfaces import uv_sphere


def _mesh(case: str):
    verts, faces = uv_sphere(10)
    if case == "open":
        faces = faces[7:]
    elif case == "flipped":
        faces = faces.copy()
        faces[::5] = faces[::5, ::-1]
    elif case == "repeated":
        faces = np.concatenate([faces, faces[:4]])
    elif case == "loop":
        faces = np.concatenate([faces, [[3, 3, 4]]])
    elif case == "two":  # a second sphere, apart
        faces = np.concatenate([faces, faces + len(verts)])
        verts = np.concatenate([verts, verts + 5.0])
    elif case == "wide":  # keys past 32 bits: int64 rows
        pad = 70000
        verts = np.concatenate([verts, np.zeros((pad, 3))])
        faces = np.concatenate([faces, [[len(verts) - 1, len(verts) - 2, len(verts) - 3]]])
    return verts, faces


CASES = ["closed", "open", "flipped", "repeated", "loop", "two", "wide"]


@pytest.mark.parametrize("case", CASES)
def test_edge_keys_are_the_sorted_face_edges(case):
    verts, faces = _mesh(case)
    n = len(verts)
    e = edge_keys(faces, n)
    rows = np.concatenate([faces[:, 0], faces[:, 1], faces[:, 2]]).astype(np.int64)
    cols = np.concatenate([faces[:, 1], faces[:, 2], faces[:, 0]]).astype(np.int64)
    key = np.sort(rows * n + cols)
    np.testing.assert_array_equal(e.rows.astype(np.int64) * n + e.cols.astype(np.int64), key)
    assert e.repeated == bool(np.any(key[1:] == key[:-1]))
    assert e.symmetric == (not e.repeated and np.array_equal(np.sort(cols * n + rows), key))
    assert e.symmetric == (case in ("closed", "two"))
    assert e.rows.dtype == (np.int64 if case == "wide" else np.uint32)


@pytest.mark.parametrize("case", CASES)
@pytest.mark.parametrize("points", [False, True])
def test_smoothing_step_from_edge_keys_is_its_own(case, points):
    verts, faces = _mesh(case)
    pts = verts * (0.1 * SKIN_THRESHOLDS.smoothing_reach) if points else None  # every edge short: it joins
    if points and case in ("closed", "open"):  # one long edge: not every edge joins (the keys are not used)
        pts[faces[0, 0]] += 10.0
    want = smoothing_step(faces, len(verts), 0.5, pts)
    got = smoothing_step(faces, len(verts), 0.5, pts, edge_keys(faces, len(verts)))
    for name in ("indptr", "indices", "data", "by_size"):
        a, b = getattr(want, name), getattr(got, name)
        assert a.dtype == b.dtype and a.tobytes() == b.tobytes(), name
    assert want.own_first == got.own_first


@pytest.mark.parametrize("case", CASES)
def test_connected_from_edge_keys_is_its_own(case):
    verts, faces = _mesh(case)
    n = len(verts)
    assert _connected(n, faces, edge_keys(faces, n)) == _connected(n, faces) == (case not in ("two", "wide"))


@pytest.mark.parametrize("case", CASES)
def test_trunk_graph_from_edge_keys_is_its_own(case):
    verts, faces = _mesh(case)
    want, sym = _edge_graph(verts, faces)
    got, sym2 = _edge_graph(verts, faces, edge_keys(faces, len(verts)))
    assert sym == sym2
    for name in ("indptr", "indices", "data"):
        np.testing.assert_array_equal(getattr(got, name), getattr(want, name))


def test_input_edges_only_for_the_working_faces_themselves():
    verts, faces = uv_sphere(10)
    same = types.SimpleNamespace(input_faces=faces, work_faces=faces, input_vertices=verts, work_vertices=verts)
    other = types.SimpleNamespace(input_faces=faces.copy(), work_faces=faces, input_vertices=verts, work_vertices=verts)
    more = types.SimpleNamespace(input_faces=faces, work_faces=faces, input_vertices=np.zeros((len(verts) + 1, 3)), work_vertices=verts)
    assert input_edges(same) is not None and input_edges(other) is None and input_edges(more) is None
    np.testing.assert_array_equal(work_edges(same).rows, edge_keys(faces, len(verts)).rows)


def test_input_edges_are_not_kept_past_their_last_user():
    verts, faces = uv_sphere(10)

    class Mesh:  # a prepared mesh the memo can hold
        input_faces = work_faces = faces
        input_vertices = work_vertices = verts

    mesh = Mesh()
    first = input_edges(mesh)
    assert input_edges(mesh) is first and kept(mesh, WORK_EDGES) is first  # made once for its users
    assert input_edges(mesh, last=True) is first and kept(mesh, WORK_EDGES) is None  # then forgotten


def test_pair_lengths_by_runs_are_the_gathered_ones():
    rng = np.random.default_rng(5)
    x, y = rng.normal(size=(50, 3)), rng.normal(size=(7, 3)) * 3
    runs = np.array([4, 0, 9, 1, 0, 12, 5])
    i = rng.integers(0, 50, size=runs.sum())
    j = np.repeat(np.arange(7), runs)
    assert _pair_lengths(x, i, y, runs=runs).tobytes() == _pair_lengths(x, i, y, j).tobytes()
