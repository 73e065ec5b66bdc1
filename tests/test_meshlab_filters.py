"""LMSA filters in pymeshlab's idiom: registry, array implementations, MeshSet layers, PLY."""
from __future__ import annotations

import json

import numpy as np
import pymeshlab
import pytest

import lazyrig
import lazyrig.meshlab as lm
from lazyrig.cli.main import main
from lazyrig.meshlab import filter_rig, inputs
from lazyrig.meshlab.apply import apply_filter, bind_meshset_methods
from lazyrig.meshlab.native import apply_on_arrays
from lazyrig.meshlab.layers import make_layer
from lazyrig.meshlab.layers_ply import read_ply_header, write_layer_ply
from lazyrig.meshlab.meshset import add_layer, custom_attribute_names, layer_from_mesh, load_mesh, mesh_ids, save_layer
from lazyrig.fit.semantics import compute_semantics
from meshlab_sample import sample_files



@pytest.fixture(scope="module", autouse=True)
def private_cache(tmp_path_factory):
    """Preparations go to a test-private cache folder, not the user's."""
    mp = pytest.MonkeyPatch()
    mp.setenv("LAZYRIG_CACHE_DIR", str(tmp_path_factory.mktemp("cache")))
    inputs.clear_memo()
    yield
    mp.undo()


@pytest.fixture(scope="module")
def sample():
    return sample_files()


@pytest.fixture(scope="module")
def body_mesh(sample):
    return sample["mesh"]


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
    return make_layer(name, pos, edges=edges)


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
    result = apply_on_arrays("LMSA: Compute Joint Semantics", layers, 0, {})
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
        apply_on_arrays("compute_joint_semantics", layers, 0, {"root_vertex": 99})
    with pytest.raises(lm.FilterError, match="unknown parameter 'rootvertex'"):
        apply_on_arrays("compute_joint_semantics", layers, 0, {"rootvertex": 1})
    cyclic = make_layer("c", TREE_POS[:3], edges=[[0, 1], [1, 2], [2, 0]])
    with pytest.raises(lm.FilterError, match="not a tree"):
        apply_on_arrays("compute_joint_semantics", [cyclic], 0, {})


def test_meshset_layer_round_trip_and_ply_with_attributes_and_edges(tmp_path):
    ms = pymeshlab.MeshSet()
    ms.create_torus()
    add_layer(ms, tree_layer(), set_as_current=True)
    tree_id = ms.current_mesh_id()
    result = apply_filter(ms, "compute_joint_semantics")
    assert result["layers"] == ["tree"]
    assert ms.mesh_number() == 2 and ms.current_mesh().label() == "tree"  # replaced, still current
    assert ms.current_mesh_id() != tree_id
    assert set(custom_attribute_names(ms, ms.current_mesh_id())) >= {
        "lmsa_orientation", "lmsa_degree", "lmsa_distance", "lmsa_magic_number"}
    layer = layer_from_mesh(ms, ms.current_mesh_id())
    assert layer["edges"].shape == (12, 2)
    path = tmp_path / "tree.ply"
    save_layer(ms, path)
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
    save_layer(ms, tmp_path / "torus.ply")
    header = read_ply_header(tmp_path / "torus.ply")
    assert header["elements"]["face"] == 576 and "lmsa_test" in header["vertex_properties"]
    ascii_path = tmp_path / "ascii.ply"
    write_layer_ply(layer, ascii_path, binary=False)
    ms3 = pymeshlab.MeshSet()
    ms3.load_new_mesh(str(ascii_path))
    np.testing.assert_allclose(ms3.current_mesh().vertex_matrix(), TREE_POS)


def test_filters_bind_as_meshset_methods():
    bound = bind_meshset_methods()
    assert set(bound) <= set(EXPECTED)
    ms = pymeshlab.MeshSet()
    add_layer(ms, tree_layer(), set_as_current=True)
    assert ms.compute_joint_semantics()["layers"] == ["tree"]
    if "compute_joint_semantics" in bound:  # (not when the native plugin bound it already)
        assert "root_vertex" in pymeshlab.MeshSet.compute_joint_semantics.__doc__


