"""Real consumers of the GLB: the Khronos validator over every shared body x motion, and
three.js GLTFLoader in headless Chromium playing the sample walk."""
from __future__ import annotations

import json
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from lazyrig.errors import RefusedError
from lazyrig.formats.gltf_write import save_gltf
from lazyrig.formats.motion_io import read_motion
from lazyrig.mesh.prepare import prepare_cached
from lazyrig.pipeline.assemble import build_rigged_mesh, fit_motion_skeleton
from lazyrig.pipeline.rig import rig_mesh
from lazyrig.sample import write_sample

from conftest import JS, SHARED, shared_bodies_with_gt, shared_motions, validate_gltf
from local_server import serve_pages

pytestmark = pytest.mark.consumer


def _load_motion(name: str):
    p = SHARED / "motions" / name
    return read_motion(p, p.with_suffix(".amc") if p.suffix == ".asf" else None)


@pytest.fixture(scope="module")
def matrix(tmp_path_factory):
    """Every shared body with ground truth x every shared motion, rigged to GLB (each body
    prepared once, through the cache)."""
    bodies, motions = shared_bodies_with_gt(), shared_motions()
    if not bodies or not motions:
        pytest.skip("shared data not available")
    out = tmp_path_factory.mktemp("matrix")
    loaded = {m: _load_motion(m) for m in motions}
    files, refused = [], {}
    for body in bodies:
        try:
            prepared = prepare_cached(SHARED / "meshes" / body / "mesh.obj")
        except RefusedError as exc:
            refused[body] = str(exc)
            continue
        for m, lm in loaded.items():
            fit = fit_motion_skeleton(prepared, lm)
            rig = build_rigged_mesh(prepared, lm, fit)
            path = out / f"{body}__{Path(m).stem}.glb"
            save_gltf(rig, str(path))
            files.append(path)
    return files, refused, len(bodies) * len(motions)


def test_validator_passes_every_body_x_motion(matrix):
    files, refused, total = matrix
    print(f"{len(files)} GLBs of {total}; refused by preparation: {refused}")
    assert len(files) + len(refused) * len(shared_motions()) == total
    reports = validate_gltf(files, timeout=1800)
    assert len(reports) == len(files)
    bad = [r for r in reports if r["errors"] or r["warnings"]]
    assert not bad, bad[:3]


def test_threejs_plays_the_walk_and_the_feet_alternate(tmp_path, artifacts_dir):
    chromium = os.environ.get("CHROMIUM", "/usr/bin/chromium")
    if shutil.which("node") is None or not Path(chromium).exists() or not (JS / "node_modules" / "three").is_dir() \
            or not (JS / "node_modules" / "playwright-core").is_dir():
        pytest.skip("node, chromium, three or playwright-core missing (run .ci/install_consumers)")
    paths = write_sample(tmp_path / "sample", pose="A")
    glb = tmp_path / "walk.glb"
    run = rig_mesh(str(paths["mesh"]), str(paths["motion"]), outputs=[str(glb)], cache_dir=str(tmp_path / "cache"))
    prepared = run.prepared
    work = prepared.frame.to_working(run.rigged.vertices)  # the exported (user's) vertices
    feet = work[:, 1] < 0.04
    groups = {"left": np.flatnonzero(feet & (work[:, 0] > 0)).tolist(), "right": np.flatnonzero(feet & (work[:, 0] < 0)).tolist()}
    (tmp_path / "groups.json").write_text(json.dumps(groups))
    rig = run.rigged
    duration = (rig.n_frames - 1) * rig.frame_time
    times = [duration * k / 12 for k in range(13)]

    with serve_pages(JS, tmp_path) as base:
        # The GLB is in glTF's own frame: +Y up, +Z front.
        up, front = "0,1,0", "0,0,1"
        url = (f"{base}/three_page/index.html?glb=/files/{glb.name}"
               f"&groups=/files/groups.json&times={','.join(map(repr, times))}&up={up}&front={front}")
        shot = artifacts_dir / "threejs_walk.png"
        proc = subprocess.run(["node", str(JS / "three_page" / "run.mjs"), str(tmp_path / "profile"), url, str(shot)],
                              capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    result = json.loads(proc.stdout)
    assert result["ok"], result
    assert result["skinnedMeshes"] == 1 and result["bones"] == rig.n_joints
    assert result["clips"][0]["duration"] == pytest.approx(duration, rel=1e-4)
    m = rig.gltf_frame_matrix()
    front_axis = np.array([0.0, 0.0, 1.0])
    height_m = prepared.height * float(np.linalg.norm(m[1]))
    gap = np.array([(np.array(s["means"]["left"]) - np.array(s["means"]["right"])) @ front_axis for s in result["states"]])
    print("left-right foot gap along the facing, over the clip:", np.round(gap / height_m, 3))
    # a walk: each foot is in front in turn, by a stride's fraction of the body height
    assert gap.max() > 0.05 * height_m and gap.min() < -0.05 * height_m
    boxes = [np.array(s["max"]) - np.array(s["min"]) for s in result["states"]]
    assert not np.allclose(boxes[0], boxes[3], atol=1e-4)  # the skinned box changes as it plays
    assert shot.exists() and shot.stat().st_size > 1000
