"""Structure of lazyrig's binary FBX 7.4 output, read back with an independent minimal reader
written here (record layout from the public format notes), plus atomicity and errors."""
from __future__ import annotations

import os
import struct
import zlib
from pathlib import Path

import numpy as np
import pytest

from lazyrig.errors import OutputError
from lazyrig.formats.fbx_convert import KTIME_PER_SECOND, euler_xyz_to_matrix, quats_to_euler_degrees
from lazyrig.formats.fbx_write import fbx_bytes, save_fbx
from lazyrig.rotations import quat_to_matrix
from lazyrig.model.rigged import RiggedMesh


# --------------------------------------------------------------------------- fixtures

def axis_angle_quat(axis, angle) -> np.ndarray:
    """(..., 4) x y z w quaternions for rotations by `angle` (array) about unit `axis`."""
    axis = np.asarray(axis, dtype=np.float64)
    axis = axis / np.linalg.norm(axis)
    angle = np.asarray(angle, dtype=np.float64)[..., None]
    return np.concatenate([np.sin(angle / 2) * axis, np.cos(angle / 2)], axis=-1)


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ax, ay, az, aw = np.moveaxis(a, -1, 0)
    bx, by, bz, bw = np.moveaxis(b, -1, 0)
    return np.stack([aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw,
                     aw * bw - ax * bx - ay * by - az * bz], axis=-1)


def tube_rig(positions: np.ndarray, parents: np.ndarray, names, rotations, translations,
             radius: float, rings: int = 6, sides: int = 12, frame_time: float = 1 / 30,
             up=(0.0, 1.0, 0.0), unit_scale_m: float = 1.0) -> RiggedMesh:
    """A tube around every bone (parent -> child), weighted between the two joints."""
    verts, faces, normals, sj, sw = [], [], [], [], []
    theta = np.linspace(0, 2 * np.pi, sides, endpoint=False)
    for j in range(1, len(parents)):
        p = parents[j]
        a, b = positions[p], positions[j]
        d = b - a
        length = np.linalg.norm(d)
        if length < 1e-9:
            continue
        d = d / length
        helper = np.array([1.0, 0, 0]) if abs(d[0]) < 0.9 else np.array([0, 0, 1.0])
        u = np.cross(d, helper)
        u /= np.linalg.norm(u)
        w = np.cross(d, u)
        t = np.linspace(0.05, 0.95, rings)
        ring_dirs = np.cos(theta)[:, None] * u + np.sin(theta)[:, None] * w  # (S, 3)
        base = len(np.concatenate(verts)) if verts else 0
        pts = a + t[:, None, None] * (b - a) + radius * ring_dirs[None]
        verts.append(pts.reshape(-1, 3))
        normals.append(np.broadcast_to(ring_dirs, (rings, sides, 3)).reshape(-1, 3))
        weight_child = np.clip((t - 0.5) * 1.5 + 0.5, 0.0, 1.0) ** 2
        jj = np.zeros((rings * sides, 4), np.uint16)
        ww = np.zeros((rings * sides, 4), np.float32)
        jj[:, 0], jj[:, 1] = p, j
        ww[:, 1] = np.repeat(weight_child, sides)
        ww[:, 0] = 1.0 - ww[:, 1]
        jj[ww[:, 1] == 0, 1] = 0
        sj.append(jj)
        sw.append(ww)
        r, s = np.meshgrid(np.arange(rings - 1), np.arange(sides), indexing="ij")
        v00 = base + r * sides + s
        v01 = base + r * sides + (s + 1) % sides
        v10 = v00 + sides
        v11 = v01 + sides
        faces.append(np.stack([np.stack([v00, v01, v11], -1), np.stack([v00, v11, v10], -1)], 2).reshape(-1, 3))
    return RiggedMesh(
        vertices=np.concatenate(verts), faces=np.concatenate(faces).astype(np.int64),
        normals=np.concatenate(normals), joint_names=tuple(names),
        joint_parents=np.asarray(parents, np.int64), joint_positions=np.asarray(positions, float),
        skin_joints=np.concatenate(sj), skin_weights=np.concatenate(sw), frame_time=frame_time,
        anim_rotations=rotations, anim_translations=translations, up_axis=up,
        unit_scale_m=unit_scale_m, name="tube")


