"""The user's mesh exactly as given (what gets skinned and exported), read at rig time.

The preparation (`mesh_io.load_mesh`) cleans and welds the mesh for analysis; this module
keeps what the user made: every vertex (an OBJ corner with its own `vt`/`vn` is its own vertex,
so UV seams stay split), faces, normals, UVs, vertex colours, materials and their base-colour
textures (OBJ + MTL `map_Kd`, PLY, glTF/GLB materials and images, embedded or beside the file).
A skinned glTF or FBX gives its meshes in their bind pose; its skins, joints and animations are
dropped (the rig replaces them).

Nothing is cached: the source is re-read from the file, and only used when its sha256 is the one
the preparation saw.
"""
from __future__ import annotations

import base64
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lazyrig.errors import InputError
from lazyrig.model.rigged import Material, Texture

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
JPEG_MAGIC = b"\xff\xd8\xff"
GLTF_TRIANGLES = 4
COMPONENT_DTYPES = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16, 5125: np.uint32, 5126: np.float32}
TYPE_SIZES = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}


@dataclass(frozen=True, eq=False)
class SourceMesh:
    """A triangle mesh with the attributes the user gave, in the file's own coordinates."""

    vertices: np.ndarray  # (V, 3) float64
    faces: np.ndarray  # (T, 3) int64
    normals: np.ndarray | None = None  # (V, 3), as given
    uvs: np.ndarray | None = None  # (V, 2), v up (OBJ/FBX convention)
    colors: np.ndarray | None = None  # (V, 4) in 0..1
    face_materials: np.ndarray | None = None  # (T,) int64 into materials
    materials: tuple[Material, ...] = ()


def image_mime(data: bytes) -> str:
    """MIME type from an image's magic bytes ("" when neither PNG nor JPEG)."""
    if data.startswith(PNG_MAGIC):
        return "image/png"
    if data.startswith(JPEG_MAGIC):
        return "image/jpeg"
    return ""


def _read_texture(path: Path) -> Texture | None:
    """A texture file beside the mesh; None when it is missing (the material keeps its colour)."""
    try:
        data = path.read_bytes()
    except OSError:
        return None
    return Texture(name=path.stem, mime=image_mime(data), data=data, source=str(path))


# --------------------------------------------------------------------------- OBJ / MTL

_OBJ_LINES = {key: re.compile(b"\n" + key + rb" ([^\n]*)") for key in (b"v", b"vt", b"vn", b"f", b"mtllib")}
_OBJ_FACE_OR_MTL = re.compile(rb"\n(f|usemtl) ([^\n]*)")


def _obj_records(data: bytes) -> dict[bytes, list]:
    """Lines by keyword (v, vt, vn, mtllib), bodies without the keyword, comments and line
    ends; f and usemtl in file order under "f|usemtl" as (keyword, body) pairs. Literal
    "\\nv " searches (a ^-anchored multi-line regex is ~5x slower, a Python loop ~10x)."""
    text = b"\n" + data.replace(b"\t", b" ")
    if b"\r" in text:
        text = text.replace(b"\r", b"")
    out: dict[bytes, list] = {key: pattern.findall(text) for key, pattern in _OBJ_LINES.items()}
    out[b"f|usemtl"] = _OBJ_FACE_OR_MTL.findall(text) if b"\nusemtl " in text else []
    for key in (b"v", b"vt", b"vn", b"f", b"mtllib"):
        if b"#" in b"".join(out[key]):  # comments after values
            out[key] = [x.split(b"#")[0] for x in out[key]]
    out[b"f|usemtl"] = [(k, b.split(b"#")[0]) for k, b in out[b"f|usemtl"]]
    return out


