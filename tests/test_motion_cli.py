"""`lazyrig inspect-motion` and `read_motion`: JSON shape, every shared motion, exit code 2 with
one clear line for malformed input."""
from __future__ import annotations

import hashlib
import json
import subprocess
import sys

import numpy as np
import pytest

from conftest import shared_motions, shared_path
from lazyrig.cli.main import main
from lazyrig.errors import InputError
from lazyrig.formats.motion_io import read_motion

from test_bvh import SIX_CHANNEL_CHILD
from test_asf import generated_pair

JOINT_KEYS = {"name", "parent", "offset", "rest_position", "end_effector", "semantics"}
SEMANTIC_KEYS = {"orientation", "degree", "distance", "magic_number"}


def run_json(capsys, *args) -> dict:
    code = main(["inspect-motion", *map(str, args), "--json"])
    out, err = capsys.readouterr()
    assert code == 0, err
    return json.loads(out)


def check_shape(report: dict, fmt: str) -> None:
    assert report["format"] == fmt
    assert isinstance(report["frames"], int) and report["frames"] >= 1
    assert isinstance(report["frame_time"], float) and report["frame_time"] > 0
    for key in ("up", "facing"):
        assert len(report[key]) == 3 and all(isinstance(v, float) for v in report[key])
        assert np.linalg.norm(report[key]) == pytest.approx(1.0, abs=1e-6)
    names = [j["name"] for j in report["joints"]]
    assert len(set(names)) == len(names)
    for i, joint in enumerate(report["joints"]):
        assert JOINT_KEYS <= set(joint)
        assert (joint["parent"] is None) == (i == 0)
        assert joint["parent"] is None or joint["parent"] in names[:i]
        assert len(joint["offset"]) == 3 and len(joint["rest_position"]) == 3
        assert isinstance(joint["end_effector"], bool)
        sem = joint["semantics"]
        assert set(sem) == SEMANTIC_KEYS
        assert sem["orientation"] in (-1, 0, 1)
        assert isinstance(sem["degree"], int) and sem["degree"] >= 1
        assert 0.0 <= sem["distance"] <= 1.0
        assert isinstance(sem["magic_number"], int) and sem["magic_number"] >= 0
    for pair in report["collisions"]:
        assert len(pair) == 2 and pair[0] in names and pair[1] in names


def test_json_shape_on_a_small_file(tmp_path, capsys):
    path = tmp_path / "six.bvh"
    path.write_text(SIX_CHANNEL_CHILD)
    report = run_json(capsys, path)
    check_shape(report, "bvh")
    assert [j["name"] for j in report["joints"]] == ["Hips", "Spine", "EndSite_Spine", "Arm", "EndSite_Arm",
                                                    "EndSite_Arm_2"]
    hips, spine = report["joints"][0], report["joints"][1]
    assert hips["offset"] == [0.0, 1.0, 0.0] and spine["rest_position"] == [0.0, 3.0, 0.0]
    assert report["joints"][2]["end_effector"] is True and spine["end_effector"] is False
    assert report["frames"] == 2 and report["frame_time"] == 0.1
    assert spine["semantics"]["degree"] == 2 and hips["semantics"]["degree"] == 2
    assert report["sha256"] == hashlib.sha256(path.read_bytes()).hexdigest()


def test_table_output(tmp_path, capsys):
    path = tmp_path / "six.bvh"
    path.write_text(SIX_CHANNEL_CHILD)
    assert main(["inspect-motion", str(path)]) == 0
    out = capsys.readouterr().out
    assert "6 joints (3 end effectors), 2 frames" in out
    lines = out.splitlines()
    assert any(line.split()[:3] == ["1", "Spine", "Hips"] for line in lines if line.strip())
    assert "ori" in out and "magic" in out


@pytest.mark.shared
@pytest.mark.parametrize("name", shared_motions())
def test_every_shared_motion_inspects(name, capsys):
    path = shared_path("motions", name)
    if path.suffix.lower() == ".asf":
        amc = path.with_suffix(".amc")
        report = run_json(capsys, path, "--amc", amc) if amc.exists() else run_json(capsys, path)
        check_shape(report, "asf")
        loaded = read_motion(path, amc if amc.exists() else None)
    else:
        report = run_json(capsys, path)
        check_shape(report, "bvh")
        loaded = read_motion(path)
    sk = loaded.motion.skeleton
    assert len(report["joints"]) == sk.n_joints
    assert report["frames"] == loaded.motion.n_frames
    np.testing.assert_allclose([j["rest_position"] for j in report["joints"]], sk.rest_positions)


