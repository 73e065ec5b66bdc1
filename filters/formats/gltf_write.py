"""Animated, skinned glTF 2.0 export (GLB by default, .gltf with an embedded buffer): the document
built as plain dicts and written as pygltflib would (`lazyrig.formats.gltf_doc`), without importing it.

Layout, chosen so the Khronos validator reports neither errors nor warnings:
scene roots are the joint hierarchy's root node and a separate mesh node (a skinned mesh must
not be a joint's child); node names are the motion's joint names; the skin lists every joint
(one common root) with MAT4 inverse bind matrices; JOINTS_0 are unsigned shorts, WEIGHTS_0
floats summing to 1 with unused slots (joint 0, weight 0); one animation per clip (named after
it; none for a bind-pose-only rig) with a rotation channel per joint and the root's
translation, linear, times f * frame_time. Every buffer view
starts on a 4-byte boundary; POSITION and animation inputs carry min/max.

glTF's own frame: everything (vertices, normals, joints, inverse bind matrices, animation) is
turned from the input's frame into +Y up, +Z front, metres (`to_gltf_frame`; the map is a signed
axis permutation times metres per unit, see RiggedMesh.gltf_frame_matrix). The surface is the
user's: TEXCOORD_0 (v flipped to glTF's top-left origin), COLOR_0, one primitive per material,
PBR metallic-roughness materials with their base-colour textures embedded in the binary buffer.
"""
from __future__ import annotations

import base64
import dataclasses
from pathlib import Path

import numpy as np

from lazyrig.atomic import write_chunks_atomic
from lazyrig.formats import gltf_doc as g
from lazyrig.formats.gltf_doc import attributes, obj
from lazyrig.mesh.vec import norm_rows
from lazyrig.model.rigged import Clip, RiggedMesh
from lazyrig.rotations import rows_times
from lazyrig.ufunc_buffer import in_small_buffers

ARRAY_BUFFER = 34962
ELEMENT_ARRAY_BUFFER = 34963
GLTF_IMAGE_MIMES = ("image/png", "image/jpeg")  # the image types core glTF 2.0 allows
SAMPLER_LINEAR = 9729
SAMPLER_LINEAR_MIPMAP_LINEAR = 9987
SAMPLER_REPEAT = 10497
AXIS_DIGITS = 6  # decimals of the report's source axes: exact for axis-aligned inputs, stable
MATRIX_DIGITS = 9  # decimals of the report's frame matrix
MAX_SHORT_INDEX = 65535  # the most vertices 16-bit indices can address
JOINT_BLOCK = 8  # joints whose quaternions are normalised together (a walk's block: 0.7 MB of float64)


class _Builder:
    """Accumulates 4-byte aligned buffer views and accessors; their bytes are kept as the arrays
    themselves (each in C order, never written to after) and joined once into the one blob."""

    def __init__(self) -> None:
        self.chunks: list = []
        self.size = 0
        self.views: list[dict] = []
        self.accessors: list[dict] = []

    def _append(self, data) -> int:
        """`data` (bytes, or a C-contiguous array's bytes) appended after padding to 4; its offset."""
        padding = -self.size % 4
        if padding:
            self.chunks.append(b"\0" * padding)
            self.size += padding
        offset = self.size
        self.chunks.append(data)
        self.size += len(data) if isinstance(data, bytes) else data.nbytes
        return offset

    def add(self, array: np.ndarray, component: int, kind: str, target: int | None = None, minmax: bool = False) -> int:
        """A buffer view and accessor for `array` (with min/max when asked); returns the accessor index."""
        data = np.ascontiguousarray(array)
        offset = self._append(data.reshape(-1).view(np.uint8))  # its bytes in C order, as tobytes gives them
        self.views.append(obj("BufferView", buffer=0, byteOffset=offset, byteLength=data.nbytes, target=target))
        count = int(data.shape[0])
        acc = obj("Accessor", bufferView=len(self.views) - 1, byteOffset=0, componentType=component, count=count, type=kind)
        if minmax:
            flat = data.reshape(count, -1)
            # column by column: numpy's axis-0 reduction over a few columns is slow (0.8 ms on 13k positions)
            acc["min"] = [float(flat[:, c].min()) for c in range(flat.shape[1])]
            acc["max"] = [float(flat[:, c].max()) for c in range(flat.shape[1])]
        self.accessors.append(acc)
        return len(self.accessors) - 1

    def add_bytes(self, data: bytes) -> int:
        """A buffer view of raw bytes (an embedded image); returns the view index."""
        offset = self._append(bytes(data))
        self.views.append(obj("BufferView", buffer=0, byteOffset=offset, byteLength=len(data)))
        return len(self.views) - 1

    def padded_chunks(self) -> tuple[list, int]:
        """The blob padded to 4 bytes, as its chunks, and its length."""
        self._append(b"")
        return self.chunks, self.size


