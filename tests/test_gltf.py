"""glTF export: structure, exact skinning data, animation timeline, Khronos validator."""
from __future__ import annotations

import json

import numpy as np
import pygltflib as g
import pytest

from lazyrig.formats.gltf_write import build_gltf, gltf_bytes, save_gltf
from lazyrig.pipeline.rig import rig_mesh
from lazyrig.model.rigged import RiggedMesh
from lazyrig.rotations import quat_to_matrix
from lazyrig.sample import write_sample

from conftest import validate_gltf

COMPONENT = {g.FLOAT: np.float32, g.UNSIGNED_SHORT: np.uint16, g.UNSIGNED_INT: np.uint32, g.UNSIGNED_BYTE: np.uint8}
WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}


def accessor_array(doc: g.GLTF2, blob: bytes, index: int) -> np.ndarray:
    acc = doc.accessors[index]
    view = doc.bufferViews[acc.bufferView]
    start = (view.byteOffset or 0) + (acc.byteOffset or 0)
    dtype = COMPONENT[acc.componentType]
    n = acc.count * WIDTH[acc.type]
    data = np.frombuffer(blob, dtype=dtype, count=n, offset=start)
    return data.reshape(acc.count, WIDTH[acc.type]) if WIDTH[acc.type] > 1 else data


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    d = tmp_path_factory.mktemp("gltf")
    paths = write_sample(d / "sample", pose="A")
    result = rig_mesh(str(paths["mesh"]), str(paths["motion"]), outputs=[str(d / "out.glb"), str(d / "out.gltf")], cache_dir=str(d / "cache"))
    return result, d


def test_structure_matches_the_motion_skeleton(run):
    result, d = run
    rig = result.rigged
    doc = g.GLTF2.load(str(d / "out.glb"))
    blob = doc.binary_blob()
    names = [n.name for n in doc.nodes]
    assert names[: rig.n_joints] == list(result.loaded_motion.motion.skeleton.names)
    parent_of = {c: i for i, n in enumerate(doc.nodes) for c in (n.children or [])}
    for j in range(rig.n_joints):
        want = int(rig.joint_parents[j])
        assert parent_of.get(j, -1) == want
    mesh_node = [i for i, n in enumerate(doc.nodes) if n.mesh is not None]
    assert mesh_node == [rig.n_joints] and mesh_node[0] not in parent_of  # not a joint's child
    skin = doc.skins[0]
    assert skin.joints == list(range(rig.n_joints))
    assert doc.accessors[skin.inverseBindMatrices].type == "MAT4"
    ibm = accessor_array(doc, blob, skin.inverseBindMatrices).reshape(-1, 4, 4).transpose(0, 2, 1)
    assert np.allclose(ibm[:, :3, 3], -rig.joint_positions, atol=1e-4)
    prim = doc.meshes[0].primitives[0]
    pos_acc = doc.accessors[prim.attributes.POSITION]
    verts = accessor_array(doc, blob, prim.attributes.POSITION)
    assert np.allclose(pos_acc.min, verts.min(axis=0)) and np.allclose(pos_acc.max, verts.max(axis=0))
    assert np.allclose(verts, rig.vertices, atol=1e-5)
    assert doc.accessors[prim.attributes.JOINTS_0].componentType == g.UNSIGNED_SHORT
    w = accessor_array(doc, blob, prim.attributes.WEIGHTS_0)
    assert np.allclose(w.sum(axis=1), 1.0, atol=1e-6)
    normals = accessor_array(doc, blob, prim.attributes.NORMAL)
    assert np.allclose(np.linalg.norm(normals, axis=1), 1.0, atol=1e-5)
    for view in doc.bufferViews:
        assert view.byteOffset % 4 == 0


