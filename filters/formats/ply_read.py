"""PLY, STL and OFF source meshes as pymeshlab reads them, without any cleaning."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from lazyrig.errors import InputError
from lazyrig.formats.source_mesh import SourceMesh, read_texture
from lazyrig.model.rigged import Material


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
        tex = read_texture(path.parent / names[0])
        materials = (Material(name=Path(names[0]).stem, base_color=(1.0, 1.0, 1.0, 1.0), texture=tex),)
        face_materials = np.zeros(len(faces), dtype=np.int64)
    return SourceMesh(verts, faces, None, uvs, colors, face_materials, materials)