def _unit_quats(rot: np.ndarray, turn: np.ndarray | None) -> np.ndarray:
    """(J, F, 4) float32: the quaternions (F, J, 4), turned by `turn` (float64, JOINT_BLOCK joints at
    a time), each joint's frames in a row, normalised in float32 (what the file holds: within
    1.2e-7 of normalising in float64 and rounding, against 6e-8 for the rounding alone). Each
    block is normalised component-major ((4, b, F) float32: contiguous passes, ((x x + y y) + z z)
    + w w as before, the same bits) and written back in the file's (b, F, 4) order by the division."""
    f = rot.shape[0]
    unit = np.empty((rot.shape[1], f, 4), dtype=np.float32)
    comp = np.empty((4, JOINT_BLOCK, f), dtype=np.float32)  # small temporaries, reused
    length, term = np.empty((JOINT_BLOCK, f), dtype=np.float32), np.empty((JOINT_BLOCK, f), dtype=np.float32)
    for j in range(0, rot.shape[1], JOINT_BLOCK):
        block = rot[:, j : j + JOINT_BLOCK].transpose(1, 0, 2)  # (b, F, 4)
        b = block.shape[0]
        c, n, t = comp[:, :b], length[:b], term[:b]
        np.copyto(c, (block if turn is None else _turned(block, turn)).transpose(2, 0, 1), casting="same_kind")
        np.multiply(c[0], c[0], out=n)
        for k in (1, 2, 3):
            n += np.multiply(c[k], c[k], out=t)
        np.divide(c, np.sqrt(n, out=n), out=unit[j : j + JOINT_BLOCK].transpose(2, 0, 1))
    return unit


def _add_animation(b: _Builder, clip: Clip, turn: np.ndarray | None = None) -> dict:
    """One glTF animation for `clip`: a rotation channel per joint and the root's translation,
    linear, keyed at f * frame_time (a single pose is held over two keys). `turn`: the rotation
    (3, 3) that takes the clip's rotations to glTF's frame, applied here a block at a time
    (to_gltf_frame's turn, row for row: the same bits) instead of to a copy of them all."""
    rot = np.asarray(clip.rotations, dtype=np.float64)
    trans = np.asarray(clip.translations, dtype=np.float64)
    if rot.shape[0] == 1:  # a single pose still needs a valid, increasing time line
        rot = np.concatenate([rot, rot])
        trans = np.concatenate([trans, trans])
    count = rot.shape[0]
    times = (np.arange(count, dtype=np.float64) * float(clip.frame_time)).astype(np.float32)
    a_time = b.add(times, g.FLOAT, g.SCALAR, minmax=True)
    samplers, channels = [], []
    unit = _unit_quats(rot, None if turn is None or np.array_equal(turn, np.eye(3)) else turn)
    for j in range(rot.shape[1]):  # a rotation channel per joint: its unit quaternions
        acc = b.add(unit[j], g.FLOAT, g.VEC4)
        samplers.append(obj("AnimationSampler", input=a_time, output=acc, interpolation="LINEAR"))
        channels.append(obj("AnimationChannel", sampler=len(samplers) - 1,
                            target=obj("AnimationChannelTarget", node=j, path="rotation")))
    acc = b.add(trans[:, 0].astype(np.float32), g.FLOAT, g.VEC3)
    samplers.append(obj("AnimationSampler", input=a_time, output=acc, interpolation="LINEAR"))
    channels.append(obj("AnimationChannel", sampler=len(samplers) - 1,
                        target=obj("AnimationChannelTarget", node=0, path="translation")))
    return obj("Animation", name=str(clip.name), samplers=samplers, channels=channels)


