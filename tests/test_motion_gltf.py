"""glTF/GLB motion input: Blender's GLB of the CMU walk (same world joints as the BVH on every
frame, same fitted joints through `rig`), the project's own GLB read back, hand-made files for
node hierarchies without skins, each interpolation and the resampling, and damaged files."""
from __future__ import annotations

import base64
import json
import struct

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from lazyrig.errors import InputError
from lazyrig.formats.bvh import read_bvh
from lazyrig.formats.gltf_motion import DEFAULT_FPS, parse_gltf_motion
from lazyrig.formats.motion_io import read_motion
from lazyrig.pipeline.rig import rig_mesh
from lazyrig.sample import write_sample

from conftest import validate_gltf
from test_motion_fbx import (TOLERANCE, WALK_FRAMES, assert_same_world_joints, blender_walk, fitted_joints_match,
                             rigged_reference)


@pytest.fixture(scope="module")
def walk(tmp_path_factory):
    return blender_walk(tmp_path_factory)


@pytest.fixture(scope="module")
def sample(tmp_path_factory):
    return write_sample(tmp_path_factory.mktemp("sample"))


# ---------------------------------------------------------------- hand-made files


class GltfBuilder:
    """A small glTF document with float accessors in one buffer."""

    def __init__(self):
        self.blob = b""
        self.doc = {"asset": {"version": "2.0"}, "nodes": [], "accessors": [], "bufferViews": [],
                    "animations": [{"samplers": [], "channels": []}]}

    def accessor(self, values, kind: str) -> int:
        data = np.asarray(values, dtype="<f4").tobytes()
        self.doc["bufferViews"].append({"buffer": 0, "byteOffset": len(self.blob), "byteLength": len(data)})
        self.blob += data
        n = len(values)
        self.doc["accessors"].append({"bufferView": len(self.doc["bufferViews"]) - 1, "componentType": 5126,
                                      "type": kind, "count": n})
        return len(self.doc["accessors"]) - 1

    def node(self, name: str, parent: int | None = None, **trs) -> int:
        self.doc["nodes"].append({"name": name, **trs})
        k = len(self.doc["nodes"]) - 1
        if parent is not None:
            self.doc["nodes"][parent].setdefault("children", []).append(k)
        return k

    def channel(self, node: int, path: str, times, values, interpolation: str = "LINEAR") -> None:
        anim = self.doc["animations"][0]
        kind = "VEC4" if path == "rotation" else "VEC3"
        anim["samplers"].append({"input": self.accessor(np.reshape(times, (-1, 1)), "SCALAR"),
                                 "output": self.accessor(values, kind), "interpolation": interpolation})
        anim["channels"].append({"sampler": len(anim["samplers"]) - 1, "target": {"node": node, "path": path}})

    def glb(self) -> bytes:
        doc = dict(self.doc, buffers=[{"byteLength": len(self.blob)}])
        text = json.dumps(doc).encode()
        text += b" " * (-len(text) % 4)
        blob = self.blob + b"\0" * (-len(self.blob) % 4)
        body = struct.pack("<II", len(text), 0x4E4F534A) + text + struct.pack("<II", len(blob), 0x004E4942) + blob
        return struct.pack("<4sII", b"glTF", 2, 12 + len(body)) + body

    def gltf(self, uri: str | None = None) -> bytes:
        uri = uri or "data:application/octet-stream;base64," + base64.b64encode(self.blob).decode()
        return json.dumps(dict(self.doc, buffers=[{"byteLength": len(self.blob), "uri": uri}])).encode()


def quat_y(deg: float) -> list[float]:
    return list(Rotation.from_euler("y", deg, degrees=True).as_quat())  # x y z w


def chain() -> GltfBuilder:
    """A scene node holding a hips-knee-foot chain (no skin), a mesh node beside the knee."""
    g = GltfBuilder()
    scene = g.node("Armature", scale=[2.0, 2.0, 2.0])
    hips = g.node("Hips", scene, translation=[0.0, 1.0, 0.0])
    knee = g.node("Knee", hips, translation=[0.0, -0.5, 0.0])
    g.node("Foot", knee, translation=[0.0, -0.5, 0.1])
    g.node("Body", hips)
    g.doc["nodes"][-1]["mesh"] = 0
    return g