def test_empty_meshset_and_no_body_are_clear_errors():
    with pytest.raises(lm.FilterError, match="empty"):
        apply_filter(pymeshlab.MeshSet(), "generate_candidate_joints")
    with pytest.raises(lm.FilterError, match="no body mesh"):
        apply_on_arrays("generate_candidate_joints", [tree_layer()], 0, {})
    with pytest.raises(lm.FilterError, match="motion_path"):
        apply_on_arrays("save_rigged_mesh", [make_layer("b", TREE_POS[:3], faces=[[0, 1, 2]])], 0, {})


def test_torus_layer_is_refused_naming_the_layer():
    from lazyrig.errors import RefusedError

    ms = pymeshlab.MeshSet()
    ms.create_torus()
    with pytest.raises(RefusedError, match="layer 'Torus'"):
        apply_filter(ms, "generate_candidate_joints")
    assert ms.mesh_number() == 1  # nothing added


def test_candidates_and_skeleton_layers_on_a_body(tmp_path, body_mesh):
    """Unedited layer: prepared from its file; edited (moved) layer: from a cached copy, and
    the candidates move with it."""
    from lazyrig.mesh.prepare import prepare_cached
    from lazyrig.model.prepared import CHAIN_ROLES

    ms = pymeshlab.MeshSet()
    load_mesh(ms, body_mesh)
    r = apply_filter(ms, "LMSA: Generate Candidate Joints")
    assert r["layers"] == ["lmsa_candidates"] and str(body_mesh) in r["log"]
    r = apply_filter(ms, "compute_candidate_skeleton", add_klines=True)
    assert r["layers"] == ["lmsa_candidate_skeleton", "lmsa_klines"]
    assert ms.current_mesh_id() == 0  # the body stays current
    prepared = prepare_cached(str(body_mesh))
    ids = mesh_ids(ms)
    cand = layer_from_mesh(ms, ids[1])
    skel = layer_from_mesh(ms, ids[2])
    expected = prepared.frame.to_input(prepared.skeleton.positions)
    np.testing.assert_allclose(cand["vertices"], expected, atol=1e-9 * prepared.height)
    assert cand["faces"].shape[0] == 0 and cand["edges"].shape[0] == 0  # a point cloud
    np.testing.assert_array_equal(cand["vertex_attributes"]["lmsa_orientation"], prepared.skeleton.semantics.orientation)
    np.testing.assert_array_equal(cand["vertex_attributes"]["lmsa_magic_number"], prepared.skeleton.semantics.magic_number)
    roles = cand["vertex_attributes"]["lmsa_chain_role"].astype(int)
    for chain in prepared.skeleton.chains:
        assert CHAIN_ROLES.index(chain.role) in set(roles[chain.candidate_ids])
    assert skel["edges"].shape == (len(expected) - 1, 2)
    parents = prepared.skeleton.parents
    assert {tuple(e) for e in skel["edges"]} == {(int(parents[j]), j) for j in range(1, len(parents))}
    for name, mid in (("candidates", ids[1]), ("skeleton", ids[2])):
        path = tmp_path / f"{name}.ply"
        save_layer(ms, path, mid)
        header = read_ply_header(path)
        assert {"lmsa_orientation", "lmsa_degree", "lmsa_distance", "lmsa_magic_number", "lmsa_chain_role"} <= set(header["vertex_properties"])
        assert header["elements"].get("edge", 0) == (len(expected) - 1 if name == "skeleton" else 0)
    # Move the body inside the MeshSet: the filter now prepares the edited geometry.
    shift = 0.5 * prepared.height
    ms.set_current_mesh(0)
    ms.compute_matrix_from_translation_rotation_scale(translationx=shift, freeze=True)
    r = apply_filter(ms, "generate_candidate_joints")
    assert str(body_mesh) not in r["log"]
    moved = layer_from_mesh(ms, mesh_ids(ms)[-1])
    assert moved["name"] == "lmsa_candidates" and ms.mesh_number() == 4  # replaced, not duplicated
    np.testing.assert_allclose(moved["vertices"], expected + [shift, 0, 0], atol=1e-4 * prepared.height)


