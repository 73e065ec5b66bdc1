"""`lazyrig batch`: statuses per scan, parallel workers (a local dask cluster), crash survival,
resume, summary. The remote-scheduler, Ctrl-C and review-page tests are in test_batch_dask.py."""
from __future__ import annotations

import json
import os
import signal
import time
from pathlib import Path

import pytest


from lazyrig.batch.run import batch_exit_code, find_scans, plan_jobs, run_batch
from lazyrig.batch.cluster import CRASH_REASON
from lazyrig.batch.scan import ScanResult


pytestmark = pytest.mark.usefixtures("private_cache")  # preparations go to a test-private cache


# ----------------------------------------------------------------------------- framework (fake worker)


def fake_runner(job):
    """Stands in for the rig in a worker: crashes hard, refuses or writes a small report."""
    name = Path(job.rel).name
    if name.startswith("crash"):
        import faulthandler

        faulthandler.disable()  # a quiet hard crash (pytest's handler would print a traceback)
        os.kill(os.getpid(), signal.SIGSEGV)
    if name.startswith("hang"):
        time.sleep(3600)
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


def _motion(tmp_path: Path) -> Path:
    """A private copy of the sample walk (the batch reads the motion up front; tests touch it)."""
    from meshlab_sample import sample_files

    return _touch(tmp_path / "m.bvh", sample_files()["motion"].read_text())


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
    motion = _motion(tmp_path)
    out = tmp_path / "out"
    lines = []

    class Stream:
        def write(self, s):
            lines.append(s)

        def flush(self):
            pass

    summary = run_batch(scans, out, str(motion), jobs=2, runner=fake_runner, progress_stream=Stream(), html=False)
    status = {s["path"]: s["status"] for s in summary["scans"]}
    assert status == {"a.obj": "ok", "crash_me.obj": "failed", "refuse.obj": "refused",
                      "sub/b.obj": "ok", "sub/c.obj": "ok", "z.obj": "ok"}
    crash = next(s for s in summary["scans"] if s["path"] == "crash_me.obj")
    assert crash["reason"] == CRASH_REASON
    assert summary["counts"] == {"ok": 4, "refused": 1, "failed": 1, "total": 6, "skipped": 0, "not_run": 0}
    assert summary["interrupted"] is False
    assert batch_exit_code(summary) == 1
    assert lines == []  # not a terminal: no progress output
    assert all(s["seconds"] >= 0 for s in summary["scans"])
    first = (out / "summary.json").read_text()
    assert json.loads(first) == summary

    # Rerun: everything is up to date, statuses kept, nothing re-run (the crasher is not re-run).
    again = run_batch(scans, out, str(motion), jobs=2, runner=fake_runner, progress_stream=Stream(), html=False)
    assert again["counts"]["skipped"] == 6
    assert {s["path"]: s["status"] for s in again["scans"]} == status

    # Touching one input re-runs just that scan.
    time.sleep(0.02)
    os.utime(scans / "z.obj")
    third = run_batch(scans, out, str(motion), jobs=1, runner=fake_runner, progress_stream=Stream(), html=False)
    assert [s["path"] for s in third["scans"] if not s["skipped"]] == ["z.obj"]
    # A newer motion re-runs everything.
    time.sleep(0.02)
    os.utime(motion)
    fourth = run_batch(scans, out, str(motion), jobs=1, runner=fake_runner, progress_stream=Stream(), html=False)
    assert fourth["counts"]["skipped"] == 0


def test_a_hung_scan_times_out_on_its_own_wall_time(tmp_path):
    scans = tmp_path / "scans"
    for rel in ["a.obj", "b.obj", "hang.obj", "c.obj", "d.obj"]:
        _touch(scans / rel)
    motion = _motion(tmp_path)
    t0 = time.perf_counter()
    summary = run_batch(scans, tmp_path / "out", str(motion), jobs=2, runner=fake_runner,
                        progress_stream=open(os.devnull, "w"), timeout=6.0, html=False)
    status = {s["path"]: (s["status"], s["reason"]) for s in summary["scans"]}
    assert status["hang.obj"] == ("failed", "timed out after 6 s")
    assert all(status[p][0] == "ok" for p in ("a.obj", "b.obj", "c.obj", "d.obj")), status
    assert time.perf_counter() - t0 < 60


