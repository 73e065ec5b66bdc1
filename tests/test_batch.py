"""`lazyrig batch`: statuses per scan, parallel workers, crash survival, resume, summary."""
from __future__ import annotations

import json
import os
import signal
import time
from pathlib import Path

import pytest

from lazyrig.batch import CRASH_REASON, ScanResult, batch_exit_code, find_scans, plan_jobs, run_batch


# ----------------------------------------------------------------------------- framework (fake worker)


def fake_runner(job):
    """Stands in for the rig in a worker: crashes hard, refuses or writes a small report."""
    name = Path(job.rel).name
    if name.startswith("crash"):
        import faulthandler

        faulthandler.disable()  # a quiet hard crash (pytest's handler would print a traceback)
        os.kill(os.getpid(), signal.SIGSEGV)
    if name.startswith("refuse"):
        return ScanResult(job.rel, "refused", "not a standing humanoid")
    out = Path(job.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    (out / "report.json").write_text(json.dumps({"schema": "lazyrig.report/1", "joints": [], "mesh": {"height": 1}}))
    time.sleep(0.05)
    return ScanResult(job.rel, "ok", None, f"{job.out_rel}/report.json", [f"{job.out_rel}/report.json"])


def _touch(path: Path, text: str = "x") -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def test_find_scans_recursive_sorted_and_mirrored_outputs(tmp_path):
    scans = tmp_path / "scans"
    for rel in ["b/body.obj", "a.PLY", "b/body.stl", "c/d/e.glb", "notes.txt", ".hidden.obj", "out/x.obj"]:
        _touch(scans / rel)
    found = [p.as_posix() for p in find_scans(scans, exclude=scans / "out")]
    assert found == ["a.PLY", "b/body.obj", "b/body.stl", "c/d/e.glb"]
    motion = _touch(tmp_path / "m.bvh")
    jobs = plan_jobs(scans, scans / "out", str(motion))
    assert [j.out_rel for j in jobs] == ["a", "b/body_obj", "b/body_stl", "c/d/e"]


def test_crash_refusal_parallel_and_resume_with_fake_worker(tmp_path):
    scans = tmp_path / "scans"
    for rel in ["a.obj", "crash_me.obj", "refuse.obj", "sub/b.obj", "sub/c.obj", "z.obj"]:
        _touch(scans / rel)
    motion = _touch(tmp_path / "m.bvh")
    out = tmp_path / "out"
    lines = []

    class Stream:
        def write(self, s):
            lines.append(s)

        def flush(self):
            pass

    summary = run_batch(scans, out, str(motion), jobs=2, runner=fake_runner, progress_stream=Stream())
    status = {s["path"]: s["status"] for s in summary["scans"]}
    assert status == {"a.obj": "ok", "crash_me.obj": "failed", "refuse.obj": "refused",
                      "sub/b.obj": "ok", "sub/c.obj": "ok", "z.obj": "ok"}
    crash = next(s for s in summary["scans"] if s["path"] == "crash_me.obj")
    assert crash["reason"] == CRASH_REASON
    assert summary["counts"] == {"ok": 4, "refused": 1, "failed": 1, "total": 6, "skipped": 0}
    assert batch_exit_code(summary) == 1
    assert sum("] " in line for line in lines) == 6  # one progress line per finished scan
    first = (out / "summary.json").read_text()
    assert json.loads(first) == summary

    # Rerun: everything is up to date, statuses kept, nothing re-run (the crasher is not re-run).
    again = run_batch(scans, out, str(motion), jobs=2, runner=fake_runner, progress_stream=Stream())
    assert again["counts"]["skipped"] == 6
    assert {s["path"]: s["status"] for s in again["scans"]} == status

    # Touching one input re-runs just that scan.
    time.sleep(0.02)
    os.utime(scans / "z.obj")
    third = run_batch(scans, out, str(motion), jobs=2, runner=fake_runner, progress_stream=Stream())
    assert [s["path"] for s in third["scans"] if not s["skipped"]] == ["z.obj"]
    # A newer motion re-runs everything.
    time.sleep(0.02)
    os.utime(motion)
    fourth = run_batch(scans, out, str(motion), jobs=2, runner=fake_runner, progress_stream=Stream())
    assert fourth["counts"]["skipped"] == 0


def test_batch_cli_bad_inputs(tmp_path, capsys):
    from lazyrig.cli.main import main

    (tmp_path / "empty").mkdir()
    motion = _touch(tmp_path / "m.bvh")
    assert main(["batch", str(tmp_path / "empty"), "--motion", str(motion), "-o", str(tmp_path / "o")]) == 2
    assert "no meshes" in capsys.readouterr().err
    assert main(["batch", str(tmp_path / "empty"), "--motion", str(tmp_path / "nope.bvh"), "-o", str(tmp_path / "o")]) == 2
