"""Animated, skinned glTF 2.0 export (GLB by default, .gltf with an embedded buffer) via pygltflib.

Layout, chosen so the Khronos validator reports neither errors nor warnings:
scene roots are the joint hierarchy's root node and a separate mesh node (a skinned mesh must
not be a joint's child); node names are the motion's joint names; the skin lists every joint
(one common root) with MAT4 inverse bind matrices; JOINTS_0 are unsigned shorts, WEIGHTS_0
floats summing to 1 with unused slots (joint 0, weight 0); one animation per clip (named after
it; none for a bind-pose-only rig) with a rotation channel per joint and the root's
translation, linear, times f * frame_time. Every buffer view
starts on a 4-byte boundary; POSITION and animation inputs carry min/max.
"""
from __future__ import annotations

import base64
from pathlib import Path

import numpy as np
import pygltflib as g

from .atomic import write_bytes_atomic
from .rig_model import Clip, RiggedMesh

ARRAY_BUFFER = 34962
ELEMENT_ARRAY_BUFFER = 34963


def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted unit vertex normals; isolated or degenerate vertices get +up (0, 1, 0)."""
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    fn = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    idx = f.reshape(-1)
    n = np.stack([np.bincount(idx, weights=np.repeat(fn[:, c], 3), minlength=len(v)) for c in range(3)], axis=1)
    length = np.linalg.norm(n, axis=1, keepdims=True)
    bad = length[:, 0] < 1e-20
    n = np.where(bad[:, None], np.array([0.0, 1.0, 0.0]), n / np.where(bad[:, None], 1.0, length))
    return n


class _Builder:
    """Accumulates 4-byte aligned buffer views and accessors into one binary blob."""

    def __init__(self) -> None:
        self.blob = bytearray()
        self.views: list[g.BufferView] = []
        self.accessors: list[g.Accessor] = []

    def add(self, array: np.ndarray, component: int, kind: str, target: int | None = None, minmax: bool = False) -> int:
        data = np.ascontiguousarray(array)
        while len(self.blob) % 4:
            self.blob.append(0)
        offset = len(self.blob)
        raw = data.tobytes()
        self.blob.extend(raw)
        self.views.append(g.BufferView(buffer=0, byteOffset=offset, byteLength=len(raw), target=target))
        count = int(data.shape[0])
        acc = g.Accessor(bufferView=len(self.views) - 1, byteOffset=0, componentType=component, count=count, type=kind)
        if minmax:
            flat = data.reshape(count, -1)
            acc.min = [float(x) for x in flat.min(axis=0)]
            acc.max = [float(x) for x in flat.max(axis=0)]
        self.accessors.append(acc)
        return len(self.accessors) - 1

    def padded_blob(self) -> bytes:
        while len(self.blob) % 4:
            self.blob.append(0)
        return bytes(self.blob)


def _add_animation(b: _Builder, clip: Clip) -> g.Animation:
    """One glTF animation for `clip`: a rotation channel per joint and the root's translation,
    linear, keyed at f * frame_time (a single pose is held over two keys)."""
    rot = np.asarray(clip.rotations, dtype=np.float64)
    trans = np.asarray(clip.translations, dtype=np.float64)
    if rot.shape[0] == 1:  # a single pose still needs a valid, increasing time line
        rot = np.concatenate([rot, rot])
        trans = np.concatenate([trans, trans])
    count = rot.shape[0]
    times = (np.arange(count, dtype=np.float64) * float(clip.frame_time)).astype(np.float32)
    a_time = b.add(times, g.FLOAT, g.SCALAR, minmax=True)
    samplers, channels = [], []
    rot32 = rot / np.linalg.norm(rot, axis=2, keepdims=True)
    rot32 = rot32.astype(np.float32)
    for j in range(rot.shape[1]):
        acc = b.add(rot32[:, j], g.FLOAT, g.VEC4)
        samplers.append(g.AnimationSampler(input=a_time, output=acc, interpolation="LINEAR"))
        channels.append(g.AnimationChannel(sampler=len(samplers) - 1, target=g.AnimationChannelTarget(node=j, path="rotation")))
    acc = b.add(trans[:, 0].astype(np.float32), g.FLOAT, g.VEC3)
    samplers.append(g.AnimationSampler(input=a_time, output=acc, interpolation="LINEAR"))
    channels.append(g.AnimationChannel(sampler=len(samplers) - 1, target=g.AnimationChannelTarget(node=0, path="translation")))
    return g.Animation(name=str(clip.name), samplers=samplers, channels=channels)


def build_gltf(rig: RiggedMesh) -> g.GLTF2:
    """The glTF document (with its binary blob set) for `rig`."""
    b = _Builder()
    verts = np.asarray(rig.vertices, dtype=np.float32)
    normals = np.asarray(rig.normals, dtype=np.float64)
    normals = (normals / np.linalg.norm(normals, axis=1, keepdims=True)).astype(np.float32)
    faces = np.asarray(rig.faces, dtype=np.int64)
    index_type = g.UNSIGNED_SHORT if len(verts) <= 65535 else g.UNSIGNED_INT
    indices = faces.reshape(-1).astype(np.uint16 if index_type == g.UNSIGNED_SHORT else np.uint32)

    a_pos = b.add(verts, g.FLOAT, g.VEC3, ARRAY_BUFFER, minmax=True)
    a_nrm = b.add(normals, g.FLOAT, g.VEC3, ARRAY_BUFFER)
    a_jnt = b.add(np.asarray(rig.skin_joints, dtype=np.uint16), g.UNSIGNED_SHORT, g.VEC4, ARRAY_BUFFER)
    a_wgt = b.add(np.asarray(rig.skin_weights, dtype=np.float32), g.FLOAT, g.VEC4, ARRAY_BUFFER)
    a_idx = b.add(indices, index_type, g.SCALAR, ELEMENT_ARRAY_BUFFER, minmax=False)

    n = rig.n_joints
    ibm = np.transpose(rig.inverse_bind_matrices(), (0, 2, 1)).astype(np.float32)  # column-major
    a_ibm = b.add(ibm.reshape(n, 16), g.FLOAT, g.MAT4)

    parents = np.asarray(rig.joint_parents, dtype=np.int64)
    local = rig.bind_local_translations()
    nodes = []
    for j in range(n):
        kids = [int(c) for c in np.flatnonzero(parents == j)]
        nodes.append(g.Node(name=rig.joint_names[j], translation=[float(x) for x in local[j]], children=kids or None))
    mesh_node = n
    nodes.append(g.Node(name=rig.name, mesh=0, skin=0))

    animations = [_add_animation(b, clip) for clip in rig.animation_clips(default_name="motion")]

    prim = g.Primitive(
        attributes=g.Attributes(POSITION=a_pos, NORMAL=a_nrm, JOINTS_0=a_jnt, WEIGHTS_0=a_wgt),
        indices=a_idx,
        mode=g.TRIANGLES,
    )
    roots = [int(j) for j in np.flatnonzero(parents < 0)]
    blob = b.padded_blob()
    doc = g.GLTF2(
        asset=g.Asset(version="2.0", generator="lazyrig"),
        scene=0,
        scenes=[g.Scene(name=rig.name, nodes=roots + [mesh_node])],
        nodes=nodes,
        meshes=[g.Mesh(name=rig.name, primitives=[prim])],
        skins=[g.Skin(name=rig.name, joints=list(range(n)), inverseBindMatrices=a_ibm, skeleton=roots[0])],
        animations=animations or None,
        accessors=b.accessors,
        bufferViews=b.views,
        buffers=[g.Buffer(byteLength=len(blob))],
    )
    doc.set_binary_blob(blob)
    return doc


def gltf_bytes(rig: RiggedMesh, binary: bool = True) -> bytes:
    """Serialised GLB (binary=True) or .gltf JSON with an embedded base64 buffer."""
    doc = build_gltf(rig)
    if binary:
        return b"".join(doc.save_to_bytes())
    blob = doc.binary_blob()
    doc.buffers[0].uri = "data:application/octet-stream;base64," + base64.b64encode(blob).decode("ascii")
    doc._glb_data = None
    return doc.to_json(separators=(",", ":")).encode("utf-8")


def save_gltf(rig: RiggedMesh, path: str) -> None:
    """Write `rig` to `path` atomically: GLB unless the extension is .gltf."""
    binary = Path(path).suffix.lower() != ".gltf"
    write_bytes_atomic(path, gltf_bytes(rig, binary=binary))
