"""LMSA filters in pymeshlab's idiom: registry, array implementations, MeshSet layers, PLY."""
from __future__ import annotations

import json

import numpy as np
import pymeshlab
import pytest

import lazyrig
import lazyrig.meshlab as lm
from lazyrig.cli.main import main
from lazyrig.meshlab import native
from lazyrig.meshlab.layers_ply import read_ply_header, write_layer_ply
from lazyrig.meshlab.meshset import custom_attribute_names, layer_from_mesh, mesh_ids
from lazyrig.semantics import compute_semantics

EXPECTED = {
    "generate_candidate_joints": "LMSA: Generate Candidate Joints",
    "compute_candidate_skeleton": "LMSA: Compute Candidate Skeleton",
    "compute_joint_semantics": "LMSA: Compute Joint Semantics",
    "compute_skeleton_match": "LMSA: Compute Skeleton Match",
    "compute_skin_weights": "LMSA: Compute Skin Weights",
    "save_rigged_mesh": "LMSA: Save Rigged Mesh",
}

# A small humanoid tree: pelvis root, spine to neck, arms, legs (Y up, +Z front, +X left).
TREE_POS = np.array([[0, 1, 0], [0, 1.3, 0], [0, 1.6, 0], [0.2, 1.5, 0], [0.45, 1.3, 0], [-0.2, 1.5, 0],
                     [-0.45, 1.3, 0], [0.1, 1, 0], [0.1, 0.5, 0.02], [0.1, 0, 0.08], [-0.1, 1, 0], [-0.1, 0.5, 0.02],
                     [-0.1, 0, 0.08]], dtype=np.float64)
TREE_PARENTS = np.array([-1, 0, 1, 1, 3, 1, 5, 0, 7, 8, 0, 10, 11])


def tree_layer(name="tree", shuffle=False):
    pos, parents = TREE_POS, TREE_PARENTS
    edges = np.array([[p, i] for i, p in enumerate(parents) if p >= 0], dtype=np.int32)
    if shuffle:  # edge direction and order must not matter
        edges = edges[::-1][:, ::-1].copy()
    return native.make_layer(name, pos, edges=edges)


def test_registry_names_params_and_errors():
    assert {f.name: f.display_name for f in lm.list_filters()} == EXPECTED
    for name, display in EXPECTED.items():
        assert lm.get_filter(display) is lm.get_filter(name) is lm.get_filter(display.upper())
        spec = lm.get_filter(name)
        assert spec.category and spec.description and len(spec.description.splitlines()) == 1
        for p in spec.params:
            assert p.type in ("bool", "int", "float", "string", "enum", "file_open", "file_save")
            assert p.description and p.label
            assert p.coerce(p.default, name) == p.default
    with pytest.raises(lm.FilterError, match="'LMSA: Nope'"):
        lm.get_filter("LMSA: Nope")
    spec = lm.get_filter("save_rigged_mesh")
    with pytest.raises(lm.FilterError, match="unknown parameter 'outptu_path'"):
        spec.resolve({"outptu_path": "x.glb"})
    with pytest.raises(lm.FilterError, match="'face_budget'.*integer"):
        spec.resolve({"face_budget": "many"})
    got = spec.resolve({"format": 3, "face_budget": "2000"})
    assert got["format"] == "fbx" and got["face_budget"] == 2000 and got["report_path"] == ""
    assert lm.get_filter("compute_candidate_skeleton").resolve({"add_klines": "true"})["add_klines"] is True
    json.dumps(lm.describe_filters())  # JSON-able for the native plugin


def test_filters_command_lists_like_pymeshlab(capsys):
    assert main(["filters"]) == 0
    out = capsys.readouterr().out
    for name, display in EXPECTED.items():
        assert name in out and display in out
    assert main(["filters", "LMSA: Save Rigged Mesh"]) == 0
    out = capsys.readouterr().out
    assert "save_rigged_mesh filter" in out and "list of parameter names:" in out
    assert "\tformat : str = 'auto'" in out and "\tface_budget : int = 50000" in out
    assert main(["filters", "--json"]) == 0
    assert [f["name"] for f in json.loads(capsys.readouterr().out)] == list(EXPECTED)
    assert main(["filters", "bogus_filter"]) == 2
    assert "bogus_filter" in capsys.readouterr().err


