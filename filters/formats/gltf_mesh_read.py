"""glTF 2.0 / GLB source meshes: every triangle primitive of the default scene, node transforms
applied (skinned meshes in their bind pose), materials and their base-colour images."""
from __future__ import annotations

import base64
from pathlib import Path
from urllib.parse import unquote

import numpy as np

from lazyrig.errors import InputError
from lazyrig.formats.source_mesh import SourceMesh, image_mime, joined, read_texture, with_default_material
from lazyrig.mesh.vec import norm_rows
from lazyrig.model.rigged import Material, Texture
from lazyrig.rotations import quat_to_matrix

GLTF_TRIANGLES = 4
COMPONENT_DTYPES = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16, 5125: np.uint32, 5126: np.float32}
TYPE_SIZES = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}
MIN_NORMAL_LENGTH = 1e-20  # a transformed normal shorter than this is left unscaled, not divided by 0


def _buffer_bytes(doc, path: Path, index: int) -> bytes:
    """The bytes of one buffer: the GLB chunk, a data URI, or the file it names beside the glTF."""
    buf = doc.buffers[index]
    if buf.uri is None:
        return doc.binary_blob() or b""
    if buf.uri.startswith("data:"):
        return base64.b64decode(buf.uri.split(",", 1)[1])
    try:
        return (path.parent / unquote(buf.uri)).read_bytes()
    except OSError as exc:
        raise InputError(str(path), f"cannot read buffer {buf.uri!r}: {exc.strerror}") from None


def _view_bytes(doc, path: Path, view_index: int, buffers: dict) -> tuple[bytes, int | None]:
    """(bytes, stride) of one buffer view, its buffer read once into `buffers`."""
    view = doc.bufferViews[view_index]
    if view.buffer not in buffers:
        buffers[view.buffer] = _buffer_bytes(doc, path, view.buffer)
    start = view.byteOffset or 0
    return buffers[view.buffer][start : start + view.byteLength], view.byteStride


def _accessor(doc, path: Path, index: int, buffers: dict) -> np.ndarray:
    """An accessor as a float64 (or int64 for integer types) array of shape (count, size)."""
    acc = doc.accessors[index]
    dtype = np.dtype(COMPONENT_DTYPES[acc.componentType]).newbyteorder("<")
    size = TYPE_SIZES[acc.type]
    if acc.bufferView is None:
        return np.zeros((acc.count, size))
    data, stride = _view_bytes(doc, path, acc.bufferView, buffers)
    item = dtype.itemsize * size
    stride = stride or item
    offset = acc.byteOffset or 0
    raw = np.frombuffer(data, dtype=np.uint8, count=(acc.count - 1) * stride + item, offset=offset) if acc.count else b""
    if not acc.count:
        return np.zeros((0, size))
    rows = np.lib.stride_tricks.as_strided(np.asarray(raw), shape=(acc.count, item), strides=(stride, 1))
    out = np.ascontiguousarray(rows).view(dtype).reshape(acc.count, size)
    if acc.normalized and dtype.kind in "iu":
        return np.maximum(out.astype(np.float64) / np.iinfo(dtype).max, -1.0)
    return out.astype(np.float64 if dtype.kind == "f" else np.int64)


def _node_matrix(node) -> np.ndarray:
    """A node's local 4x4 matrix (its matrix, else T @ R @ S)."""
    if node.matrix:
        return np.asarray(node.matrix, dtype=np.float64).reshape(4, 4).T
    m = np.eye(4)
    r = quat_to_matrix(np.asarray(node.rotation, dtype=np.float64)) if node.rotation else np.eye(3)
    s = np.asarray(node.scale, dtype=np.float64) if node.scale else np.ones(3)
    m[:3, :3] = r * s
    if node.translation:
        m[:3, 3] = node.translation
    return m


def _gltf_image(doc, path: Path, index: int, buffers: dict) -> Texture | None:
    """An image as a Texture: from a buffer view, a data URI or a file beside (None when missing)."""
    img = doc.images[index]
    name = img.name or f"image{index}"
    if img.bufferView is not None:
        data, _ = _view_bytes(doc, path, img.bufferView, buffers)
        return Texture(name=name, mime=img.mimeType or image_mime(data), data=bytes(data))
    if img.uri and img.uri.startswith("data:"):
        data = base64.b64decode(img.uri.split(",", 1)[1])
        return Texture(name=name, mime=image_mime(data), data=data)
    if img.uri:
        tex = read_texture(path.parent / unquote(img.uri))
        return tex
    return None


