"""FBX motion input: the node-tree reader (binary, ASCII, damage), FBX written by Blender from
the CMU walk (same world joints as the BVH on every frame, same fitted joints through `rig`),
and the project's own FBX writer read back."""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import zlib
from pathlib import Path

import numpy as np
import pytest

from conftest import shared_path, validate_gltf
from lazyrig.cli.main import main
from lazyrig.errors import InputError
from lazyrig.formats.bvh import read_bvh
from lazyrig.formats.fbx_motion import evaluate_curve, _Curve
from lazyrig.formats.fbx_transform import fbx_rotation
from lazyrig.formats.fbx_read import parse_fbx_bytes, properties70, read_fbx_document, split_object_name
from lazyrig.formats.motion_io import read_motion
from lazyrig.pipeline.rig import rig_mesh
from lazyrig.rotations import quat_to_matrix
from lazyrig.sample import write_sample
from lazyrig.model.skeleton import Motion, Skeleton

WALK_FRAMES = 240  # frames of the CMU walk exported through Blender (enough for two steps; quick)
TOLERANCE = 1e-4  # of the skeleton's height, as issue 12 asks

BLENDER_SCRIPT = r'''
import sys
import bpy, builtins
src, out_fbx, out_glb = sys.argv[sys.argv.index("--") + 1:]
_open = builtins.open
builtins.open = lambda f, mode="r", *a, **k: _open(f, mode.replace("U", ""), *a, **k)  # 3.4's BVH importer opens "rU"
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.import_anim.bvh(filepath=src, update_scene_fps=False, update_scene_duration=True)
builtins.open = _open
arm = bpy.context.selected_objects[0]
# a small mesh skinned to every bone, so that both exporters write the rest pose (BindPose / skin)
bpy.ops.mesh.primitive_cube_add(size=1.0)
cube = bpy.context.active_object
for bone in arm.data.bones:
    cube.vertex_groups.new(name=bone.name).add(list(range(len(cube.data.vertices))), 1.0 / len(arm.data.bones), "REPLACE")
cube.modifiers.new("skin", "ARMATURE").object = arm
cube.parent = arm
bpy.ops.object.select_all(action="SELECT")
bpy.ops.export_scene.fbx(filepath=out_fbx, bake_anim=True, bake_anim_simplify_factor=0.0, add_leaf_bones=True,
                         bake_anim_use_nla_strips=False, bake_anim_use_all_actions=False)
# glTF has no bone tails: add the leaf bones the FBX exporter adds, so the BVH End Sites survive
bpy.context.view_layer.objects.active = arm
bpy.ops.object.mode_set(mode="EDIT")
for bone in [b for b in arm.data.edit_bones if not b.children]:
    leaf = arm.data.edit_bones.new(bone.name + "_end")
    leaf.head, leaf.tail, leaf.parent = bone.tail, bone.tail + (bone.tail - bone.head) * 0.25, bone
bpy.ops.object.mode_set(mode="OBJECT")
bpy.ops.object.select_all(action="SELECT")
bpy.ops.export_scene.gltf(filepath=out_glb, export_format="GLB", export_force_sampling=True)
'''


# ---------------------------------------------------------------- helpers shared with test_motion_gltf


def cut_bvh(src: Path, dst: Path, frames: int) -> Path:
    """The first `frames` frames of a BVH file (keeps the tests quick)."""
    head, rest = src.read_text().split("Frame Time:")
    lines = rest.splitlines()
    head = head.rsplit("Frames:", 1)[0] + f"Frames: {frames}\n"
    dst.write_text(head + "Frame Time:" + "\n".join(lines[:frames + 1]) + "\n")
    return dst


