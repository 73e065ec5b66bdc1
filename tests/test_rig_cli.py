"""`lazyrig rig`: outputs, deterministic report, cache reuse, refusals with exit 3, atomicity."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from lazyrig.cli.main import main
from lazyrig.sample import write_sample

from conftest import shared_path

REPORT_KEYS = {"schema", "tool_version", "mesh", "motion", "joints", "unmatched", "skin", "outputs", "timings_s"}

CHAIN_BVH = """HIERARCHY
ROOT a
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT b
  {
    OFFSET 0 10 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    JOINT c
    {
      OFFSET 0 10 0
      CHANNELS 3 Zrotation Xrotation Yrotation
      End Site
      {
        OFFSET 0 10 0
      }
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.033333
0 0 0 0 0 0 0 0 0 0 0 0
0 0 0 0 0 0 0 10 0 0 0 0
"""


@pytest.fixture(scope="module")
def sample(tmp_path_factory):
    d = tmp_path_factory.mktemp("cli")
    paths = write_sample(d / "sample", pose="A")
    return d, paths


def _rig(args: list[str]) -> int:
    return main(["rig", *map(str, args)])


def _without_timings(report_text: str) -> str:
    data = json.loads(report_text)
    data.pop("timings_s")
    return json.dumps(data, sort_keys=True)


def test_rig_writes_glb_fbx_png_and_report(sample, capsys):
    d, paths = sample
    out = d / "run1"
    out.mkdir()
    rc = _rig([paths["mesh"], paths["motion"], "-o", out / "m.glb", "-o", out / "m.fbx", "--report", out / "r.json",
               "--png", out / "rig.png", "--cache-dir", d / "cache"])
    assert rc == 0
    for name in ("m.glb", "m.fbx", "r.json", "rig.png"):
        assert (out / name).stat().st_size > 0
    assert (out / "m.glb").read_bytes()[:4] == b"glTF"
    assert (out / "rig.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    rep = json.loads((out / "r.json").read_text())
    assert REPORT_KEYS <= set(rep)
    assert rep["schema"] == "lazyrig.report/1"
    assert set(rep["mesh"]) >= {"path", "sha256", "faces_in", "faces_used", "up", "front", "pose", "height"}
    assert set(rep["motion"]) >= {"path", "sha256", "format", "joints", "frames", "frame_time"}
    assert rep["mesh"]["path"] == str(paths["mesh"]) and rep["motion"]["format"] == "bvh"
    assert len(rep["joints"]) == rep["motion"]["joints"]
    for j in rep["joints"]:
        assert set(j) >= {"name", "parent", "semantics", "matched", "candidate", "position", "confidence", "reason"}
        assert set(j["semantics"]) == {"orientation", "degree", "distance", "magic_number"}
        assert 0.0 <= j["confidence"] <= 1.0
        assert (j["reason"] is None) == j["matched"]
    assert {u["name"] for u in rep["unmatched"]} == {j["name"] for j in rep["joints"] if not j["matched"]}
    assert rep["skin"]["unweighted_vertices"] == 0 and 1 <= rep["skin"]["max_influences"] <= 4
    # positions are in the input's own coordinates: the fitted hips sit at the mesh's hip height
    gt = {j["name"]: j["position"] for j in json.loads(Path(paths["joints"]).read_text())["joints"]}
    hips = next(j for j in rep["joints"] if j["parent"] is None)
    assert abs(hips["position"][1] - gt["pelvis"][1]) < 0.05 * 1.75
    assert "mannequin" in capsys.readouterr().out


def test_report_is_deterministic_and_cache_is_reused(sample):
    d, paths = sample
    out = d / "det"
    out.mkdir()
    texts, glbs = [], []
    for _ in range(2):
        assert _rig([paths["mesh"], paths["motion"], "-o", out / "m.glb", "--report", out / "r.json", "--cache-dir", d / "cache2"]) == 0
        texts.append((out / "r.json").read_text())
        glbs.append((out / "m.glb").read_bytes())
    a, b = texts
    assert _without_timings(a) == _without_timings(b)
    # byte-identical apart from the one "timings_s" block
    strip = lambda t: t[: t.index('"timings_s"')] + t[t.index("}", t.index('"timings_s"')) :]
    assert strip(a) == strip(b)
    assert glbs[0] == glbs[1]
    t0, t1 = json.loads(a)["timings_s"], json.loads(b)["timings_s"]
    assert t0["mesh_cache"] == "miss" and t1["mesh_cache"] == "hit"
    assert t1["prepare"] == 0.0


def test_second_motion_reuses_the_prepared_mesh(sample):
    d, paths = sample
    motion = shared_path("motions", "mocapbank_19j.bvh")
    out = d / "second"
    out.mkdir()
    assert _rig([paths["mesh"], paths["motion"], "-o", out / "a.glb", "--cache-dir", d / "cache3"]) == 0
    assert _rig([paths["mesh"], motion, "-o", out / "b.glb", "--report", out / "b.json", "--cache-dir", d / "cache3"]) == 0
    rep = json.loads((out / "b.json").read_text())
    assert rep["timings_s"]["mesh_cache"] == "hit" and rep["timings_s"]["prepare"] == 0.0
    assert rep["motion"]["joints"] == 24


def test_asf_amc_needs_and_takes_amc(sample):
    d, paths = sample
    asf = shared_path("motions", "cmu_pirouette.asf")
    out = d / "asf"
    out.mkdir()
    assert _rig([paths["mesh"], asf, "--amc", asf.with_suffix(".amc"), "-o", out / "p.glb", "--report", out / "p.json", "--cache-dir", d / "cache"]) == 0
    assert json.loads((out / "p.json").read_text())["motion"]["format"] == "asf"


def test_non_humanoid_motion_is_refused_and_nothing_is_written(sample, capsys):
    d, paths = sample
    out = d / "chain"
    out.mkdir()
    bvh = out / "chain.bvh"
    bvh.write_text(CHAIN_BVH)
    rc = _rig([paths["mesh"], bvh, "-o", out / "x.glb", "--report", out / "x.json", "--png", out / "x.png", "--cache-dir", d / "cache"])
    assert rc == 3
    assert "not humanoid" in capsys.readouterr().err
    assert sorted(p.name for p in out.iterdir()) == ["chain.bvh"]


def test_refused_mesh_exits_3_without_outputs(sample, capsys):
    d, paths = sample
    out = d / "cube"
    out.mkdir()
    verts = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], float)
    faces = [[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1], [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]]
    obj = out / "cube.obj"
    obj.write_text("".join(f"v {a} {b} {c}\n" for a, b, c in verts) + "".join(f"f {a+1} {b+1} {c+1}\n" for a, b, c in faces))
    rc = _rig([obj, paths["motion"], "-o", out / "x.glb", "--report", out / "x.json", "--no-cache"])
    assert rc == 3
    assert "refused" in capsys.readouterr().err
    assert sorted(p.name for p in out.iterdir()) == ["cube.obj"]


def test_bad_outputs_are_rejected_before_any_work(sample, capsys):
    d, paths = sample
    assert _rig([paths["mesh"], paths["motion"], "-o", d / "x.obj"]) == 2
    (d / "a_file").write_text("not a folder")
    assert _rig([paths["mesh"], paths["motion"], "-o", d / "a_file" / "x.glb"]) == 2
    err = capsys.readouterr().err
    assert f"{d / 'x.obj'}: cannot write: -o must end in .glb or .gltf or .fbx" in err
    assert f"{d / 'a_file' / 'x.glb'}: cannot write: folder {d / 'a_file'} is an existing file" in err
    assert not (d / "x.obj").exists()
    # a missing folder is created, as every command does (tests/test_cli_outputs.py)
    assert _rig([paths["mesh"], paths["motion"], "-o", d / "no_such_dir" / "x.glb"]) == 0
    assert (d / "no_such_dir" / "x.glb").stat().st_size > 0


def test_a_cached_rig_and_the_help_import_only_what_they_use(sample, tmp_path):
    """Fast start: a rig whose mesh is already prepared (and whose motion and skin are cached)
    never loads pymeshlab, scipy, pygltflib or numpy.ma (~15 ms: np.median, np.percentile and
    np.unique load it; lazyrig.mesh.vec has their bits) (nor the batch's dask), nor the package's own
    preparation, skinning and FBX modules (test_house.LAZY_MODULES and what they import), and
    `lazyrig --help` loads no numpy; both checked in a fresh interpreter."""
    import subprocess
    import sys

    from test_house import LAZY_MODULES

    d, paths = sample
    cache = tmp_path / "cache"
    first = [str(paths["mesh"]), str(paths["motion"]), "--cache-dir", str(cache)]
    assert _rig([*first, "-o", tmp_path / "first.glb"]) == 0
    unused = ("pymeshlab", "distributed", "dask", "scipy", "pygltflib", "numpy.ma", *LAZY_MODULES, "lazyrig.mesh.march",
              "lazyrig.mesh.assembly", "lazyrig.mesh.contours", "lazyrig.skin.rigid", "lazyrig.skin.smoothing",
              "lazyrig.fit.arm_landmarks", "lazyrig.fit.leg_landmarks", "lazyrig.fit.mirror_landmarks")
    probe = ("import sys\nfrom lazyrig.cli.main import main\n"
             f"code = main(['rig', *{first!r}, '-o', {str(tmp_path / 'again.glb')!r}])\n"
             f"print(code, sorted(m for m in {unused!r} if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True).stdout
    assert out.strip().splitlines()[-1] == "0 []"
    assert (tmp_path / "again.glb").read_bytes() == (tmp_path / "first.glb").read_bytes()
    probe = ("import sys, contextlib, io\nfrom lazyrig.cli.main import main\n"
             "with contextlib.suppress(SystemExit), contextlib.redirect_stdout(io.StringIO()):\n    main(['--help'])\n"
             "print(sorted(m for m in ('numpy', 'scipy', 'pymeshlab', 'pygltflib') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_a_new_skeleton_on_a_cached_mesh_imports_no_scipy_spatial(sample, tmp_path):
    """The "lazy" case (mesh prepared and cached, a skeleton no skin entry holds): the skin is
    made, its mislabelled points re-fitted against every bone (`skin.bone_samples.BoneSamples`, asked
    in the probe), without loading scipy.spatial (~0.2 s) or numpy.ma (~10 ms); the same bytes as the first run."""
    import subprocess
    import sys

    d, paths = sample
    cache = tmp_path / "cache"
    first = [str(paths["mesh"]), str(paths["motion"]), "--cache-dir", str(cache)]
    assert _rig([*first, "-o", tmp_path / "first.glb"]) == 0
    for entry in [*cache.glob("skin-*"), *cache.glob("retarget-*")]:  # the skeleton's entries only
        entry.unlink()
    assert list(cache.glob("skinmesh-*")), "the mesh-only skin pieces stay cached"
    probe = ("import sys\nimport lazyrig.skin.bone_samples as g\nasked = []\nnearest = g.BoneSamples.nearest_distance\n"
             "g.BoneSamples.nearest_distance = lambda self, p: asked.append(len(p)) or nearest(self, p)\n"
             "from lazyrig.cli.main import main\n"
             f"code = main(['rig', *{first!r}, '-o', {str(tmp_path / 'again.glb')!r}])\n"
             "print(code, bool(asked), 'scipy.spatial' in sys.modules, 'numpy.ma' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True).stdout
    assert out.strip().splitlines()[-1] == "0 True False False"
    assert (tmp_path / "again.glb").read_bytes() == (tmp_path / "first.glb").read_bytes()


def _rig_skeleton_only(sample, name: str, *extra) -> tuple[int, Path]:
    """The sample's walk with `Frames: 0` (a skeleton-only export) rigged into `name`/."""
    d, paths = sample
    out = d / name
    out.mkdir()
    head = Path(paths["motion"]).read_text().split("MOTION")[0]
    bvh = out / "skeleton_only.bvh"
    bvh.write_text(head + "MOTION\nFrames: 0\nFrame Time: 0.033333\n")
    rc = _rig([paths["mesh"], bvh, "-o", out / "r.glb", "-o", out / "r.fbx", "--report", out / "r.json",
               "--cache-dir", d / "cache", *extra])
    return rc, out


def test_a_motion_without_frames_rigs_its_rest_pose(sample, capsys):
    """A BVH whose `Frames:` is 0 rigs like an ASF without AMC: one rest frame and a warning,
    not a crash in the animation; --strict refuses it and writes nothing."""
    rc, out = _rig_skeleton_only(sample, "no_frames")
    assert rc == 0
    assert "no frames: the rig holds the rest pose only" in capsys.readouterr().err
    report = json.loads((out / "r.json").read_text())
    assert report["motion"]["frames"] == 1
    assert any("no frames" in w for w in report["motion"]["warnings"])
    assert (out / "r.glb").stat().st_size > 0 and (out / "r.fbx").stat().st_size > 0
    rc, strict = _rig_skeleton_only(sample, "no_frames_strict", "--strict")
    assert rc == 2 and sorted(p.name for p in strict.iterdir()) == ["skeleton_only.bvh"]


@pytest.mark.consumer
def test_a_rest_pose_rig_passes_the_validator(sample):
    """The one-frame rig of a motion without frames: 0 errors, 0 warnings from the Khronos validator."""
    from conftest import validate_gltf
    rc, out = _rig_skeleton_only(sample, "no_frames_valid")
    assert rc == 0
    (result,) = validate_gltf([out / "r.glb"])
    assert not result["errors"] and not result["warnings"], result
