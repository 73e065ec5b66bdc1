"""Binary FBX 7.4 writer for a RiggedMesh (numpy + zlib; no Autodesk SDK, no Blender).

Layout written (one file, version 7400, 32-bit record headers):
header, FBXHeaderExtension, FileId/CreationTime/Creator, GlobalSettings (axes and unit scale
of the input), Documents, References, Definitions, Objects (mesh Model + Geometry, an armature
Null, one LimbNode Model + NodeAttribute per joint, Skin Deformer with one Cluster per joint,
BindPose, per clip an AnimationStack/Layer/CurveNodes/Curves), Connections, Takes (one Take
per clip), footer. A bind-pose-only rig has no stack and no take.
Positions stay in the input's own coordinates and units; GlobalSettings says what they are.
The user's surface goes with the mesh: a UV layer ("UVMap", by polygon vertex, indexed), vertex
colours, a material layer (by polygon) and one Phong Material per material, its base-colour
texture a Texture + Video with the image bytes embedded (Content) and its file name beside.
"""
from __future__ import annotations

import os
import struct
import zlib
from dataclasses import dataclass, field

import numpy as np

from lazyrig.atomic import write_bytes_atomic
from lazyrig.errors import LazyrigError, OutputError
from lazyrig.model.rigged import RiggedMesh
from lazyrig.rotations import quat_to_matrix

FBX_VERSION = 7400
KTIME_PER_SECOND = 46186158000
HEADER_MAGIC = b"Kaydara FBX Binary  \x00\x1a\x00"
SENTINEL = b"\x00" * 13
# FBX readers pair a fixed CreationTime with a fixed FileId (and footer id); files written at a
# fixed time are also byte-reproducible, which keeps outputs deterministic.
CREATION_TIME = b"1970-01-01 10:00:00:000"
FILE_ID = bytes.fromhex("28b32aebb624ccc2bfc8b02aa92bfcf1")
FOOTER_ID = bytes.fromhex("fabcab09d0c8d466b176fb831cf7267e")
FOOTER_MAGIC = bytes.fromhex("f85a8c6adef5d97eece90ce3758f290b")
COMPRESS_ABOVE_BYTES = 128
# Nodes that always carry a nested-list terminator even when empty (the SDK expects it).
ALWAYS_NESTED = {b"AnimationStack", b"AnimationLayer"}
# GlobalSettings TimeMode enum values for common frame rates (FBX SDK FbxTime::EMode).
TIME_MODES = ((120.0, 1), (100.0, 2), (60.0, 3), (50.0, 4), (48.0, 5), (30.0, 6), (25.0, 10),
              (24.0, 11), (96.0, 15), (72.0, 16))
TIME_MODE_CUSTOM = 14
KEY_FLAGS_LINEAR = 0x00000004 | 0x00000100  # linear interpolation, auto tangent
KEY_DATA_FLOAT = (0.0, 0.0, 9.419963346924634e-30, 0.0)  # default weights/velocities


# --------------------------------------------------------------------------- records

@dataclass
class Node:
    """One FBX node record: a name, typed properties and nested nodes."""

    name: bytes
    props: list[tuple[bytes, bytes]] = field(default_factory=list)
    children: list["Node"] = field(default_factory=list)

    def add(self, name: bytes, *props: tuple[bytes, bytes]) -> "Node":
        """Append and return a child node."""
        child = Node(name, list(props))
        self.children.append(child)
        return child


def i32(v: int) -> tuple[bytes, bytes]:
    """int32 property ('I')."""
    return b"I", struct.pack("<i", int(v))


def i64(v: int) -> tuple[bytes, bytes]:
    """int64 property ('L'): object ids and KTime values."""
    return b"L", struct.pack("<q", int(v))


def f64(v: float) -> tuple[bytes, bytes]:
    """float64 property ('D')."""
    return b"D", struct.pack("<d", float(v))


def boolean(v: bool) -> tuple[bytes, bytes]:
    """bool property ('C', one byte)."""
    return b"C", b"\x01" if v else b"\x00"


def string(v: str | bytes) -> tuple[bytes, bytes]:
    """String property ('S': uint32 length + UTF-8 bytes, no terminator)."""
    data = v.encode("utf-8") if isinstance(v, str) else v
    return b"S", struct.pack("<I", len(data)) + data


def raw(v: bytes) -> tuple[bytes, bytes]:
    """Raw bytes property ('R')."""
    return b"R", struct.pack("<I", len(v)) + v


_ARRAY_TYPES = {b"d": "<f8", b"f": "<f4", b"i": "<i4", b"l": "<i8"}


def array(code: bytes, values) -> tuple[bytes, bytes]:
    """Typed array property; zlib-compressed (encoding 1) when larger than 128 bytes."""
    flat = np.ascontiguousarray(np.asarray(values).ravel(), dtype=_ARRAY_TYPES[code])
    data = flat.tobytes()
    encoding = 0
    if len(data) > COMPRESS_ABOVE_BYTES:
        data, encoding = zlib.compress(data, 6), 1
    return code, struct.pack("<3I", flat.size, encoding, len(data)) + data