def _turned(rotations, r: np.ndarray) -> np.ndarray:
    """Quaternions (..., 4) conjugated by the rotation `r`: a copy, C order."""
    rot = np.array(rotations, dtype=np.float64, order="C")  # a copy, C order (reshaped below as a view)
    axes = rot.reshape(-1, 4)[:, :3]  # every quaternion's axis as the rows of one matrix product
    axes[:] = rows_times(axes, r.T)  # a proper rotation turns a quaternion's axis, keeps w
    return rot


def gltf_turn(rig: RiggedMesh) -> np.ndarray:
    """The rotation R (3, 3) of the map M = s R from the rig's frame to glTF's."""
    m = rig.gltf_frame_matrix()
    return m / float(np.cbrt(np.linalg.det(m)))


def to_gltf_frame(rig: RiggedMesh, rotations: bool = True) -> RiggedMesh:
    """`rig` in glTF's frame (+Y up, +Z front, metres): positions and translations by the
    matrix M = s R, normals by R, every local rotation conjugated by R (q -> R q R^T keeps
    the world pose W' = M W M^-1 of each joint). `rotations` False: the local rotations left
    as they are (a writer turning them itself by `gltf_turn`)."""
    m = rig.gltf_frame_matrix()
    r = gltf_turn(rig)

    def turn(values) -> np.ndarray:
        return _turned(values, r) if rotations else values

    def move(translations) -> np.ndarray:
        return rows_times(translations, m.T)

    clips = rig.clips
    if clips is not None:  # every clip in the same frame as the mesh
        clips = tuple(dataclasses.replace(c, rotations=turn(c.rotations), translations=move(c.translations))
                      for c in clips)
    return dataclasses.replace(
        rig,
        vertices=move(rig.vertices),
        normals=rows_times(rig.normals, r.T),
        joint_positions=move(rig.joint_positions),
        anim_rotations=turn(rig.anim_rotations),
        anim_translations=move(rig.anim_translations),
        clips=clips,
        up_axis=(0.0, 1.0, 0.0),
        front_axis=(0.0, 0.0, 1.0),
        unit_scale_m=1.0,
    )


def gltf_frame_info(rig: RiggedMesh) -> dict:
    """What the glTF conversion did (for the report): source up/front, metres per unit, matrix."""
    m = rig.gltf_frame_matrix()

    def clean(values, digits: int) -> list[float]:
        return [float(x) + 0.0 for x in np.round(values, digits)]  # + 0.0: no "-0.0" in the JSON

    return {
        "source_up": clean(m[1] / np.linalg.norm(m[1]), AXIS_DIGITS),
        "source_front": clean(m[2] / np.linalg.norm(m[2]), AXIS_DIGITS),
        "metres_per_unit": float(rig.unit_scale_m),
        "unit_source": str(rig.metadata.get("unit_source", "guessed")),
        "up_source": str(rig.metadata.get("up_source", "detected")),
        "matrix": [clean(row, MATRIX_DIGITS) for row in m],
    }


def _texture_index(b: "_Builder", texture, images: list, textures: list, cache: dict) -> int | None:
    """Embed `texture` once (buffer view + image + texture); None for a type glTF cannot hold."""
    if texture is None or texture.mime not in GLTF_IMAGE_MIMES or not texture.data:
        return None
    key = id(texture)
    if key not in cache:
        view = b.add_bytes(texture.data)
        images.append(obj("Image", name=texture.name or None, bufferView=view, mimeType=texture.mime))
        textures.append(obj("Texture", sampler=0, source=len(images) - 1, name=texture.name or None))
        cache[key] = len(textures) - 1
    return cache[key]


def _materials(b: "_Builder", rig: RiggedMesh) -> tuple[list, list, list]:
    """glTF materials, images and textures for `rig.materials` (textures embedded)."""
    mats, images, textures, cache = [], [], [], {}
    for mat in rig.materials:
        tex = _texture_index(b, mat.texture, images, textures, cache)
        pbr = obj(
            "PbrMetallicRoughness",
            baseColorFactor=[float(min(max(c, 0.0), 1.0)) for c in mat.base_color],
            metallicFactor=float(min(max(mat.metallic, 0.0), 1.0)),
            roughnessFactor=float(min(max(mat.roughness, 0.0), 1.0)),
            baseColorTexture=obj("TextureInfo", index=tex) if tex is not None else None,
        )
        alpha = "BLEND" if mat.base_color[3] < 1.0 else "OPAQUE"
        mats.append(obj("Material", name=mat.name or None, pbrMetallicRoughness=pbr, doubleSided=bool(mat.double_sided),
                        alphaMode=alpha))
    return mats, images, textures


