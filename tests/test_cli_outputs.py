"""Every command that writes checks every output path before any work: known extension, folder
present (created when missing, the same rule everywhere), writable; the message names that
path, exit code 2, no traceback, nothing written and the mesh never prepared. Numbers too."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from lazyrig.sample import write_sample

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def sample(tmp_path_factory):
    d = tmp_path_factory.mktemp("outputs")
    paths = write_sample(d / "sample", pose="A")
    (d / "blocker").write_text("a file where a folder is expected\n")
    return d, paths


def lazyrig(*args, cache: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "LAZYRIG_CACHE_DIR": str(cache)}
    return subprocess.run([sys.executable, "-m", "lazyrig.cli", *map(str, args)], capture_output=True, text=True,
                          env=env, timeout=600)


def assert_refused(run: subprocess.CompletedProcess, path, cache: Path, *, words: str = "") -> None:
    """Exit 2, one message naming `path`, no traceback, and no work: the cache was never made."""
    assert run.returncode == 2, (run.returncode, run.stdout, run.stderr)
    lines = [ln for ln in run.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith(f"lazyrig: error: {path}:"), run.stderr
    assert words in lines[0], run.stderr
    assert "Traceback" not in run.stderr and not run.stdout
    assert not cache.exists(), "the mesh was prepared before the output was checked"


def rig_cases(d: Path, mesh: Path, motion: Path):
    """(arguments, the path the error must name, words in the message) for `lazyrig rig`."""
    ok = d / "rig_ok"
    return [
        (["-o", d / "m.obj"], d / "m.obj", "must end in .glb or .gltf or .fbx"),
        (["-o", ok / "m.glb", "-o", d / "blocker" / "m.fbx"], d / "blocker" / "m.fbx", "is an existing file, not a folder"),
        (["-o", ok / "m.glb", "--report", d / "r.txt"], d / "r.txt", "--report must end in .json"),
        (["-o", ok / "m.glb", "--report", d / "blocker" / "r.json"], d / "blocker" / "r.json", "is an existing file, not a folder"),
        (["-o", ok / "m.glb", "--png", d / "r.jpg"], d / "r.jpg", "--png must end in .png"),
        (["-o", ok / "m.glb", "--png", d / "blocker" / "rig.png"], d / "blocker" / "rig.png", "is an existing file, not a folder"),
        (["-o", ok / "m.glb", "-o", ok / "m.glb"], ok / "m.glb", "given twice"),
        (["-o", d / "sample"], d / "sample", "must end in"),
    ]


@pytest.mark.parametrize("case", range(8))
def test_rig_output_errors_name_their_path_before_any_work(sample, tmp_path, case):
    d, paths = sample
    args, named, words = rig_cases(d, paths["mesh"], paths["motion"])[case]
    cache = tmp_path / "cache"
    run = lazyrig("rig", paths["mesh"], paths["motion"], *args, cache=cache)
    assert_refused(run, named, cache, words=words)
    assert not (d / "rig_ok").exists()  # nothing else was written, not even the good output's folder


def test_rig_output_that_is_a_folder_is_refused(sample, tmp_path):
    d, paths = sample
    folder = tmp_path / "looks_like.glb"
    folder.mkdir()
    cache = tmp_path / "cache"
    assert_refused(lazyrig("rig", paths["mesh"], paths["motion"], "-o", folder, cache=cache), folder, cache,
                   words="existing folder")


def test_output_over_an_input_is_refused(sample, tmp_path):
    d, paths = sample
    glb_input = tmp_path / "body.glb"
    glb_input.write_bytes(b"not read: the output check comes first")
    cache = tmp_path / "cache"
    run = lazyrig("rig", glb_input, paths["motion"], "-o", glb_input, cache=cache)
    assert_refused(run, glb_input, cache, words="is one of the inputs")


def test_missing_output_folders_are_created_by_every_command(sample, tmp_path):
    d, paths = sample
    cache = tmp_path / "cache"
    new = tmp_path / "new" / "deeper"
    run = lazyrig("rig", paths["mesh"], paths["motion"], "-o", new / "a" / "m.glb", "--report", new / "b" / "r.json",
                  "--png", new / "c" / "rig.png", cache=cache)
    assert run.returncode == 0, run.stderr
    assert all((new / p).stat().st_size > 0 for p in ("a/m.glb", "b/r.json", "c/rig.png"))
    assert lazyrig("sample", "-o", tmp_path / "s" / "t", cache=cache).returncode == 0
    assert (tmp_path / "s" / "t" / "mannequin.obj").exists()
    run = lazyrig("prepare", paths["mesh"], "-o", tmp_path / "p" / "q" / "m.npz", cache=cache)
    assert run.returncode == 0 and (tmp_path / "p" / "q" / "m.npz").exists(), run.stderr
    run = lazyrig("inspect-mesh", paths["mesh"], "--png", tmp_path / "i" / "j" / "m.png", cache=cache)
    assert run.returncode == 0 and (tmp_path / "i" / "j" / "m.png").read_bytes()[:4] == b"\x89PNG", run.stderr


def test_sample_into_an_unusable_folder_is_refused_before_building(sample, tmp_path):
    d, _ = sample
    for target in (d / "blocker", d / "blocker" / "sub"):
        run = lazyrig("sample", "-o", target, cache=tmp_path / "cache")
        assert run.returncode == 2 and f"lazyrig: error: {target}:" in run.stderr, run.stderr
        assert "Traceback" not in run.stderr
    assert (d / "blocker").read_text().startswith("a file")


@pytest.mark.parametrize("args, named, words", [
    (["prepare", "{mesh}", "-o", "{d}/prepared.txt"], "{d}/prepared.txt", "-o must end in .npz"),
    (["prepare", "{mesh}", "-o", "{d}/blocker/prepared.npz"], "{d}/blocker/prepared.npz", "not a folder"),
    (["inspect-mesh", "{mesh}", "--png", "{d}/r.jpg"], "{d}/r.jpg", "--png must end in .png"),
    (["inspect-mesh", "{mesh}", "--png", "{d}/blocker/r.png"], "{d}/blocker/r.png", "not a folder"),
    (["run-mlx", "{repo}/mlx_scripts/clean_and_decimate.mlx", "{mesh}", "-o", "{d}/blocker"], "{d}/blocker",
     "not a folder"),
    (["batch", "{d}/sample", "--motion", "{motion}", "-o", "{d}/blocker"], "{d}/blocker", "not a folder"),
    (["batch", "{d}/sample", "--motion", "{motion}", "-o", "{d}/blocker/out"], "{d}/blocker/out", "cannot create"),
])
def test_other_commands_check_their_outputs_first(sample, tmp_path, args, named, words):
    d, paths = sample
    fill = {"mesh": paths["mesh"], "motion": paths["motion"], "d": d, "repo": REPO}
    cache = tmp_path / "cache"
    run = lazyrig(*[a.format(**fill) for a in args], cache=cache)
    assert_refused(run, named.format(**fill), cache, words=words)


@pytest.mark.parametrize("args, words", [
    (["rig", "{mesh}", "{motion}", "-o", "{t}/m.glb", "--face-budget", "-5"], "--face-budget -5"),
    (["rig", "{mesh}", "{motion}", "-o", "{t}/m.glb", "--face-budget", "0"], "--face-budget 0"),
    (["prepare", "{mesh}", "--face-budget", "-5"], "--face-budget -5"),
    (["inspect-mesh", "{mesh}", "--face-budget", "0"], "--face-budget 0"),
    (["batch", "{d}/sample", "--motion", "{motion}", "-o", "{t}/b", "--face-budget", "-5"], "--face-budget -5"),
    (["batch", "{d}/sample", "--motion", "{motion}", "-o", "{t}/b", "--jobs", "0"], "--jobs 0"),
    (["batch", "{d}/sample", "--motion", "{motion}", "-o", "{t}/b", "--timeout", "-1"], "--timeout -1"),
])
def test_bad_numbers_are_refused_before_any_work(sample, tmp_path, args, words):
    d, paths = sample
    fill = {"mesh": paths["mesh"], "motion": paths["motion"], "d": d, "t": tmp_path}
    cache = tmp_path / "cache"
    run = lazyrig(*[a.format(**fill) for a in args], cache=cache)
    assert run.returncode == 2, run.stderr
    assert words in run.stderr and "Traceback" not in run.stderr
    assert not cache.exists() and not (tmp_path / "m.glb").exists() and not (tmp_path / "b").exists()