def test_node_hierarchy_without_skin_linear_slerp_and_scene_scale():
    g = chain()
    g.channel(1, "rotation", [0.0, 1.0], [quat_y(0), quat_y(90)])
    g.channel(1, "translation", [0.0, 1.0], [[0, 1, 0], [1, 1, 0]])
    motion = parse_gltf_motion(g.glb(), "chain.glb")
    assert motion.skeleton.names == ("Hips", "Knee", "Foot")  # the mesh node and the scene node are not joints
    assert motion.n_frames == 2 and motion.frame_time == pytest.approx(1.0)  # keys on a 1 s grid
    assert motion.skeleton.end_effector.tolist() == [False, False, True]
    rest = motion.skeleton.rest_positions
    np.testing.assert_allclose(rest, [[0, 2, 0], [0, 1, 0], [0, 0, 0.2]], atol=1e-6)  # scene scale 2 folded in
    end = motion.world_positions()[1]
    np.testing.assert_allclose(end[0], [2, 2, 0], atol=1e-6)
    np.testing.assert_allclose(end[2] - end[0], Rotation.from_euler("y", 90, degrees=True).apply([0, -2, 0.2]),
                               atol=1e-6)
    half = parse_gltf_motion(g.glb(), "chain.glb", fps=2.0)  # resampled: slerp half-way is 45 degrees
    assert half.n_frames == 3
    np.testing.assert_allclose(half.world_positions()[1, 2] - half.world_positions()[1, 0],
                               Rotation.from_euler("y", 45, degrees=True).apply([0, -2, 0.2]), atol=1e-6)


def test_step_and_cubicspline_and_irregular_keys():
    g = chain()
    g.channel(2, "translation", [0.0, 0.31, 1.1], [[0, -0.5, 0], [0, -0.4, 0], [0, -0.3, 0]], "STEP")
    # CUBICSPLINE: (in-tangent, value, out-tangent) per key
    g.channel(1, "translation", [0.0, 1.0], [[0, 0, 0], [0, 1, 0], [1, 0, 0], [0, 0, 0], [0, 1, 0], [0, 0, 0]],
              "CUBICSPLINE")
    motion = parse_gltf_motion(g.glb(), "mixed.glb")
    assert motion.frame_time == pytest.approx(1 / DEFAULT_FPS)  # keys off any grid: the default rate
    assert motion.n_frames == int(round(1.1 * DEFAULT_FPS)) + 1
    t = np.arange(motion.n_frames) / DEFAULT_FPS
    local = motion.local_translations() * 0.5  # undo the scene scale of 2
    step = np.where(t < 0.31, -0.5, np.where(t < 1.1 - 1e-6, -0.4, -0.3))
    np.testing.assert_allclose(local[:, 1, 1], step, atol=1e-6)  # node 2 is the knee, joint 1
    s = np.clip(t, 0, 1)
    hermite_x = (s ** 3 - 2 * s ** 2 + s) * 1.0  # out-tangent (1, 0, 0) of key 0, dt = 1
    np.testing.assert_allclose(local[:, 0, 0], hermite_x, atol=1e-6)
    np.testing.assert_allclose(local[:, 0, 1], 1.0, atol=1e-6)


def test_gltf_with_external_buffer_and_data_uri_read_the_same(tmp_path):
    g = chain()
    g.channel(1, "rotation", [0.0, 0.5, 1.0], [quat_y(0), quat_y(30), quat_y(60)])
    (tmp_path / "chain.bin").write_bytes(g.blob)
    (tmp_path / "chain.gltf").write_bytes(g.gltf("chain.bin"))
    (tmp_path / "embedded.gltf").write_bytes(g.gltf())
    (tmp_path / "chain.glb").write_bytes(g.glb())
    motions = [read_motion(tmp_path / n) for n in ("chain.gltf", "embedded.gltf", "chain.glb")]
    assert {m.format for m in motions} == {"gltf"}
    for m in motions[1:]:
        np.testing.assert_allclose(m.motion.world_positions(), motions[0].motion.world_positions())