def bind_locals(positions, parents) -> np.ndarray:
    local = positions.copy()
    local[1:] -= positions[parents[1:]]
    return local


def chain_rig(n_frames: int = 12) -> RiggedMesh:
    """A 5-joint vertical chain (1.6 units tall) that bends and whose root walks along +X."""
    parents = np.array([-1, 0, 1, 2, 3])
    positions = np.array([[0, 0.2, 0], [0, 0.6, 0], [0, 1.0, 0], [0, 1.4, 0], [0, 1.8, 0]], float)
    t = np.arange(n_frames) / max(n_frames - 1, 1)
    rot = np.zeros((n_frames, 5, 4))
    rot[..., 3] = 1
    for j, amp in ((1, 0.9), (2, 0.7), (3, -0.5)):
        rot[:, j] = quat_mul(axis_angle_quat((0, 0, 1), amp * np.sin(2 * np.pi * t)),
                             axis_angle_quat((1, 0, 0), 0.3 * amp * t))
    rot[:, 0] = axis_angle_quat((0, 1, 0), 2.5 * t)  # root turns > 90 degrees
    trans = np.broadcast_to(bind_locals(positions, parents), (n_frames, 5, 3)).copy()
    trans[:, 0, 0] += 0.8 * t
    names = ["root", "spine", "chest", "neck", "head"]
    return tube_rig(positions, parents, names, rot, trans, radius=0.12, frame_time=1 / 30)


def tree_rig(n_frames: int = 240, seed: int = 3) -> RiggedMesh:
    """34 joints (10-joint spine with four 6-joint limbs), ~5k vertices, random smooth motion,
    Z up, in centimetres (unit 0.01 m)."""
    rng = np.random.default_rng(seed)
    pos, parents, names = [[0, 0, 90.0]], [-1], ["hips"]
    for i in range(1, 10):
        pos.append([0, 0, 90.0 + 8 * i])
        parents.append(i - 1)
        names.append(f"spine{i}")
    for limb, (attach, direction) in enumerate(((0, (1, 0, -1)), (0, (-1, 0, -1)), (7, (1, 0, 0)), (7, (-1, 0, 0)))):
        prev = attach
        d = np.asarray(direction, float) / np.linalg.norm(direction)
        for k in range(6):
            pos.append(list(np.asarray(pos[prev]) + 9 * d + [0, 0.5 * k, 0]))
            parents.append(prev)
            names.append(f"limb{limb}_{k}")
            prev = len(pos) - 1
    pos = np.asarray(pos)
    parents = np.asarray(parents)
    j = len(parents)
    t = np.arange(n_frames) * (1 / 120)
    freqs = rng.uniform(0.3, 1.5, (j, 3))
    phases = rng.uniform(0, 2 * np.pi, (j, 3))
    amps = rng.uniform(0.2, 1.2, (j, 3))
    angles = amps * np.sin(2 * np.pi * freqs * t[:, None, None] + phases)  # (F, J, 3)
    rot = quat_mul(quat_mul(axis_angle_quat((0, 0, 1), angles[..., 2]), axis_angle_quat((0, 1, 0), angles[..., 1])),
                   axis_angle_quat((1, 0, 0), angles[..., 0]))
    trans = np.broadcast_to(bind_locals(pos, parents), (n_frames, j, 3)).copy()
    trans[:, 0] += np.stack([30 * np.sin(t), 20 * t, 3 * np.sin(5 * t)], -1)
    return tube_rig(pos, parents, names, rot, trans, radius=2.5, rings=8, sides=20, frame_time=1 / 120,
                    up=(0.0, 0.0, 1.0), unit_scale_m=0.01)


