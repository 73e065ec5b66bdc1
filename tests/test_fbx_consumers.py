"""Real readers judge lazyrig's FBX: three.js FBXLoader in headless Chromium, `assimp info`
and Blender's FBX importer (one Blender process for all files). Each reader must load the
skinned mesh, its bones and the clip, and the skinned bounding boxes at two times must match
an independent numpy linear-blend skinning of the same rig (and the GLB, when the glTF writer
is there) within 1% of height. Skips cleanly when a reader is not installed."""
from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from lazyrig.errors import LazyrigError
from lazyrig.formats.fbx_write import save_fbx
from lazyrig.formats.gltf_write import save_gltf
from lazyrig.formats.motion_io import read_motion
from lazyrig.model.rigged import RiggedMesh
from lazyrig.pipeline.rig import rig_mesh
from conftest import JS, SHARED, shared_bodies_with_gt, shared_motions
from local_server import serve_pages
from test_fbx import chain_rig, skinned_vertices, tree_rig

TOLERANCE = 0.01  # of body height


@dataclass
class Case:
    name: str
    rig: RiggedMesh
    path: Path
    frames: tuple[int, int]
    glb: Path | None = None

    @property
    def height(self) -> float:
        up = np.abs(np.asarray(self.rig.up_axis, float))
        return float(np.ptp(self.rig.vertices @ (up / np.linalg.norm(up))))

    def expected_box(self, frame: int) -> np.ndarray:
        v = skinned_vertices(self.rig, frame)
        return np.stack([v.min(0), v.max(0)])

    def weighted_joints(self) -> int:
        return int(np.unique(self.rig.skin_joints[self.rig.skin_weights > 0]).size)


def with_unweighted_leaf(rig: RiggedMesh) -> RiggedMesh:
    """The rig plus one extra end joint that no vertex follows (like a mocap end site)."""
    f = rig.n_frames
    tip = rig.joint_positions[-1] + [0.0, 0.15, 0.0]
    rot = np.concatenate([rig.anim_rotations, np.tile([0, 0, 0, 1.0], (f, 1, 1))], 1)
    tr = np.concatenate([rig.anim_translations, np.tile([0, 0.15, 0.0], (f, 1, 1))], 1)
    return RiggedMesh(**{**rig.__dict__, "joint_names": rig.joint_names + ("head_end",),
                         "joint_parents": np.r_[rig.joint_parents, rig.n_joints - 1],
                         "joint_positions": np.r_[rig.joint_positions, tip[None]],
                         "anim_rotations": rot, "anim_translations": tr})


def _read_shared_motion(path: Path):
    """A shared motion file as a lazyrig Motion (an ASF with the first AMC beside it)."""
    amc = None
    if path.suffix.lower() == ".asf":
        found = sorted(path.parent.glob(path.stem + "*.amc"))
        amc = found[0] if found else None
    return read_motion(path, amc=amc).motion
    return None


def motion_tube_rig(motion, name: str) -> RiggedMesh:
    """A real mocap skeleton and its whole motion driving tubes built around its rest bones:
    real joint counts, names, end sites, zero-length bones and frame rates, no rigging step."""
    from lazyrig.rotations import matrix_to_quat
    from test_fbx import tube_rig
    sk = motion.skeleton
    rest = np.asarray(sk.rest_positions, dtype=np.float64)
    height = float(np.ptp(rest[:, 1])) or 1.0
    rig = tube_rig(rest, np.asarray(sk.parents), sk.names, matrix_to_quat(motion.rotations),
                   motion.local_translations().astype(np.float64), radius=0.02 * height, rings=4, sides=8,
                   frame_time=float(motion.frame_time))
    return RiggedMesh(**{**rig.__dict__, "name": name})