def test_match_skin_and_save_on_the_sample(tmp_path, sample):
    from lazyrig.pipeline.rig import rig_mesh

    ms = pymeshlab.MeshSet()
    load_mesh(ms, sample["mesh"])
    motion = str(sample["motion"])
    r = apply_filter(ms, "compute_skeleton_match", motion_path=motion)
    run = rig_mesh(str(sample["mesh"]), motion)
    joints = run.report["joints"]
    assert r["layers"] == ["lmsa_skeleton"]
    for j in joints:  # every joint name is in the log with its state
        assert f" {j['name']}: {'matched' if j['matched'] else 'unmatched'}" in r["log"]
    skel = layer_from_mesh(ms, mesh_ids(ms)[-1])
    np.testing.assert_allclose(skel["vertices"], [j["position"] for j in joints], atol=1e-5 * run.prepared.height)
    np.testing.assert_array_equal(skel["vertex_attributes"]["lmsa_matched"], [float(j["matched"]) for j in joints])
    assert skel["edges"].shape == (len(joints) - 1, 2)

    # Clean in the MeshSet as MeshLab users do: same geometry as lazyrig's own cleaning, so the
    # weights land on this layer (one weight per vertex of it).
    ms.meshing_remove_duplicate_vertices()
    ms.meshing_remove_unreferenced_vertices()
    ms.meshing_remove_duplicate_faces()
    ms.meshing_remove_null_faces()
    r = apply_filter(ms, "LMSA: Compute Skin Weights", motion_path=motion, show_joint="LeftUpLeg")
    body_id = ms.current_mesh_id()
    assert ms.current_mesh().label() == "mannequin.obj"  # the body got the weights, still current
    assert r["layers"] == ["mannequin.obj"] and str(sample["mesh"]) in r["log"]
    body = layer_from_mesh(ms, body_id)
    names = list(run.rigged.joint_names)
    w = np.stack([body["vertex_attributes"][f"lmsa_w_{n.lower()}"] for n in names], axis=1)
    np.testing.assert_allclose(w.sum(axis=1), 1.0, atol=1e-5)
    assert ((w > 0).sum(axis=1) <= 4).all()
    # The rig holds the user's own vertices (the T sample has 2 duplicates the layer's cleaning
    # welded): each layer vertex carries the weights of the rig vertex at its position.
    from lazyrig.formats.mesh_read import transfer_map
    onto = transfer_map(body["vertices"], run.rigged.vertices)
    assert onto.distance.max() < 1e-6 * run.prepared.height
    expected = filter_rig.dense_weights(run.rigged.skin_joints, run.rigged.skin_weights, len(names))[onto.nearest]
    np.testing.assert_allclose(w, expected, atol=1e-7)
    leg = names.index("LeftUpLeg")
    np.testing.assert_allclose(body["vertex_quality"], w[:, leg], atol=1e-7)
    heavy = w[:, leg] > 0.9
    assert heavy.any() and (body["vertex_colors"][heavy, 0] > body["vertex_colors"][heavy, 2]).all()  # red = weight 1
    with pytest.raises(lm.FilterError, match="no joint named 'Nope'"):
        apply_filter(ms, "compute_skin_weights", motion_path=motion, show_joint="Nope")
    path = tmp_path / "skinned.ply"
    save_layer(ms, path, body_id)
    header = read_ply_header(path)
    assert {f"lmsa_w_{n.lower()}" for n in names} <= set(header["vertex_properties"])
    assert {"quality", "red"} <= set(header["vertex_properties"]) and header["elements"]["face"] == len(run.prepared.input_faces)

    out = tmp_path / "rigged.glb"
    report = tmp_path / "report.json"
    r = apply_filter(ms, "save_rigged_mesh", motion_path=motion, output_path=str(out), report_path=str(report))
    assert out.read_bytes()[:4] == b"glTF" and json.loads(report.read_text())["joints"] == joints
    with pytest.raises(lm.FilterError, match="extension .glb but format is fbx"):
        apply_filter(ms, "save_rigged_mesh", motion_path=motion, output_path=str(out), format="fbx")