def world_matrices(rigged: RiggedMesh, frame: float) -> np.ndarray:
    """(J, 4, 4) joint world matrices at a (possibly fractional) frame: translations lerped,
    quaternions slerped (as glTF linear interpolation does)."""
    f0 = int(np.floor(frame))
    f1 = min(f0 + 1, rigged.n_frames - 1)
    a = frame - f0
    q0, q1 = rigged.anim_rotations[f0], rigged.anim_rotations[f1].copy()
    q1[(q0 * q1).sum(-1) < 0] *= -1
    dot = np.clip((q0 * q1).sum(-1), -1, 1)
    omega = np.arccos(dot)
    so = np.sin(omega)
    small = so < 1e-9
    w0 = np.where(small, 1 - a, np.sin((1 - a) * omega) / np.where(small, 1, so))
    w1 = np.where(small, a, np.sin(a * omega) / np.where(small, 1, so))
    q = w0[:, None] * q0 + w1[:, None] * q1
    tr = (1 - a) * rigged.anim_translations[f0] + a * rigged.anim_translations[f1]
    local = np.tile(np.eye(4), (rigged.n_joints, 1, 1))
    local[:, :3, :3] = quat_to_matrix(q)
    local[:, :3, 3] = tr
    world = np.empty_like(local)
    for j, p in enumerate(rigged.joint_parents):
        world[j] = local[j] if p < 0 else world[p] @ local[j]
    return world


def skinned_vertices(rigged: RiggedMesh, frame: float) -> np.ndarray:
    """Linear blend skinning: v' = sum_k w_k (world_jk @ inverse_bind_jk) v."""
    skin = world_matrices(rigged, frame) @ rigged.inverse_bind_matrices()
    hom = np.c_[rigged.vertices, np.ones(len(rigged.vertices))]
    per_influence = np.einsum("vkab,vb->vka", skin[rigged.skin_joints.astype(int)], hom)[..., :3]
    return (per_influence * rigged.skin_weights[..., None].astype(np.float64)).sum(1)


# --------------------------------------------------------------------------- reader

class Rec:
    def __init__(self, name, props, children):
        self.name, self.props, self.children = name, props, children

    def find(self, name):
        return [c for c in self.children if c.name == name]

    def one(self, name):
        found = self.find(name)
        assert len(found) == 1, (name, len(found))
        return found[0]

    def p70(self) -> dict:
        return {p.props[0]: p.props[4:] for p in self.one("Properties70").children}


SCALARS = {b"Y": "<h", b"C": "<?", b"I": "<i", b"F": "<f", b"D": "<d", b"L": "<q"}
ARRAYS = {b"f": "<f4", b"d": "<f8", b"l": "<i8", b"i": "<i4", b"b": "<u1"}


def read_fbx(data: bytes):
    """Minimal independent binary FBX (7.x, 32-bit) reader -> (version, top-level records).
    Checks every end offset, the nested-list null records and the footer."""
    assert data[:23] == b"Kaydara FBX Binary  \x00\x1a\x00"
    version = struct.unpack_from("<I", data, 23)[0]

    def read_record(pos):
        end, nprops, plen, nlen = struct.unpack_from("<3IB", data, pos)
        if end == 0:
            return None, pos + 13
        assert end <= len(data)
        name = data[pos + 13: pos + 13 + nlen].decode()
        cur = pos + 13 + nlen
        props_start = cur
        props = []
        for _ in range(nprops):
            code = data[cur:cur + 1]
            cur += 1
            if code in SCALARS:
                fmt = SCALARS[code]
                props.append(struct.unpack_from(fmt, data, cur)[0])
                cur += struct.calcsize(fmt)
            elif code in ARRAYS:
                n, enc, clen = struct.unpack_from("<3I", data, cur)
                cur += 12
                blob = data[cur:cur + clen]
                cur += clen
                if enc == 1:
                    blob = zlib.decompress(blob)
                arr = np.frombuffer(blob, ARRAYS[code])
                assert arr.size == n
                props.append(arr)
            elif code in (b"S", b"R"):
                n = struct.unpack_from("<I", data, cur)[0]
                cur += 4
                props.append(data[cur:cur + n] if code == b"R" else data[cur:cur + n].decode())
                cur += n
            else:
                raise AssertionError(f"unknown property type {code!r}")
        assert cur - props_start == plen
        children = []
        if cur < end:
            while cur < end - 13:
                child, cur = read_record(cur)
                assert child is not None
                children.append(child)
            assert data[cur:end] == b"\x00" * 13, name
            cur = end
        assert cur == end
        return Rec(name, props, children), end

    pos, top = 27, []
    while True:
        rec, pos = read_record(pos)
        if rec is None:
            break
        top.append(rec)
    footer = data[pos:]
    assert footer[:16] == bytes.fromhex("fabcab09d0c8d466b176fb831cf7267e")
    assert (len(data) - 140) % 16 == 0  # padding aligns the version field to 16 bytes
    assert footer[-16:] == bytes.fromhex("f85a8c6adef5d97eece90ce3758f290b")
    assert struct.unpack_from("<I", footer, len(footer) - 140)[0] == version
    assert footer[-136:-16] == b"\x00" * 120
    return version, top


