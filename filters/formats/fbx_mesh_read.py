"""FBX source meshes (binary or ASCII 7.x, node tree from :mod:`.fbx_read`): every Geometry
"Mesh" placed by its Model (skinned meshes as bound; clusters, skeletons and animation ignored),
UVs, vertex colours, materials by polygon, diffuse textures embedded or beside the file; and
what an FBX file declares of its axes and unit."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lazyrig.errors import InputError
from lazyrig.formats.fbx_read import connections, objects_by_id, properties70, read_fbx_document, split_object_name
from lazyrig.formats.fbx_transform import fbx_rotation, local_matrices, static_channels, vec3
from lazyrig.formats.source_mesh import (SourceMesh, fan_triangles, image_mime, joined, read_texture, unique_rows,
                                         with_default_material)
from lazyrig.model.rigged import Material, Texture

UV_RESOLUTION = 1e9  # corners whose UVs agree to 1 / this are one vertex
MAX_MODEL_DEPTH = 256  # a parent chain longer than this is a damaged (cyclic) hierarchy
FBX_DEFAULT_DIFFUSE = (0.8, 0.8, 0.8)  # the SDK's DiffuseColor when a material gives none
CM_PER_M = 100.0  # FBX's UnitScaleFactor counts centimetres per unit


@dataclass
class _Links:
    """The document's objects and how they connect."""

    objects: dict
    links: list
    models: dict  # Model objects by id
    parent_model: dict[int, int]  # Model id -> its parent's id
    children_of: dict[int, list]  # parent id -> [(kind, child, property)]


def _model_matrix(model, links: _Links, path: str) -> np.ndarray:
    """World matrix of a Model: its parent chain of FBX node transforms (fbx_transform), times
    its geometric transform (which applies to its own geometry only)."""
    m = np.eye(4)
    node, guard = model, 0
    while node is not None and guard < MAX_MODEL_DEPTH:
        p = properties70(node)
        m = local_matrices(p, static_channels(p, path), path)[0] @ m
        node = links.models.get(links.parent_model.get(node.prop(0)))
        guard += 1
    p = properties70(model)
    g = np.eye(4)
    g[:3, :3] = fbx_rotation(vec3(p, "GeometricRotation", (0.0, 0.0, 0.0), path), "XYZ") * \
        vec3(p, "GeometricScaling", (1.0, 1.0, 1.0), path)
    g[:3, 3] = vec3(p, "GeometricTranslation", (0.0, 0.0, 0.0), path)
    return m @ g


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
                    return Texture(name=split_object_name(video.prop(1))[0] or "texture", mime=image_mime(data), data=data)
                names += [video.find(k).prop(0) for k in ("RelativeFilename", "Filename") if video.find(k) is not None]
        names += [tex.find(k).prop(0) for k in ("RelativeFilename", "FileName") if tex.find(k) is not None]
        for name in names:
            if isinstance(name, str) and name:
                for candidate in (path.parent / name.replace("\\", "/"), path.parent / Path(name.replace("\\", "/")).name):
                    if candidate.is_file():
                        return read_texture(candidate)
    return None


def read_fbx(path: Path) -> SourceMesh:
    """Binary/ASCII FBX 7.x meshes: one output vertex per distinct (control point, UV) corner
    of every Geometry "Mesh", placed by its Model, with its materials by polygon."""
    doc = read_fbx_document(path)
    links = _links(doc)
    verts, faces, uvs, colours, fmat, materials = [], [], [], [], [], []
    mat_index: dict[int, int] = {}
    offset = 0
    for gid, geom in links.objects.items():
        if geom.name != "Geometry" or geom.prop(2) != "Mesh" or geom.find("Vertices") is None:
            continue
        owner = next((p for k, c, p, _ in links.links if c == gid and k == "OO" and p in links.models), None)
        part = _geometry_part(geom, links.models.get(owner), links, path)
        if part is None:
            continue
        pts, tri, uv, col, counts, poly = part
        verts.append(pts)
        uvs.append(uv)
        colours.append(col)
        faces.append(tri + offset)
        offset += len(pts)
        lut = _owner_materials(links, owner, mat_index, materials, path)
        fmat.append(lut[np.clip(_polygon_materials(geom, len(counts)), 0, len(lut) - 1)][poly])
    if not verts:
        raise InputError(str(path), "FBX file has no mesh geometry")
    materials, fm = with_default_material(tuple(materials), np.concatenate(fmat))
    return SourceMesh(np.concatenate(verts), np.concatenate(faces).astype(np.int64), None,
                      joined(uvs, verts, 2, 0.0), joined(colours, verts, 4, 1.0), fm if materials else None, materials)