@pytest.mark.parametrize("damage, needle", [
    (lambda b: b[:30], "runs past the end|truncated"),
    (lambda b: b[:4] + struct.pack("<I", 1) + b[8:], "GLB version 1"),
    (lambda b: b"glTF" + b"\0" * 4, "shorter than"),
    (lambda b: b"{\"asset\": {\"version\": \"2.0\"}, \"nodes\": [{\"children\": [0]}], \"animations\": []}",
     "more than one parent|no animations"),
    (lambda b: b"{not json", "JSON is not valid"),
    (lambda b: b"PK\x03\x04", "not a GLB file"),
])
def test_damaged_gltf_is_a_clean_input_error(damage, needle):
    g = chain()
    g.channel(1, "rotation", [0.0, 1.0], [quat_y(0), quat_y(90)])
    with pytest.raises(InputError, match=needle) as info:
        parse_gltf_motion(damage(g.glb()), "bad.glb")
    assert str(info.value).startswith("bad.glb")


def test_accessor_out_of_its_buffer_view_is_named():
    g = chain()
    g.channel(1, "rotation", [0.0, 1.0], [quat_y(0), quat_y(90)])
    g.doc["accessors"][1]["count"] = 50
    with pytest.raises(InputError, match="runs past its bufferView"):
        parse_gltf_motion(g.glb(), "bad.glb")


def test_gltf_without_animation_is_refused_by_name():
    g = chain()
    g.doc["animations"] = []
    with pytest.raises(InputError, match="no animations in this file"):
        parse_gltf_motion(g.glb(), "still.glb")


# ---------------------------------------------------------------- Blender's GLB and the project's own


@pytest.mark.consumer
@pytest.mark.shared
def test_blender_glb_has_the_bvh_world_joints_on_every_frame(walk):
    bvh = read_bvh(walk["bvh"])
    loaded = read_motion(walk["glb"])
    assert loaded.format == "gltf" and loaded.warnings == ()
    assert loaded.motion.frame_time == pytest.approx(1 / 24, rel=1e-5)  # Blender samples at the scene rate
    assert_same_world_joints(bvh, loaded.motion, WALK_FRAMES)


@pytest.mark.consumer
@pytest.mark.shared
@pytest.mark.slow
def test_rig_with_blender_glb_fits_the_same_joints_and_validates(walk, sample, tmp_path):
    outputs = fitted_joints_match(sample["mesh"], {"bvh": walk["bvh"], "glb": walk["glb"]}, tmp_path)
    reports = validate_gltf([outputs["glb"]])
    assert not reports[0]["errors"] and not reports[0]["warnings"], reports[0]


def test_own_glb_round_trip(sample, tmp_path):
    run = rig_mesh(str(sample["mesh"]), str(sample["motion"]), outputs=[str(tmp_path / "out.glb")],
                   cache_dir=str(tmp_path / "cache"))
    reference = rigged_reference(run.rigged)
    motion = read_motion(tmp_path / "out.glb").motion
    assert motion.n_frames == run.rigged.n_frames
    assert motion.frame_time == pytest.approx(run.rigged.frame_time, rel=1e-5)
    idx = [motion.skeleton.names.index(n) for n in reference.skeleton.names]
    height = float(np.ptp(run.rigged.joint_positions, axis=0).max())
    np.testing.assert_allclose(motion.skeleton.rest_positions[idx], run.rigged.joint_positions, atol=1e-5 * height)
    err = np.abs(motion.world_positions()[:, idx] - reference.world_positions()).max() / height
    print(f"own GLB round trip: {motion.n_frames} frames, worst {err:.2e} of height")
    assert err < TOLERANCE


def test_long_clip_keys_in_float32_keep_their_rate():
    """120 fps keys over 23 s: float32 rounding of the times must not be taken for an irregular grid."""
    g = chain()
    times = (np.arange(2752) / 120.0).astype(np.float32)
    g.channel(1, "rotation", times, [quat_y(a) for a in np.linspace(0, 90, times.size)])
    motion = parse_gltf_motion(g.glb(), "long.glb")
    assert motion.n_frames == 2752 and motion.frame_time == pytest.approx(1 / 120, rel=1e-6)