def parse(rigged):
    version, top = read_fbx(fbx_bytes(rigged))
    return version, {r.name: r for r in top}


def objects_by_id(tree):
    return {r.props[0]: r for r in tree["Objects"].children}


def conns(tree):
    return [tuple(c.props) for c in tree["Connections"].children]


# --------------------------------------------------------------------------- tests

def test_layout_header_footer_and_global_settings():
    rig = tree_rig(n_frames=20)
    version, tree = parse(rig)
    assert version == 7400
    for name in ("FBXHeaderExtension", "FileId", "CreationTime", "GlobalSettings", "Documents",
                 "Definitions", "Objects", "Connections"):
        assert name in tree
    assert tree["FBXHeaderExtension"].one("FBXVersion").props == [7400]
    gs = tree["GlobalSettings"].p70()
    # Z up, right-handed: up Z+, coord X+, front = X x Z = -Y.
    assert gs["UpAxis"] == [2] and gs["UpAxisSign"] == [1]
    assert gs["CoordAxis"] == [0] and gs["CoordAxisSign"] == [1]
    assert gs["FrontAxis"] == [1] and gs["FrontAxisSign"] == [-1]
    assert gs["UnitScaleFactor"] == [pytest.approx(1.0)]  # centimetres
    assert gs["TimeMode"] == [1]  # 120 fps
    assert gs["TimeSpanStop"] == [round(19 / 120 * KTIME_PER_SECOND)]
    _, tree_y = parse(chain_rig())
    gs_y = tree_y["GlobalSettings"].p70()
    assert (gs_y["UpAxis"], gs_y["FrontAxis"], gs_y["FrontAxisSign"], gs_y["CoordAxis"]) == ([1], [2], [1], [0])
    assert gs_y["UnitScaleFactor"] == [pytest.approx(100.0)]
    assert gs_y["TimeMode"] == [6]  # 30 fps


def test_geometry_round_trips():
    rig = chain_rig()
    _, tree = parse(rig)
    geom = tree["Objects"].one("Geometry")
    assert geom.props[1] == "tube\x00\x01Geometry" and geom.props[2] == "Mesh"
    verts = geom.one("Vertices").props[0].reshape(-1, 3)
    np.testing.assert_array_equal(verts, rig.vertices)
    pvi = geom.one("PolygonVertexIndex").props[0].reshape(-1, 3)
    assert (pvi[:, :2] >= 0).all() and (pvi[:, 2] < 0).all()
    pvi = pvi.copy()
    pvi[:, 2] = ~pvi[:, 2]
    np.testing.assert_array_equal(pvi, rig.faces)
    normals = geom.one("LayerElementNormal")
    assert normals.one("MappingInformationType").props == ["ByPolygonVertex"]
    n = normals.one("Normals").props[0].reshape(-1, 3)
    np.testing.assert_allclose(n, rig.normals[rig.faces.ravel()])


