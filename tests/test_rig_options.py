"""`lazyrig rig` options: several motions (one glTF animation / FBX AnimationStack each, judged by
the Khronos validator, three.js and Blender), --in-place, --frames, --fps, --bind-pose-only,
motions with another skeleton, and an ASF given without its AMC."""
from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pygltflib
import pytest

from lazyrig.formats.bvh import read_bvh, write_bvh
from lazyrig.animate.clip import remove_ground_motion, resample_clip, slerp_quaternions
from lazyrig.sample import write_sample
from lazyrig.model.skeleton import Motion, Skeleton

from conftest import JS, shared_path, validate_gltf
from local_server import serve_pages
from test_fbx import read_fbx
from test_rig_cli import CHAIN_BVH

IN_PLACE_TOLERANCE_M = 0.01  # the bound: the root within 1 cm of its start on the ground plane
TRAVEL_HEIGHTS_PER_S = 0.7  # forward speed (body heights a second) added to the sample walk so it travels


def lazyrig(*args, cache: Path, timeout: int = 600) -> subprocess.CompletedProcess:
    """The installed command line in a fresh process (exit code, stdout and stderr as a user sees them)."""
    env = {**os.environ, "LAZYRIG_CACHE_DIR": str(cache)}
    return subprocess.run([sys.executable, "-m", "lazyrig.cli", *map(str, args)], capture_output=True, text=True,
                          env=env, timeout=timeout)


def travelling(motion: Motion, speed: float) -> Motion:
    """`motion` with its root moving forward (+Z, the sample's facing) at `speed` units per second."""
    t = np.arange(motion.n_frames) * motion.frame_time
    root = motion.root_translation.copy()
    root[:, 2] += speed * t
    return Motion(motion.skeleton, motion.frame_time, root, motion.rotations, motion.translations)


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    """The sample mesh, its walk, the walk travelling forward and a shorter, faster variant
    (every other frame, backwards): same skeleton, different frames."""
    d = tmp_path_factory.mktemp("options")
    paths = write_sample(d / "sample", pose="A")
    walk = read_bvh(paths["motion"])
    height = float(np.ptp(walk.skeleton.rest_positions[:, 1]))  # the BVH's own units
    write_bvh(d / "walk_forward.bvh", travelling(walk, TRAVEL_HEIGHTS_PER_S * height))
    back = Motion(walk.skeleton, walk.frame_time, walk.root_translation[::-2].copy(), walk.rotations[::-2].copy())
    write_bvh(d / "walk_back.bvh", back)
    (d / "chain.bvh").write_text(CHAIN_BVH)
    return {"dir": d, "mesh": paths["mesh"], "walk": paths["motion"], "forward": d / "walk_forward.bvh",
            "back": d / "walk_back.bvh", "chain": d / "chain.bvh", "cache": d / "cache", "n_walk": walk.n_frames,
            "n_back": back.n_frames, "frame_time": walk.frame_time}


@pytest.fixture(scope="module")
def two_clips(data):
    """One run with two motions: a GLB and an FBX."""
    out = data["dir"] / "two"
    run = lazyrig("rig", data["mesh"], data["walk"], "--motion", data["back"], "-o", out / "m.glb",
                  "-o", out / "m.fbx", "--report", out / "r.json", cache=data["cache"])
    assert run.returncode == 0, run.stderr
    return out


def root_track(glb: Path, animation: int = 0) -> np.ndarray:
    """(F, 3) keyed translation of the skeleton's root node in animation `animation` of a GLB."""
    doc = pygltflib.GLTF2.load(str(glb))
    blob = doc.binary_blob()
    anim = doc.animations[animation]
    root = doc.scenes[0].nodes[0]
    for ch in anim.channels:
        if ch.target.node == root and ch.target.path == "translation":
            acc = doc.accessors[anim.samplers[ch.sampler].output]
            view = doc.bufferViews[acc.bufferView]
            return np.frombuffer(blob, np.float32, acc.count * 3, view.byteOffset + (acc.byteOffset or 0)).reshape(-1, 3)
    raise AssertionError("no root translation channel")