@pytest.mark.shared
def test_read_motion_fingerprints():
    asf = shared_path("motions", "cmu_pirouette.asf")
    amc = shared_path("motions", "cmu_pirouette.amc")
    loaded = read_motion(asf, amc)
    assert loaded.format == "asf" and loaded.amc_path == str(amc)
    assert loaded.sha256 == hashlib.sha256(asf.read_bytes() + amc.read_bytes()).hexdigest()
    assert read_motion(asf).sha256 == hashlib.sha256(asf.read_bytes()).hexdigest()
    assert read_motion(asf).motion.n_frames == 1


def test_read_motion_extension_is_case_insensitive(tmp_path):
    path = tmp_path / "UPPER.BVH"
    path.write_text(SIX_CHANNEL_CHILD)
    loaded = read_motion(path)
    assert loaded.format == "bvh" and loaded.motion.n_frames == 2
    asf_text, amc_text, _ = generated_pair(n_frames=3)
    (tmp_path / "g.ASF").write_text(asf_text)
    (tmp_path / "g.Amc").write_text(amc_text)
    assert read_motion(tmp_path / "g.ASF", tmp_path / "g.Amc").motion.n_frames == 3


@pytest.mark.parametrize("filename, content, needle", [
    ("x.mot", "whatever", "unknown motion file extension"),
    ("x.fbx", "whatever", "not an FBX file"),
    ("x.glb", "whatever", "not a GLB file"),
    ("x.amc", "1\nroot 0 0 0 0 0 0\n", "pass the .asf"),
    ("empty.bvh", "", "empty file"),
    ("blank.asf", "\n \n", "empty file"),
])
def test_read_motion_rejects(tmp_path, filename, content, needle):
    path = tmp_path / filename
    path.write_text(content)
    with pytest.raises(InputError, match=needle):
        read_motion(path)


def test_read_motion_missing_file_and_amc_with_bvh(tmp_path):
    with pytest.raises(InputError, match="no such file"):
        read_motion(tmp_path / "nope.bvh")
    path = tmp_path / "a.bvh"
    path.write_text(SIX_CHANNEL_CHILD)
    with pytest.raises(InputError, match="only accompany"):
        read_motion(path, tmp_path / "a.amc")


def _malformed_cases():
    asf_text, amc_text, _ = generated_pair(n_frames=2)
    lfoot = next(l for l in amc_text.splitlines() if l.startswith("lfoot "))
    return {
        "truncated": ("t.bvh", SIX_CHANNEL_CHILD.split("JOINT Arm")[0], None),
        "channel_count": ("c.bvh", SIX_CHANNEL_CHILD.replace("90 0 0  30", "90 0 0 0  30"), None),
        "non_numeric": ("n.bvh", SIX_CHANNEL_CHILD.replace("90 0 0  30", "90 0 x1  30"), None),
        "no_motion": ("m.bvh", SIX_CHANNEL_CHILD.split("MOTION")[0], None),
        "nan": ("nan.bvh", SIX_CHANNEL_CHILD.replace("90 0 0  30", "90 0 nan  30"), None),
        "asf_cycle": ("cy.asf", asf_text.replace("    lknee lfoot\n", "    lknee lfoot\n    lfoot lhip\n"), None),
        "amc_count": ("ok.asf", asf_text, amc_text.replace(lfoot, lfoot + " 3.0", 1)),
        "amc_nan": ("ok.asf", asf_text, amc_text.replace(lfoot, "lfoot nan 1", 1)),
    }


@pytest.mark.parametrize("case", list(_malformed_cases()))
def test_malformed_input_exits_2_with_one_line(case, tmp_path, capsys):
    filename, text, amc = _malformed_cases()[case]
    path = tmp_path / filename
    path.write_text(text)
    args = ["inspect-motion", str(path), "--json"]
    bad = path
    if amc is not None:
        bad = tmp_path / "bad.amc"
        bad.write_text(amc)
        args += ["--amc", str(bad)]
    code = main(args)
    out, err = capsys.readouterr()
    assert code == 2
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1
    assert lines[0].startswith(f"lazyrig: error: {bad}:")
    line_no = lines[0].split(f"{bad}:")[1].split(":")[0]
    assert line_no.isdigit() and int(line_no) >= 1
    assert "Traceback" not in err