def test_progress_is_a_bar_on_a_terminal_and_silent_otherwise():
    from lazyrig.batch.progress import Progress

    class Stream:
        def __init__(self, tty):
            self.tty, self.text = tty, ""

        def isatty(self):
            return self.tty

        def write(self, s):
            self.text += s

        def flush(self):
            pass

    for tty, quiet in ((True, False), (False, False), (True, True)):
        stream = Stream(tty)
        bar = Progress(3, stream, quiet, initial=[ScanResult("old.obj", "ok", skipped=True)])
        bar.set_running(["dir/b.obj"])
        assert "running b.obj" in bar.postfix()
        bar.update(ScanResult("a.obj", "ok"))
        bar.set_running([])
        bar.update(ScanResult("b.obj", "failed", "cannot\nread"))
        bar.close()
        assert bar.postfix() == "ok 2 refused 0 failed 1"
        if tty and not quiet:
            assert "3/3" in stream.text and "ok 2 refused 0 failed 1" in stream.text and "running b.obj" in stream.text
            assert "scan/s" in stream.text or "s/scan" in stream.text  # the rate
        else:
            assert stream.text == ""


def test_batch_cli_bad_inputs(tmp_path, capsys):
    from lazyrig.cli.main import main

    (tmp_path / "empty").mkdir()
    assert main(["batch", str(tmp_path / "empty"), "--motion", str(_motion(tmp_path)), "-o", str(tmp_path / "o")]) == 2
    assert "no meshes" in capsys.readouterr().err
    assert main(["batch", str(tmp_path / "empty"), "--motion", str(tmp_path / "nope.bvh"), "-o", str(tmp_path / "o")]) == 2
    # A bad motion is one up-front error naming the file, before any scan (or folder) is touched.
    scans = tmp_path / "scans"
    _touch(scans / "a.obj")
    _touch(scans / "b.obj")
    motion = _touch(tmp_path / "bad.bvh", "HIERARCHY\nROOT Hips\n{\n OFFSET 0 0\n")
    capsys.readouterr()
    assert main(["batch", str(scans), "--motion", str(motion), "-o", str(tmp_path / "o2")]) == 2
    err = capsys.readouterr().err
    assert err.count("error") == 1 and str(motion) in err
    assert not (tmp_path / "o2").exists()


# ----------------------------------------------------------------------------- the real rig


def without_timings(summary_text: str) -> dict:
    """A summary.json with each scan's wall time taken out (the one non-deterministic field)."""
    data = json.loads(summary_text)
    for s in data["scans"]:
        assert s.pop("seconds") >= 0
    return data

SHARED_BODY = "cesium_man"
SHARED_SCAN = "scan_hermes"


def _scan_folder(root: Path, all_shared: bool = False) -> dict[str, set[str]]:
    """A folder of scans: bodies (sample + shared when present), a statue scan, a corrupt and an
    empty file and a torus; returns {relative path: allowed statuses}."""
    import pymeshlab

    from conftest import SHARED
    from meshlab_sample import sample_files

    expect: dict[str, set[str]] = {}
    sample = sample_files()
    (root / "bodies").mkdir(parents=True)
    (root / "bodies" / "mannequin.obj").symlink_to(sample["mesh"])
    expect["bodies/mannequin.obj"] = {"ok"}
    meshes = SHARED / "meshes"
    if meshes.is_dir():
        names = sorted(p.name for p in meshes.iterdir()) if all_shared else [SHARED_BODY, SHARED_SCAN]
        for name in names:
            kind = "scans" if name.startswith("scan_") else "bodies"
            rel = f"{kind}/{name}/mesh.obj"
            (root / kind / name).mkdir(parents=True, exist_ok=True)
            (root / rel).symlink_to(meshes / name / "mesh.obj")
            # Bodies with ground truth must rig; statues give a rig or a clear refusal.
            expect[rel] = {"ok"} if (meshes / name / "skeleton_gt.json").exists() else {"ok", "refused"}
    bad = root / "bad"
    bad.mkdir()
    (bad / "corrupt.ply").write_bytes(b"ply\nformat binary_little_endian 1.0\nelement vertex 1000\nproperty float x\n"
                                      b"property float y\nproperty float z\nelement face 2000\n"
                                      b"property list uchar int vertex_indices\nend_header\n\x01\x02garbage")
    expect["bad/corrupt.ply"] = {"failed"}
    (bad / "empty.stl").write_bytes(b"")
    expect["bad/empty.stl"] = {"failed"}
    # pymeshlab 2025.07 segfaults loading an OBJ whose face points past the vertices; lazyrig
    # checks the indices first, so this is a clean failure naming file and line (worker
    # crashes themselves are covered by the fake-worker test above).
    (bad / "crash.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 999999\n")
    expect["bad/crash.obj"] = {"failed"}
    ms = pymeshlab.MeshSet()
    ms.create_torus()
    ms.save_current_mesh(str(root / "torus.ply"))
    expect["torus.ply"] = {"refused"}
    return expect