def _face_groups(faces: np.ndarray, face_materials, n_materials: int) -> list[tuple[int | None, np.ndarray]]:
    """Faces split by material (one primitive each, in material order); no materials: one group."""
    if n_materials == 0 or face_materials is None:
        return [(None, faces)]
    fm = np.clip(np.asarray(face_materials, dtype=np.int64), 0, n_materials - 1)
    return [(int(k), faces[fm == k]) for k in range(n_materials) if (fm == k).any()]


def gltf_document(rig: RiggedMesh) -> tuple[dict, bytes]:
    """The glTF document (plain dicts, lazyrig.formats.gltf_doc) and its binary blob for `rig`,
    in glTF's frame."""
    doc, chunks = _document(rig)
    return doc, b"".join(chunks)


def _document(rig: RiggedMesh) -> tuple[dict, list]:
    """gltf_document with the blob as its chunks (joined, they are the blob)."""
    r = gltf_turn(rig)
    rig = to_gltf_frame(_root_moves(rig), rotations=False)  # the clips' rotations turned as they are written
    b = _Builder()
    primitives, materials, images, textures = _primitives(b, rig)
    n = rig.n_joints
    ibm = np.transpose(rig.inverse_bind_matrices(), (0, 2, 1)).astype(np.float32)  # column-major
    a_ibm = b.add(ibm.reshape(n, 16), g.FLOAT, g.MAT4)
    parents = np.asarray(rig.joint_parents, dtype=np.int64)
    nodes = _joint_nodes(rig, parents)
    mesh_node = n
    nodes.append(obj("Node", name=rig.name, mesh=0, skin=0))
    animations = [_add_animation(b, clip, r) for clip in rig.animation_clips(default_name="motion")]
    roots = [int(j) for j in np.flatnonzero(parents < 0)]
    chunks, size = b.padded_chunks()
    doc = obj(
        "GLTF2",
        asset=obj("Asset", version="2.0", generator="lazyrig"),
        scene=0,
        scenes=[obj("Scene", name=rig.name, nodes=roots + [mesh_node])],
        nodes=nodes,
        meshes=[obj("Mesh", name=rig.name, primitives=primitives)],
        materials=materials,
        images=images,
        textures=textures,
        samplers=[obj("Sampler", magFilter=SAMPLER_LINEAR, minFilter=SAMPLER_LINEAR_MIPMAP_LINEAR,
                      wrapS=SAMPLER_REPEAT, wrapT=SAMPLER_REPEAT)] if textures else [],
        skins=[obj("Skin", name=rig.name, joints=list(range(n)), inverseBindMatrices=a_ibm, skeleton=roots[0])],
        animations=animations or None,
        accessors=b.accessors,
        bufferViews=b.views,
        buffers=[obj("Buffer", byteLength=size)],
    )
    return doc, chunks


def _root_moves(rig: RiggedMesh) -> RiggedMesh:
    """`rig` with each clip's translations cut to the root's (F, 1, 3): the only ones a glTF
    animation holds (the others are the bind's, in the nodes), so no other joint's are turned."""
    clips = None if rig.clips is None else \
        tuple(dataclasses.replace(c, translations=np.asarray(c.translations)[:, :1]) for c in rig.clips)
    return dataclasses.replace(rig, anim_translations=np.asarray(rig.anim_translations)[:, :1], clips=clips)


def build_gltf(rig: RiggedMesh):
    """The same document as a pygltflib GLTF2 with its binary blob (for callers and tests that
    read it with pygltflib; the export itself does not import it)."""
    import pygltflib

    doc, blob = gltf_document(rig)
    out = pygltflib.GLTF2.from_json(g.json_text(doc, binary=False).decode("utf-8"))
    out.set_binary_blob(blob)
    return out