def _number_rows(lines: list[bytes], width: int, path: Path, what: str) -> np.ndarray:
    """Rows of the first `width` numbers of each line (numpy parse; a per-line one when ragged)."""
    if not lines:
        return np.zeros((0, width))
    counts = {len(lines[0].split()), len(lines[-1].split())}
    flat = np.fromstring(b" ".join(lines), dtype=np.float64, sep=" ") if len(counts) == 1 else None
    n = counts.pop() if flat is not None else 0
    if flat is not None and n >= width and flat.size == n * len(lines):
        return flat.reshape(len(lines), n)[:, :width] if n == width else flat.reshape(len(lines), n)
    try:
        rows = [[float(x) for x in ln.split()] for ln in lines]
    except ValueError:
        raise InputError(str(path), f"a {what} line is not a list of numbers") from None
    if min(len(r) for r in rows) < width:
        raise InputError(str(path), f"a {what} line has fewer than {width} numbers")
    m = max(len(r) for r in rows)
    return np.array([r + [np.nan] * (m - len(r)) for r in rows])


def _face_corners(lines: list[bytes]) -> tuple[np.ndarray, np.ndarray]:
    """(corner count per face line, (C, 3) v/vt/vn indices with 0 for an absent one)."""
    text = b"\n".join(lines)
    raw = np.frombuffer(text, dtype=np.uint8)
    gap = (raw == 10) | (raw == 32)
    token_at = np.flatnonzero(~gap & np.concatenate([[True], gap[:-1]]))  # first byte of each token
    line_at = np.concatenate([[0], np.flatnonzero(raw == 10) + 1, [len(raw)]])
    counts = np.diff(np.searchsorted(token_at, line_at)).astype(np.int64)
    tokens = text.split()
    blob = b" ".join(tokens).replace(b"//", b"/0/")
    parts = tokens[0].replace(b"//", b"/0/").count(b"/") + 1 if tokens else 1
    if blob.count(b"/") == len(tokens) * (parts - 1):
        idx = np.fromstring(blob.replace(b"/", b" "), dtype=np.int64, sep=" ").reshape(len(tokens), parts)
    else:  # mixed "v", "v/vt" and "v/vt/vn" corners in one file
        rows = [(t.replace(b"//", b"/0/") + b"/0/0").split(b"/")[:3] for t in tokens]
        idx = np.array([[int(x or 0) for x in r] for r in rows], dtype=np.int64)
    out = np.zeros((len(tokens), 3), dtype=np.int64)
    out[:, : idx.shape[1]] = idx[:, :3]
    return counts, out