def _shared_motion_cases(out: Path) -> list[Case]:
    cases = []
    for motion_name in shared_motions():
        motion = _read_shared_motion(SHARED / "motions" / motion_name)
        if motion is None:
            continue
        stem = Path(motion_name).stem
        rig = motion_tube_rig(motion, stem)
        path = out / f"motion__{stem}.fbx"
        save_fbx(rig, path)
        f = rig.n_frames
        cases.append(Case(path.stem, rig, path, (min(3, f - 1), (2 * f) // 3)))
    return cases


def full_matrix() -> bool:
    """Every shared body in CI (CI=true) or with LAZYRIG_FBX_FULL=1; two bodies otherwise."""
    return os.environ.get("LAZYRIG_FBX_FULL") == "1" or os.environ.get("CI", "").lower() in ("1", "true")


def pipeline_bodies() -> list[str]:
    bodies = shared_bodies_with_gt()
    if full_matrix():
        return bodies
    # Locally: the first body and the Z-up centimetre one (different axes and scale).
    return list(dict.fromkeys(bodies[:1] + [b for b in bodies if "zup" in b][:1]))


PIPELINE_NOTES: list[str] = []  # bodies the rig pipeline itself could not rig (not FBX failures)
PREFERRED_BVH = "bandai_namco_walk_normal_001.bvh"


def _shared_rig_cases(out: Path) -> list[Case]:
    """Every shared body x one BVH and the ASF/AMC motion through the full pipeline
    (`lazyrig.pipeline.rig.rig_mesh` writing the FBX and the GLB from one run), when both exist."""
    motions = shared_motions()
    bvh = [m for m in motions if m == PREFERRED_BVH] or [m for m in motions if m.lower().endswith(".bvh")][:1]
    asf = [m for m in motions if m.lower().endswith(".asf")][:1]
    cases = []
    for body in pipeline_bodies():
        for motion in bvh + asf:
            motion_path = SHARED / "motions" / motion
            amc = None
            if motion.lower().endswith(".asf"):
                found = sorted(motion_path.parent.glob(motion_path.stem + "*.amc"))
                if not found:
                    continue
                amc = str(found[0])
            stem = f"rig__{body}__{Path(motion).stem}"
            fbx, glb = out / f"{stem}.fbx", out / f"{stem}.glb"
            try:
                run = rig_mesh(str(SHARED / "meshes" / body / "mesh.obj"), str(motion_path), amc=amc,
                               outputs=[str(fbx), str(glb)])
            except LazyrigError as exc:
                PIPELINE_NOTES.append(f"{body} x {motion}: {exc}")
                continue
            f = run.rigged.n_frames
            cases.append(Case(stem, run.rigged, fbx, (min(3, f - 1), (2 * f) // 3), glb))
    return cases


def _textured_sample_cases(out: Path) -> list[Case]:
    """The textured sample (OBJ + MTL + PNG) through the pipeline: UV layer, material and an
    embedded texture must not disturb any reader (no shared data needed)."""
    from lazyrig.pipeline.rig import rig_mesh
    from lazyrig.sample import write_sample
    paths = write_sample(out / "textured_sample", "A", 1.75, textured=True)
    fbx, glb = out / "textured_sample.fbx", out / "textured_sample.glb"
    run = rig_mesh(str(paths["textured_mesh"]), str(paths["motion"]), outputs=[str(fbx), str(glb)],
                   cache_dir=str(out / "cache"))
    f = run.rigged.n_frames
    return [Case("textured_sample", run.rigged, fbx, (min(3, f - 1), (2 * f) // 3), glb)]


@pytest.fixture(scope="module")
def cases(tmp_path_factory) -> list[Case]:
    out = tmp_path_factory.mktemp("fbx_consumers")
    fixtures = [("chain", chain_rig(n_frames=24)), ("chain_unweighted_leaf", with_unweighted_leaf(chain_rig())),
                ("tree34_zup_cm", tree_rig(n_frames=360))]
    result = []
    for name, rig in fixtures:
        path, glb = out / f"{name}.fbx", out / f"{name}.glb"
        save_fbx(rig, path)
        save_gltf(rig, glb)
        result.append(Case(name, rig, path, (3, (2 * rig.n_frames) // 3), glb))
    result += _textured_sample_cases(out)
    result += _shared_motion_cases(out)
    result += _shared_rig_cases(out)
    return result


def expected_parents(rig: RiggedMesh, sanitize=lambda n: n) -> dict:
    """{joint: parent joint or None} with the exporter's unique names."""
    from lazyrig.formats.fbx_skeleton import unique_names
    names = [sanitize(n) for n in unique_names(rig.joint_names, reserved=(rig.name, f"{rig.name}_armature"))]
    return {names[j]: (names[p] if p >= 0 else None) for j, p in enumerate(rig.joint_parents)}


def three_name(name: str) -> str:
    """three.js PropertyBinding.sanitizeNodeName: whitespace to _, drops the [ ] . : / characters."""
    return re.sub(r"[\[\]\.:\/]", "", re.sub(r"\s", "_", name))


def glb_box_in_input(box, rig: RiggedMesh) -> np.ndarray:
    """A GLB bounding box (glTF frame: +Y up, metres) in the rig's input coordinates and units,
    where FBXLoader leaves the FBX: the conversion is a signed axis permutation times a scale,
    so the box's corners map onto the converted box's corners exactly."""
    corners = np.asarray([box["min"], box["max"]], dtype=np.float64) @ np.linalg.inv(rig.gltf_frame_matrix()).T
    return np.stack([corners.min(axis=0), corners.max(axis=0)])


def box_error(box, expected, height) -> float:
    return float(np.abs(np.asarray([box["min"], box["max"]]) - expected).max() / height)


# --------------------------------------------------------------------------- assimp

@pytest.mark.skipif(shutil.which("assimp") is None, reason="assimp (Debian assimp-utils) not installed")
def test_assimp_reports_bones_and_one_animation(cases):
    for case in cases:
        run = subprocess.run(["assimp", "info", str(case.path)], capture_output=True, text=True, timeout=300)
        assert run.returncode == 0, (case.name, run.stdout[-2000:], run.stderr[-2000:])
        stats = dict(re.findall(r"^(Bones|Animations|Meshes|Vertices|Animation Channels):\s+(\d+)", run.stdout, re.M))
        assert int(stats["Meshes"]) == 1, case.name
        assert int(stats["Animations"]) == 1, case.name
        # One cluster per joint, so assimp makes an aiBone for every joint (even unweighted ones).
        assert int(stats["Bones"]) == case.rig.n_joints, (case.name, stats)
        assert int(stats["Animation Channels"]) == case.rig.n_joints, (case.name, stats)
        assert not re.search(r"\b(warn|error)", run.stdout + run.stderr, re.I), case.name


# --------------------------------------------------------------------------- Blender

BLENDER_SCRIPT = r'''
import json, sys
import bpy
files = json.loads(open(sys.argv[sys.argv.index("--") + 1]).read())
for item in files:
    path = item["path"]
    bpy.ops.wm.read_factory_settings(use_empty=True)
    print("@@BEGIN", flush=True)
    result = bpy.ops.import_scene.fbx(filepath=path)
    sys.stdout.flush()
    sys.stderr.flush()
    print("@@END", flush=True)
    scene = bpy.context.scene
    arms = [o for o in scene.objects if o.type == "ARMATURE"]
    meshes = [o for o in scene.objects if o.type == "MESH"]
    info = {"path": path, "result": sorted(result), "armatures": len(arms),
            "bones": [len(a.data.bones) for a in arms], "meshes": len(meshes),
            "fps": scene.render.fps / scene.render.fps_base,
            "actions": [a.name for a in bpy.data.actions],
            "action_range": [list(a.frame_range) for a in bpy.data.actions],
            "vertex_groups": [sorted(g.name for g in m.vertex_groups) for m in meshes],
            "modifiers": [[md.type for md in m.modifiers] for m in meshes],
            "bone_parents": {b.name: (b.parent.name if b.parent else None) for a in arms for b in a.data.bones},
            "boxes": {}}
    if meshes and bpy.data.actions:
        start = bpy.data.actions[0].frame_range[0]
        mesh = meshes[0]
        for f in item["frames"]:
            scene.frame_set(int(round(start + f)))
            ev = mesh.evaluated_get(bpy.context.evaluated_depsgraph_get())
            me = ev.to_mesh()
            co = [0.0] * (len(me.vertices) * 3)
            me.vertices.foreach_get("co", co)
            ev.to_mesh_clear()
            xs, ys, zs = co[0::3], co[1::3], co[2::3]
            # Mesh-local coordinates are the file's own (the importer puts axis and unit
            # conversion on the objects), so they compare directly with the input.
            info["boxes"][str(f)] = {"min": [min(xs), min(ys), min(zs)], "max": [max(xs), max(ys), max(zs)]}
    print("@@INFO " + json.dumps(info), flush=True)
'''


@pytest.fixture(scope="module")
def blender_results(cases, tmp_path_factory):
    if shutil.which("blender") is None:
        pytest.skip("blender not installed")
    work = tmp_path_factory.mktemp("blender")
    script = work / "check_fbx.py"
    script.write_text(BLENDER_SCRIPT)
    listing = work / "files.json"
    listing.write_text(json.dumps([{"path": str(c.path), "frames": list(c.frames)} for c in cases]))
    run = subprocess.run(["blender", "-b", "--factory-startup", "--python-exit-code", "1",
                          "--python", str(script), "--", str(listing)],
                         capture_output=True, text=True, timeout=900, env={**os.environ, "PYTHONUNBUFFERED": "1"})
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    infos = [json.loads(line[7:]) for line in run.stdout.splitlines() if line.startswith("@@INFO ")]
    # Importer output: everything between the markers (stdout), plus all of stderr.
    chunks = re.findall(r"@@BEGIN\n(.*?)@@END", run.stdout, re.S)
    assert len(infos) == len(cases) == len(chunks), run.stdout[-3000:]
    return infos, chunks, run.stderr


def test_blender_imports_armature_vertex_groups_and_action(cases, blender_results):
    infos, chunks, stderr = blender_results
    for case, info, chunk in zip(cases, infos, chunks):
        noise = [ln for ln in chunk.splitlines() if re.search(r"warn|error", ln, re.I)]
        assert not noise, (case.name, noise)
        assert info["result"] == ["FINISHED"], case.name
        assert info["armatures"] == 1 and info["bones"] == [case.rig.n_joints], (case.name, info)
        assert info["meshes"] == 1 and info["modifiers"] == [["ARMATURE"]], case.name
        assert info["bone_parents"] == expected_parents(case.rig), case.name
        weighted = sorted(case.rig.joint_names[j] for j in np.unique(case.rig.skin_joints[case.rig.skin_weights > 0]))
        assert set(weighted) <= set(info["vertex_groups"][0]), case.name
        assert len(info["actions"]) == 1, (case.name, info["actions"])
        first, last = info["action_range"][0]
        assert last - first == pytest.approx(max(case.rig.n_frames, 2) - 1, abs=1e-3), (case.name, info["action_range"])
        assert info["fps"] == pytest.approx(1 / case.rig.frame_time, rel=1e-3)
    assert not re.search(r"\b(warning|error)\b.*fbx", stderr, re.I), stderr[-2000:]


def test_blender_skinned_boxes_match_numpy_skinning(cases, blender_results):
    infos, _, _ = blender_results
    for case, info in zip(cases, infos):
        for f in case.frames:
            err = box_error(info["boxes"][str(f)], case.expected_box(f), case.height)
            print(f"blender {case.name} frame {f}: bbox error {err:.2e} of height")
            assert err < TOLERANCE, (case.name, f, err)


# --------------------------------------------------------------------------- three.js

@pytest.fixture(scope="module")
def three_results(cases, tmp_path_factory, artifacts_dir):
    if shutil.which("node") is None or not Path("/usr/bin/chromium").exists():
        pytest.skip("node or chromium not installed")
    if not (JS / "node_modules" / "three").is_dir() or not (JS / "node_modules" / "playwright-core").is_dir():
        pytest.skip("tests/js node_modules missing (run .ci/install_consumers)")
    served = tmp_path_factory.mktemp("served")
    for case in cases:
        os.symlink(case.path, served / case.path.name)
        if case.glb is not None:
            os.symlink(case.glb, served / case.glb.name)
    with serve_pages(JS, served) as base:
        page = f"{base}/fbx_page/index.html"
        jobs = []
        for case in cases:
            # Two key frames, then one half-way between keys (FBX vs GLB vs slerped numpy).
            sample = [*case.frames, case.frames[0] + 0.5]
            job = {"fbx": f"/files/{case.path.name}", "times": [f * case.rig.frame_time for f in sample]}
            if case.glb is not None:
                job["glb"] = f"/files/{case.glb.name}"
            jobs.append(job)
        # Screenshot artifacts: the chain fixture, and the first rigged shared body if any.
        for case, job in zip(cases, jobs):
            if case.name == "chain" or case.name == next((c.name for c in cases if c.name.startswith("rig__")), None):
                job["screenshot"] = str(artifacts_dir / f"fbx_three_{case.name}.png")
        jobs_file = served / "jobs.json"
        jobs_file.write_text(json.dumps(jobs))
        run = subprocess.run(["node", str(JS / "fbx_page" / "run.mjs"), str(tmp_path_factory.mktemp("chromium")),
                              page, str(jobs_file)], capture_output=True, text=True, timeout=1800, cwd=JS)
    assert run.returncode == 0, run.stderr[-3000:]
    results = json.loads(run.stdout)
    assert len(results) == len(cases)
    return results


def test_three_fbxloader_loads_skinned_mesh_bones_and_clip(cases, three_results):
    for case, res in zip(cases, three_results):
        assert res["ok"], (case.name, res.get("error"), res.get("console"))
        fbx = res["fbx"]
        assert fbx["skinnedMeshes"] == 1, case.name
        assert fbx["skeletonBones"] == case.rig.n_joints and fbx["boneObjects"] == case.rig.n_joints, (case.name, fbx)
        assert fbx["boneParents"] == expected_parents(case.rig, three_name), case.name
        assert len(fbx["clips"]) == 1, case.name
        clip = fbx["clips"][0]
        assert clip["duration"] == pytest.approx((max(case.rig.n_frames, 2) - 1) * case.rig.frame_time, rel=1e-4)
        assert clip["tracks"] >= case.rig.n_joints, case.name
        assert fbx["unitScaleFactor"] == pytest.approx(case.rig.unit_scale_m * 100)
        unexpected = [w for w in res["warnings"] if "Z-UP" not in w]
        assert not unexpected, (case.name, unexpected)


def test_three_skinned_boxes_match_numpy_skinning_and_glb(cases, three_results):
    for case, res in zip(cases, three_results):
        fbx = res["fbx"]
        boxes = fbx["boxes"]
        for f, box in zip([*case.frames, case.frames[0] + 0.5], boxes):
            err = box_error(box, case.expected_box(f), case.height)
            print(f"three.js {case.name} frame {f}: bbox error {err:.2e} of height")
            assert err < TOLERANCE, (case.name, f, err)
        # The two times really differ (the clip plays), unless the motion is a single pose.
        if case.rig.n_frames < 10:
            continue
        moved = box_error(boxes[1], np.asarray([boxes[0]["min"], boxes[0]["max"]]), case.height)
        assert moved > 0.02, (case.name, moved)
        if "glb" in res:
            for t, box, glb_box in zip(fbx["times"], boxes, res["glb"]["boxes"]):
                err = box_error(box, glb_box_in_input(glb_box, case.rig), case.height)
                print(f"three.js {case.name} t={t}: FBX vs GLB bbox difference {err:.2e} of height")
                assert err < TOLERANCE, (case.name, t, err)


def test_shared_bodies_went_through_the_pipeline(cases):
    """With the shared data and the rig pipeline present, every body x motion pair is in the
    reader checks above (a pipeline refusal is reported here, not hidden)."""
    if not shared_bodies_with_gt():
        pytest.skip("shared data absent")
    rigged = [c for c in cases if c.name.startswith("rig__")]
    print(f"pipeline cases: {len(rigged)}; not rigged: {PIPELINE_NOTES}")
    assert not PIPELINE_NOTES
    assert len(rigged) == 2 * len(pipeline_bodies())