def _check_batch(tmp_path, all_shared: bool):
    from lazyrig.cli.main import main
    from meshlab_sample import sample_files

    scans = tmp_path / "scans"
    expect = _scan_folder(scans, all_shared)
    motion = str(sample_files()["motion"])
    out1, out2 = tmp_path / "run1", tmp_path / "run2"
    assert main(["batch", str(scans), "--motion", motion, "-o", str(out1), "--jobs", "2"]) == 1  # some refused/failed
    summary = json.loads((out1 / "summary.json").read_text())
    got = {s["path"]: s for s in summary["scans"]}
    assert set(got) == set(expect)
    for rel, allowed in expect.items():
        assert got[rel]["status"] in allowed, (rel, got[rel])
        if got[rel]["status"] == "ok":
            report = json.loads((out1 / got[rel]["report"]).read_text())
            assert report["schema"] == "lazyrig.report/1" and report["joints"]
            assert all((out1 / o).is_file() for o in got[rel]["outputs"])
            assert any(o.endswith(".glb") for o in got[rel]["outputs"])
        else:
            assert got[rel]["reason"] and got[rel]["report"] is None
    assert got["bad/empty.stl"]["reason"].endswith("file is empty")
    assert "crash.obj:4: face refers to vertex 999999" in got["bad/crash.obj"]["reason"]
    assert "cannot read mesh" in got["bad/corrupt.ply"]["reason"]
    assert "refused" not in got["torus.ply"]["reason"] and got["torus.ply"]["reason"]
    assert got["bodies/mannequin.obj"]["report"] == "bodies/mannequin/report.json"  # mirrors the relative path

    # Second run: everything is up to date and skipped, statuses kept, summary otherwise identical.
    first = json.loads((out1 / "summary.json").read_text())
    assert main(["batch", str(scans), "--motion", motion, "-o", str(out1), "--jobs", "2"]) == 1
    second = json.loads((out1 / "summary.json").read_text())
    assert second["counts"]["skipped"] == len(expect)
    for a, b in zip(first["scans"], second["scans"]):
        assert b["skipped"] and {**a, "skipped": True} == b

    # An identical batch into another folder diffs clean; a joint moved by 2% of height does not.
    assert main(["batch", str(scans), "--motion", motion, "-o", str(out2), "--jobs", "2"]) == 1
    assert without_timings((out2 / "summary.json").read_text()) == without_timings(
        (out1 / "summary.json").read_text().replace('"skipped": true', '"skipped": false').replace(f'"skipped": {len(expect)}', '"skipped": 0'))
    assert main(["report", "diff", str(out1), str(out2)]) == 0
    rep_path = out2 / got["bodies/mannequin.obj"]["report"]
    rep = json.loads(rep_path.read_text())
    joint = rep["joints"][5]
    joint["position"][0] += 0.02 * rep["mesh"]["height"]
    rep_path.write_text(json.dumps(rep))
    return out1, out2, joint["name"]