def _unique_rows(*columns: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """np.unique(rows, axis=0) for non-negative-or--1 integer columns via 1-D int64 keys (a
    structured sort is ~20x slower): (unique rows sorted by the first column, inverse)."""
    key = np.zeros(len(columns[0]), dtype=np.int64)
    for col in columns[::-1]:
        col = np.asarray(col, dtype=np.int64) + 1
        _, dense = np.unique(key, return_inverse=True)
        key = col * (int(dense.max()) + 1 if len(dense) else 1) + dense.reshape(-1)
    uniq, first, inverse = np.unique(key, return_index=True, return_inverse=True)
    rows = np.stack([np.asarray(c, dtype=np.int64)[first] for c in columns], axis=1)
    return rows, inverse.reshape(-1)


def _resolve(index: np.ndarray, count: int) -> np.ndarray:
    """OBJ 1-based (or negative, from the end) indices to 0-based; -1 where absent (0)."""
    out = np.where(index > 0, index - 1, np.where(index < 0, count + index, -1))
    return np.where((out >= 0) & (out < count), out, -1)


def _read_mtl(path: Path) -> dict[str, Material]:
    """Materials of one MTL file: Kd, d / Tr, map_Kd (options before the file name skipped)."""
    try:
        text = path.read_text(encoding="utf-8", errors="replace")
    except OSError:
        return {}
    out: dict[str, dict] = {}
    current = None
    for line in text.splitlines():
        words = line.split("#")[0].split()
        if not words:
            continue
        key, rest = words[0], words[1:]
        if key == "newmtl" and rest:
            current = out.setdefault(" ".join(rest), {"kd": (0.8, 0.8, 0.8), "d": 1.0, "map": None})
        elif current is None:
            continue
        elif key == "Kd" and len(rest) >= 3:
            current["kd"] = tuple(float(x) for x in rest[:3])
        elif key == "d" and rest:
            current["d"] = float(rest[-1])
        elif key == "Tr" and rest:
            current["d"] = 1.0 - float(rest[-1])
        elif key == "map_Kd" and rest:
            current["map"] = line.split("#")[0].strip().split(None, 1)[1].split()[-1]
    mats = {}
    for name, m in out.items():
        tex = _read_texture(path.parent / m["map"]) if m["map"] else None
        colour = (1.0, 1.0, 1.0) if tex is not None and tex.mime else m["kd"]  # a texture replaces Kd in viewers
        mats[name] = Material(name=name, base_color=(*colour, float(m["d"])), texture=tex)
    return mats


def read_obj(path: Path) -> SourceMesh:
    """OBJ with its corners kept: one output vertex per distinct (v, vt, vn) triple."""
    data = path.read_bytes()
    records = _obj_records(data)
    v_rows = _number_rows(records[b"v"], 3, path, "v")
    positions = v_rows[:, :3]
    colours = v_rows[:, 3:6] if v_rows.shape[1] >= 6 and np.isfinite(v_rows[:, 3:6]).all() else None
    uv_all = _number_rows(records[b"vt"], 2, path, "vt")[:, :2]
    vn_all = _number_rows(records[b"vn"], 3, path, "vn")[:, :3]
    items = records[b"f|usemtl"]
    face_lines = records[b"f"]  # the common case (no usemtl): no per-line bookkeeping
    is_mtl = np.array([kind == b"usemtl" for kind, _ in items], dtype=bool)
    names: list[str] = []
    mtl_of_item = np.full(len(items), -1, dtype=np.int64)
    for k in np.flatnonzero(is_mtl):  # one step per usemtl line, not per face
        name = items[k][1].decode("utf-8", "replace").strip()
        if name not in names:
            names.append(name)
        mtl_of_item[k] = names.index(name)
    # Each face takes the last usemtl before it.
    last = np.maximum.accumulate(np.where(is_mtl, np.arange(len(items)), -1)) if len(items) else np.zeros(0, np.int64)
    current = np.where(last >= 0, mtl_of_item[np.maximum(last, 0)], -1)
    if items:
        keep = [k for k, (kind, _) in enumerate(items) if kind == b"f"]
        face_lines = [items[k][1] for k in keep]
        face_mtl = current[keep]
    else:
        face_mtl = np.full(len(face_lines), -1, dtype=np.int64)
    if not face_lines:
        raise InputError(str(path), "mesh has no faces")
    counts, corners = _face_corners(face_lines)
    if (counts < 3).any():
        raise InputError(str(path), "a face has fewer than 3 corners")
    vi = _resolve(corners[:, 0], len(positions))
    ti = _resolve(corners[:, 1], len(uv_all)) if len(uv_all) else np.full(len(vi), -1)
    ni = _resolve(corners[:, 2], len(vn_all)) if len(vn_all) else np.full(len(vi), -1)
    if (vi < 0).any():
        raise InputError(str(path), "face refers to a vertex that does not exist")
    keys, inverse = _unique_rows(vi, ti, ni)
    # Fan triangulation of every polygon: (first, k, k + 1).
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    n_tri = counts - 2
    face_of = np.repeat(np.arange(len(counts)), n_tri)
    k = np.arange(n_tri.sum()) - np.repeat(np.cumsum(n_tri) - n_tri, n_tri) + 1
    tri = np.stack([inverse[starts[face_of]], inverse[starts[face_of] + k], inverse[starts[face_of] + k + 1]], axis=1)
    ok = (tri[:, 0] != tri[:, 1]) & (tri[:, 1] != tri[:, 2]) & (tri[:, 0] != tri[:, 2])
    tri, face_of = tri[ok], face_of[ok]
    uvs = uv_all[np.maximum(keys[:, 1], 0)] if len(uv_all) and (keys[:, 1] >= 0).all() else None
    normals = vn_all[np.maximum(keys[:, 2], 0)] if len(vn_all) and (keys[:, 2] >= 0).all() else None
    colors = None
    if colours is not None:
        colors = np.concatenate([np.clip(colours[keys[:, 0]], 0, 1), np.ones((len(keys), 1))], axis=1)
    library: dict[str, Material] = {}
    for lib in records[b"mtllib"]:
        for name in lib.decode("utf-8", "replace").split():
            library.update(_read_mtl(path.parent / name))
    materials, face_materials = (), None
    if names:
        materials = tuple(library.get(n, Material(name=n)) for n in names)
        fm = np.asarray(face_mtl, dtype=np.int64)[face_of]
        if (fm < 0).any():  # faces before the first usemtl get a default material of their own
            materials = materials + (Material(name="default"),)
            fm = np.where(fm < 0, len(materials) - 1, fm)
        face_materials = fm
    return SourceMesh(positions[keys[:, 0]].astype(np.float64), tri.astype(np.int64), normals, uvs, colors,
                      face_materials, materials)


# --------------------------------------------------------------------------- glTF / GLB

def _buffer_bytes(doc, path: Path, index: int) -> bytes:
    buf = doc.buffers[index]
    if buf.uri is None:
        return doc.binary_blob() or b""
    if buf.uri.startswith("data:"):
        return base64.b64decode(buf.uri.split(",", 1)[1])
    from urllib.parse import unquote

    try:
        return (path.parent / unquote(buf.uri)).read_bytes()
    except OSError as exc:
        raise InputError(str(path), f"cannot read buffer {buf.uri!r}: {exc.strerror}") from None


def _view_bytes(doc, path: Path, view_index: int, buffers: dict) -> tuple[bytes, int | None]:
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
    if node.matrix:
        return np.asarray(node.matrix, dtype=np.float64).reshape(4, 4).T
    from lazyrig.rotations import quat_to_matrix

    m = np.eye(4)
    r = quat_to_matrix(np.asarray(node.rotation, dtype=np.float64)) if node.rotation else np.eye(3)
    s = np.asarray(node.scale, dtype=np.float64) if node.scale else np.ones(3)
    m[:3, :3] = r * s
    if node.translation:
        m[:3, 3] = node.translation
    return m


def _gltf_image(doc, path: Path, index: int, buffers: dict) -> Texture | None:
    from urllib.parse import unquote

    img = doc.images[index]
    name = img.name or f"image{index}"
    if img.bufferView is not None:
        data, _ = _view_bytes(doc, path, img.bufferView, buffers)
        return Texture(name=name, mime=img.mimeType or image_mime(data), data=bytes(data))
    if img.uri and img.uri.startswith("data:"):
        data = base64.b64decode(img.uri.split(",", 1)[1])
        return Texture(name=name, mime=image_mime(data), data=data)
    if img.uri:
        tex = _read_texture(path.parent / unquote(img.uri))
        return tex
    return None


def _gltf_materials(doc, path: Path, buffers: dict) -> tuple[Material, ...]:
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
    if not parts:
        raise InputError(str(path), "glTF scene has no triangle meshes")
    verts, faces, normals, uvs, colours, fmat = [], [], [], [], [], []
    offset = 0
    for prim, m in parts:
        a = prim.attributes
        p = _accessor(doc, path, a.POSITION, buffers)
        idx = _accessor(doc, path, prim.indices, buffers).reshape(-1, 3) if prim.indices is not None \
            else np.arange(len(p)).reshape(-1, 3)
        verts.append(p @ m[:3, :3].T + m[:3, 3])
        faces.append(idx + offset)
        offset += len(p)
        normal_m = np.linalg.inv(m[:3, :3]).T
        n = _accessor(doc, path, a.NORMAL, buffers) @ normal_m.T if a.NORMAL is not None else None
        normals.append(n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-20) if n is not None else None)
        uv = _accessor(doc, path, a.TEXCOORD_0, buffers) if a.TEXCOORD_0 is not None else None
        uvs.append(np.stack([uv[:, 0], 1.0 - uv[:, 1]], axis=1) if uv is not None else None)
        c = _accessor(doc, path, a.COLOR_0, buffers) if a.COLOR_0 is not None else None
        if c is not None and c.shape[1] == 3:
            c = np.concatenate([c, np.ones((len(c), 1))], axis=1)
        colours.append(c)
        fmat.append(np.full(len(idx), -1 if prim.material is None else int(prim.material), dtype=np.int64))

    def joined(items, width, fill):
        if all(x is None for x in items):
            return None
        return np.concatenate([x if x is not None else np.full((len(v), width), fill) for x, v in zip(items, verts)])

    fm = np.concatenate(fmat)
    if (fm < 0).any() and materials:
        materials = materials + (Material(name="default"),)
        fm = np.where(fm < 0, len(materials) - 1, fm)
    face_materials = fm if materials else None
    return SourceMesh(np.concatenate(verts), np.concatenate(faces).astype(np.int64),
                      joined(normals, 3, 0.0) if all(n is not None for n in normals) else None,
                      joined(uvs, 2, 0.0), joined(colours, 4, 1.0), face_materials, materials)