def object_name(name: str, cls: str) -> tuple[bytes, bytes]:
    """Binary FBX spelling of "Class::Name": name, 0x00 0x01, class."""
    return string(name.encode("utf-8") + b"\x00\x01" + cls.encode("ascii"))


def encode_node(node: Node, offset: int) -> bytes:
    """Serialise one node starting at absolute file `offset` (end offsets are absolute)."""
    props = b"".join(code + payload for code, payload in node.props)
    head_len = 13 + len(node.name) + len(props)
    parts = []
    pos = offset + head_len
    for child in node.children:
        blob = encode_node(child, pos)
        parts.append(blob)
        pos += len(blob)
    if node.children or not node.props or node.name in ALWAYS_NESTED:
        parts.append(SENTINEL)
        pos += len(SENTINEL)
    if pos > 0xFFFFFFFF:
        raise OverflowError("FBX 7.4 file larger than 4 GiB")
    header = struct.pack("<3IB", pos, len(node.props), len(props), len(node.name))
    return header + node.name + props + b"".join(parts)


def encode_document(top_level: list[Node], version: int = FBX_VERSION) -> bytes:
    """Whole file: magic header, top-level nodes, terminating null record and footer."""
    out = bytearray(HEADER_MAGIC + struct.pack("<I", version))
    for node in top_level:
        out += encode_node(node, len(out))
    out += SENTINEL
    out += FOOTER_ID + b"\x00" * 4
    pad = (16 - len(out) % 16) % 16 or 16
    out += b"\x00" * pad
    out += struct.pack("<I", version) + b"\x00" * 120 + FOOTER_MAGIC
    return bytes(out)


# --------------------------------------------------------------------------- properties

def p_node(parent: Node) -> Node:
    """A Properties70 block under `parent`."""
    return parent.add(b"Properties70")


def prop(p70: Node, name: str, ptype: str, label: str, flags: str, *values) -> None:
    """One Properties70 'P' record: name, type, label, flags, then the typed values."""
    p70.add(b"P", string(name), string(ptype), string(label), string(flags), *values)


def prop_vec(p70: Node, name: str, ptype: str, vec, flags: str = "A") -> None:
    """A three-double 'P' record (vectors, colours, Lcl transforms)."""
    prop(p70, name, ptype, "", flags, *(f64(v) for v in vec))


# --------------------------------------------------------------------------- maths

def euler_xyz_to_matrix(angles_rad: np.ndarray) -> np.ndarray:
    """(..., 3) FBX eEulerXYZ angles -> matrices Rz @ Ry @ Rx (X applied first)."""
    cx, cy, cz = np.moveaxis(np.cos(angles_rad), -1, 0)
    sx, sy, sz = np.moveaxis(np.sin(angles_rad), -1, 0)
    m = np.empty(np.shape(angles_rad)[:-1] + (3, 3))
    m[..., 0, 0] = cz * cy
    m[..., 0, 1] = cz * sy * sx - sz * cx
    m[..., 0, 2] = cz * sy * cx + sz * sx
    m[..., 1, 0] = sz * cy
    m[..., 1, 1] = sz * sy * sx + cz * cx
    m[..., 1, 2] = sz * sy * cx - cz * sx
    m[..., 2, 0] = -sy
    m[..., 2, 1] = cy * sx
    m[..., 2, 2] = cy * cx
    return m