def test_animation_has_every_frame(run):
    result, d = run
    rig = result.rigged
    doc = g.GLTF2.load(str(d / "out.glb"))
    blob = doc.binary_blob()
    anim = doc.animations[0]
    rot_channels = [c for c in anim.channels if c.target.path == "rotation"]
    tr_channels = [c for c in anim.channels if c.target.path == "translation"]
    assert len(rot_channels) == rig.n_joints and [c.target.node for c in tr_channels] == [0]
    times = accessor_array(doc, blob, anim.samplers[0].input)
    assert len(times) == rig.n_frames
    assert np.allclose(times, np.arange(rig.n_frames) * rig.frame_time, atol=1e-6)
    inp = doc.accessors[anim.samplers[0].input]
    assert inp.min == [0.0] and inp.max[0] == pytest.approx((rig.n_frames - 1) * rig.frame_time, rel=1e-6)
    assert all(s.interpolation == "LINEAR" for s in anim.samplers)
    q = accessor_array(doc, blob, anim.samplers[rot_channels[3].sampler].output)
    assert np.allclose(q, rig.anim_rotations[:, rot_channels[3].target.node], atol=1e-6)


def _skin(doc: g.GLTF2, blob: bytes, frame: int) -> np.ndarray:
    """Linear blend skinning of the exported mesh at one keyframe, from the GLB data alone."""
    anim = doc.animations[0]
    n = len(doc.skins[0].joints)
    local_r = np.zeros((n, 4))
    local_t = np.array([doc.nodes[j].translation for j in range(n)], dtype=np.float64)
    for c in anim.channels:
        out = accessor_array(doc, blob, anim.samplers[c.sampler].output)[frame]
        if c.target.path == "rotation":
            local_r[c.target.node] = out
        else:
            local_t[c.target.node] = out
    parent = {c: i for i, nd in enumerate(doc.nodes[:n]) for c in (nd.children or [])}
    world = np.zeros((n, 4, 4))
    for j in range(n):
        m = np.eye(4)
        m[:3, :3] = quat_to_matrix(local_r[j])
        m[:3, 3] = local_t[j]
        world[j] = world[parent[j]] @ m if j in parent else m
    ibm = accessor_array(doc, blob, doc.skins[0].inverseBindMatrices).reshape(-1, 4, 4).transpose(0, 2, 1)
    prim = doc.meshes[0].primitives[0]
    v = accessor_array(doc, blob, prim.attributes.POSITION).astype(np.float64)
    jj = accessor_array(doc, blob, prim.attributes.JOINTS_0).astype(np.int64)
    ww = accessor_array(doc, blob, prim.attributes.WEIGHTS_0).astype(np.float64)
    skinm = np.einsum("vk,vkab->vab", ww, (world @ ibm)[jj])
    return np.einsum("vab,vb->va", skinm[:, :3, :3], v) + skinm[:, :3, 3]


def test_identity_rotations_give_the_bind_pose(run):
    result, _ = run
    rig = result.rigged
    ident = np.zeros_like(rig.anim_rotations[:2])
    ident[..., 3] = 1.0
    trans = np.broadcast_to(rig.bind_local_translations(), (2,) + rig.anim_translations.shape[1:]).copy()
    still = RiggedMesh(**{**rig.__dict__, "anim_rotations": ident, "anim_translations": trans})
    doc = build_gltf(still)
    assert np.allclose(_skin(doc, doc.binary_blob(), 1), rig.vertices, atol=1e-4)


def test_the_walk_moves_feet_alternately(run):
    """Skinned from the GLB: the lowest vertices of the two feet swap which is in front."""
    result, d = run
    doc = g.GLTF2.load(str(d / "out.glb"))
    blob = doc.binary_blob()
    prepared = result.prepared
    work = prepared.frame.to_working(result.rigged.vertices)  # the exported vertices, input frame
    feet = work[:, 1] < 0.04
    left, right = feet & (work[:, 0] > 0), feet & (work[:, 0] < 0)
    front = np.array([0.0, 0.0, 1.0])  # the GLB is in glTF's frame: the body faces +Z
    gaps = []
    for f in range(0, result.rigged.n_frames, 5):
        s = _skin(doc, blob, f)
        gaps.append(float((s[left] @ front).mean() - (s[right] @ front).mean()))
    gaps = np.array(gaps)
    assert gaps.max() > 0.05 * prepared.height and gaps.min() < -0.05 * prepared.height


def test_gltf_text_variant_embeds_its_buffer(run):
    _, d = run
    doc = json.loads((d / "out.gltf").read_text())
    assert doc["buffers"][0]["uri"].startswith("data:application/octet-stream;base64,")
    assert doc["asset"]["version"] == "2.0"