# --------------------------------------------------------------------------- PLY, STL, OFF

def read_with_pymeshlab(path: Path) -> SourceMesh:
    """PLY/STL/OFF as pymeshlab reads them, without any cleaning (per-vertex colours and
    texture coordinates kept; a PLY's `comment TextureFile` becomes the material's texture)."""
    import pymeshlab

    ms = pymeshlab.MeshSet()
    try:
        ms.load_new_mesh(str(path))
    except Exception as exc:
        first = (str(exc).strip().splitlines() or ["unknown error"])[0]
        raise InputError(str(path), f"cannot read mesh: {first}") from None
    m = ms.current_mesh()
    verts = np.array(m.vertex_matrix(), dtype=np.float64)
    faces = np.array(m.face_matrix(), dtype=np.int64)
    colors = np.array(m.vertex_color_matrix(), dtype=np.float64) if m.has_vertex_color() else None
    uvs = np.array(m.vertex_tex_coord_matrix(), dtype=np.float64) if m.has_vertex_tex_coord() else None
    if colors is not None and np.allclose(colors, colors[0]):
        colors = None  # pymeshlab fills a uniform default colour when the file has none
    materials, face_materials = (), None
    names = list(m.textures().keys()) if m.texture_number() else []
    if names and uvs is not None:
        tex = _read_texture(path.parent / names[0])
        materials = (Material(name=Path(names[0]).stem, base_color=(1.0, 1.0, 1.0, 1.0), texture=tex),)
        face_materials = np.zeros(len(faces), dtype=np.int64)
    return SourceMesh(verts, faces, None, uvs, colors, face_materials, materials)