def test_skeleton_skin_and_bind_pose():
    rig = tree_rig(n_frames=10)
    _, tree = parse(rig)
    objs = objects_by_id(tree)
    links = conns(tree)
    models = {r.props[1].split("\x00")[0]: r for r in tree["Objects"].find("Model")}
    limbs = [r for r in tree["Objects"].find("Model") if r.props[2] == "LimbNode"]
    assert len(limbs) == rig.n_joints
    ids = {name: models[name].props[0] for name in rig.joint_names}
    parent_of = {c[1]: c[2] for c in links if c[0] == "OO" and (c[2] == 0 or objs[c[2]].name != "Deformer")}
    for j, name in enumerate(rig.joint_names):
        p = rig.joint_parents[j]
        if p >= 0:
            assert parent_of[ids[name]] == ids[rig.joint_names[p]]
        else:
            armature = objs[parent_of[ids[name]]]
            assert armature.props[2] == "Null" and parent_of[armature.props[0]] == 0
        lt = models[name].p70()["Lcl Translation"]
        np.testing.assert_allclose(lt, rig.bind_local_translations()[j], atol=1e-12)
        attrs = [objs[c[1]] for c in links if c[0] == "OO" and c[2] == ids[name] and objs.get(c[1]) is not None
                 and objs[c[1]].name == "NodeAttribute"]
        assert len(attrs) == 1 and attrs[0].props[2] == "LimbNode"
    # Skin -> geometry; one cluster per joint, linked to its bone; weights reproduce the skin.
    geom_id = tree["Objects"].one("Geometry").props[0]
    skins = [r for r in tree["Objects"].find("Deformer") if r.props[2] == "Skin"]
    assert len(skins) == 1 and parent_of[skins[0].props[0]] == geom_id
    clusters = [r for r in tree["Objects"].find("Deformer") if r.props[2] == "Cluster"]
    assert len(clusters) == rig.n_joints
    dense = np.zeros((len(rig.vertices), rig.n_joints))
    for cl in clusters:
        assert ("OO", cl.props[0], skins[0].props[0]) in links
        bone = [c[1] for c in links if c[0] == "OO" and c[2] == cl.props[0]]
        assert len(bone) == 1
        j = rig.joint_names.index(objs[bone[0]].props[1].split("\x00")[0])
        link = cl.one("TransformLink").props[0].reshape(4, 4)
        np.testing.assert_allclose(link[3, :3], rig.joint_positions[j])
        np.testing.assert_allclose(cl.one("Transform").props[0].reshape(4, 4) @ link, np.eye(4), atol=1e-12)
        dense[cl.one("Indexes").props[0], j] += cl.one("Weights").props[0]
    expect = np.zeros_like(dense)
    np.add.at(expect, (np.repeat(np.arange(len(rig.vertices)), 4), rig.skin_joints.ravel().astype(int)),
              rig.skin_weights.ravel())
    np.testing.assert_allclose(dense, expect, atol=1e-7)
    # Bind pose: every joint + mesh + armature, matrices = bind world translations.
    pose = tree["Objects"].one("Pose")
    assert pose.props[2] == "BindPose"
    nodes = {pn.one("Node").props[0]: pn.one("Matrix").props[0].reshape(4, 4) for pn in pose.find("PoseNode")}
    assert pose.one("NbPoseNodes").props == [len(nodes)] and len(nodes) == rig.n_joints + 2
    for j, name in enumerate(rig.joint_names):
        np.testing.assert_allclose(nodes[ids[name]][3, :3], rig.joint_positions[j])


def test_animation_curves_reproduce_the_motion():
    rig = tree_rig(n_frames=300)
    _, tree = parse(rig)
    objs = objects_by_id(tree)
    links = conns(tree)
    models = {r.props[0]: r.props[1].split("\x00")[0] for r in tree["Objects"].find("Model")}
    stacks, layers = tree["Objects"].find("AnimationStack"), tree["Objects"].find("AnimationLayer")
    assert len(stacks) == 1 and len(layers) == 1
    assert ("OO", layers[0].props[0], stacks[0].props[0]) in links
    assert stacks[0].p70()["LocalStop"] == [round(299 / 120 * KTIME_PER_SECOND)]
    channels = {}
    for c in links:
        if c[0] == "OP" and objs.get(c[1]) is not None and objs[c[1]].name == "AnimationCurveNode":
            assert ("OO", c[1], layers[0].props[0]) in links
            channels[(models[c[2]], c[3])] = c[1]
    curves = {}
    for c in links:
        if c[0] == "OP" and objs.get(c[1]) is not None and objs[c[1]].name == "AnimationCurve":
            curves[(c[2], c[3])] = objs[c[1]]
    n_rot = sum(1 for k in channels if k[1] == "Lcl Rotation")
    assert n_rot == rig.n_joints
    assert {k[0] for k in channels if k[1] == "Lcl Translation"} == {"hips"}
    expected_times = np.round(np.arange(300) / 120 * KTIME_PER_SECOND).astype(np.int64)
    for j, name in enumerate(rig.joint_names):
        node = channels[(name, "Lcl Rotation")]
        assert objs[node].props[1] == "R\x00\x01AnimCurveNode"
        deg = np.stack([curves[(node, f"d|{a}")].one("KeyValueFloat").props[0] for a in "XYZ"], -1)
        for a in "XYZ":
            curve = curves[(node, f"d|{a}")]
            np.testing.assert_array_equal(curve.one("KeyTime").props[0], expected_times)
            assert curve.one("KeyAttrRefCount").props[0].tolist() == [300]
        # Continuous curves (no 360-degree jumps) that rebuild the quaternion rotation.
        assert np.abs(np.diff(deg, axis=0)).max() < 30
        m = euler_xyz_to_matrix(np.radians(deg.astype(np.float64)))
        np.testing.assert_allclose(m, quat_to_matrix(rig.anim_rotations[:, j]), atol=2e-5)
    node = channels[("hips", "Lcl Translation")]
    tr = np.stack([curves[(node, f"d|{a}")].one("KeyValueFloat").props[0] for a in "XYZ"], -1)
    np.testing.assert_allclose(tr, rig.anim_translations[:, 0], rtol=1e-6, atol=1e-4)