def fbx_stacks(path: Path) -> list[tuple[str, int]]:
    """(name, LocalStop KTime) of every AnimationStack in an FBX file, read independently."""
    _, top = read_fbx(path.read_bytes())
    objects = next(r for r in top if r.name == "Objects")
    stacks = []
    for rec in objects.find("AnimationStack"):
        stacks.append((rec.props[1].split("\x00")[0], int(rec.p70()["LocalStop"][0])))
    return stacks


# --------------------------------------------------------------------------- several motions

def test_two_motions_give_two_named_animations_and_two_fbx_stacks(data, two_clips):
    doc = pygltflib.GLTF2.load(str(two_clips / "m.glb"))
    assert [a.name for a in doc.animations] == ["walk", "walk_back"]
    times = [doc.accessors[a.samplers[0].input] for a in doc.animations]
    assert [t.count for t in times] == [data["n_walk"], data["n_back"]]
    assert times[1].max[0] == pytest.approx((data["n_back"] - 1) * data["frame_time"], rel=1e-5)
    stacks = fbx_stacks(two_clips / "m.fbx")
    assert [name for name, _ in stacks] == ["walk", "walk_back"]
    assert stacks[0][1] > stacks[1][1] > 0  # each stack keeps its own length
    rep = json.loads((two_clips / "r.json").read_text())
    assert [c["name"] for c in rep["clips"]] == ["walk", "walk_back"]
    assert [c["frames"] for c in rep["clips"]] == [data["n_walk"], data["n_back"]]
    assert rep["motion"]["path"] == str(data["walk"])  # the skeleton's motion, as in a one-motion report


def test_several_motion_report_is_deterministic_and_a_plain_run_adds_no_key(data, two_clips, tmp_path):
    again = tmp_path / "again"
    run = lazyrig("rig", data["mesh"], data["walk"], "--motion", data["back"], "-o", two_clips / "m.glb",
                  "-o", two_clips / "m.fbx", "--report", again / "r.json", cache=data["cache"])
    assert run.returncode == 0, run.stderr
    first, second = (json.loads(p.read_text()) for p in (two_clips / "r.json", again / "r.json"))
    for rep in (first, second):
        rep.pop("timings_s")
    assert first == second
    plain = tmp_path / "plain.json"
    assert lazyrig("rig", data["mesh"], data["walk"], "-o", tmp_path / "p.glb", "--report", plain,
                   cache=data["cache"]).returncode == 0
    assert not {"clips", "options", "warnings"} & set(json.loads(plain.read_text()))


def test_second_clip_is_the_second_motion_retargeted(data, two_clips):
    """walk_back is every other frame of the walk backwards: its keys are the walk's keys."""
    doc = pygltflib.GLTF2.load(str(two_clips / "m.glb"))
    blob = doc.binary_blob()

    def rotations(a):
        anim = doc.animations[a]
        acc = doc.accessors[anim.samplers[3].output]
        view = doc.bufferViews[acc.bufferView]
        return np.frombuffer(blob, np.float32, acc.count * 4, view.byteOffset).reshape(-1, 4)

    walk, back = rotations(0), rotations(1)
    picked = walk[::-2]
    dots = np.abs(np.einsum("fk,fk->f", picked, back))
    assert dots.min() > 1 - 1e-5


def test_glb_with_two_animations_validates_clean(two_clips):
    reports = validate_gltf([two_clips / "m.glb"])
    assert reports[0]["errors"] == 0 and reports[0]["warnings"] == 0, reports