def blender_walk(tmp_path_factory) -> dict[str, Path]:
    """The CMU walk cut to WALK_FRAMES, and the FBX and GLB Blender writes from it (made once per run)."""
    src = shared_path("motions", "cmu_cgspeed_01_01.bvh")
    if shutil.which("blender") is None:
        pytest.skip("blender not installed")
    work = tmp_path_factory.getbasetemp() / "blender_walk"
    files = {"bvh": work / "walk.bvh", "fbx": work / "walk.fbx", "glb": work / "walk.glb"}
    if all(p.exists() for p in files.values()):
        return files
    work.mkdir(exist_ok=True)
    cut_bvh(src, files["bvh"], WALK_FRAMES)
    script = work / "export.py"
    script.write_text(BLENDER_SCRIPT)
    import numpy as _np  # Blender 3.4's glTF exporter needs numpy: lend it ours

    env = dict(os.environ, PYTHONPATH=str(Path(_np.__file__).resolve().parents[1]))
    run = subprocess.run(["blender", "-b", "--factory-startup", "--python-exit-code", "1", "--python", str(script),
                          "--", str(files["bvh"]), str(files["fbx"]), str(files["glb"])],
                         capture_output=True, text=True, timeout=600, env=env)
    assert run.returncode == 0, run.stdout[-2000:] + run.stderr[-2000:]
    return files