def test_euler_conversion_is_continuous_through_flips_and_gimbal_lock():
    f = 400
    t = np.linspace(0, 1, f)
    # Spin 3 full turns about Y (passes y = +-90 degrees) with a wobble about X, plus an exact lock.
    q = quat_mul(axis_angle_quat((0, 1, 0), 6 * np.pi * t), axis_angle_quat((1, 0, 0), 0.4 * np.sin(9 * t)))
    lock = axis_angle_quat((0, 1, 0), np.full(3, np.pi / 2))
    q = np.concatenate([q, lock])[:, None, :]
    deg = quats_to_euler_degrees(q)
    np.testing.assert_allclose(euler_xyz_to_matrix(np.radians(deg)), quat_to_matrix(q), atol=1e-9)
    step = np.abs(np.diff(deg[:f, 0], axis=0)).max()
    assert step < 25, step


def test_joint_names_are_made_unique():
    rig = chain_rig()
    clashing = RiggedMesh(**{**rig.__dict__, "joint_names": ("root", "spine", "spine", "tube", "")})
    _, tree = parse(clashing)
    names = [r.props[1].split("\x00")[0] for r in tree["Objects"].find("Model")]
    assert len(names) == len(set(names)) == 7
    assert {"tube", "tube_armature", "root", "spine", "spine_2", "tube_2", "joint4"} == set(names)


def test_same_input_gives_identical_bytes():
    rig = chain_rig()
    assert fbx_bytes(rig) == fbx_bytes(rig)


def test_large_arrays_are_compressed():
    rig = tree_rig(n_frames=240)
    data = fbx_bytes(rig)
    raw_bytes = rig.vertices.size * 8 + rig.faces.size * 4 * 4 + rig.n_joints * 3 * 240 * 12
    assert len(data) < raw_bytes
    _, tree = parse(rig)
    geom = tree["Objects"].one("Geometry")
    assert geom.one("Vertices").props[0].size == rig.vertices.size


def test_save_is_atomic_and_unwritable_path_is_clear(tmp_path, monkeypatch):
    rig = chain_rig()
    out = tmp_path / "a.fbx"
    save_fbx(rig, out)
    good = out.read_bytes()
    assert good == fbx_bytes(rig)
    # A failure while encoding leaves the previous file untouched and no temporary behind.
    import lazyrig.formats.fbx_write as mod

    def boom(_):
        raise OverflowError("simulated")
    monkeypatch.setattr(mod, "encode_document", boom)
    with pytest.raises(OutputError):
        save_fbx(rig, out)
    monkeypatch.undo()
    assert out.read_bytes() == good
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.fbx"]
    # Failure during the write itself: nothing half-written appears.
    import lazyrig.atomic as atomic_mod
    real_replace = os.replace

    def failing_replace(src, dst):
        raise OSError(28, "No space left on device")
    monkeypatch.setattr(atomic_mod.os, "replace", failing_replace)
    with pytest.raises(OutputError, match="No space"):
        save_fbx(rig, tmp_path / "b.fbx")
    monkeypatch.setattr(atomic_mod.os, "replace", real_replace)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.fbx"]
    with pytest.raises(OutputError, match="does not exist"):
        save_fbx(rig, tmp_path / "missing" / "x.fbx")
    with pytest.raises(OutputError):
        save_fbx(rig, tmp_path)  # a directory
    if os.geteuid() != 0:
        locked = tmp_path / "locked"
        locked.mkdir()
        locked.chmod(0o500)
        try:
            with pytest.raises(OutputError):
                save_fbx(rig, locked / "x.fbx")
        finally:
            locked.chmod(0o700)