def read_source_mesh(path: str) -> SourceMesh:
    """The mesh at `path` with everything the user gave (see the module docstring)."""
    p = Path(path)
    suffix = p.suffix.lower()
    if suffix == ".obj":
        return read_obj(p)
    if suffix in (".gltf", ".glb"):
        return read_gltf(p)
    if suffix == ".fbx":
        return read_fbx(p)
    return read_with_pymeshlab(p)


# --------------------------------------------------------------------------- onto the source

@dataclass(frozen=True, eq=False)
class Transfer:
    """Per source vertex, the welded (prepared) input vertex it takes its skin from."""

    nearest: np.ndarray  # (V_source,) int64 into the prepared input vertices
    distance: np.ndarray  # (V_source,) float64, input units


def transfer_map(source_vertices: np.ndarray, welded_vertices: np.ndarray) -> Transfer:
    """Nearest welded vertex of every source vertex (cKDTree). Welding only merged vertices at
    one position, so every referenced source vertex finds its own at distance 0, and the split
    copies of a UV seam find the same one: identical weights on both sides of the seam."""
    from scipy.spatial import cKDTree

    tree = cKDTree(np.asarray(welded_vertices, dtype=np.float64), balanced_tree=False, compact_nodes=False)
    d, near = tree.query(np.asarray(source_vertices, dtype=np.float64))
    return Transfer(near.astype(np.int64), d)