def _wrap_near(angles: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """Add multiples of 2 pi to each angle so it lies within pi of `reference`."""
    return angles + 2 * np.pi * np.round((reference - angles) / (2 * np.pi))


def matrices_to_euler_xyz(m: np.ndarray) -> np.ndarray:
    """(F, J, 3, 3) rotation matrices -> (F, J, 3) continuous eEulerXYZ angles in radians.

    Each frame takes, of the two equivalent Euler triples (and their 2 pi shifts), the one
    nearest the previous frame's, so curves never jump by a full turn; at gimbal lock the X
    angle is held at the previous frame's value."""
    cy = np.hypot(m[..., 0, 0], m[..., 1, 0])
    locked = cy < 1e-9
    y = np.arctan2(-m[..., 2, 0], cy)
    x = np.where(locked, np.arctan2(-m[..., 1, 2], m[..., 1, 1]), np.arctan2(m[..., 2, 1], m[..., 2, 2]))
    z = np.where(locked, 0.0, np.arctan2(m[..., 1, 0], m[..., 0, 0]))
    first = np.stack([x, y, z], axis=-1)
    second = np.stack([x + np.pi, np.pi - y, z + np.pi], axis=-1)
    out = np.empty_like(first)
    prev = first[0]
    lock_sign = np.sign(-m[..., 2, 0])  # +1: depends on x - z, -1: on x + z
    for f in range(first.shape[0]):
        a = _wrap_near(first[f], prev)
        b = _wrap_near(second[f], prev)
        pick_b = ((b - prev) ** 2).sum(-1) < ((a - prev) ** 2).sum(-1)
        best = np.where(pick_b[:, None], b, a)
        lk = locked[f]
        if lk.any():
            # Only x - z (y = +90) or x + z (y = -90) is fixed: keep x, move z to match.
            x0 = first[f, lk, 0]
            xp = prev[lk, 0] if f else x0
            s = lock_sign[f, lk]
            best[lk, 0] = xp
            best[lk, 1] = first[f, lk, 1]
            best[lk, 2] = np.where(s > 0, xp - x0, x0 - xp)
            best[lk] = _wrap_near(best[lk], prev[lk])
        out[f] = best
        prev = best
    return out


def quats_to_euler_degrees(quats: np.ndarray) -> np.ndarray:
    """(F, J, 4) x y z w quaternions -> (F, J, 3) continuous eEulerXYZ degrees."""
    return np.degrees(matrices_to_euler_xyz(quat_to_matrix(quats)))


def axis_system(up_axis) -> tuple[tuple[int, int], tuple[int, int], tuple[int, int]]:
    """(up, front, coord) as (axis index, sign) pairs, right-handed, for the input's up."""
    up = np.asarray(up_axis, dtype=np.float64)
    u = int(np.argmax(np.abs(up)))
    us = 1 if up[u] >= 0 else -1
    c = 2 if u == 0 else 0
    front = np.cross(np.eye(3)[c], us * np.eye(3)[u])
    fi = int(np.argmax(np.abs(front)))
    return (u, us), (fi, int(np.sign(front[fi]))), (c, 1)


def time_mode(fps: float) -> int:
    """GlobalSettings TimeMode for a frame rate (custom when it is no standard rate)."""
    for rate, mode in TIME_MODES:
        if abs(fps - rate) <= 1e-3 * rate:
            return mode
    return TIME_MODE_CUSTOM


def nominal_rate(fps: float) -> float:
    """The standard rate `fps` rounds to (0.0333333 s frames are 30 fps), else `fps`: keys
    then fall exactly on the readers' frame grid instead of drifting off it."""
    for rate, _ in TIME_MODES:
        if abs(fps - rate) <= 1e-3 * rate:
            return rate
    return fps


def translation_matrix(p) -> np.ndarray:
    """4x4 FBX matrix (16 doubles, column-major, translation in elements 12..14)."""
    m = np.eye(4)
    m[3, :3] = p
    return m.ravel()


def cluster_members(rigged: RiggedMesh) -> list[tuple[np.ndarray, np.ndarray]]:
    """Per joint: (vertex indices, weights) of every vertex it influences (weight > 0)."""
    joints = np.asarray(rigged.skin_joints, dtype=np.int64)
    weights = np.asarray(rigged.skin_weights, dtype=np.float64)
    v_idx = np.repeat(np.arange(joints.shape[0]), joints.shape[1])
    j_flat, w_flat = joints.ravel(), weights.ravel()
    keep = w_flat > 0
    v_idx, j_flat, w_flat = v_idx[keep], j_flat[keep], w_flat[keep]
    # Merge duplicate (vertex, joint) slots, then group by joint.
    key = j_flat * joints.shape[0] + v_idx
    uniq, inverse = np.unique(key, return_inverse=True)
    w_sum = np.bincount(inverse, weights=w_flat)
    j_u, v_u = uniq // joints.shape[0], uniq % joints.shape[0]
    bounds = np.searchsorted(j_u, np.arange(rigged.n_joints + 1))
    return [(v_u[a:b], w_sum[a:b]) for a, b in zip(bounds[:-1], bounds[1:])]


# --------------------------------------------------------------------------- document

def _check(rigged: RiggedMesh) -> None:
    v, t, j, f = len(rigged.vertices), len(rigged.faces), rigged.n_joints, rigged.n_frames
    problems = []
    if rigged.vertices.shape != (v, 3) or rigged.normals.shape != (v, 3):
        problems.append("vertices/normals must be (V, 3)")
    if rigged.faces.shape != (t, 3) or (t and (rigged.faces.min() < 0 or rigged.faces.max() >= v)):
        problems.append("faces must be (T, 3) indices into the vertices")
    if j == 0 or rigged.joint_parents.shape != (j,) or rigged.joint_positions.shape != (j, 3):
        problems.append("joint names/parents/positions disagree")
    elif rigged.joint_parents[0] != -1 or np.any(rigged.joint_parents[1:] >= np.arange(1, j)) \
            or np.any(rigged.joint_parents[1:] < 0):
        problems.append("joint parents must be topologically ordered with one root first")
    if rigged.skin_joints.shape != (v, 4) or rigged.skin_weights.shape != (v, 4):
        problems.append("skin must be (V, 4)")
    elif v and rigged.skin_joints.max() >= j:
        problems.append("skin joint index out of range")
    if f < 1 or rigged.anim_rotations.shape != (f, j, 4) or rigged.anim_translations.shape != (f, j, 3):
        problems.append("animation must be (F, J, 4) rotations and (F, J, 3) translations")
    if not rigged.frame_time > 0:
        problems.append("frame_time must be positive")
    if not (np.isfinite(rigged.unit_scale_m) and rigged.unit_scale_m > 0):
        problems.append("unit_scale_m must be a positive number of metres")
    for clip in rigged.clips or ():
        cf = clip.n_frames
        if cf < 1 or clip.rotations.shape != (cf, j, 4) or clip.translations.shape != (cf, j, 3):
            problems.append(f"clip {clip.name!r} must be (F, J, 4) rotations and (F, J, 3) translations")
        elif not clip.frame_time > 0:
            problems.append(f"clip {clip.name!r}: frame_time must be positive")
        elif not (np.isfinite(clip.rotations).all() and np.isfinite(clip.translations).all()):
            problems.append(f"non-finite values in clip {clip.name!r}")
    if rigged.uvs is not None and np.shape(rigged.uvs) != (v, 2):
        problems.append("uvs must be (V, 2)")
    if rigged.colors is not None and np.shape(rigged.colors) != (v, 4):
        problems.append("colors must be (V, 4)")
    if rigged.face_materials is not None and np.shape(rigged.face_materials) != (t,):
        problems.append("face_materials must be (T,)")
    if not problems:
        arrays = (rigged.vertices, rigged.normals, rigged.joint_positions, rigged.skin_weights,
                  rigged.anim_rotations, rigged.anim_translations)
        if not all(np.isfinite(np.asarray(a, dtype=np.float64)).all() for a in arrays):
            problems.append("non-finite values in the rig")
        elif (np.linalg.norm(rigged.anim_rotations, axis=-1) < 1e-12).any():
            problems.append("zero-length rotation quaternion")
    if problems:
        raise ValueError("; ".join(problems))


def unique_names(joint_names, reserved=()) -> list[str]:
    """Joint names made unique and non-empty (readers bind animation by name): repeats and
    clashes with `reserved` get a numeric suffix, empty names become joint<index>."""
    taken = set(reserved)
    out = []
    for j, name in enumerate(joint_names):
        base = str(name).strip() or f"joint{j}"
        candidate, k = base, 1
        while candidate in taken:
            k += 1
            candidate = f"{base}_{k}"
        taken.add(candidate)
        out.append(candidate)
    return out


@dataclass(frozen=True, eq=False)
class _ClipKeys:
    """One clip as FBX keys: rotations and translations per frame, key times in KTime."""

    name: str
    fps: float
    ktimes: np.ndarray  # (F,) int64
    rotations: np.ndarray  # (F, J, 4)
    translations: np.ndarray  # (F, J, 3)

    @property
    def stop(self) -> int:
        return int(self.ktimes[-1])


def _clip_keys(clip) -> _ClipKeys:
    """A clip's keys; a single pose is held for one frame (readers want a non-empty time span)."""
    rotations = np.asarray(clip.rotations, dtype=np.float64)
    translations = np.asarray(clip.translations, dtype=np.float64)
    if rotations.shape[0] == 1:
        rotations, translations = np.repeat(rotations, 2, 0), np.repeat(translations, 2, 0)
    fps = nominal_rate(1.0 / clip.frame_time)
    ktimes = np.round(np.arange(rotations.shape[0]) * (KTIME_PER_SECOND / fps)).astype(np.int64)
    return _ClipKeys(str(clip.name), fps, ktimes, rotations, translations)


class _Ids:
    """Deterministic, unique, positive int64 object ids."""

    def __init__(self) -> None:
        self.next = 1_000_000

    def __call__(self) -> int:
        self.next += 1
        return self.next


def _surface_layers(geom: Node, rigged: RiggedMesh) -> list[str]:
    """UV, vertex-colour and material layer elements of the Geometry; returns their types."""
    corners = np.asarray(rigged.faces, dtype=np.int64).ravel()
    kinds = []
    if rigged.uvs is not None:
        uv = geom.add(b"LayerElementUV", i32(0))
        uv.add(b"Version", i32(101))
        uv.add(b"Name", string("UVMap"))
        uv.add(b"MappingInformationType", string("ByPolygonVertex"))
        uv.add(b"ReferenceInformationType", string("IndexToDirect"))
        uv.add(b"UV", array(b"d", np.asarray(rigged.uvs, dtype=np.float64)[:, :2]))
        uv.add(b"UVIndex", array(b"i", corners))
        kinds.append("LayerElementUV")
    if rigged.colors is not None:
        col = geom.add(b"LayerElementColor", i32(0))
        col.add(b"Version", i32(101))
        col.add(b"Name", string("Col"))
        col.add(b"MappingInformationType", string("ByPolygonVertex"))
        col.add(b"ReferenceInformationType", string("IndexToDirect"))
        col.add(b"Colors", array(b"d", np.clip(np.asarray(rigged.colors, dtype=np.float64), 0.0, 1.0)))
        col.add(b"ColorIndex", array(b"i", corners))
        kinds.append("LayerElementColor")
    if rigged.materials:
        n = len(rigged.materials)
        fm = np.zeros(len(rigged.faces), dtype=np.int64) if rigged.face_materials is None \
            else np.clip(np.asarray(rigged.face_materials, dtype=np.int64), 0, n - 1)
        mat = geom.add(b"LayerElementMaterial", i32(0))
        mat.add(b"Version", i32(101))
        mat.add(b"Name", string(""))
        mat.add(b"MappingInformationType", string("ByPolygon" if n > 1 else "AllSame"))
        mat.add(b"ReferenceInformationType", string("IndexToDirect"))
        mat.add(b"Materials", array(b"i", fm if n > 1 else [0]))
        kinds.append("LayerElementMaterial")
    return kinds


TEXTURE_EXTENSIONS = {"image/png": ".png", "image/jpeg": ".jpg"}


def _material_objects(objects: Node, connect, new_id, rigged: RiggedMesh, mesh_id: int) -> None:
    """One Material per rig material (in layer order, linked to the mesh Model), each texture
    a Texture linked to DiffuseColor and a Video holding the image bytes."""
    videos: dict[int, tuple[int, str]] = {}
    for k, mat in enumerate(rigged.materials):
        mat_id = new_id()
        name = mat.name or f"material{k}"
        node = objects.add(b"Material", i64(mat_id), object_name(name, "Material"), string(""))
        node.add(b"Version", i32(102))
        node.add(b"ShadingModel", string("Phong"))
        node.add(b"MultiLayer", i32(0))
        p70 = p_node(node)
        prop_vec(p70, "DiffuseColor", "Color", mat.base_color[:3])
        prop(p70, "DiffuseFactor", "Number", "", "A", f64(1.0))
        prop(p70, "TransparencyFactor", "Number", "", "A", f64(1.0 - float(mat.base_color[3])))
        prop(p70, "Opacity", "Number", "", "A", f64(float(mat.base_color[3])))
        prop_vec(p70, "SpecularColor", "Color", (0.0, 0.0, 0.0))
        connect(mat_id, mesh_id)
        tex = mat.texture
        if tex is None or not tex.data:
            continue
        if id(tex) not in videos:
            video_id = new_id()
            file_name = (tex.name or f"texture{k}") + TEXTURE_EXTENSIONS.get(tex.mime, "")
            if tex.source:
                file_name = os.path.basename(tex.source)
            video = objects.add(b"Video", i64(video_id), object_name(tex.name or file_name, "Video"), string("Clip"))
            video.add(b"Type", string("Clip"))
            prop(p_node(video), "Path", "KString", "XRefUrl", "", string(file_name))
            video.add(b"UseMipMap", i32(0))
            video.add(b"Filename", string(file_name))
            video.add(b"RelativeFilename", string(file_name))
            video.add(b"Content", raw(tex.data))
            videos[id(tex)] = (video_id, file_name)
        video_id, file_name = videos[id(tex)]
        tex_id = new_id()
        texture = objects.add(b"Texture", i64(tex_id), object_name(tex.name or file_name, "Texture"), string(""))
        texture.add(b"Type", string("TextureVideoClip"))
        texture.add(b"Version", i32(202))
        texture.add(b"TextureName", object_name(tex.name or file_name, "Texture"))
        p70 = p_node(texture)
        prop(p70, "UVSet", "KString", "", "", string("UVMap"))
        prop(p70, "UseMaterial", "bool", "", "", i32(1))
        texture.add(b"Media", object_name(tex.name or file_name, "Video"))
        texture.add(b"FileName", string(file_name))
        texture.add(b"RelativeFilename", string(file_name))
        texture.add(b"ModelUVTranslation", f64(0.0), f64(0.0))
        texture.add(b"ModelUVScaling", f64(1.0), f64(1.0))
        texture.add(b"Texture_Alpha_Source", string("None"))
        texture.add(b"Cropping", i32(0), i32(0), i32(0), i32(0))
        connect(video_id, tex_id)
        connect(tex_id, mat_id, "DiffuseColor")


def build_document(rigged: RiggedMesh) -> list[Node]:
    """The FBX node tree (top-level nodes) for a rigged, animated mesh."""
    _check(rigged)
    new_id = _Ids()
    n_joints = rigged.n_joints
    clips = [_clip_keys(c) for c in rigged.animation_clips(default_name="Take 001")]
    fps = clips[0].fps if clips else nominal_rate(1.0 / rigged.frame_time)
    stop = max((c.stop for c in clips), default=0)
    clip_name = clips[0].name if clips else ""
    mesh_name = str(rigged.name or "lazyrig")
    armature_name = f"{mesh_name}_armature"
    joint_names = unique_names(rigged.joint_names, reserved=(mesh_name, armature_name))
    top: list[Node] = []

    # FBXHeaderExtension
    ext = Node(b"FBXHeaderExtension")
    ext.add(b"FBXHeaderVersion", i32(1003))
    ext.add(b"FBXVersion", i32(FBX_VERSION))
    ext.add(b"EncryptionType", i32(0))
    stamp = ext.add(b"CreationTimeStamp")
    for key, val in (("Version", 1000), ("Year", 1970), ("Month", 1), ("Day", 1), ("Hour", 10),
                     ("Minute", 0), ("Second", 0), ("Millisecond", 0)):
        stamp.add(key.encode(), i32(val))
    ext.add(b"Creator", string("lazyrig FBX writer"))
    info = ext.add(b"SceneInfo", object_name("GlobalInfo", "SceneInfo"), string("UserData"))
    info.add(b"Type", string("UserData"))
    info.add(b"Version", i32(100))
    meta = info.add(b"MetaData")
    meta.add(b"Version", i32(100))
    for key in ("Title", "Subject", "Author", "Keywords", "Revision", "Comment"):
        meta.add(key.encode(), string(""))
    p70 = p_node(info)
    for key in ("ApplicationVendor", "ApplicationName"):
        prop(p70, f"Original|{key}", "KString", "", "", string("lazyrig"))
    prop(p70, "Original|ApplicationVersion", "KString", "", "", string("1"))
    top.append(ext)
    top.append(Node(b"FileId", [raw(FILE_ID)]))
    top.append(Node(b"CreationTime", [string(CREATION_TIME)]))
    top.append(Node(b"Creator", [string("lazyrig FBX writer")]))

    # GlobalSettings
    (up, up_sign), (front, front_sign), (coord, coord_sign) = axis_system(rigged.up_axis)
    cm_per_unit = float(rigged.unit_scale_m) * 100.0
    gs = Node(b"GlobalSettings")
    gs.add(b"Version", i32(1000))
    p70 = p_node(gs)
    for key, val in (("UpAxis", up), ("UpAxisSign", up_sign), ("FrontAxis", front),
                     ("FrontAxisSign", front_sign), ("CoordAxis", coord),
                     ("CoordAxisSign", coord_sign), ("OriginalUpAxis", up),
                     ("OriginalUpAxisSign", up_sign)):
        prop(p70, key, "int", "Integer", "", i32(val))
    prop(p70, "UnitScaleFactor", "double", "Number", "", f64(cm_per_unit))
    prop(p70, "OriginalUnitScaleFactor", "double", "Number", "", f64(cm_per_unit))
    prop_vec(p70, "AmbientColor", "ColorRGB", (0, 0, 0), "")
    prop(p70, "DefaultCamera", "KString", "", "", string("Producer Perspective"))
    prop(p70, "TimeMode", "enum", "", "", i32(time_mode(fps)))
    prop(p70, "TimeProtocol", "enum", "", "", i32(2))
    prop(p70, "SnapOnFrameMode", "enum", "", "", i32(0))
    prop(p70, "TimeSpanStart", "KTime", "Time", "", i64(0))
    prop(p70, "TimeSpanStop", "KTime", "Time", "", i64(stop))
    prop(p70, "CustomFrameRate", "double", "Number", "", f64(fps))
    prop(p70, "CurrentTimeMarker", "int", "Integer", "", i32(-1))
    top.append(gs)

    # Documents / References
    docs = Node(b"Documents")
    docs.add(b"Count", i32(1))
    doc = docs.add(b"Document", i64(new_id()), string("Scene"), string("Scene"))
    p70 = p_node(doc)
    prop(p70, "SourceObject", "object", "", "")
    prop(p70, "ActiveAnimStackName", "KString", "", "", string(clip_name))
    doc.add(b"RootNode", i64(0))
    top.append(docs)
    top.append(Node(b"References"))

    objects = Node(b"Objects")
    connections = Node(b"Connections")

    def connect(child: int, parent: int, prop_name: str | None = None) -> None:
        """Object-object ('OO') link, or object-property ('OP') when `prop_name` is given."""
        if prop_name is None:
            connections.add(b"C", string("OO"), i64(child), i64(parent))
        else:
            connections.add(b"C", string("OP"), i64(child), i64(parent), string(prop_name))

    def model(model_id: int, name: str, kind: str, translation) -> Node:
        node = objects.add(b"Model", i64(model_id), object_name(name, "Model"), string(kind))
        node.add(b"Version", i32(232))
        p70 = p_node(node)
        prop(p70, "RotationActive", "bool", "", "", i32(1))
        prop(p70, "InheritType", "enum", "", "", i32(1))
        prop(p70, "DefaultAttributeIndex", "int", "Integer", "", i32(0))
        prop_vec(p70, "Lcl Translation", "Lcl Translation", translation)
        prop_vec(p70, "Lcl Rotation", "Lcl Rotation", (0, 0, 0))
        prop_vec(p70, "Lcl Scaling", "Lcl Scaling", (1, 1, 1))
        node.add(b"Shading", boolean(True))
        node.add(b"Culling", string("CullingOff"))
        return node

    # Mesh: Geometry + Model
    geom_id, mesh_id = new_id(), new_id()
    geom = objects.add(b"Geometry", i64(geom_id), object_name(mesh_name, "Geometry"), string("Mesh"))
    p_node(geom)
    geom.add(b"GeometryVersion", i32(124))
    geom.add(b"Vertices", array(b"d", rigged.vertices))
    faces = np.asarray(rigged.faces, dtype=np.int64).copy()
    faces[:, 2] = ~faces[:, 2]
    geom.add(b"PolygonVertexIndex", array(b"i", faces))
    layer_normal = geom.add(b"LayerElementNormal", i32(0))
    layer_normal.add(b"Version", i32(101))
    layer_normal.add(b"Name", string(""))
    layer_normal.add(b"MappingInformationType", string("ByPolygonVertex"))
    layer_normal.add(b"ReferenceInformationType", string("Direct"))
    layer_normal.add(b"Normals", array(b"d", np.asarray(rigged.normals)[rigged.faces.ravel()]))
    kinds = ["LayerElementNormal"] + _surface_layers(geom, rigged)
    layer = geom.add(b"Layer", i32(0))
    layer.add(b"Version", i32(100))
    for kind in kinds:
        element = layer.add(b"LayerElement")
        element.add(b"Type", string(kind))
        element.add(b"TypedIndex", i32(0))
    model(mesh_id, mesh_name, "Mesh", (0, 0, 0))
    connect(mesh_id, 0)
    connect(geom_id, mesh_id)
    _material_objects(objects, connect, new_id, rigged, mesh_id)

    # Armature: a Null holding the joint hierarchy (importers name the armature after it).
    arm_id, arm_attr_id = new_id(), new_id()
    model(arm_id, armature_name, "Null", (0, 0, 0))
    attr = objects.add(b"NodeAttribute", i64(arm_attr_id), object_name(armature_name, "NodeAttribute"), string("Null"))
    attr.add(b"TypeFlags", string("Null"))
    connect(arm_attr_id, arm_id)
    connect(arm_id, 0)

    # Joints
    bind_local = rigged.bind_local_translations()
    joint_ids = [new_id() for _ in range(n_joints)]
    extent = float(np.ptp(rigged.joint_positions, axis=0).max()) or 1.0
    for j, name in enumerate(joint_names):
        model(joint_ids[j], name, "LimbNode", bind_local[j])
        attr_id = new_id()
        attr = objects.add(b"NodeAttribute", i64(attr_id), object_name(name, "NodeAttribute"), string("LimbNode"))
        p70 = p_node(attr)
        prop(p70, "Size", "double", "Number", "", f64(extent * 0.02))
        attr.add(b"TypeFlags", string("Skeleton"))
        connect(attr_id, joint_ids[j])
        parent = int(rigged.joint_parents[j])
        connect(joint_ids[j], arm_id if parent < 0 else joint_ids[parent])

    # Skin deformer + clusters
    skin_id = new_id()
    skin = objects.add(b"Deformer", i64(skin_id), object_name(mesh_name, "Deformer"), string("Skin"))
    skin.add(b"Version", i32(101))
    skin.add(b"Link_DeformAcuracy", f64(50.0))
    skin.add(b"SkinningType", string("Linear"))
    connect(skin_id, geom_id)
    for j, (indices, weights) in enumerate(cluster_members(rigged)):
        cluster_id = new_id()
        name = joint_names[j]
        cluster = objects.add(b"Deformer", i64(cluster_id), object_name(name, "SubDeformer"), string("Cluster"))
        cluster.add(b"Version", i32(100))
        cluster.add(b"UserData", string(""), string(""))
        cluster.add(b"Indexes", array(b"i", indices))
        cluster.add(b"Weights", array(b"d", weights))
        cluster.add(b"Transform", array(b"d", translation_matrix(-rigged.joint_positions[j])))
        cluster.add(b"TransformLink", array(b"d", translation_matrix(rigged.joint_positions[j])))
        connect(cluster_id, skin_id)
        connect(joint_ids[j], cluster_id)

    # Bind pose
    pose = objects.add(b"Pose", i64(new_id()), object_name(f"{mesh_name}_bindpose", "Pose"), string("BindPose"))
    pose.add(b"Type", string("BindPose"))
    pose.add(b"Version", i32(100))
    pose.add(b"NbPoseNodes", i32(n_joints + 2))
    for node_id, position in [(mesh_id, (0, 0, 0)), (arm_id, (0, 0, 0))] + \
            list(zip(joint_ids, rigged.joint_positions)):
        pose_node = pose.add(b"PoseNode")
        pose_node.add(b"Node", i64(node_id))
        pose_node.add(b"Matrix", array(b"d", translation_matrix(position)))

    # Animation: one AnimationStack (with its BaseLayer) per clip
    tolerance = 1e-7 * extent  # a joint whose translation moves less keeps its bind offset

    def curve_node(layer_id: int, model_id: int, short: str, channel: str, values: np.ndarray,
                   key_times, key_count) -> None:
        node_id = new_id()
        node = objects.add(b"AnimationCurveNode", i64(node_id), object_name(short, "AnimCurveNode"), string(""))
        p70 = p_node(node)
        for axis in range(3):
            prop(p70, f"d|{'XYZ'[axis]}", "Number", "", "A", f64(values[0, axis]))
        connect(node_id, layer_id)
        connect(node_id, model_id, channel)
        for axis in range(3):
            curve_id = new_id()
            curve = objects.add(b"AnimationCurve", i64(curve_id), object_name("", "AnimCurve"), string(""))
            curve.add(b"Default", f64(values[0, axis]))
            curve.add(b"KeyVer", i32(4008))
            curve.add(b"KeyTime", key_times)
            curve.add(b"KeyValueFloat", array(b"f", values[:, axis]))
            curve.add(b"KeyAttrFlags", key_flags)
            curve.add(b"KeyAttrDataFloat", key_data)
            curve.add(b"KeyAttrRefCount", key_count)
            connect(curve_id, node_id, f"d|{'XYZ'[axis]}")

    key_flags = array(b"i", [KEY_FLAGS_LINEAR])
    key_data = array(b"f", KEY_DATA_FLOAT)
    for clip in clips:
        stack_id, layer_id = new_id(), new_id()
        stack = objects.add(b"AnimationStack", i64(stack_id), object_name(clip.name, "AnimStack"), string(""))
        p70 = p_node(stack)
        for key in ("LocalStart", "ReferenceStart"):
            prop(p70, key, "KTime", "Time", "", i64(0))
        for key in ("LocalStop", "ReferenceStop"):
            prop(p70, key, "KTime", "Time", "", i64(clip.stop))
        objects.add(b"AnimationLayer", i64(layer_id), object_name("BaseLayer", "AnimLayer"), string(""))
        connect(layer_id, stack_id)
        key_times = array(b"l", clip.ktimes)
        key_count = array(b"i", [len(clip.ktimes)])
        euler = quats_to_euler_degrees(clip.rotations)
        for j in range(n_joints):
            moves = np.abs(clip.translations[:, j] - bind_local[j]).max() > tolerance
            if j == 0 or rigged.joint_parents[j] < 0 or moves:
                curve_node(layer_id, joint_ids[j], "T", "Lcl Translation", clip.translations[:, j], key_times, key_count)
            curve_node(layer_id, joint_ids[j], "R", "Lcl Rotation", euler[:, j], key_times, key_count)

    # Definitions (object counts per type, as the SDK writes them)
    counts = {}
    for node in objects.children:
        counts[node.name] = counts.get(node.name, 0) + 1
    defs = Node(b"Definitions")
    defs.add(b"Version", i32(100))
    defs.add(b"Count", i32(sum(counts.values()) + 1))
    defs.add(b"ObjectType", string("GlobalSettings")).add(b"Count", i32(1))
    for name, count in counts.items():
        defs.add(b"ObjectType", string(name)).add(b"Count", i32(count))

    takes = Node(b"Takes")
    takes.add(b"Current", string(clip_name))
    for clip in clips:
        take = takes.add(b"Take", string(clip.name))
        take.add(b"FileName", string(clip.name.replace(" ", "_") + ".tak"))
        take.add(b"LocalTime", i64(0), i64(clip.stop))
        take.add(b"ReferenceTime", i64(0), i64(clip.stop))

    top += [defs, objects, connections, takes]
    return top


def fbx_bytes(rigged: RiggedMesh) -> bytes:
    """The complete binary FBX 7.4 file for `rigged`, in memory."""
    return encode_document(build_document(rigged))


def save_fbx(rigged: RiggedMesh, path: str | os.PathLike) -> None:
    """Write `rigged` as binary FBX 7.4 to `path`, atomically (no partial file on failure);
    an unwritable path or an inconsistent rig raises OutputError."""
    try:
        data = fbx_bytes(rigged)
    except (ValueError, OverflowError) as exc:
        raise OutputError(str(path), f"cannot encode FBX: {exc}") from None
    try:
        write_bytes_atomic(path, data)
    except LazyrigError:
        raise
    except OSError as exc:
        raise OutputError(str(path), exc.strerror or str(exc)) from None