def test_validator_reports_nothing(run):
    _, d = run
    reports = validate_gltf([d / "out.glb", d / "out.gltf"], timeout=900)
    for r in reports:
        assert r["errors"] == 0 and r["warnings"] == 0, r


def test_single_frame_motion_exports_a_valid_clip(run, tmp_path):
    result, _ = run
    rig = result.rigged
    one = RiggedMesh(**{**rig.__dict__, "anim_rotations": rig.anim_rotations[:1], "anim_translations": rig.anim_translations[:1]})
    save_gltf(one, str(tmp_path / "one.glb"))
    doc = g.GLTF2.load(str(tmp_path / "one.glb"))
    assert doc.accessors[doc.animations[0].samplers[0].input].count == 2
    assert validate_gltf([tmp_path / "one.glb"])[0]["errors"] == 0
    assert gltf_bytes(one)[:4] == b"glTF"


@pytest.mark.parametrize("up, unit", [((0.0, 0.0, 1.0), 0.01), ((1.0, 0.0, 0.0), 1.0), ((0.0, -1.0, 0.0), 0.0254)])
def test_rotations_turned_block_by_block_are_the_frame_turns(run, up, unit):
    """The writer turns each block of joints' rotations into glTF's frame as it writes them: the
    channels are those of the rotations turned all at once (to_gltf_frame), bit for bit, as
    float32 normalised in float32; within 1.2e-7 of normalising in float64 and rounding."""
    from lazyrig.formats.gltf_write import to_gltf_frame

    result, _ = run
    rig = RiggedMesh(**{**result.rigged.__dict__, "up_axis": up, "unit_scale_m": unit})
    doc = build_gltf(rig)
    blob = doc.binary_blob()
    turned = np.asarray(to_gltf_frame(rig).anim_rotations, dtype=np.float64)
    unit_q = turned.astype(np.float32)
    sq = unit_q * unit_q
    unit_q /= np.sqrt(((sq[..., 0] + sq[..., 1]) + sq[..., 2]) + sq[..., 3])[..., None]
    rounded = (turned / np.linalg.norm(turned, axis=-1, keepdims=True)).astype(np.float32)
    for channel in doc.animations[0].channels:
        if channel.target.path == "rotation":
            got = accessor_array(doc, blob, doc.animations[0].samplers[channel.sampler].output)
            assert np.array_equal(got, unit_q[:, channel.target.node])
            assert np.abs(got - rounded[:, channel.target.node]).max() <= 1.2e-7
    assert not np.array_equal(turned, rig.anim_rotations)  # the frame does turn them


def test_unit_quats_are_each_quaternion_normalised_in_float32_and_accessor_bounds_per_column():
    """_unit_quats (blocks normalised component-major) gives, per joint and frame, the float32
    quaternion divided by the float32 sqrt of ((x x + y y) + z z) + w w, turned first when asked;
    an accessor's min / max are its columns' (NaN-free data), whatever the joint count vs JOINT_BLOCK."""
    import numpy as np

    from lazyrig.formats import gltf_write as gw

    rng = np.random.default_rng(17)
    for joints in (1, gw.JOINT_BLOCK, gw.JOINT_BLOCK + 3):
        rot = rng.normal(size=(23, joints, 4))
        for turn in (None, np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])):
            q = rot if turn is None else gw._turned(rot, turn)
            q32 = q.transpose(1, 0, 2).astype(np.float32)
            sq = q32 * q32
            expected = q32 / np.sqrt(((sq[..., 0] + sq[..., 1]) + sq[..., 2]) + sq[..., 3])[..., None]
            assert np.array_equal(gw._unit_quats(rot, turn).view(np.uint32), expected.view(np.uint32))
    b = gw._Builder()
    pts = rng.normal(size=(50, 3)).astype(np.float32)
    acc = b.accessors[b.add(pts, 5126, "VEC3", minmax=True)]
    assert acc["min"] == [float(x) for x in pts.min(axis=0)] and acc["max"] == [float(x) for x in pts.max(axis=0)]
