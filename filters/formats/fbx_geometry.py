"""The FBX mesh: its Geometry (vertices, triangles, normals, UV / colour / material layers) and
Model, and one Phong Material per rig material with its base-colour Texture and Video (the image
bytes embedded, its file name beside)."""
from __future__ import annotations

import os

import numpy as np

from lazyrig.formats.fbx_nodes import Node, array, f64, i32, i64, object_name, p_node, prop, prop_vec, raw, string
from lazyrig.formats.fbx_objects import ObjectGraph
from lazyrig.model.rigged import RiggedMesh

TEXTURE_EXTENSIONS = {"image/png": ".png", "image/jpeg": ".jpg"}


def add_geometry(graph: ObjectGraph, rigged: RiggedMesh, mesh_name: str) -> tuple[int, int]:
    """The Geometry and its Mesh Model (linked to the root); returns (geometry id, model id)."""
    geom_id, mesh_id = graph.new_id(), graph.new_id()
    geom = graph.add(b"Geometry", i64(geom_id), object_name(mesh_name, "Geometry"), string("Mesh"))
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
    graph.model(mesh_id, mesh_name, "Mesh", (0, 0, 0))
    graph.connect(mesh_id, 0)
    graph.connect(geom_id, mesh_id)
    return geom_id, mesh_id


def _surface_layers(geom: Node, rigged: RiggedMesh) -> list[str]:
    """UV, vertex-colour and material layer elements of the Geometry; returns their types."""
    corners = np.asarray(rigged.faces, dtype=np.int64).ravel()
    kinds = []
    if rigged.uvs is not None:
        uv = np.asarray(rigged.uvs, dtype=np.float64)[:, :2]
        kinds.append(_corner_layer(geom, "LayerElementUV", "UVMap", (b"UV", uv), (b"UVIndex", corners)))
    if rigged.colors is not None:
        colors = np.clip(np.asarray(rigged.colors, dtype=np.float64), 0.0, 1.0)
        kinds.append(_corner_layer(geom, "LayerElementColor", "Col", (b"Colors", colors), (b"ColorIndex", corners)))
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


def _corner_layer(geom: Node, kind: str, name: str, data: tuple[bytes, np.ndarray], index: tuple[bytes, np.ndarray]) -> str:
    """A by-polygon-vertex, index-to-direct layer element of (key, values); returns its type."""
    layer = geom.add(kind.encode(), i32(0))
    layer.add(b"Version", i32(101))
    layer.add(b"Name", string(name))
    layer.add(b"MappingInformationType", string("ByPolygonVertex"))
    layer.add(b"ReferenceInformationType", string("IndexToDirect"))
    layer.add(data[0], array(b"d", data[1]))
    layer.add(index[0], array(b"i", index[1]))
    return kind


def add_materials(graph: ObjectGraph, rigged: RiggedMesh, mesh_id: int) -> None:
    """One Material per rig material (in layer order, linked to the mesh Model), each texture
    a Texture linked to DiffuseColor and a Video holding the image bytes (one per image)."""
    videos: dict[int, tuple[int, str]] = {}
    for k, mat in enumerate(rigged.materials):
        mat_id = _material(graph, mat, mat.name or f"material{k}")
        graph.connect(mat_id, mesh_id)
        tex = mat.texture
        if tex is None or not tex.data:
            continue
        if id(tex) not in videos:
            videos[id(tex)] = _video(graph, tex, k)
        video_id, file_name = videos[id(tex)]
        tex_id = _texture(graph, tex, file_name)
        graph.connect(video_id, tex_id)
        graph.connect(tex_id, mat_id, "DiffuseColor")


def _material(graph: ObjectGraph, mat, name: str) -> int:
    """A Phong Material of the base colour and opacity; returns its id."""
    mat_id = graph.new_id()
    node = graph.add(b"Material", i64(mat_id), object_name(name, "Material"), string(""))
    node.add(b"Version", i32(102))
    node.add(b"ShadingModel", string("Phong"))
    node.add(b"MultiLayer", i32(0))
    p70 = p_node(node)
    prop_vec(p70, "DiffuseColor", "Color", mat.base_color[:3])
    prop(p70, "DiffuseFactor", "Number", "", "A", f64(1.0))
    prop(p70, "TransparencyFactor", "Number", "", "A", f64(1.0 - float(mat.base_color[3])))
    prop(p70, "Opacity", "Number", "", "A", f64(float(mat.base_color[3])))
    prop_vec(p70, "SpecularColor", "Color", (0.0, 0.0, 0.0))
    return mat_id


def _video(graph: ObjectGraph, tex, k: int) -> tuple[int, str]:
    """A Video holding the image bytes; returns (its id, the image's file name)."""
    video_id = graph.new_id()
    file_name = (tex.name or f"texture{k}") + TEXTURE_EXTENSIONS.get(tex.mime, "")
    if tex.source:
        file_name = os.path.basename(tex.source)
    video = graph.add(b"Video", i64(video_id), object_name(tex.name or file_name, "Video"), string("Clip"))
    video.add(b"Type", string("Clip"))
    prop(p_node(video), "Path", "KString", "XRefUrl", "", string(file_name))
    video.add(b"UseMipMap", i32(0))
    video.add(b"Filename", string(file_name))
    video.add(b"RelativeFilename", string(file_name))
    video.add(b"Content", raw(tex.data))
    return video_id, file_name


def _texture(graph: ObjectGraph, tex, file_name: str) -> int:
    """A Texture on the UVMap layer showing the Video of `file_name`; returns its id."""
    tex_id = graph.new_id()
    texture = graph.add(b"Texture", i64(tex_id), object_name(tex.name or file_name, "Texture"), string(""))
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
    return tex_id