# --------------------------------------------------------------------------- FBX

def _fbx_euler(deg) -> np.ndarray:
    from lazyrig.formats.fbx_convert import euler_xyz_to_matrix

    return euler_xyz_to_matrix(np.radians(np.asarray(deg, dtype=np.float64)))


def _fbx_model_matrix(model, parents: dict, models: dict) -> np.ndarray:
    """World matrix of a Model: parent chain of T * PreRotation * R * PostRotation^-1 * S
    (rotation pivots and offsets are not used by the exporters this reads)."""
    from lazyrig.formats.fbx_read import properties70

    m = np.eye(4)
    node, guard = model, 0
    while node is not None and guard < 256:
        p = properties70(node)
        local = np.eye(4)
        r = _fbx_euler(p.get("PreRotation", [0, 0, 0])[-3:]) @ _fbx_euler(p.get("Lcl Rotation", [0, 0, 0])[-3:]) \
            @ _fbx_euler(p.get("PostRotation", [0, 0, 0])[-3:]).T
        local[:3, :3] = r * np.asarray(p.get("Lcl Scaling", [1, 1, 1])[-3:], dtype=np.float64)
        local[:3, 3] = np.asarray(p.get("Lcl Translation", [0, 0, 0])[-3:], dtype=np.float64)
        m = local @ m
        node = models.get(parents.get(node.prop(0)))
        guard += 1
    return m


def _fbx_layer(geom, name: str, data_key: str, index_key: str, n_corners: int, corners_cp: np.ndarray,
               polygon_of: np.ndarray, width: int) -> np.ndarray | None:
    """A layer element as one row per polygon corner (None when absent or of an unknown mapping)."""
    el = geom.find(name)
    if el is None or el.find(data_key) is None:
        return None
    data = np.asarray(el.find(data_key).prop(0), dtype=np.float64).reshape(-1, width)
    mapping = str(el.find("MappingInformationType").prop(0)) if el.find("MappingInformationType") else "ByPolygonVertex"
    reference = str(el.find("ReferenceInformationType").prop(0)) if el.find("ReferenceInformationType") else "Direct"
    index = np.asarray(el.find(index_key).prop(0), dtype=np.int64) if el.find(index_key) is not None and \
        reference in ("IndexToDirect", "Index") else None
    if mapping == "ByPolygonVertex":
        rows = index if index is not None else np.arange(n_corners)
    elif mapping in ("ByVertice", "ByVertex", "ByControlPoint"):
        rows = index[corners_cp] if index is not None else corners_cp
    elif mapping == "ByPolygon":
        rows = index[polygon_of] if index is not None else polygon_of
    elif mapping == "AllSame":
        rows = np.zeros(n_corners, dtype=np.int64)
    else:
        return None
    if len(rows) != n_corners or (len(rows) and (rows.min() < 0 or rows.max() >= len(data))):
        return None
    return data[rows]