def _links(doc) -> _Links:
    """The objects by id, the connections, and the Model hierarchy of a document."""
    objects = objects_by_id(doc)
    links = connections(doc)
    parent_model, children_of = {}, {}
    for kind, child, parent, prop in links:
        children_of.setdefault(parent, []).append((kind, child, prop))
        if kind == "OO" and objects.get(child) is not None and objects[child].name == "Model":
            parent_model[child] = parent
    models = {uid: o for uid, o in objects.items() if o.name == "Model"}
    return _Links(objects, links, models, parent_model, children_of)


def _geometry_part(geom, model, links: _Links, path: Path) -> tuple | None:
    """(placed vertices, (T, 3) local triangles, UVs, colours, corners per polygon, polygon of
    each triangle) of one Geometry; None when it has no polygons."""
    cps = np.asarray(geom.find("Vertices").prop(0), dtype=np.float64).reshape(-1, 3)
    pvi = np.asarray(geom.find("PolygonVertexIndex").prop(0), dtype=np.int64)
    if not len(pvi):
        return None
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
        q = np.round(uv * UV_RESOLUTION).astype(np.int64)
        uv_key = unique_rows(np.unique(q[:, 0], return_inverse=True)[1].reshape(-1),
                             np.unique(q[:, 1], return_inverse=True)[1].reshape(-1))[1]
    keys, inverse = unique_rows(corners_cp, uv_key)
    first = np.zeros(len(keys), dtype=np.int64)
    first[inverse] = np.arange(n)
    m = _model_matrix(model, links, str(path)) if model is not None else np.eye(4)
    pts = cps[keys[:, 0]]
    counts = np.diff(np.concatenate([[0], np.flatnonzero(ends) + 1]))
    tri, poly = fan_triangles(counts, inverse)
    return (pts @ m[:3, :3].T + m[:3, 3], tri, uv[first] if uv is not None else None,
            col[first] if col is not None else None, counts, poly)


def _owner_materials(links: _Links, owner, mat_index: dict[int, int], materials: list[Material],
                     path: Path) -> np.ndarray:
    """Global material index of each Material linked to the owning Model, in link order ([-1]
    when none); new ones are appended to `materials`."""
    objects = links.objects
    own = [c for kk, c, _ in links.children_of.get(owner, []) if objects.get(c) is not None and objects[c].name == "Material"]
    for mid in own:
        if mid not in mat_index:
            mp = properties70(objects[mid])
            colour = [float(x) for x in mp.get("DiffuseColor", mp.get("Diffuse", FBX_DEFAULT_DIFFUSE))[-3:]]
            opacity = float(mp.get("Opacity", [1.0])[-1]) if "Opacity" in mp else 1.0
            tex = _fbx_texture(objects, links.children_of, mid, path)
            mat_index[mid] = len(materials)
            materials.append(Material(name=split_object_name(objects[mid].prop(1))[0] or f"material{len(materials)}",
                                      base_color=(*((1.0, 1.0, 1.0) if tex is not None and tex.mime else colour), opacity),
                                      texture=tex))
    return np.array([mat_index[mid] for mid in own] or [-1], dtype=np.int64)


def _polygon_materials(geom, n_polygons: int) -> np.ndarray:
    """The LayerElementMaterial index of each polygon (one for all when it gives one)."""
    el = geom.find("LayerElementMaterial")
    local = np.zeros(n_polygons, dtype=np.int64)
    if el is not None and el.find("Materials") is not None:
        raw = np.asarray(el.find("Materials").prop(0), dtype=np.int64)
        local = raw if len(raw) == n_polygons else np.full(n_polygons, raw[0] if len(raw) else 0)
    return local


def fbx_declared_frame(path: str) -> tuple[tuple[float, float, float] | None, float | None]:
    """(up axis, metres per unit) an FBX file's GlobalSettings declare (None where absent)."""
    gs = read_fbx_document(path).find("GlobalSettings")
    if gs is None:
        return None, None
    p = properties70(gs)
    up = None
    if "UpAxis" in p:
        axis, sign = int(p["UpAxis"][-1]), int(p.get("UpAxisSign", [1])[-1])
        up = tuple(float(sign if k == axis else 0) for k in range(3))
    unit = float(p["UnitScaleFactor"][-1]) / CM_PER_M if "UnitScaleFactor" in p else None
    return up, unit if unit and unit > 0 else None