def test_batch_over_scans_with_bad_files_parallel_resume_and_diff(tmp_path, capsys):
    from lazyrig.cli.main import main

    out1, out2, moved = _check_batch(tmp_path, all_shared=False)
    capsys.readouterr()
    assert main(["report", "diff", str(out1), str(out2)]) == 1
    out = capsys.readouterr().out
    assert f"joint {moved} moved by 0.0200 of body height" in out and "bodies/mannequin.obj" in out


@pytest.mark.slow
def test_batch_over_every_shared_mesh(tmp_path):
    from conftest import shared_path

    shared_path("meshes")
    _check_batch(tmp_path, all_shared=True)


def test_batch_with_the_rig_script_matches_the_plain_batch(tmp_path):
    """--script rig.mlx over a folder gives the plain batch's reports (timings aside)."""
    import pymeshlab

    from lazyrig.cli.main import main
    from meshlab_sample import sample_files

    s = sample_files()
    scans = tmp_path / "scans"
    scans.mkdir()
    (scans / "mannequin.obj").symlink_to(s["mesh"])
    ms = pymeshlab.MeshSet()
    ms.create_torus()
    ms.save_current_mesh(str(scans / "torus.ply"))
    script = Path(__file__).resolve().parents[1] / "mlx_scripts" / "rig.mlx"
    plain, scripted = tmp_path / "plain", tmp_path / "scripted"
    assert main(["batch", str(scans), "--motion", str(s["motion"]), "-o", str(plain), "--jobs", "2"]) == 1
    assert main(["batch", str(scans), "--motion", str(s["motion"]), "--script", str(script), "-o", str(scripted), "--jobs", "2"]) == 1
    a = json.loads((plain / "summary.json").read_text())
    b = json.loads((scripted / "summary.json").read_text())
    assert [(x["path"], x["status"]) for x in b["scans"]] == [("mannequin.obj", "ok"), ("torus.ply", "refused")]
    assert [x["status"] for x in a["scans"]] == [x["status"] for x in b["scans"]]
    ra = json.loads((plain / "mannequin" / "report.json").read_text())
    rb = json.loads((scripted / "mannequin" / "report.json").read_text())
    for r in (ra, rb):
        r.pop("timings_s")
        r.pop("outputs")
    assert ra == rb
    ok = b["scans"][0]
    assert "mannequin/mannequin.glb" in ok["outputs"] and "mannequin/02_mannequin.ply" in ok["outputs"]
    bad = tmp_path / "bad.mlx"
    bad.write_text('<!DOCTYPE FilterScript>\n<FilterScript>\n <filter name="LMSA: Nope"/>\n</FilterScript>\n')
    assert main(["batch", str(scans), "--motion", str(s["motion"]), "--script", str(bad), "-o", str(tmp_path / "x")]) == 2


def test_report_html_cli_escapes_user_strings_and_rejects_a_non_batch_folder(tmp_path, capsys):
    from lazyrig.cli.main import main

    hostile = "<img src=x onerror=alert(1)>.obj"
    out = tmp_path / "out"
    out.mkdir()
    (out / "summary.json").write_text(json.dumps({
        "schema": "lazyrig.batch/1", "scans_dir": "<b>scans</b>", "motion": "m.bvh", "counts": {},
        "scans": [{"path": hostile, "status": "failed", "reason": "bad <script>alert(2)</script>", "report": None,
                   "outputs": [], "skipped": False, "seconds": 1.0, "confidence": None, "unmatched": None}]}))
    assert main(["report", "html", str(out)]) == 0
    assert capsys.readouterr().out.strip() == str(out / "index.html")
    page = (out / "index.html").read_text()
    assert "<img src=x" not in page and "<script>alert" not in page and "<b>scans" not in page
    assert "&lt;img src=x onerror=alert(1)&gt;.obj" in page and "bad &lt;script&gt;alert(2)&lt;/script&gt;" in page
    assert (out / "_review" / "three" / "build" / "three.module.js").is_file()
    assert (out / "_review" / "three" / "LICENSE").read_text().startswith("The MIT License")
    (tmp_path / "empty").mkdir()
    assert main(["report", "html", str(tmp_path / "empty")]) == 2
    assert "neither summary.json nor report.json" in capsys.readouterr().err