def test_threejs_lists_both_animations(data, two_clips, tmp_path):
    chromium = os.environ.get("CHROMIUM", "/usr/bin/chromium")
    if shutil.which("node") is None or not Path(chromium).exists() or not (JS / "node_modules" / "three").is_dir() \
            or not (JS / "node_modules" / "playwright-core").is_dir():
        pytest.skip("node, chromium, three or playwright-core missing (run .ci/install_consumers)")
    with serve_pages(JS, two_clips) as base:
        url = f"{base}/three_page/index.html?glb=/files/m.glb&times=0,0.5"
        proc = subprocess.run(["node", str(JS / "three_page" / "run.mjs"), str(tmp_path / "profile"), url],
                              capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    result = json.loads(proc.stdout)
    assert result["ok"], result
    assert [c["name"] for c in result["clips"]] == ["walk", "walk_back"]
    ft = data["frame_time"]
    assert [c["duration"] for c in result["clips"]] == pytest.approx([(data["n_walk"] - 1) * ft, (data["n_back"] - 1) * ft], rel=1e-4)


def test_assimp_reads_two_animations_from_the_glb_and_the_fbx(two_clips):
    if shutil.which("assimp") is None:
        pytest.skip("assimp not installed")
    for name in ("m.glb", "m.fbx"):
        run = subprocess.run(["assimp", "info", str(two_clips / name)], capture_output=True, text=True, timeout=300)
        assert run.returncode == 0, run.stderr[-2000:]
        stats = dict(re.findall(r"^(Animations|Meshes):\s+(\d+)", run.stdout, re.M))
        assert stats == {"Animations": "2", "Meshes": "1"}, (name, stats)


BLENDER_ACTIONS = r'''
import json, sys
import bpy
out = {}
for path in sys.argv[sys.argv.index("--") + 1:]:
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.import_scene.fbx(filepath=path)
    arms = [o for o in bpy.context.scene.objects if o.type == "ARMATURE"]
    out[path] = {"actions": sorted(a.name for a in bpy.data.actions),
                 "ranges": [list(a.frame_range) for a in sorted(bpy.data.actions, key=lambda a: a.name)],
                 "armatures": len(arms), "meshes": sum(o.type == "MESH" for o in bpy.context.scene.objects)}
print("@@RESULT " + json.dumps(out), flush=True)
'''


def blender_actions(tmp_path: Path, files: list[Path]) -> dict:
    if shutil.which("blender") is None:
        pytest.skip("blender not installed")
    script = tmp_path / "actions.py"
    script.write_text(BLENDER_ACTIONS)
    run = subprocess.run(["blender", "-b", "--factory-startup", "--python-exit-code", "1", "--python", str(script),
                          "--", *map(str, files)], capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    line = next(ln for ln in run.stdout.splitlines() if ln.startswith("@@RESULT "))
    return json.loads(line[9:])


def test_blender_lists_two_actions_from_the_fbx_and_none_for_bind_pose(data, two_clips, tmp_path):
    bind = data["dir"] / "bind_blender" / "m.fbx"
    run = lazyrig("rig", data["mesh"], data["walk"], "--bind-pose-only", "-o", bind, cache=data["cache"])
    assert run.returncode == 0, run.stderr
    got = blender_actions(tmp_path, [two_clips / "m.fbx", bind])
    two = got[str(two_clips / "m.fbx")]
    print("Blender actions:", two)
    assert two["armatures"] == 1 and two["meshes"] == 1
    assert len(two["actions"]) == 2
    assert any("walk_back" in a for a in two["actions"]) and any("walk" in a and "back" not in a for a in two["actions"])
    lengths = sorted(r[1] - r[0] for r in two["ranges"])
    assert lengths == pytest.approx(sorted([data["n_walk"] - 1, data["n_back"] - 1]), abs=1e-3)
    still = got[str(bind)]
    assert still["armatures"] == 1 and still["meshes"] == 1 and still["actions"] == []


def test_a_further_motion_in_other_axes_and_units_plays_the_same_on_the_rig(data, tmp_path):
    """The same walk written Z up at half the size (same joints): each clip is retargeted with
    its own up axis and leg length, so both clips key the same rotations and root track."""
    walk = read_bvh(data["walk"])
    y_to_z = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
    sk = walk.skeleton
    zup = Motion(Skeleton(sk.names, sk.parents, 0.5 * sk.offsets @ y_to_z.T, sk.end_effector), walk.frame_time,
                 0.5 * walk.root_translation @ y_to_z.T, y_to_z @ walk.rotations @ y_to_z.T)
    write_bvh(tmp_path / "walk_zup.bvh", zup)
    out = tmp_path / "m.glb"
    run = lazyrig("rig", data["mesh"], data["walk"], tmp_path / "walk_zup.bvh", "-o", out, cache=data["cache"])
    assert run.returncode == 0, run.stderr
    doc = pygltflib.GLTF2.load(str(out))
    blob = doc.binary_blob()

    def keys(a: int, s: int, width: int) -> np.ndarray:
        acc = doc.accessors[doc.animations[a].samplers[s].output]
        view = doc.bufferViews[acc.bufferView]
        return np.frombuffer(blob, np.float32, acc.count * width, view.byteOffset).reshape(-1, width)

    n = len(doc.animations[0].samplers)
    for s in range(n - 1):
        assert np.abs(np.einsum("fk,fk->f", keys(0, s, 4), keys(1, s, 4))).min() > 1 - 1e-5
    np.testing.assert_allclose(keys(1, n - 1, 3), keys(0, n - 1, 3), atol=1e-5)


def test_motion_with_another_skeleton_is_refused_before_any_work(data, tmp_path):
    out = tmp_path / "x"
    cache = tmp_path / "fresh_cache"
    run = lazyrig("rig", data["mesh"], data["walk"], data["chain"], "-o", out / "m.glb", cache=cache)
    assert run.returncode == 2
    assert str(data["chain"]) in run.stderr and "skeleton differs from the first motion" in run.stderr
    assert "Traceback" not in run.stderr
    assert not (out / "m.glb").exists() and not cache.exists()  # the mesh was never prepared


def test_same_stem_twice_gets_distinct_clip_names(data, tmp_path):
    other = tmp_path / "again" / "walk.bvh"
    other.parent.mkdir()
    shutil.copy(data["walk"], other)
    run = lazyrig("rig", data["mesh"], data["walk"], other, "-o", tmp_path / "m.glb", cache=data["cache"])
    assert run.returncode == 0, run.stderr
    assert [a.name for a in pygltflib.GLTF2.load(str(tmp_path / "m.glb")).animations] == ["walk", "walk_2"]


# --------------------------------------------------------------------------- root motion, range, rate

def test_in_place_keeps_the_root_within_a_centimetre_on_the_ground_plane(data, tmp_path):
    keep, still = tmp_path / "keep.glb", tmp_path / "inplace.glb"
    for out, extra in ((keep, ["--root-motion", "keep"]), (still, ["--in-place"])):
        run = lazyrig("rig", data["mesh"], data["forward"], "-o", out, *extra, cache=data["cache"])
        assert run.returncode == 0, run.stderr
    moving, fixed = root_track(keep), root_track(still)  # the sample is Y up, metres
    travel = np.linalg.norm((moving - moving[0])[:, [0, 2]], axis=1)
    drift = np.linalg.norm((fixed - fixed[0])[:, [0, 2]], axis=1)
    print(f"root travel kept: {travel.max():.3f} m; in place: {drift.max() * 1000:.3f} mm")
    assert travel.max() > 1.5  # the captured walk travels (about 2.4 m on the 1.75 m sample)
    assert drift.max() < IN_PLACE_TOLERANCE_M
    np.testing.assert_allclose(fixed[:, 1], moving[:, 1], atol=1e-6)  # vertical bob kept
    assert np.ptp(fixed[:, 1]) > 1e-3


def test_frames_range_keeps_those_frames(data, tmp_path):
    full, part = tmp_path / "full.glb", tmp_path / "part.glb"
    assert lazyrig("rig", data["mesh"], data["walk"], "-o", full, cache=data["cache"]).returncode == 0
    run = lazyrig("rig", data["mesh"], data["walk"], "--frames", "10:30", "-o", part, cache=data["cache"])
    assert run.returncode == 0, run.stderr
    np.testing.assert_allclose(root_track(part), root_track(full)[10:30], atol=1e-7)
    run = lazyrig("rig", data["mesh"], data["walk"], "--frames", "45:", "-o", part, cache=data["cache"])
    assert run.returncode == 0 and len(root_track(part)) == data["n_walk"] - 45


@pytest.mark.parametrize("frames, message", [
    ("10:500", "is outside its 60 frames"), ("30:10", "the end must be after the start"),
    ("a:b", "expected A:B"), ("5", "expected A:B"), ("-3:10", "start at 0"),
])
def test_bad_frames_are_refused_before_any_work(data, tmp_path, frames, message):
    cache = tmp_path / "fresh_cache"
    run = lazyrig("rig", data["mesh"], data["walk"], f"--frames={frames}", "-o", tmp_path / "m.glb", cache=cache)
    assert run.returncode == 2, run.stderr
    assert message in run.stderr and "Traceback" not in run.stderr
    if "outside" in message:
        assert str(data["walk"]) in run.stderr  # names the motion that is too short
    assert not (tmp_path / "m.glb").exists() and not cache.exists()


def test_fps_resamples_every_clip(data, tmp_path):
    out = tmp_path / "m.glb"
    run = lazyrig("rig", data["mesh"], data["walk"], data["back"], "--fps", "15", "-o", out, "--report",
                  tmp_path / "r.json", cache=data["cache"])
    assert run.returncode == 0, run.stderr
    full = tmp_path / "full.glb"
    assert lazyrig("rig", data["mesh"], data["walk"], "-o", full, cache=data["cache"]).returncode == 0
    doc = pygltflib.GLTF2.load(str(out))
    times = [doc.accessors[a.samplers[0].input] for a in doc.animations]
    duration = (data["n_walk"] - 1) * data["frame_time"]
    assert times[0].count == int(np.floor(duration * 15 + 1e-9)) + 1
    assert times[0].max[0] == pytest.approx((times[0].count - 1) / 15, rel=1e-6)
    np.testing.assert_allclose(root_track(out), root_track(full)[::2], atol=1e-6)  # 30 -> 15 fps: every other frame
    rep = json.loads((tmp_path / "r.json").read_text())
    assert rep["options"]["fps"] == 15 and all(c["frame_time"] == pytest.approx(1 / 15, abs=1e-6) for c in rep["clips"])
    reports = validate_gltf([out])
    assert reports[0]["errors"] == 0 and reports[0]["warnings"] == 0, reports


@pytest.mark.parametrize("fps", ["0", "-24", "nan", "inf"])
def test_bad_fps_is_refused_before_any_work(data, tmp_path, fps):
    cache = tmp_path / "fresh_cache"
    run = lazyrig("rig", data["mesh"], data["walk"], f"--fps={fps}", "-o", tmp_path / "m.glb", cache=cache)
    assert run.returncode == 2 and "--fps" in run.stderr and "Traceback" not in run.stderr
    assert not cache.exists()


def test_bind_pose_only_has_no_animation_and_validates(data, tmp_path):
    glb, fbx = tmp_path / "b.glb", tmp_path / "b.fbx"
    run = lazyrig("rig", data["mesh"], data["walk"], "--bind-pose-only", "-o", glb, "-o", fbx, "--report",
                  tmp_path / "r.json", cache=data["cache"])
    assert run.returncode == 0, run.stderr
    doc = pygltflib.GLTF2.load(str(glb))
    assert not doc.animations and len(doc.skins) == 1 and len(doc.skins[0].joints) > 20
    assert fbx_stacks(fbx) == []
    _, top = read_fbx(fbx.read_bytes())
    objects = next(r for r in top if r.name == "Objects")
    assert objects.find("Deformer") and not objects.find("AnimationCurveNode")
    rep = json.loads((tmp_path / "r.json").read_text())
    assert rep["options"]["bind_pose_only"] is True and rep["clips"] == []
    reports = validate_gltf([glb])
    assert reports[0]["errors"] == 0 and reports[0]["warnings"] == 0, reports


# --------------------------------------------------------------------------- ASF without AMC

def test_asf_without_amc_gives_the_rest_pose_with_a_warning(data, tmp_path):
    asf = shared_path("motions", "cmu_pirouette.asf")
    run = lazyrig("rig", data["mesh"], asf, "-o", tmp_path / "m.glb", "--report", tmp_path / "r.json",
                  cache=data["cache"])
    assert run.returncode == 0, run.stderr
    assert "warning" in run.stderr and str(asf) in run.stderr and "--amc" in run.stderr
    rep = json.loads((tmp_path / "r.json").read_text())
    assert len(rep["warnings"]) == 1 and str(asf) in rep["warnings"][0] and rep["motion"]["frames"] == 1


def test_one_asf_with_two_amcs_gives_two_clips(data, tmp_path):
    asf = shared_path("motions", "cmu_pirouette.asf")
    amc = asf.with_suffix(".amc")
    run = lazyrig("rig", data["mesh"], asf, "--amc", amc, "--amc", amc, "--frames", "0:40", "-o", tmp_path / "m.glb",
                  cache=data["cache"])
    assert run.returncode == 0, run.stderr
    assert "warning" not in run.stderr
    doc = pygltflib.GLTF2.load(str(tmp_path / "m.glb"))
    assert [a.name for a in doc.animations] == ["cmu_pirouette", "cmu_pirouette_2"]
    assert [doc.accessors[a.samplers[0].input].count for a in doc.animations] == [40, 40]


# --------------------------------------------------------------------------- library pieces

def test_remove_ground_motion_keeps_height_and_removes_travel():
    rng = np.random.default_rng(4)
    track = rng.normal(size=(50, 3))
    up = np.array([0.0, 0.0, 1.0])  # a Z-up input
    flat = remove_ground_motion(track, up)
    np.testing.assert_allclose(flat[:, :2], np.broadcast_to(track[0, :2], (50, 2)))
    np.testing.assert_allclose(flat[:, 2], track[:, 2])
    tilted = np.array([1.0, 1.0, 0.0]) / np.sqrt(2)
    moved = remove_ground_motion(track, tilted) - track[0]
    np.testing.assert_allclose(moved - np.outer(moved @ tilted, tilted), 0.0, atol=1e-12)


def test_slerp_matches_scipy_and_resample_keeps_source_frames():
    from scipy.spatial.transform import Rotation, Slerp

    rng = np.random.default_rng(9)
    keys = Rotation.random(6, random_state=3)
    t = rng.uniform(0, 1, size=5)
    ours = slerp_quaternions(keys.as_quat()[:5], keys.as_quat()[1:], t)
    ref = np.stack([Slerp([0, 1], keys[i:i + 2])(t[i]).as_quat() for i in range(5)])
    np.testing.assert_allclose(np.abs(np.einsum("fk,fk->f", ours, ref)), 1.0, atol=1e-12)
    rot = keys.as_quat()[:, None]  # (6, 1, 4)
    trans = rng.normal(size=(6, 1, 3))
    r2, t2, dt = resample_clip(rot, trans, 0.1, 20.0)  # 10 fps -> 20 fps: the source frames and midpoints
    assert r2.shape == (11, 1, 4) and dt == 0.05
    np.testing.assert_allclose(np.abs(np.einsum("fjk,fjk->fj", r2[::2], rot)), 1.0, atol=1e-12)
    np.testing.assert_allclose(t2[1::2], 0.5 * (trans[:-1] + trans[1:]), atol=1e-12)
    mid = Slerp([0, 1], keys[2:4])(0.5).as_quat()
    assert abs(r2[5, 0] @ mid) == pytest.approx(1.0, abs=1e-12)