def test_subprocess_exit_code_and_no_traceback(tmp_path):
    path = tmp_path / "trunc.bvh"
    path.write_text(SIX_CHANNEL_CHILD.rstrip("\n")[:-6])  # cut inside the last frame line
    proc = subprocess.run([sys.executable, "-m", "lazyrig.cli", "inspect-motion", str(path)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert proc.stdout == ""
    assert proc.stderr.strip().count("\n") == 0
    assert f"{path}:{len(path.read_text().splitlines())}:" in proc.stderr
    assert "truncated" in proc.stderr and "Traceback" not in proc.stderr
    missing = subprocess.run([sys.executable, "-m", "lazyrig.cli", "inspect-motion", str(tmp_path / "no.bvh")],
                             capture_output=True, text=True, timeout=120)
    assert missing.returncode == 2 and "no such file" in missing.stderr and "Traceback" not in missing.stderr


def test_warnings_in_json_and_table_and_strict_exits_2(tmp_path, capsys):
    path = tmp_path / "stale.bvh"
    text = SIX_CHANNEL_CHILD.replace("Frames: 2", "Frames: 9").replace("JOINT Arm", "JOINT Left Arm")
    path.write_text(text)
    report = run_json(capsys, path)
    frames_line = text.splitlines().index("Frames: 9") + 1
    arm_line = text.splitlines().index("  JOINT Left Arm") + 1
    assert report["frames"] == 2
    assert report["warnings"] == [f"{path}:{arm_line}: joint name 'Left Arm' has spaces; read as 'Left_Arm'",
                                  f"{path}:{frames_line}: 'Frames: 9' but the file has 2 frame lines; read the 2 present"]
    assert main(["inspect-motion", str(path)]) == 0
    out = capsys.readouterr().out
    assert f"warning: {path}:{frames_line}: 'Frames: 9'" in out
    assert main(["inspect-motion", str(path), "--strict"]) == 2
    out, err = capsys.readouterr()
    assert out == "" and err.strip().count("\n") == 0
    assert err.startswith(f"lazyrig: error: {path}:{arm_line}: joint name 'Left Arm' has spaces")
    assert "(and 1 more)" in err and "--strict" in err
    clean = tmp_path / "clean.bvh"
    clean.write_text(SIX_CHANNEL_CHILD)
    assert main(["inspect-motion", str(clean), "--strict", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["warnings"] == []


def test_rig_carries_warnings_into_the_report_and_strict_refuses(tmp_path, capsys):
    from lazyrig.sample import write_sample

    s = write_sample(tmp_path / "sample")
    text = s["motion"].read_text()
    n = int(text.split("Frames:")[1].split()[0])
    stale = tmp_path / "stale.bvh"
    stale.write_text(text.replace(f"Frames: {n}", f"Frames: {n + 5}"))
    frames_line = stale.read_text().splitlines().index(f"Frames: {n + 5}") + 1
    out, report = tmp_path / "o.glb", tmp_path / "r.json"
    assert main(["rig", str(s["mesh"]), str(stale), "--strict", "-o", str(out), "--report", str(report),
                 "--cache-dir", str(tmp_path / "cache")]) == 2
    err = capsys.readouterr().err
    assert f"{stale}:{frames_line}: 'Frames: {n + 5}'" in err and "--strict" in err
    assert not out.exists() and not report.exists()
    assert main(["rig", str(s["mesh"]), str(stale), "-o", str(out), "--report", str(report),
                 "--cache-dir", str(tmp_path / "cache")]) == 0
    assert f"warning: {stale}:{frames_line}:" in capsys.readouterr().err
    rep = json.loads(report.read_text())
    assert rep["motion"]["warnings"] == [f"{stale}:{frames_line}: 'Frames: {n + 5}' but the file has {n} frame lines; "
                                         f"read the {n} present"]
    assert rep["motion"]["frames"] == n
