"""The procedural sample: watertight mannequin, its ground truth, and the walk BVH."""
from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.spatial import cKDTree

from lazyrig.cli.main import main
from lazyrig.formats.bvh import read_bvh
from lazyrig.sample import build_mesh, build_sample, write_sample
from lazyrig.sample.body import ARM_ANGLE_FROM_DOWN
from lazyrig.sample.polygonise import is_watertight
from lazyrig.fit.semantics import compute_semantics

HEIGHT = 1.75


@pytest.fixture(scope="session")
def samples():
    """The three poses, built once per session (build_sample is also cached in-process)."""
    return {pose: build_sample(pose, HEIGHT) for pose in "TAV"}


@pytest.fixture(scope="session")
def written(tmp_path_factory):
    out = tmp_path_factory.mktemp("sample_A")
    return out, write_sample(out, "A", HEIGHT)


def winding_numbers(vertices: np.ndarray, faces: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Generalised winding number of each point (van Oosterom-Strackee solid angles)."""
    out = []
    for p in points:
        a, b, c = (vertices[faces[:, k]] - p for k in range(3))
        la, lb, lc = (np.linalg.norm(x, axis=1) for x in (a, b, c))
        det = np.einsum("ij,ij->i", a, np.cross(b, c))
        den = la * lb * lc + np.einsum("ij,ij->i", a, b) * lc + np.einsum("ij,ij->i", b, c) * la + np.einsum("ij,ij->i", c, a) * lb
        out.append(np.arctan2(det, den).sum() / (2 * np.pi))
    return np.array(out)


@pytest.mark.parametrize("pose", list("TAV"))
def test_mesh_is_one_closed_outward_shell_of_about_20k_faces(samples, pose):
    s = samples[pose]
    assert is_watertight(s.vertices, s.faces)
    assert 15000 <= len(s.faces) <= 25000
    tri = s.vertices[s.faces]
    volume = np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])).sum() / 6
    assert volume > 0  # outward orientation
    # A human of 1.75 m is roughly 60-90 litres.
    assert 0.04 < volume < 0.12, volume
    assert np.isfinite(s.vertices).all()
    assert len(np.unique(s.faces)) == len(s.vertices)  # no unused vertices


@pytest.mark.parametrize("pose", list("TAV"))
def test_height_exact_feet_on_floor_facing_plus_z(samples, pose):
    s = samples[pose]
    assert s.vertices[:, 1].min() == pytest.approx(0.0, abs=1e-9)
    assert s.vertices[:, 1].max() == pytest.approx(HEIGHT, abs=1e-9)
    j = dict(zip(s.joint_names, s.joints))
    assert j["l_toe"][2] > j["l_ankle"][2] + 0.05 * HEIGHT  # toes point to +Z
    assert j["l_hip"][0] > 0 and j["r_hip"][0] < 0  # the character's left is +X
    assert j["head"][1] > j["neck"][1] > j["chest"][1] > j["pelvis"][1] > j["l_knee"][1] > j["l_ankle"][1]


@pytest.mark.parametrize("pose", list("TAV"))
def test_every_ground_truth_joint_is_inside_the_mesh(samples, pose):
    s = samples[pose]
    w = winding_numbers(s.vertices, s.faces, s.joints)
    assert np.all(w > 0.99), dict(zip(s.joint_names, np.round(w, 3)))
    outside = winding_numbers(s.vertices, s.faces, np.array([[0, 2.0, 0], [0.5, 0.1, 0.5], [0, 0.4, 0]]) * HEIGHT / 1.75)
    assert np.all(np.abs(outside) < 0.01)  # above the head, beside the feet, between the knees


@pytest.mark.parametrize("pose", list("TAV"))
def test_both_sides_symmetric(samples, pose):
    s = samples[pose]
    j = dict(zip(s.joint_names, s.joints))
    for name, p in j.items():
        if name.startswith("l_"):
            np.testing.assert_allclose(j["r_" + name[2:]], p * [-1, 1, 1], atol=1e-12)
        elif not name.startswith("r_"):
            assert abs(p[0]) < 1e-12
    # Mirrored vertices lie on the surface: distance to a dense sampling of the triangles
    # (15 barycentric points each, spacing ~ a fifth of an edge).
    bary = np.array([(i, j, 4 - i - j) for i in range(5) for j in range(5 - i)], float) / 4
    tri = s.vertices[s.faces]
    dense = np.einsum("kb,fbc->fkc", bary, tri).reshape(-1, 3)
    d, _ = cKDTree(dense).query(s.vertices * [-1, 1, 1])
    assert d.mean() < 0.0015 * HEIGHT and d.max() < 0.008 * HEIGHT, (d.mean(), d.max())


@pytest.mark.parametrize("pose", list("TAV"))
def test_arm_angles_match_the_pose(samples, pose):
    s = samples[pose]
    j = dict(zip(s.joint_names, s.joints))
    for side in "lr":
        for a, b in (("shoulder", "elbow"), ("elbow", "wrist")):
            v = j[f"{side}_{b}"] - j[f"{side}_{a}"]
            angle = np.degrees(np.arccos(-v[1] / np.linalg.norm(v)))
            assert abs(angle - ARM_ANGLE_FROM_DOWN[pose]) < 5.0
    expected = {"T": 90, "A": 45, "V": 18}[pose]
    assert abs(ARM_ANGLE_FROM_DOWN[pose] - expected) < 5.0


def test_v_pose_hands_clear_of_the_hips(samples):
    s = samples["V"]
    j = dict(zip(s.joint_names, s.joints))
    hand_top, hand_bottom = j["l_wrist"][1], s.vertices[s.vertices[:, 0] > 0.15 * HEIGHT, 1].min()
    assert hand_bottom < hand_top
    for y in np.linspace(hand_bottom + 0.01 * HEIGHT, hand_top, 8):
        band = s.vertices[(np.abs(s.vertices[:, 1] - y) < 0.006 * HEIGHT) & (s.vertices[:, 0] > 0)]
        xs = np.sort(band[:, 0])
        assert np.diff(xs).max() >= 0.02 * HEIGHT, y  # a gap between thigh/hip and hand


def test_ground_truth_semantics_sides(samples):
    s = samples["A"]
    parents = np.array([-1 if p is None else s.joint_names.index(p) for p in s.joint_parents])
    sem = compute_semantics(s.joints, parents, [0, 1, 0])
    stated = np.array([1 if n.startswith("l_") else -1 if n.startswith("r_") else 0 for n in s.joint_names])
    np.testing.assert_array_equal(sem.orientation, stated)
    np.testing.assert_allclose(sem.facing, [0, 0, 1], atol=0.05)


def test_files_written_and_ground_truth_json_shape(written, samples):
    out, paths = written
    assert {p.name for p in out.iterdir()} == {"mannequin.obj", "mannequin_joints.json", "walk.bvh"}
    doc = json.loads(paths["joints"].read_text())
    assert doc["units"] == "m" and doc["up_axis"] == "Y" and doc["source"] == "lazyrig sample"
    names = [j["name"] for j in doc["joints"]]
    assert len(names) == len(set(names)) == 19
    for j in doc["joints"]:
        assert set(j) >= {"name", "parent", "position"} and (j["parent"] is None or j["parent"] in names)
    np.testing.assert_allclose([j["position"] for j in doc["joints"]], samples["A"].joints, atol=1e-6)
    lines = paths["mesh"].read_text().splitlines()
    v = np.array([[float(x) for x in l.split()[1:]] for l in lines if l.startswith("v ")])
    f = np.array([[int(x) for x in l.split()[1:]] for l in lines if l.startswith("f ")]) - 1
    np.testing.assert_allclose(v, samples["A"].vertices, atol=1e-6)
    np.testing.assert_array_equal(f, samples["A"].faces)


def test_walk_bvh_has_its_own_skeleton_and_alternating_feet(written, samples):
    _, paths = written
    motion = read_bvh(paths["motion"])
    sk = motion.skeleton
    gt_names = set(samples["A"].joint_names)
    assert not gt_names & set(sk.names)
    assert sk.n_joints != len(gt_names) and int(np.count_nonzero(~sk.end_effector)) != len(gt_names)
    assert "LeftShoulder" in sk.names and np.count_nonzero(sk.end_effector) == 5
    assert motion.n_frames == 60 and motion.frame_time == pytest.approx(1 / 30)
    world = motion.world_positions()
    la, ra = sk.index("LeftFoot"), sk.index("RightFoot")
    quarter, three_quarters = motion.n_frames // 4, 3 * motion.n_frames // 4
    assert world[quarter, la, 2] > world[quarter, ra, 2] + 20  # cm: left ahead
    assert world[three_quarters, la, 2] < world[three_quarters, ra, 2] - 20
    # Arms counter-swing: the left hand is behind when the left foot is ahead.
    lh = sk.index("LeftHand")
    assert world[quarter, lh, 2] < world[three_quarters, lh, 2] - 10
    # Knee bend in swing, pelvis bob, a stance foot on the floor, toes never below it.
    knee = sk.index("LeftLeg")
    assert np.degrees(np.arccos(np.clip((np.trace(motion.rotations[:, knee], axis1=1, axis2=2) - 1) / 2, -1, 1))).max() > 30
    assert 2.0 < np.ptp(world[:, 0, 1]) < 8.0
    ankles_low = world[:, [la, ra], 1].min(axis=1)
    np.testing.assert_allclose(ankles_low, sk.rest_positions[la, 1], atol=0.05)
    toes = [i for i, n in enumerate(sk.names) if n.startswith("EndSite_") and "Toe" in n]
    assert world[:, toes, 1].min() > -0.5
    # Looping: the frame after the last would be frame 0 (the step between last and first is
    # as small as any other step).
    steps = np.abs(np.diff(np.concatenate([world, world[:1]]), axis=0)).max(axis=(1, 2))
    assert steps[-1] <= steps.max() + 1e-9 and steps.max() < 6.0
    # The walk's rest skeleton stands as tall as the mesh (cm).
    assert np.ptp(sk.rest_positions[:, 1]) == pytest.approx(HEIGHT * 100, rel=0.01)


def test_output_is_deterministic(tmp_path, written):
    out, paths = written
    again = write_sample(tmp_path / "again", "A", HEIGHT)
    for role in paths:
        assert paths[role].read_bytes() == again[role].read_bytes(), role
    v1, f1, _ = build_mesh("V")  # uncached build twice
    v2, f2, _ = build_mesh("V")
    np.testing.assert_array_equal(v1, v2)
    np.testing.assert_array_equal(f1, f2)


def test_cli_sample(tmp_path, capsys):
    assert main(["sample", "-o", str(tmp_path / "s"), "--pose", "t", "--height", "1.6"]) == 0
    doc = json.loads((tmp_path / "s" / "mannequin_joints.json").read_text())
    assert doc["pose"] == "T" and doc["height"] == 1.6
    assert read_bvh(tmp_path / "s" / "walk.bvh").n_frames == 60
    assert main(["sample", "-o", str(tmp_path / "s"), "--height", "0"]) == 2
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert main(["sample", "-o", str(blocker / "sub")]) == 2
    err = capsys.readouterr().err
    assert "out of range" in err and "Traceback" not in err


def test_height_scales(samples):
    small = build_sample("A", 1.2)
    assert np.ptp(small.vertices[:, 1]) == pytest.approx(1.2, abs=1e-9)
    np.testing.assert_allclose(small.joints, samples["A"].joints * 1.2 / HEIGHT, atol=1e-9)
