"""`lazyrig batch` on a real dask cluster (a `dask scheduler` and two `dask worker` processes on
127.0.0.1): the same summary as the local run, a worker killed mid-batch, Ctrl-C, and the
review page in headless Chromium."""
from __future__ import annotations

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from lazyrig.batch.resume import STAMP_NAME

from conftest import JS

pytestmark = pytest.mark.usefixtures("private_cache")

HOSTILE = "<img src=x onerror=alert(1)>.obj"
BIN = Path(sys.executable).parent
FACE_BUDGET = "6000"  # small working meshes keep the suite quick; the method is the same
EXPECT = {"tall_T.obj": "ok", "short_A.obj": "ok", "mid_V.obj": "ok", HOSTILE: "ok", "torus.ply": "refused",
          "bad/corrupt.ply": "failed", "bad/empty.stl": "failed"}


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _scans(root: Path) -> Path:
    """Sample bodies at three poses and heights (one with a hostile name), a torus, a corrupt
    and an empty file; returns the walk motion."""
    import pymeshlab

    from meshlab_sample import sample_files

    root.mkdir(parents=True)
    for name, pose, height in (("tall_T.obj", "T", 1.9), ("short_A.obj", "A", 1.55), ("mid_V.obj", "V", 1.75),
                               (HOSTILE, "A", 1.7)):
        (root / name).symlink_to(sample_files(pose, height)["mesh"])
    (root / "bad").mkdir()
    (root / "bad" / "corrupt.ply").write_bytes(b"ply\nformat binary_little_endian 1.0\nelement vertex 1000\n"
                                               b"property float x\nend_header\n\x01\x02garbage")
    (root / "bad" / "empty.stl").write_bytes(b"")
    ms = pymeshlab.MeshSet()
    ms.create_torus()
    ms.save_current_mesh(str(root / "torus.ply"))
    return sample_files("A", 1.75)["motion"]


def _lazyrig(*args: str, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([str(BIN / "lazyrig"), *args], capture_output=True, text=True, timeout=600, **kw)


def _timings_aside(path: Path) -> dict:
    data = json.loads(path.read_text())
    for s in data["scans"]:
        assert s.pop("seconds") >= 0
    return data


class Cluster:
    """A `dask scheduler` and `dask worker` processes, each in its own process group."""

    def __init__(self, tmp: Path, n_workers: int = 2):
        self.port = _free_port()
        self.address = f"tcp://127.0.0.1:{self.port}"
        env = {**os.environ, "DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES": "2"}
        self.log = open(tmp / "dask.log", "w")
        kw = dict(stdout=self.log, stderr=subprocess.STDOUT, start_new_session=True, env=env, cwd=tmp)
        self.scheduler = subprocess.Popen([str(BIN / "dask"), "scheduler", "--host", "127.0.0.1", "--port",
                                           str(self.port), "--no-dashboard"], **kw)
        self.workers = [subprocess.Popen([str(BIN / "dask"), "worker", self.address, "--nthreads", "1",
                                          "--host", "127.0.0.1", "--no-dashboard", "--memory-limit", "0",
                                          "--name", f"w{k}"], **kw) for k in range(n_workers)]
        self.wait_for(n_workers)

    def n_workers(self) -> int:
        from distributed import Client

        with Client(self.address, timeout=30, set_as_default=False) as c:
            return len(c.scheduler_info(n_workers=-1)["workers"])

    def wait_for(self, n: int, limit: float = 120.0) -> None:
        t0 = time.monotonic()
        while time.monotonic() - t0 < limit:
            try:
                if self.n_workers() >= n:
                    return
            except OSError:
                pass
            time.sleep(0.5)
        raise AssertionError(f"dask cluster did not get {n} workers in {limit:g} s")

    def kill(self, proc: subprocess.Popen) -> None:
        """SIGKILL a process group (the worker and its scan process: a lost machine)."""
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=30)

    def close(self) -> None:
        for proc in [*self.workers, self.scheduler]:
            self.kill(proc)
        self.log.close()


