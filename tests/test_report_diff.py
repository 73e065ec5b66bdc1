"""`lazyrig report diff`: reports, summaries and output folders; tolerance; exit codes."""
from __future__ import annotations

import copy
import json
from pathlib import Path

import pytest

from lazyrig.cli.main import main
from lazyrig.report.diff import diff_paths, diff_reports


def make_report(height: float = 2.0) -> dict:
    joints = []
    names = ["Hips", "Spine", "Head", "LeftUpLeg", "LeftLeg", "RightUpLeg", "RightLeg", "LeftHand"]
    parents = [None, "Hips", "Spine", "Hips", "LeftUpLeg", "Hips", "RightUpLeg", "Spine"]
    for k, (name, parent) in enumerate(zip(names, parents)):
        joints.append({"name": name, "parent": parent, "semantics": {"orientation": 0}, "matched": name != "LeftHand",
                       "candidate": None if name == "LeftHand" else k, "position": [0.1 * k, height * k / 10, 0.0],
                       "confidence": 0.9, "reason": "interpolated" if name == "LeftHand" else None})
    return {"schema": "lazyrig.report/1", "tool_version": "0.1.0",
            "mesh": {"path": "m.obj", "sha256": "x", "faces_in": 10, "faces_used": 10, "up": [0, 1, 0],
                     "front": [0, 0, 1], "pose": "T", "height": height},
            "motion": {"path": "w.bvh"}, "joints": joints, "unmatched": [{"name": "LeftHand", "reason": "interpolated"}],
            "skin": {}, "outputs": {}, "timings_s": {"total": 1.0}}


def write(path: Path, data: dict) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data))
    return path


def test_identical_reports_diff_clean_and_timings_never_count(tmp_path, capsys):
    a = make_report()
    b = copy.deepcopy(a)
    b["timings_s"] = {"total": 99.0, "match": 3.0}
    b["tool_version"] = "9.9"
    b["outputs"] = {"glb": "/elsewhere/x.glb"}
    assert main(["report", "diff", str(write(tmp_path / "a.json", a)), str(write(tmp_path / "b.json", b))]) == 0
    assert "equal within tolerance" in capsys.readouterr().out


def test_joint_moved_by_two_percent_is_named_and_exits_1(tmp_path, capsys):
    a = make_report(height=2.0)
    b = copy.deepcopy(a)
    b["joints"][4]["position"][0] += 0.02 * 2.0  # LeftLeg moves 2% of height
    pa, pb = write(tmp_path / "a.json", a), write(tmp_path / "b.json", b)
    assert main(["report", "diff", str(pa), str(pb)]) == 1
    out = capsys.readouterr().out
    assert "LeftLeg" in out and "2.00%" in out
    assert "Spine" not in out
    # Under a looser tolerance the same move is accepted.
    assert main(["report", "diff", str(pa), str(pb), "--tol", "0.025"]) == 0
    capsys.readouterr()
    assert main(["report", "diff", str(pa), str(pb), "--json"]) == 1
    data = json.loads(capsys.readouterr().out)
    assert data["equal"] is False
    [change] = data["changes"]
    assert change["kind"] == "joint_moved" and change["joint"] == "LeftLeg"
    assert change["moved"] == pytest.approx(0.02, abs=1e-9)


def test_move_just_under_tolerance_is_equal():
    a = make_report(height=1.7)
    b = copy.deepcopy(a)
    b["joints"][2]["position"][2] += 0.0099 * 1.7
    assert diff_reports(a, b, 0.01) == []


def test_matched_set_changes_are_listed():
    a = make_report()
    b = copy.deepcopy(a)
    b["joints"][3]["matched"] = False
    b["joints"][3]["reason"] = "no candidate with equal semantics"
    b["joints"][7]["matched"] = True
    b["joints"].pop(1)  # Spine removed
    kinds = {(c.kind, c.joint) for c in diff_reports(a, b, 0.01)}
    assert ("joint_unmatched", "LeftUpLeg") in kinds
    assert ("joint_matched", "LeftHand") in kinds
    assert ("joint_removed", "Spine") in kinds


def summary(scans: list[dict]) -> dict:
    return {"schema": "lazyrig.batch/1", "counts": {}, "scans": scans}


def test_summaries_and_folders(tmp_path, capsys):
    base, new = tmp_path / "base", tmp_path / "new"
    rep = make_report()
    for root in (base, new):
        write(root / "a" / "report.json", rep)
    write(base / "summary.json", summary([
        {"path": "a.obj", "status": "ok", "reason": None, "report": "a/report.json"},
        {"path": "b.obj", "status": "ok", "reason": None, "report": None},
        {"path": "gone.obj", "status": "refused", "reason": "torus"},
    ]))
    write(new / "summary.json", summary([
        {"path": "a.obj", "status": "ok", "reason": None, "report": "a/report.json"},
        {"path": "b.obj", "status": "failed", "reason": "cannot read mesh"},
        {"path": "new.obj", "status": "ok", "reason": None, "report": None},
    ]))
    assert main(["report", "diff", str(base), str(new)]) == 1
    out = capsys.readouterr().out
    assert "b.obj now failing" in out and "cannot read mesh" in out
    assert "gone.obj removed" in out and "new.obj added" in out
    changes = diff_paths(base, new)
    assert {c.kind for c in changes} == {"status_changed", "scan_removed", "scan_added"}
    # The report of a scan ok in both is compared too.
    moved = copy.deepcopy(rep)
    moved["joints"][0]["position"][1] += 0.05 * 2.0
    write(new / "a" / "report.json", moved)
    assert any(c.kind == "joint_moved" and c.scan == "a.obj" and c.joint == "Hips" for c in diff_paths(base, new))
    # Same folder against itself: clean.
    assert main(["report", "diff", str(base), str(base / "summary.json")]) == 0


def test_unreadable_input_exits_2(tmp_path, capsys):
    good = write(tmp_path / "a.json", make_report())
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    assert main(["report", "diff", str(good), str(bad)]) == 2
    assert main(["report", "diff", str(good), str(tmp_path / "missing.json")]) == 2
    other = write(tmp_path / "other.json", {"hello": 1})
    assert main(["report", "diff", str(good), str(other)]) == 2
    summ = write(tmp_path / "s" / "summary.json", summary([]))
    assert main(["report", "diff", str(good), str(summ)]) == 2
    assert "bad.json" in capsys.readouterr().err
