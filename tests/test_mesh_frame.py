"""Decimation, and the body frame under axis permutations and turns the data set lacks."""
from __future__ import annotations

import json

import numpy as np
import pytest

from conftest import SHARED, shared_path
from lazyrig.mesh.decimate import decimate
from lazyrig.mesh.io import read_working_mesh
from lazyrig.mesh.prepare import prepare_mesh
from mesh_eval import score_body


@pytest.mark.parametrize("method", ["fast_simplification", "pymeshlab"])
def test_decimate_reaches_the_budget_and_keeps_the_shape(method):
    m = read_working_mesh(shared_path("meshes", "makehuman_base", "mesh.obj"))
    v, f, used = decimate(m.vertices, m.faces, 8000, method=method)
    assert used == method
    assert 7000 <= len(f) <= 8000 and f.max() < len(v)
    assert np.allclose(v.min(axis=0), m.vertices.min(axis=0), atol=0.02 * np.ptp(m.vertices[:, 1]))
    same, same_f, none = decimate(m.vertices, m.faces, 10**6)
    assert none == "none" and same_f is m.faces or np.array_equal(same_f, m.faces)


def _write_obj(path, v, f):
    path.write_text("\n".join([f"v {x:.7g} {y:.7g} {z:.7g}" for x, y, z in v] + [f"f {a+1} {b+1} {c+1}" for a, b, c in f]) + "\n")


@pytest.mark.shared
@pytest.mark.parametrize("body,turn_deg", [("makehuman_base", 75), ("gdquest_gdbot", 120), ("gdquest_sophia", 200)])
def test_frame_for_minus_x_up_and_a_turned_body(tmp_path, body, turn_deg):
    """A body with up along -X and its facing turned about the vertical (a frame no file in
    the data set uses): the frame is recovered and the GT still lies on the chains."""
    src = shared_path("meshes", body)
    m = read_working_mesh(src / "mesh.obj")
    a = np.radians(turn_deg)
    turn = np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])  # about Y
    up_to_minus_x = np.array([[0, -1, 0], [1, 0, 0], [0, 0, 1]], dtype=float)  # +Y -> -X
    rot = up_to_minus_x @ turn
    _write_obj(tmp_path / "mesh.obj", m.vertices @ rot.T * 3.0 + [10, 20, 30], m.faces)
    gt = json.loads((src / "skeleton_gt.json").read_text())
    for j in gt["joints"]:
        j["position"] = list(np.asarray(j["position"]) @ rot.T * 3.0 + [10, 20, 30])
    (tmp_path / "skeleton_gt.json").write_text(json.dumps(gt))
    p = prepare_mesh(tmp_path / "mesh.obj")
    assert np.allclose(p.frame.up, [-1, 0, 0], atol=1e-9)
    assert np.allclose(p.frame.front, rot @ [0, 0, 1], atol=0.05)
    canon = json.loads((SHARED / "canon.json").read_text())
    canon["bodies"][tmp_path.name] = canon["bodies"][body]
    scores = score_body(p, tmp_path, canon)
    assert max(scores.values()) < 0.03, scores


@pytest.mark.parametrize("pose", ["T", "A", "V"])
def test_procedural_mannequin_all_poses(pose, tmp_path):
    """The project's own procedural mannequin (geometry unlike the shared bodies), in each
    pose; the V one also turned 40 degrees, Z up and in centimetres."""
    from lazyrig.sample import GT_NAMES, build_sample
    from mesh_eval import JOINT_CHAIN, chain_points_input, point_polyline_distance

    s = build_sample(pose)
    v, joints = s.vertices, s.joints
    if pose == "V":
        a = np.radians(40)
        turn = np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])
        y_to_z = np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]], dtype=float)  # +Y -> +Z, +Z -> -Y
        rot = y_to_z @ turn
        v, joints = v @ rot.T * 100.0, joints @ rot.T * 100.0
    _write_obj(tmp_path / "m.obj", v, s.faces)
    p = prepare_mesh(tmp_path / "m.obj")
    assert p.pose == pose
    if pose == "V":
        assert np.allclose(p.frame.up, [0, 0, 1], atol=1e-9)
    gt = dict(zip(GT_NAMES, joints))
    d = {j: point_polyline_distance(gt[j], chain_points_input(p, role)) / p.height for j, role in JOINT_CHAIN.items()}
    assert max(d.values()) < 0.03, d


@pytest.mark.parametrize("deg", [5.0, 8.0])
def test_arms_hanging_against_the_body(tmp_path, monkeypatch, deg):
    """The mannequin's arms 8 degrees from vertical merge with the torso down to the wrists
    (implicit surface): the fused part is followed as a lobe of the torso section and the GT
    still lies on the chains. At 5 degrees even the hands touch the hips (once refused: the
    hand's march walked through the pelvis into a leg): the hand is followed on down as a lobe
    of the hips' section, and the GT lies on the chains too."""
    import lazyrig.sample as sample
    from mesh_eval import JOINT_CHAIN, chain_points_input, point_polyline_distance

    monkeypatch.setitem(sample.body.ARM_ANGLE_FROM_DOWN, "V", deg)
    sample.build_sample.cache_clear()
    try:
        s = sample.build_sample("V")
    finally:
        sample.build_sample.cache_clear()
    _write_obj(tmp_path / "m.obj", s.vertices, s.faces)
    p = prepare_mesh(tmp_path / "m.obj")
    assert p.pose == "V"
    gt = dict(zip(sample.GT_NAMES, s.joints))
    d = {j: point_polyline_distance(gt[j], chain_points_input(p, role)) / p.height for j, role in JOINT_CHAIN.items()}
    assert max(d.values()) < 0.03, d