def _gltf_materials(doc, path: Path, buffers: dict) -> tuple[Material, ...]:
    """The document's materials: base colour (and its texture), metallic, roughness, sides."""
    images: dict[int, Texture | None] = {}
    out = []
    for k, mat in enumerate(doc.materials or []):
        pbr = mat.pbrMetallicRoughness
        colour = tuple(pbr.baseColorFactor) if pbr and pbr.baseColorFactor else (1.0, 1.0, 1.0, 1.0)
        tex = None
        if pbr and pbr.baseColorTexture is not None and doc.textures:
            source = doc.textures[pbr.baseColorTexture.index].source
            if source is not None:
                if source not in images:
                    images[source] = _gltf_image(doc, path, source, buffers)
                tex = images[source]
        out.append(Material(
            name=mat.name or f"material{k}", base_color=tuple(float(c) for c in colour), texture=tex,
            metallic=float(pbr.metallicFactor if pbr and pbr.metallicFactor is not None else 1.0),
            roughness=float(pbr.roughnessFactor if pbr and pbr.roughnessFactor is not None else 1.0),
            double_sided=bool(mat.doubleSided)))
    return tuple(out)



def read_gltf(path: Path) -> SourceMesh:
    """Every triangle primitive of the default scene, node transforms applied (skinned meshes
    in their bind pose, as the spec says: their node transform is ignored)."""
    import pygltflib

    try:
        doc = pygltflib.GLTF2().load(str(path))
    except Exception as exc:  # pygltflib raises plain exceptions on bad JSON/GLB
        raise InputError(str(path), f"cannot read glTF: {exc}") from None
    buffers: dict = {}
    materials = _gltf_materials(doc, path, buffers)
    parts = _triangle_primitives(doc)
    if not parts:
        raise InputError(str(path), "glTF scene has no triangle meshes")
    verts, faces, normals, uvs, colours, fmat = [], [], [], [], [], []
    offset = 0
    for prim, m in parts:
        p, idx, n, uv, c = _primitive_arrays(doc, path, prim, m, buffers)
        verts.append(p)
        faces.append(idx + offset)
        offset += len(p)
        normals.append(n)
        uvs.append(uv)
        colours.append(c)
        fmat.append(np.full(len(idx), -1 if prim.material is None else int(prim.material), dtype=np.int64))
    materials, fm = with_default_material(materials, np.concatenate(fmat))
    face_materials = fm if materials else None
    return SourceMesh(np.concatenate(verts), np.concatenate(faces).astype(np.int64),
                      joined(normals, verts, 3, 0.0) if all(n is not None for n in normals) else None,
                      joined(uvs, verts, 2, 0.0), joined(colours, verts, 4, 1.0), face_materials, materials)


def _triangle_primitives(doc) -> list[tuple[object, np.ndarray]]:
    """(primitive, world matrix) of every triangle primitive with positions in the default
    scene, breadth first; a skinned mesh is placed at the identity (its bind pose)."""
    scene = doc.scenes[doc.scene or 0] if doc.scenes else None
    stack = [(n, np.eye(4)) for n in (scene.nodes if scene else range(len(doc.nodes)))]
    parts = []
    while stack:
        index, parent = stack.pop(0)
        node = doc.nodes[index]
        world = parent @ _node_matrix(node)
        if node.mesh is not None:
            placed = np.eye(4) if node.skin is not None else world
            for prim in doc.meshes[node.mesh].primitives:
                if (prim.mode if prim.mode is not None else GLTF_TRIANGLES) == GLTF_TRIANGLES and \
                        prim.attributes.POSITION is not None:
                    parts.append((prim, placed))
        stack.extend((c, world) for c in (node.children or []))
    return parts


def _primitive_arrays(doc, path: Path, prim, m: np.ndarray, buffers: dict) -> tuple:
    """(positions placed by `m`, (T, 3) local triangles, unit normals, UVs with v up, RGBA
    colours) of one primitive; None for an attribute it lacks."""
    a = prim.attributes
    p = _accessor(doc, path, a.POSITION, buffers)
    idx = _accessor(doc, path, prim.indices, buffers).reshape(-1, 3) if prim.indices is not None \
        else np.arange(len(p)).reshape(-1, 3)
    normal_m = np.linalg.inv(m[:3, :3]).T
    n = _accessor(doc, path, a.NORMAL, buffers) @ normal_m.T if a.NORMAL is not None else None
    n = n / np.maximum(norm_rows(n)[:, None], MIN_NORMAL_LENGTH) if n is not None else None  # np.linalg.norm's bits
    uv = _accessor(doc, path, a.TEXCOORD_0, buffers) if a.TEXCOORD_0 is not None else None
    uv = np.stack([uv[:, 0], 1.0 - uv[:, 1]], axis=1) if uv is not None else None
    c = _accessor(doc, path, a.COLOR_0, buffers) if a.COLOR_0 is not None else None
    if c is not None and c.shape[1] == 3:
        c = np.concatenate([c, np.ones((len(c), 1))], axis=1)
    return p @ m[:3, :3].T + m[:3, 3], idx, n, uv, c
