"""The skin's per-mesh pieces made faster give the bits they gave: trunk_other's surface graph
laid out by one key sort (and searched as a directed graph where it is symmetric), the vertex
normals an axis at a time, and the smoothing's reach ORed slot by slot."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from lazyrig.mesh.normals import vertex_normals
from lazyrig.mesh.vec import cross_rows, norm_rows
from lazyrig.skin import limits
from lazyrig.skin.limits import OTHER, TRUNK_OTHER, _edge_graph, _pair_lengths, trunk_other
from lazyrig.skin.smoothing import smoothing_step
from lazyrig.skin.smoothing_layout import own_bits
from lazyrig.skin.thresholds import SKIN_THRESHOLDS
from surfaces import uv_sphere


def _reference_sources(verts, faces, labels):
    """trunk_other's search as first written: scipy's coo graph, searched undirected."""
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    w = _pair_lengths(verts, e[:, 0], verts, e[:, 1]) + SKIN_THRESHOLDS.label_edge_floor
    graph = coo_matrix((w, (e[:, 0], e[:, 1])), shape=(len(verts), len(verts))).tocsr()
    return dijkstra(graph, directed=False, indices=np.flatnonzero(labels != OTHER), min_only=True, return_predecessors=True)


@pytest.mark.parametrize("case", ["closed", "open", "flipped", "twice"])
def test_trunk_others_graph_is_scipys(case):
    verts, faces = uv_sphere(12)
    rng = np.random.default_rng(3)
    verts = verts + rng.normal(size=verts.shape) * 1e-3
    if case == "open":
        faces = faces[5:]
    elif case == "flipped":
        faces = faces.copy()
        faces[::7] = faces[::7, ::-1]
    elif case == "twice":
        faces = np.concatenate([faces, faces[:3]])
    graph, symmetric = _edge_graph(verts, faces)
    assert symmetric is (case == "closed")
    want = _reference_sources(verts, faces, np.where(verts[:, 0] > 0.5, 1, OTHER))
    ref = coo_matrix((np.ones(3 * len(faces)), (faces.T.ravel(), faces[:, [1, 2, 0]].T.ravel())), shape=graph.shape).tocsr()
    np.testing.assert_array_equal(graph.indptr, ref.indptr)
    np.testing.assert_array_equal(graph.indices, ref.indices)
    labels = np.where(verts[:, 0] > 0.5, limits.ARM_ROLES[0], OTHER)
    labels[verts[:, 2] > 0.6] = 1 if limits.ARM_ROLES[0] != 1 else 2
    got = trunk_other(labels, verts, faces, np.inf)
    _, _, source = _reference_sources(verts, faces, labels)
    trunk = (labels == OTHER) & (source >= 0)
    trunk[trunk] = ~np.isin(labels[source[trunk]], limits.ARM_ROLES)
    np.testing.assert_array_equal(got, np.where(trunk, TRUNK_OTHER, labels))
    assert (got == TRUNK_OTHER).any() and (got == OTHER).any()
    assert want[0].shape == (len(verts),)


def test_vertex_normals_are_the_cross_products_bits():
    verts, faces = uv_sphere(12)
    rng = np.random.default_rng(4)
    verts = verts * 10.0 ** rng.integers(-3, 2, size=(1, 3)) + rng.normal(size=verts.shape) * 1e-2
    verts = np.concatenate([verts, [[5.0, 5.0, 5.0]]])  # a vertex in no face: +up
    a = verts[faces[:, 0]]
    fn = cross_rows(verts[faces[:, 1]] - a, verts[faces[:, 2]] - a)
    np.testing.assert_array_equal(fn, np.cross(verts[faces[:, 1]] - a, verts[faces[:, 2]] - a))
    n = np.stack([np.bincount(faces.reshape(-1), weights=np.repeat(fn[:, c], 3), minlength=len(verts)) for c in range(3)], axis=1)
    length = norm_rows(n)[:, None]
    bad = length[:, 0] < 1e-20
    want = np.where(bad[:, None], np.array([0.0, 1.0, 0.0]), n / np.where(bad[:, None], 1.0, length))
    got = vertex_normals(verts, faces)
    assert got.flags.c_contiguous and got.dtype == np.float64
    np.testing.assert_array_equal(got, want)
    np.testing.assert_array_equal(got[-1], [0.0, 1.0, 0.0])


@pytest.mark.parametrize("n_joints", [12, 70])
def test_reach_by_whole_slots_is_the_segments_or(n_joints):
    verts, faces = uv_sphere(12)
    step = smoothing_step(faces, len(verts), 0.5)
    assert step.own_first
    rng = np.random.default_rng(n_joints)
    joints = rng.integers(0, n_joints, size=(len(verts), 4))
    own = rng.random((len(verts), 4)) < 0.3
    own[:, 0] = True
    keys = np.unique((np.arange(len(verts))[:, None] * n_joints + joints)[own])
    bits = np.zeros((len(verts), n_joints), dtype=bool)
    bits[np.divmod(keys, n_joints)] = True
    for _ in range(3):  # a vertex's joints and its neighbours', three times
        bits = np.logical_or.reduceat(bits[step.indices], step.indptr[:-1], axis=0)
    got = step.neighbours.reach(own_bits(joints, own, n_joints), 3)
    unpacked = np.unpackbits(got.view(np.uint8), axis=1, count=n_joints, bitorder="little").astype(bool)
    np.testing.assert_array_equal(unpacked, bits)