def test_joint_semantics_on_arrays_matches_the_shared_function():
    layers = [tree_layer(shuffle=True)]
    result = lm.apply_on_arrays("LMSA: Compute Joint Semantics", layers, 0, {})
    [out] = result["layers"]
    assert out["replace"] == 0 and out["name"] == "tree"
    ref = compute_semantics(TREE_POS, TREE_PARENTS)
    attrs = out["vertex_attributes"]
    np.testing.assert_array_equal(attrs["lmsa_orientation"], ref.orientation)
    np.testing.assert_array_equal(attrs["lmsa_degree"], ref.degree)
    np.testing.assert_allclose(attrs["lmsa_distance"], ref.distance)
    np.testing.assert_array_equal(attrs["lmsa_magic_number"], ref.magic_number)
    # left arm is +1, right arm -1, spine 0 (the tree faces +Z with +X its left)
    assert attrs["lmsa_orientation"][4] == 1 and attrs["lmsa_orientation"][6] == -1 and attrs["lmsa_orientation"][1] == 0
    assert "13 joints" in result["log"]
    with pytest.raises(lm.FilterError, match="root_vertex"):
        lm.apply_on_arrays("compute_joint_semantics", layers, 0, {"root_vertex": 99})
    with pytest.raises(lm.FilterError, match="unknown parameter 'rootvertex'"):
        lm.apply_on_arrays("compute_joint_semantics", layers, 0, {"rootvertex": 1})
    cyclic = native.make_layer("c", TREE_POS[:3], edges=[[0, 1], [1, 2], [2, 0]])
    with pytest.raises(lm.FilterError, match="not a tree"):
        lm.apply_on_arrays("compute_joint_semantics", [cyclic], 0, {})


def test_meshset_layer_round_trip_and_ply_with_attributes_and_edges(tmp_path):
    ms = pymeshlab.MeshSet()
    ms.create_torus()
    lm.add_layer(ms, tree_layer(), set_as_current=True)
    tree_id = ms.current_mesh_id()
    result = lazyrig.apply_filter(ms, "compute_joint_semantics")
    assert result["layers"] == ["tree"]
    assert ms.mesh_number() == 2 and ms.current_mesh().label() == "tree"  # replaced, still current
    assert ms.current_mesh_id() != tree_id
    assert set(custom_attribute_names(ms, ms.current_mesh_id())) >= {
        "lmsa_orientation", "lmsa_degree", "lmsa_distance", "lmsa_magic_number"}
    layer = layer_from_mesh(ms, ms.current_mesh_id())
    assert layer["edges"].shape == (12, 2)
    path = tmp_path / "tree.ply"
    lm.save_layer(ms, path)
    header = read_ply_header(path)
    assert header["elements"] == {"vertex": 13, "face": 0, "edge": 12}
    assert {"quality", "red", "lmsa_orientation", "lmsa_degree", "lmsa_distance", "lmsa_magic_number"} <= set(header["vertex_properties"])
    ms2 = pymeshlab.MeshSet()
    ms2.load_new_mesh(str(path))  # MeshLab's own reader sees the edges
    assert ms2.current_mesh().edge_number() == 12 and ms2.current_mesh().vertex_number() == 13
    np.testing.assert_allclose(ms2.current_mesh().vertex_scalar_array(), layer["vertex_quality"])
    # A face layer with attributes goes through pymeshlab's own PLY export.
    ms.set_current_mesh(mesh_ids(ms)[0])
    ms.current_mesh().add_vertex_custom_scalar_attribute(np.arange(ms.current_mesh().vertex_number(), dtype=float), "lmsa_test")
    lm.save_layer(ms, tmp_path / "torus.ply")
    header = read_ply_header(tmp_path / "torus.ply")
    assert header["elements"]["face"] == 576 and "lmsa_test" in header["vertex_properties"]
    ascii_path = tmp_path / "ascii.ply"
    write_layer_ply(layer, ascii_path, binary=False)
    ms3 = pymeshlab.MeshSet()
    ms3.load_new_mesh(str(ascii_path))
    np.testing.assert_allclose(ms3.current_mesh().vertex_matrix(), TREE_POS)


def test_empty_meshset_and_no_body_are_clear_errors():
    with pytest.raises(lm.FilterError, match="empty"):
        lazyrig.apply_filter(pymeshlab.MeshSet(), "generate_candidate_joints")
    with pytest.raises(lm.FilterError, match="no body mesh"):
        lm.apply_on_arrays("generate_candidate_joints", [tree_layer()], 0, {})
    with pytest.raises(lm.FilterError, match="motion_path"):
        lm.apply_on_arrays("save_rigged_mesh", [native.make_layer("b", TREE_POS[:3], faces=[[0, 1, 2]])], 0, {})