@pytest.fixture(scope="module")
def batches(tmp_path_factory):
    """The same scans through a local `--jobs 2` run and through `--scheduler`."""
    tmp = tmp_path_factory.mktemp("dask_batch")
    motion = _scans(tmp / "scans")
    local = _lazyrig("batch", str(tmp / "scans"), "--motion", str(motion), "-o", str(tmp / "local"), "--jobs", "2",
                     "--face-budget", FACE_BUDGET)
    assert local.returncode == 1, local.stderr[-3000:]  # refused and failed scans
    cluster = Cluster(tmp)
    try:
        remote = _lazyrig("batch", str(tmp / "scans"), "--motion", str(motion), "-o", str(tmp / "remote"),
                          "--scheduler", cluster.address, "--face-budget", FACE_BUDGET)
        yield {"tmp": tmp, "motion": motion, "cluster": cluster, "remote": remote}
    finally:
        cluster.close()


def test_the_cluster_run_equals_the_local_run(batches):
    tmp = batches["tmp"]
    assert batches["remote"].returncode == 1, batches["remote"].stderr[-3000:]
    local, remote = _timings_aside(tmp / "local" / "summary.json"), _timings_aside(tmp / "remote" / "summary.json")
    assert remote == local
    assert {s["path"]: s["status"] for s in remote["scans"]} == EXPECT
    ok = [s for s in remote["scans"] if s["status"] == "ok"]
    for s in ok:
        assert s["confidence"]["min"] <= s["confidence"]["mean"] <= 1 and s["unmatched"] >= 0
        assert {Path(o).name for o in s["outputs"]} == {"mannequin.glb", "rig.png"}
        for o in s["outputs"]:  # same per-scan outputs whichever backend ran them
            assert (tmp / "remote" / o).read_bytes() == (tmp / "local" / o).read_bytes() or o.endswith(".png")
    assert (tmp / "remote" / "index.html").is_file() and (tmp / "remote" / "_review" / "viewer.js").is_file()
    # resumable whichever backend ran it: a local rerun over the cluster's output skips everything
    again = _lazyrig("batch", str(tmp / "scans"), "--motion", str(batches["motion"]), "-o", str(tmp / "remote"),
                     "--jobs", "1", "--face-budget", FACE_BUDGET)
    assert again.returncode == 1 and json.loads((tmp / "remote" / "summary.json").read_text())["counts"]["skipped"] == 7


def test_review_page_in_headless_chromium(batches, artifacts_dir):
    from lazyrig.report.html import write_review_page

    chromium = os.environ.get("CHROMIUM", "/usr/bin/chromium")
    if shutil.which("node") is None or not Path(chromium).exists() or not (JS / "node_modules" / "playwright-core").is_dir():
        pytest.skip("node, chromium or playwright-core missing (run .ci/install_consumers)")
    from local_server import serve_pages

    tmp = batches["tmp"]
    page_dir = tmp / "review"
    shutil.copytree(tmp / "remote", page_dir, symlinks=True)
    rep = page_dir / "tall_T" / "report.json"
    data = json.loads(rep.read_text())
    data["joints"][3]["position"][1] += 0.05 * data["mesh"]["height"]  # a joint moved against the base
    rep.write_text(json.dumps(data))
    assert write_review_page(page_dir, base=tmp / "local") == page_dir / "index.html"
    html = (page_dir / "index.html").read_text()
    assert HOSTILE not in html and "&lt;img src=x onerror=alert(1)&gt;.obj" in html
    with serve_pages(page_dir, page_dir) as base:
        shot = artifacts_dir / "batch_review_page.png"
        proc = subprocess.run(["node", str(JS / "report_page" / "run.mjs"), str(tmp / "profile"), f"{base}/index.html",
                               HOSTILE, str(shot)], capture_output=True, text=True, timeout=300, cwd=JS)
    assert proc.returncode == 0, proc.stderr[-3000:]
    r = json.loads(proc.stdout)
    assert r["cards"] == len(EXPECT) and sorted(r["names"]) == sorted(EXPECT)
    assert r["mixer"]["error"] is None and r["mixer"]["clips"] == 1
    assert r["mixer"]["later"] > r["mixer"]["first"] > 0  # the opened card plays
    assert r["dialogs"] == [] and r["injected"] == 0  # the hostile name ran nothing
    assert [m for m in r["console"] if m["type"] in ("error", "pageerror")] == []
    assert all(u.startswith(base) or u.startswith("data:") for u in r["requests"])  # nothing from the network
    assert r["shownFailedOnly"] == 2 and r["shownLowBelow1"] == 4
    assert r["diffMoved"] == [data["joints"][3]["name"]]
    assert shot.stat().st_size > 10000
    print(f"review page screenshot: {shot}")