def _fbx_texture(doc_objects: dict, children_of: dict, material_id: int, path: Path) -> Texture | None:
    """The texture linked to a material's DiffuseColor, its bytes from the Video's Content or
    from the file it names (relative to the FBX first)."""
    for kind, child, prop in children_of.get(material_id, []):
        tex = doc_objects.get(child)
        if tex is None or tex.name != "Texture" or (prop not in (None, "DiffuseColor", "Maya|baseColor")):
            continue
        names = []
        for _, vid, _ in children_of.get(child, []):
            video = doc_objects.get(vid)
            if video is not None and video.name == "Video":
                content = video.find("Content")
                data = content.prop(0) if content is not None else None
                if isinstance(data, bytes) and data:
                    from lazyrig.formats.fbx_read import split_object_name

                    return Texture(name=split_object_name(video.prop(1))[0] or "texture", mime=image_mime(data), data=data)
                names += [video.find(k).prop(0) for k in ("RelativeFilename", "Filename") if video.find(k) is not None]
        names += [tex.find(k).prop(0) for k in ("RelativeFilename", "FileName") if tex.find(k) is not None]
        for name in names:
            if isinstance(name, str) and name:
                for candidate in (path.parent / name.replace("\\", "/"), path.parent / Path(name.replace("\\", "/")).name):
                    if candidate.is_file():
                        return _read_texture(candidate)
    return None