def _primitives(b: _Builder, rig: RiggedMesh) -> tuple[list, list, list, list]:
    """(primitives, one per material's faces, sharing the vertex attributes; materials, images,
    textures), their accessors and image bytes added to `b`."""
    verts = np.asarray(rig.vertices, dtype=np.float32)
    normals = np.asarray(rig.normals, dtype=np.float64)
    normals = (normals / norm_rows(normals)[:, None]).astype(np.float32)  # np.linalg.norm's bits, without its reduction
    faces = np.asarray(rig.faces, dtype=np.int64)
    index_type = g.UNSIGNED_SHORT if len(verts) <= MAX_SHORT_INDEX else g.UNSIGNED_INT
    index_dtype = np.uint16 if index_type == g.UNSIGNED_SHORT else np.uint32
    a_pos = b.add(verts, g.FLOAT, g.VEC3, ARRAY_BUFFER, minmax=True)
    a_nrm = b.add(normals, g.FLOAT, g.VEC3, ARRAY_BUFFER)
    a_jnt = b.add(np.asarray(rig.skin_joints, dtype=np.uint16), g.UNSIGNED_SHORT, g.VEC4, ARRAY_BUFFER)
    a_wgt = b.add(np.asarray(rig.skin_weights, dtype=np.float32), g.FLOAT, g.VEC4, ARRAY_BUFFER)
    extra = {}
    if rig.uvs is not None:
        uv = np.asarray(rig.uvs, dtype=np.float64).copy()
        uv[:, 1] = 1.0 - uv[:, 1]  # glTF's texture origin is the top-left corner
        extra["TEXCOORD_0"] = b.add(uv.astype(np.float32), g.FLOAT, g.VEC2, ARRAY_BUFFER)
    if rig.colors is not None:
        extra["COLOR_0"] = b.add(np.clip(np.asarray(rig.colors, dtype=np.float32), 0.0, 1.0), g.FLOAT, g.VEC4, ARRAY_BUFFER)
    materials, images, textures = _materials(b, rig)
    primitives = []
    for mat, group in _face_groups(faces, rig.face_materials, len(materials)):
        a_idx = b.add(group.reshape(-1).astype(index_dtype), index_type, g.SCALAR, ELEMENT_ARRAY_BUFFER, minmax=False)
        primitives.append(obj(
            "Primitive", attributes=attributes(POSITION=a_pos, NORMAL=a_nrm, JOINTS_0=a_jnt, WEIGHTS_0=a_wgt, **extra),
            indices=a_idx, material=mat, mode=g.TRIANGLES))
    return primitives, materials, images, textures


def _joint_nodes(rig: RiggedMesh, parents: np.ndarray) -> list:
    """One node per joint at its bind translation relative to its parent, with its children."""
    local = rig.bind_local_translations()
    nodes = []
    for j in range(rig.n_joints):
        kids = [int(c) for c in np.flatnonzero(parents == j)]
        nodes.append(obj("Node", name=rig.joint_names[j], translation=[float(x) for x in local[j]], children=kids or None))
    return nodes


@in_small_buffers
def gltf_chunks(rig: RiggedMesh, binary: bool = True) -> list:
    """gltf_bytes as buffers to write one after the other (joined, they are its bytes): a GLB's
    arrays are written as they are, not copied into one blob and then into the file's bytes."""
    doc, chunks = _document(rig)
    if binary and g.views_packed(doc["bufferViews"], sum(len(c) if isinstance(c, bytes) else c.nbytes for c in chunks)):
        for view in doc["bufferViews"]:  # as glb_container's packing leaves them
            view["byteOffset"], view["buffer"] = view.get("byteOffset") or 0, 0
        return [g.glb_head(doc, doc["buffers"][0]["byteLength"]), *chunks]
    blob = b"".join(chunks)
    if binary:
        return [g.glb_container(doc, blob)]
    doc["buffers"][0]["uri"] = "data:application/octet-stream;base64," + base64.b64encode(blob).decode("ascii")
    return [g.json_text(doc, binary=False)]


def gltf_bytes(rig: RiggedMesh, binary: bool = True) -> bytes:
    """Serialised GLB (binary=True) or .gltf JSON with an embedded base64 buffer, byte for byte
    what pygltflib's save_to_bytes / to_json write for the document."""
    return b"".join(gltf_chunks(rig, binary=binary))


def save_gltf(rig: RiggedMesh, path: str) -> None:
    """Write `rig` to `path` atomically: GLB unless the extension is .gltf."""
    binary = Path(path).suffix.lower() != ".gltf"
    write_chunks_atomic(path, gltf_chunks(rig, binary=binary))
