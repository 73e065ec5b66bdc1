"""The numpy ball search of the re-cuts (lazyrig.mesh.faceblocks) gives the face-centre k-d
tree's faces in the tree's order, less only faces the plane does not cross; where a distance
sits on a radius it leaves the answer to the tree, and the cuts made either way are the same."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from conftest import shared_path
from test_mesh_recut import assert_same_loops
from test_recut_batch import holed_torus, requests
from lazyrig.mesh.faceblocks import near_crossed
from lazyrig.mesh.io import read_working_mesh
from lazyrig.mesh.recut import Mesh, cut_at, cut_many
from lazyrig.mesh.slicing import unit_normal


def body_mesh() -> Mesh:
    """The shared makehuman body in body-height units, with its trees."""
    body = read_working_mesh(shared_path("meshes", "makehuman_base", "mesh.obj"))
    return Mesh.build((body.vertices - body.vertices.min(axis=0)) / np.ptp(body.vertices[:, 1]), body.faces)


def crossed(mesh: Mesh, faces: np.ndarray, unit: np.ndarray, offset: float) -> np.ndarray:
    """The faces among `faces` the plane cuts (some corner at or above it, some below), as the slicer decides."""
    s = np.take(mesh.v @ unit, np.take(mesh.f, faces, axis=0))
    up = s >= offset
    return faces[up.any(axis=1) & ~up.all(axis=1)]


def ask(mesh: Mesh, reqs: list):
    """near_crossed of (point, normal, ball) requests, as the re-cuts ask it."""
    points = np.array([p for p, _, _ in reqs])
    radii = np.array([b + mesh.face_reach for _, _, b in reqs])
    return near_crossed(mesh.blocks, points, radii, np.array([unit_normal(n) for _, n, _ in reqs]),
                        np.array([float(p @ n) for p, n, _ in reqs])), points, radii


def check_against_tree(mesh: Mesh, reqs: list) -> int:
    """Every request's faces: a subsequence of the tree's list holding all of its crossed faces."""
    (faces, counts), points, radii = ask(mesh, reqs)
    at, kept = 0, 0
    for (p, n, _), point, r, c in zip(reqs, points, radii, counts.tolist()):
        tree = np.asarray(mesh.tree.query_ball_point(point, r), dtype=np.int64)
        got = faces[at : at + c]
        at += c
        rank = {f: i for i, f in enumerate(tree.tolist())}
        assert all(f in rank for f in got.tolist()) and np.all(np.diff([rank[f] for f in got.tolist()]) > 0)
        assert set(crossed(mesh, tree, unit_normal(n), float(p @ n)).tolist()) <= set(got.tolist())
        kept += c
    return kept


@pytest.mark.parametrize("seed", range(3))
def test_torus_faces_are_the_trees_crossed_ones_in_its_order(seed):
    v, f = holed_torus()
    mesh = Mesh.build(v, f)
    assert check_against_tree(mesh, requests(v, np.random.default_rng(seed), 20, 3.0)) > 100


def test_body_faces_are_the_trees_crossed_ones_in_its_order():
    mesh = body_mesh()
    reqs = requests(mesh.v, np.random.default_rng(3), 30, 0.08)
    total = sum(len(mesh.tree.query_ball_point(p, b + mesh.face_reach)) for p, _, b in reqs)
    kept = check_against_tree(mesh, reqs)
    assert 0 < kept < total / 2  # most faces of a ball are not crossed: the slicer sees fewer


def test_a_centre_on_the_radius_leaves_the_answer_to_the_tree():
    v, f = holed_torus()
    mesh = Mesh.build(v, f)
    point = mesh.centres[17] + np.array([0.3, 0.4, 0.0])
    r = float(np.sqrt(((mesh.centres[17] - point) ** 2).sum()))
    args = (point[None], np.array([r]), np.array([[0.0, 0.0, 1.0]]), np.array([float(point[2])]))
    assert near_crossed(mesh.blocks, *args) is None
    assert near_crossed(mesh.blocks, args[0], args[1] * 1.5, *args[2:]) is not None
    assert near_crossed(mesh.blocks, args[0] * np.nan, *args[1:]) is None


@pytest.mark.parametrize("seed", range(3))
def test_cuts_equal_those_from_the_trees_lists(seed):
    v, f = holed_torus()
    mesh = Mesh.build(v, f)
    plain = dataclasses.replace(mesh, blocks=None)  # the tree's lists, as before
    reqs = requests(v, np.random.default_rng(seed), 12, 3.0)
    for got, ref in zip(cut_many(mesh, reqs), cut_many(plain, reqs)):
        assert_same_loops(got, ref)
    for r in reqs[:4]:
        assert_same_loops(cut_at(mesh, *r), cut_at(plain, *r))


def test_body_cuts_equal_those_from_the_trees_lists():
    mesh = body_mesh()
    plain = dataclasses.replace(mesh, blocks=None)
    reqs = requests(mesh.v, np.random.default_rng(11), 16, 0.08)
    for got, ref in zip(cut_many(mesh, reqs), cut_many(plain, reqs)):
        assert_same_loops(got, ref)