def _similarity(a: np.ndarray, b: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """Scale, rotation and translation with b ~ s R a + t (least squares, Umeyama)."""
    ma, mb = a.mean(0), b.mean(0)
    u, sv, vt = np.linalg.svd((b - mb).T @ (a - ma))
    d = np.diag([1.0, 1.0, np.sign(np.linalg.det(u @ vt))])
    r = u @ d @ vt
    s = float(np.trace(np.diag(sv) @ d) / ((a - ma) ** 2).sum())
    return s, r, mb - s * r @ ma


def joint_key(name: str) -> str:
    """BVH 'EndSite_X' and Blender's leaf bone 'X_end' name the same joint."""
    if name.startswith("EndSite_"):
        return name[len("EndSite_"):] + "#end"
    if name.endswith("_end"):
        return name[:-len("_end")] + "#end"
    return name


def assert_same_world_joints(reference: Motion, other: Motion, frames: int) -> float:
    """Every joint of `reference` is in `other` (by name) and moves the same on every frame, up to
    one similarity (units, axes, armature root) fitted on the rest pose; returns the worst error."""
    ref_names = [joint_key(n) for n in reference.skeleton.names]
    other_names = [joint_key(n) for n in other.skeleton.names]
    assert sorted(ref_names) == sorted(other_names)
    idx = [other_names.index(n) for n in ref_names]
    rest_ref = reference.skeleton.rest_positions
    s, r, t = _similarity(other.skeleton.rest_positions[idx], rest_ref)
    height = float(np.ptp(rest_ref, axis=0).max())
    assert other.n_frames >= frames and reference.n_frames >= frames
    a = reference.world_positions(slice(0, frames))
    b = s * np.einsum("ab,fjb->fja", r, other.world_positions(slice(0, frames))[:, idx]) + t
    err = float(np.abs(a - b).max() / height)
    print(f"world joints: {frames} frames x {len(idx)} joints, scale {s:.6g}, worst {err:.2e} of height")
    assert err < TOLERANCE
    return err


def rigged_reference(rigged) -> Motion:
    """Forward kinematics of a RiggedMesh's animation as a Motion (bind pose = identity rotations)."""
    sk = Skeleton(rigged.joint_names, rigged.joint_parents, rigged.bind_local_translations(),
                  np.zeros(rigged.n_joints, dtype=bool))
    return Motion(sk, rigged.frame_time, rigged.anim_translations[:, 0], quat_to_matrix(rigged.anim_rotations),
                  rigged.anim_translations)


def fitted_joints_match(mesh: Path, motions: dict[str, Path], tmp_path: Path) -> dict[str, Path]:
    """`lazyrig rig` with each motion; the fitted joints equal the BVH's to TOLERANCE of the mesh height."""
    runs, outputs = {}, {}
    for kind, motion in motions.items():
        out = tmp_path / f"rigged_{kind}.glb"
        report = tmp_path / f"rigged_{kind}.json"
        assert main(["rig", str(mesh), str(motion), "-o", str(out), "--report", str(report),
                     "--cache-dir", str(tmp_path / "cache")]) == 0
        runs[kind] = json.loads(report.read_text())
        outputs[kind] = out
    base = runs["bvh"]
    height = base["mesh"]["height"]
    ref = {joint_key(j["name"]): np.array(j["position"]) for j in base["joints"]}
    for kind, rep in runs.items():
        got = {joint_key(j["name"]): np.array(j["position"]) for j in rep["joints"]}
        assert sorted(got) == sorted(ref), kind
        err = max(float(np.abs(got[k] - ref[k]).max()) for k in ref) / height
        print(f"rig with {kind}: {len(ref)} fitted joints, worst {err:.2e} of the mesh height")
        assert err < TOLERANCE, kind
        assert rep["motion"]["format"] == {"bvh": "bvh", "fbx": "fbx", "glb": "gltf"}[kind]
    return outputs


@pytest.fixture(scope="module")
def walk(tmp_path_factory):
    return blender_walk(tmp_path_factory)


@pytest.fixture(scope="module")
def sample(tmp_path_factory):
    return write_sample(tmp_path_factory.mktemp("sample"))


# ---------------------------------------------------------------- node-tree reader


def _ascii(node, depth=0) -> list[str]:
    """ASCII FBX 7.4 text of a parsed tree (test helper: FBX SDK layout, arrays as *N { a: }."""
    out = []
    pad = "\t" * depth
    for c in node.children:
        if len(c.props) == 1 and isinstance(c.props[0], np.ndarray):
            a = c.props[0]
            body = ",".join(repr(float(x)) if a.dtype.kind == "f" else str(int(x)) for x in a)
            out += [f"{pad}{c.name}: *{a.size} {{", f"{pad}\ta: {body}", f"{pad}}}"]
            continue
        vals = []
        for v in c.props:
            if isinstance(v, str):
                name, cls = split_object_name(v)
                vals.append('"' + (f"{cls}::{name}" if "\x00\x01" in v else v).replace('"', "&quot;") + '"')
            elif isinstance(v, bytes):
                vals.append('"' + v.hex() + '"')
            else:
                vals.append(repr(v))
        line = f"{pad}{c.name}: " + ", ".join(vals)
        if c.children:
            out += [line + " {", *_ascii(c, depth + 1), pad + "}"]
        else:
            out.append(line)
    return out


def _same_tree(a, b) -> None:
    assert a.name == b.name and len(a.props) == len(b.props) and len(a.children) == len(b.children), a.name
    for p, q in zip(a.props, b.props):
        if isinstance(p, np.ndarray):
            np.testing.assert_allclose(p, q, rtol=1e-6)
        elif isinstance(p, str):
            assert split_object_name(p) == split_object_name(q)
        elif not isinstance(p, bytes):
            assert p == pytest.approx(q, rel=1e-6)
    for c, d in zip(a.children, b.children):
        _same_tree(c, d)


def test_binary_and_ascii_fbx_give_the_same_tree(walk, tmp_path):
    doc = read_fbx_document(walk["fbx"])
    assert doc.binary and doc.version >= 7000
    assert [c.name for c in doc.children][:2] == ["FBXHeaderExtension", "FileId"]
    models = doc.find("Objects").find_all("Model")
    assert {split_object_name(m.props[1])[0] for m in models} >= {"Hips", "LeftFoot", "Head_end"}
    hips = next(m for m in models if split_object_name(m.props[1])[0] == "Hips")
    assert hips.props[2] == "LimbNode" and len(properties70(hips)["Lcl Translation"]) == 3
    text = "; FBX 7.4.0 project file\n" + "\n".join(_ascii(doc)) + "\n"
    ascii_path = tmp_path / "walk_ascii.fbx"
    ascii_path.write_text(text)
    again = read_fbx_document(ascii_path)
    assert not again.binary and again.version == doc.version
    _same_tree(doc, again)
    a, b = read_motion(walk["fbx"]).motion, read_motion(ascii_path).motion
    np.testing.assert_allclose(b.world_positions(), a.world_positions(), atol=1e-9)


def _tiny_fbx(tmp_path) -> bytes:
    """The project's FBX writer's bytes for a rigged sample (small, valid)."""
    from lazyrig.formats.fbx_nodes import Node, encode_document, i32, string

    root = Node(b"FBXHeaderExtension")
    root.add(b"FBXVersion", i32(7400))
    objects = Node(b"Objects")
    objects.add(b"Model", string("x"))
    return encode_document([root, objects])


@pytest.mark.parametrize("damage, needle", [
    (lambda d: d[:40], "damaged binary FBX"),
    (lambda d: d[:23] + (6100).to_bytes(4, "little") + d[27:], "FBX version 6100 is not supported"),
    (lambda d: b"Kaydara FBX Binary  \x00\x1a", "not a binary FBX file"),
    (lambda d: d[:27] + (10 ** 9).to_bytes(4, "little") + d[31:], "outside its parent"),
    (lambda d: b"; FBX 7.4.0 project file\nObjects:  {\n\tModel: 1, \"Model::x\", \"LimbNode\" {\n", "not closed"),
    (lambda d: b"; FBX\nObjects:  {\n\tVertices: *3 {\n\t\ta: 1,2\n\t}\n}\n", "array says 3 values but holds 2"),
    (lambda d: b"hello world", "not an FBX file"),
])
def test_damaged_fbx_is_a_clean_input_error(tmp_path, damage, needle):
    data = damage(_tiny_fbx(tmp_path))
    with pytest.raises(InputError) as info:
        parse_fbx_bytes(data, "bad.fbx")
    assert needle in str(info.value) and str(info.value).startswith("bad.fbx")


def test_corrupt_compressed_array_names_the_byte(tmp_path):
    from lazyrig.formats.fbx_nodes import Node, encode_document, i32

    objects = Node(b"Objects")
    packed = zlib.compress(np.arange(100, dtype="<f8").tobytes())
    bad = packed[:10] + bytes(b ^ 0xFF for b in packed[10:20]) + packed[20:]
    objects.add(b"Vertices", (b"d", (100).to_bytes(4, "little") + (1).to_bytes(4, "little")
                              + len(bad).to_bytes(4, "little") + bad))
    root = Node(b"FBXHeaderExtension")
    root.add(b"FBXVersion", i32(7400))
    with pytest.raises(InputError, match="compressed array is corrupt|array says 100 values"):
        parse_fbx_bytes(encode_document([root, objects]), "z.fbx")


def test_fbx_without_a_skeleton_is_refused_by_name(tmp_path):
    path = tmp_path / "mesh_only.fbx"
    path.write_bytes(_tiny_fbx(tmp_path))
    with pytest.raises(InputError, match="no skeleton in this FBX file"):
        read_motion(path)


# ---------------------------------------------------------------- rotations and curves


@pytest.mark.parametrize("order", ["XYZ", "XZY", "YZX", "YXZ", "ZXY", "ZYX"])
def test_fbx_rotation_order_applies_the_first_axis_first(order):
    angles = np.array([20.0, -35.0, 50.0])
    from scipy.spatial.transform import Rotation

    # extrinsic (fixed-axis) rotations, the first axis applied first: FBX's eEuler<order>
    expected = Rotation.from_euler(order.lower(), [angles["XYZ".index(a)] for a in order], degrees=True).as_matrix()
    np.testing.assert_allclose(fbx_rotation(angles, order), expected, atol=1e-12)


def test_curve_interpolation_constant_linear_cubic():
    times = np.array([0.0, 1.0, 3.0])
    values = np.array([0.0, 10.0, 4.0])
    flags = np.array([0x2, 0x4, 0x8])  # constant after key 0, linear after key 1, (cubic: last key)
    curve = _Curve(times, values, flags, np.zeros(3), np.zeros(3))
    np.testing.assert_allclose(evaluate_curve(curve, np.array([-1.0, 0.5, 1.0, 2.0, 3.0, 9.0])),
                               [0.0, 0.0, 10.0, 7.0, 4.0, 4.0])
    cubic = _Curve(np.array([0.0, 2.0]), np.array([1.0, 3.0]), np.array([0x8, 0x8]), np.array([2.0, 0.0]),
                   np.array([-1.0, 0.0]))
    s = 0.25  # Hermite at t = 0.5: h00 v0 + h10 dt m0 + h01 v1 + h11 dt m1
    expected = ((2 * s**3 - 3 * s**2 + 1) * 1 + (s**3 - 2 * s**2 + s) * 2 * 2.0
                + (-2 * s**3 + 3 * s**2) * 3 + (s**3 - s**2) * 2 * -1.0)
    assert evaluate_curve(cubic, np.array([0.5]))[0] == pytest.approx(expected)


# ---------------------------------------------------------------- Blender's FBX and the project's own


@pytest.mark.consumer
@pytest.mark.shared
def test_blender_fbx_has_the_bvh_world_joints_on_every_frame(walk):
    bvh = read_bvh(walk["bvh"])
    loaded = read_motion(walk["fbx"])
    assert loaded.format == "fbx" and loaded.warnings == ()
    assert int(loaded.motion.skeleton.end_effector.sum()) == int(bvh.skeleton.end_effector.sum())
    assert loaded.motion.frame_time == pytest.approx(1 / 24)  # Blender's scene rate, one key per BVH frame
    assert_same_world_joints(bvh, loaded.motion, WALK_FRAMES)


@pytest.mark.consumer
@pytest.mark.shared
@pytest.mark.slow
def test_rig_with_blender_fbx_fits_the_same_joints_and_validates(walk, sample, tmp_path):
    outputs = fitted_joints_match(sample["mesh"], {"bvh": walk["bvh"], "fbx": walk["fbx"]}, tmp_path)
    reports = validate_gltf([outputs["fbx"]])
    assert not reports[0]["errors"] and not reports[0]["warnings"], reports[0]


def test_own_fbx_writer_round_trip(sample, tmp_path):
    run = rig_mesh(str(sample["mesh"]), str(sample["motion"]), outputs=[str(tmp_path / "out.fbx")],
                   cache_dir=str(tmp_path / "cache"))
    reference = rigged_reference(run.rigged)
    loaded = read_motion(tmp_path / "out.fbx")
    assert loaded.format == "fbx"
    motion = loaded.motion
    assert motion.n_frames == run.rigged.n_frames
    assert motion.frame_time == pytest.approx(run.rigged.frame_time, rel=1e-6)
    assert set(motion.skeleton.names) == set(reference.skeleton.names)
    idx = [motion.skeleton.names.index(n) for n in reference.skeleton.names]
    height = float(np.ptp(run.rigged.joint_positions, axis=0).max())
    np.testing.assert_allclose(motion.skeleton.rest_positions[idx], run.rigged.joint_positions, atol=1e-6 * height)
    err = np.abs(motion.world_positions()[:, idx] - reference.world_positions()).max() / height
    print(f"own FBX round trip: {motion.n_frames} frames, worst {err:.2e} of height")
    assert err < TOLERANCE


def _fbx_chain(pre_rotation, order_index: int, rotation_active: int, curve_deg) -> bytes:
    """Armature Null (scale 10) > Hips > Knee > Foot LimbNodes; Knee has PreRotation, RotationOrder
    and one Lcl Rotation key per axis at t = 0 and 1 s (30 fps)."""
    from lazyrig.formats.fbx_nodes import Node, array, encode_document, f64, i32, i64, object_name, p_node, prop, prop_vec, string

    header = Node(b"FBXHeaderExtension")
    header.add(b"FBXVersion", i32(7400))
    settings = Node(b"GlobalSettings")
    prop(p_node(settings), "TimeMode", "enum", "", "", i32(6))
    objects, conns = Node(b"Objects"), Node(b"Connections")
    arm = objects.add(b"Model", i64(10), object_name("Armature", "Model"), string("Null"))
    prop_vec(p_node(arm), "Lcl Scaling", "Lcl Scaling", (10, 10, 10))
    conns.add(b"C", string("OO"), i64(10), i64(0))
    for k, (name, t) in enumerate([("Hips", (0, 1, 0)), ("Knee", (0, -0.5, 0)), ("Foot", (0, -0.5, 0.2))]):
        m = objects.add(b"Model", i64(20 + k), object_name(name, "Model"), string("LimbNode"))
        p = p_node(m)
        prop_vec(p, "Lcl Translation", "Lcl Translation", t)
        if name == "Knee":
            prop(p, "RotationActive", "bool", "", "", i32(rotation_active))
            prop(p, "RotationOrder", "enum", "", "", i32(order_index))
            prop_vec(p, "PreRotation", "Vector3D", pre_rotation)
        conns.add(b"C", string("OO"), i64(20 + k), i64(10 if k == 0 else 19 + k))
    objects.add(b"AnimationStack", i64(40), object_name("Take", "AnimStack"), string(""))
    objects.add(b"AnimationLayer", i64(41), object_name("Base", "AnimLayer"), string(""))
    conns.add(b"C", string("OO"), i64(41), i64(40))
    objects.add(b"AnimationCurveNode", i64(50), object_name("R", "AnimCurveNode"), string(""))
    conns.add(b"C", string("OO"), i64(50), i64(41))
    conns.add(b"C", string("OP"), i64(50), i64(21), string("Lcl Rotation"))
    for axis in range(3):
        c = objects.add(b"AnimationCurve", i64(60 + axis), object_name("", "AnimCurve"), string(""))
        c.add(b"Default", f64(0))
        c.add(b"KeyTime", array(b"l", [0, 46186158000]))
        c.add(b"KeyValueFloat", array(b"f", [0.0, curve_deg[axis]]))
        conns.add(b"C", string("OP"), i64(60 + axis), i64(50), string("d|" + "XYZ"[axis]))
    return encode_document([header, settings, objects, conns])


@pytest.mark.parametrize("active", [1, 0])
def test_pre_rotation_rotation_order_and_armature_scale(tmp_path, active):
    from scipy.spatial.transform import Rotation

    pre, angles = (30.0, 0.0, 45.0), (10.0, 20.0, 60.0)
    path = tmp_path / "chain.fbx"
    path.write_bytes(_fbx_chain(pre, 4, active, angles))  # 4 = eEulerZXY
    motion = read_motion(path).motion
    assert motion.skeleton.names == ("Hips", "Knee", "Foot") and motion.n_frames == 31  # 1 s at 30 fps
    assert motion.frame_time == pytest.approx(1 / 30)
    hips = np.array([0.0, 10.0, 0.0])
    knee = hips + np.array([0.0, -5.0, 0.0])
    for frame, fraction in ((0, 0.0), (15, 0.5), (30, 1.0)):
        rot = Rotation.from_euler("zxy" if active else "xyz",
                                  [a * fraction for a in (np.array(angles)[[2, 0, 1]] if active else angles)],
                                  degrees=True)
        if active:
            rot = Rotation.from_euler("xyz", pre, degrees=True) * rot
        foot = knee + rot.apply([0.0, -5.0, 2.0])
        np.testing.assert_allclose(motion.world_positions()[frame], [hips, knee, foot], atol=1e-5)