def test_inconsistent_rig_is_an_output_error(tmp_path):
    rig = chain_rig()
    bad = RiggedMesh(**{**rig.__dict__, "skin_joints": rig.skin_joints[:-1]})
    with pytest.raises(OutputError, match="skin"):
        save_fbx(bad, tmp_path / "bad.fbx")
    nan_rot = rig.anim_rotations.copy()
    nan_rot[2, 1, 0] = np.nan
    with pytest.raises(OutputError, match="non-finite"):
        save_fbx(RiggedMesh(**{**rig.__dict__, "anim_rotations": nan_rot}), tmp_path / "nan.fbx")
    zero_rot = rig.anim_rotations.copy()
    zero_rot[0, 0] = 0
    with pytest.raises(OutputError, match="quaternion"):
        save_fbx(RiggedMesh(**{**rig.__dict__, "anim_rotations": zero_rot}), tmp_path / "zero.fbx")
    assert not any(tmp_path.iterdir())


def test_euler_conversion_of_random_rotations_is_exact():
    rng = np.random.default_rng(7)
    q = rng.normal(size=(500, 3, 4)) * rng.uniform(0.5, 2.0, size=(500, 3, 1))  # not unit length
    deg = quats_to_euler_degrees(q)
    np.testing.assert_allclose(euler_xyz_to_matrix(np.radians(deg)), quat_to_matrix(q), atol=1e-9)


def test_numpy_skinning_reference_is_sane():
    rig = chain_rig(n_frames=3)
    rest_rot = np.zeros_like(rig.anim_rotations)
    rest_rot[..., 3] = 1
    rest_tr = np.broadcast_to(rig.bind_local_translations(), rig.anim_translations.shape).copy()
    rest = RiggedMesh(**{**rig.__dict__, "anim_rotations": rest_rot, "anim_translations": rest_tr})
    np.testing.assert_allclose(skinned_vertices(rest, 1.5), rig.vertices, atol=1e-12)
    # Rigid root turn by 90 degrees about Y: every vertex turns about the root's vertical axis.
    turned_rot = rest_rot.copy()
    turned_rot[:, 0] = axis_angle_quat((0, 1, 0), np.pi / 2)
    turned = RiggedMesh(**{**rest.__dict__, "anim_rotations": turned_rot})
    v = rig.vertices - rig.joint_positions[0]
    expect = np.c_[v[:, 2], v[:, 1], -v[:, 0]] + rig.joint_positions[0]
    np.testing.assert_allclose(skinned_vertices(turned, 2.0), expect, atol=1e-12)


def test_single_pose_is_held_for_one_frame():
    rig = chain_rig(n_frames=5)
    one = RiggedMesh(**{**rig.__dict__, "anim_rotations": rig.anim_rotations[2:3],
                        "anim_translations": rig.anim_translations[2:3]})
    _, tree = parse(one)
    stack = tree["Objects"].one("AnimationStack")
    assert stack.p70()["LocalStop"] == [round(rig.frame_time * KTIME_PER_SECOND)]
    for curve in tree["Objects"].find("AnimationCurve"):
        values = curve.one("KeyValueFloat").props[0]
        assert values.size == 2 and values[0] == values[1]


@pytest.mark.parametrize("up", [(1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1), (0.1, 0.2, 0.97)])
def test_axis_system_is_right_handed_for_every_up(up):
    from lazyrig.formats.fbx_convert import axis_system
    (u, us), (f, fs), (c, cs) = axis_system(up)
    assert sorted((u, f, c)) == [0, 1, 2]
    assert u == int(np.argmax(np.abs(up))) and us == np.sign(up[u])
    e = np.eye(3)
    # FBX front (parity) axis = coord x up, as in the axis tables importers use.
    np.testing.assert_array_equal(np.cross(cs * e[c], us * e[u]), fs * e[f])