def read_fbx(path: Path) -> SourceMesh:
    """Binary/ASCII FBX 7.x meshes (lazyrig.formats.fbx_read): every Geometry "Mesh" placed by
    its Model (skinned meshes as bound; clusters, skeletons and animation ignored), one output
    vertex per distinct (control point, UV) corner, UVs, vertex colours, materials by polygon,
    diffuse textures embedded or beside the file."""
    from lazyrig.formats.fbx_read import connections, objects_by_id, properties70, read_fbx_document, split_object_name

    doc = read_fbx_document(path)
    objects = objects_by_id(doc)
    links = connections(doc)
    parent_model, children_of = {}, {}
    for kind, child, parent, prop in links:
        children_of.setdefault(parent, []).append((kind, child, prop))
        if kind == "OO" and objects.get(child) is not None and objects[child].name == "Model":
            parent_model[child] = parent
    models = {uid: o for uid, o in objects.items() if o.name == "Model"}
    verts, faces, uvs, colours, fmat, materials = [], [], [], [], [], []
    mat_index: dict[int, int] = {}
    offset = 0
    for gid, geom in objects.items():
        if geom.name != "Geometry" or geom.prop(2) != "Mesh" or geom.find("Vertices") is None:
            continue
        owner = next((p for k, c, p, _ in links if c == gid and k == "OO" and p in models), None)
        cps = np.asarray(geom.find("Vertices").prop(0), dtype=np.float64).reshape(-1, 3)
        pvi = np.asarray(geom.find("PolygonVertexIndex").prop(0), dtype=np.int64)
        if not len(pvi):
            continue
        ends = pvi < 0
        corners_cp = np.where(ends, ~pvi, pvi)
        if corners_cp.max() >= len(cps):
            raise InputError(str(path), "FBX polygon refers to a vertex that does not exist")
        polygon_of = np.concatenate([[0], np.cumsum(ends)[:-1]])
        n = len(pvi)
        uv = _fbx_layer(geom, "LayerElementUV", "UV", "UVIndex", n, corners_cp, polygon_of, 2)
        col = _fbx_layer(geom, "LayerElementColor", "Colors", "ColorIndex", n, corners_cp, polygon_of, 4)
        uv_key = np.zeros(n, dtype=np.int64)
        if uv is not None:  # corners with equal UVs (to 1e-9) are one
            q = np.round(uv * 1e9).astype(np.int64)
            uv_key = _unique_rows(np.unique(q[:, 0], return_inverse=True)[1].reshape(-1),
                                  np.unique(q[:, 1], return_inverse=True)[1].reshape(-1))[1]
        keys, inverse = _unique_rows(corners_cp, uv_key)
        first = np.zeros(len(keys), dtype=np.int64)
        first[inverse] = np.arange(n)
        model = models.get(owner)
        m = _fbx_model_matrix(model, parent_model, models) if model is not None else np.eye(4)
        if model is not None:
            p = properties70(model)
            g = np.eye(4)
            g[:3, :3] = _fbx_euler(p.get("GeometricRotation", [0, 0, 0])[-3:]) * \
                np.asarray(p.get("GeometricScaling", [1, 1, 1])[-3:], dtype=np.float64)
            g[:3, 3] = np.asarray(p.get("GeometricTranslation", [0, 0, 0])[-3:], dtype=np.float64)
            m = m @ g
        pts = cps[keys[:, 0]]
        verts.append(pts @ m[:3, :3].T + m[:3, 3])
        uvs.append(uv[first] if uv is not None else None)
        colours.append(col[first] if col is not None else None)
        # Polygons fanned into triangles.
        starts = np.concatenate([[0], np.flatnonzero(ends)[:-1] + 1])
        counts = np.flatnonzero(ends) + 1 - starts
        n_tri = np.maximum(counts - 2, 0)
        poly = np.repeat(np.arange(len(counts)), n_tri)
        k = np.arange(n_tri.sum()) - np.repeat(np.cumsum(n_tri) - n_tri, n_tri) + 1
        tri = np.stack([inverse[starts[poly]], inverse[starts[poly] + k], inverse[starts[poly] + k + 1]], axis=1)
        faces.append(tri + offset)
        offset += len(pts)
        # Materials: those linked to the owning Model, in link order, indexed by polygon.
        own = [c for kk, c, _ in children_of.get(owner, []) if objects.get(c) is not None and objects[c].name == "Material"]
        for mid in own:
            if mid not in mat_index:
                mp = properties70(objects[mid])
                colour = [float(x) for x in mp.get("DiffuseColor", mp.get("Diffuse", [0.8, 0.8, 0.8]))[-3:]]
                opacity = float(mp.get("Opacity", [1.0])[-1]) if "Opacity" in mp else 1.0
                tex = _fbx_texture(objects, children_of, mid, path)
                mat_index[mid] = len(materials)
                materials.append(Material(name=split_object_name(objects[mid].prop(1))[0] or f"material{len(materials)}",
                                          base_color=(*((1.0, 1.0, 1.0) if tex is not None and tex.mime else colour), opacity),
                                          texture=tex))
        el = geom.find("LayerElementMaterial")
        local = np.zeros(len(counts), dtype=np.int64)
        if el is not None and el.find("Materials") is not None:
            raw = np.asarray(el.find("Materials").prop(0), dtype=np.int64)
            local = raw if len(raw) == len(counts) else np.full(len(counts), raw[0] if len(raw) else 0)
        lut = np.array([mat_index[mid] for mid in own] or [-1], dtype=np.int64)
        fmat.append(lut[np.clip(local, 0, len(lut) - 1)][poly])
    if not verts:
        raise InputError(str(path), "FBX file has no mesh geometry")

    def joined(items, width, fill):
        if all(x is None for x in items):
            return None
        return np.concatenate([x if x is not None else np.full((len(v), width), fill) for x, v in zip(items, verts)])

    fm = np.concatenate(fmat)
    if materials and (fm < 0).any():
        materials.append(Material(name="default"))
        fm = np.where(fm < 0, len(materials) - 1, fm)
    return SourceMesh(np.concatenate(verts), np.concatenate(faces).astype(np.int64), None,
                      joined(uvs, 2, 0.0), joined(colours, 4, 1.0), fm if materials else None, tuple(materials))


def fbx_declared_frame(path: str) -> tuple[tuple[float, float, float] | None, float | None]:
    """(up axis, metres per unit) an FBX file's GlobalSettings declare (None where absent)."""
    from lazyrig.formats.fbx_read import properties70, read_fbx_document

    gs = read_fbx_document(path).find("GlobalSettings")
    if gs is None:
        return None, None
    p = properties70(gs)
    up = None
    if "UpAxis" in p:
        axis, sign = int(p["UpAxis"][-1]), int(p.get("UpAxisSign", [1])[-1])
        up = tuple(float(sign if k == axis else 0) for k in range(3))
    unit = float(p["UnitScaleFactor"][-1]) / 100.0 if "UnitScaleFactor" in p else None
    return up, unit if unit and unit > 0 else None