def test_a_worker_killed_mid_batch(batches):
    tmp, cluster = batches["tmp"], batches["cluster"]
    out = tmp / "killed"
    proc = subprocess.Popen([str(BIN / "lazyrig"), "batch", str(tmp / "scans"), "--motion", str(batches["motion"]),
                             "-o", str(out), "--scheduler", cluster.address, "--face-budget", FACE_BUDGET,
                             "--no-html"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    t0 = time.monotonic()
    while not list(out.rglob(STAMP_NAME)) and time.monotonic() - t0 < 300 and proc.poll() is None:
        time.sleep(0.05)
    assert proc.poll() is None, "the batch ended before a worker could be killed"
    cluster.kill(cluster.workers[0])  # a lost machine, in the middle of the batch
    _, err = proc.communicate(timeout=600)
    assert proc.returncode == 1, err[-3000:]
    summary = json.loads((out / "summary.json").read_text())
    assert {s["path"]: s["status"] for s in summary["scans"]} == EXPECT
    assert summary["counts"]["not_run"] == 0 and cluster.n_workers() == 1


def _sigint_default(argv: list[str]) -> list[str]:
    """`argv` run with SIGINT at its default disposition, as a terminal's foreground job has it: a
    suite started in the background without job control (`cmd &` in a script) ignores SIGINT, its
    children inherit that, and an ignored SIGINT never becomes Python's KeyboardInterrupt (the
    batch then ran to its end, exit 1). Reset before exec (the same pid, so killpg reaches it)."""
    reset = "import os, signal, sys; signal.signal(signal.SIGINT, signal.SIG_DFL); os.execv(sys.argv[1], sys.argv[1:])"
    return [sys.executable, "-c", reset, *argv]


def test_ctrl_c_stops_at_once_writes_what_finished_and_resumes(batches):
    tmp = batches["tmp"]
    out = tmp / "interrupted"
    args = [str(BIN / "lazyrig"), "batch", str(tmp / "scans"), "--motion", str(batches["motion"]), "-o", str(out),
            "--jobs", "2", "--face-budget", FACE_BUDGET]
    proc = subprocess.Popen(_sigint_default(args), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    t0 = time.monotonic()
    while not list(out.rglob(STAMP_NAME)) and time.monotonic() - t0 < 300 and proc.poll() is None:
        time.sleep(0.02)
    assert proc.poll() is None, "the batch ended before it could be interrupted"
    t_int = time.monotonic()
    os.killpg(proc.pid, signal.SIGINT)  # what a terminal's Ctrl-C does: the whole foreground group
    _, err = proc.communicate(timeout=60)
    stopped = time.monotonic() - t_int
    print(f"Ctrl-C to exit: {stopped:.2f} s")
    assert proc.returncode == 130 and "interrupted" in err
    assert stopped < 1.5
    summary = json.loads((out / "summary.json").read_text())
    done = {s["path"] for s in summary["scans"]}
    stamped = {json.loads(p.read_text())["scan"] for p in out.rglob(STAMP_NAME)}
    assert summary["interrupted"] is True and done == stamped and 0 < len(done) < len(EXPECT)
    assert summary["counts"]["not_run"] == len(EXPECT) - len(done)
    time.sleep(1.0)
    assert {json.loads(p.read_text())["scan"] for p in out.rglob(STAMP_NAME)} == stamped  # nothing ran on
    resumed = subprocess.run(args + ["--quiet"], capture_output=True, text=True, timeout=600)
    assert resumed.returncode == 1, resumed.stderr[-3000:]
    final = json.loads((out / "summary.json").read_text())
    assert {s["path"]: s["status"] for s in final["scans"]} == EXPECT and final["interrupted"] is False
    assert {s["path"] for s in final["scans"] if s["skipped"]} == done  # the interrupted scans were done now
