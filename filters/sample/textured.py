"""The sample's textured variant (`write_sample(..., textured=True)`, extra files beside the plain ones).

mannequin_textured.obj (+ .mtl) with a cylindrical UV map about the body's vertical axis (the
seam at the back: vertices of faces across it are split, same position, u + 1), the
mannequin_texture.png checker of two bold colours, and the same mesh as mannequin_textured.glb
(texture embedded) and mannequin_textured.gltf (texture referenced beside it).
"""
from __future__ import annotations

import base64
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from lazyrig.atomic import write_bytes_atomic, write_text_atomic
from lazyrig.mesh.normals import vertex_normals
from lazyrig.report.render import encode_png

if TYPE_CHECKING:
    from lazyrig.sample import Sample

TEXTURE_SIZE = 256  # pixels, square
TEXTURE_CELLS = 8  # checker cells along each side
TEXTURE_COLOURS = ((255, 110, 0), (0, 90, 255))  # orange and blue: hues a lit grey mesh never shows
UV_SEAM_SPREAD = 0.5  # a face whose corners' u spread more than this crosses the seam
UV_DIGITS = 6


def texture_image() -> np.ndarray:
    """(S, S, 3) uint8 checker of TEXTURE_COLOURS."""
    cell = np.arange(TEXTURE_SIZE) * TEXTURE_CELLS // TEXTURE_SIZE
    odd = (cell[:, None] + cell[None, :]) % 2
    return np.asarray(TEXTURE_COLOURS, dtype=np.uint8)[odd]


def textured_mesh(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Vertices, faces and UVs (v up, rounded to UV_DIGITS) of a cylindrical map about the
    vertical axis through the body's centre; the corners of seam-crossing faces with u < 0.5
    become copies with u + 1, so no triangle interpolates across the seam."""
    v = np.asarray(vertices, dtype=np.float64)
    centre = 0.5 * (v.min(axis=0) + v.max(axis=0))
    height = float(np.ptp(v[:, 1]))
    u = np.arctan2(v[:, 0] - centre[0], v[:, 2] - centre[2]) / (2 * np.pi) + 0.5
    uv = np.stack([u, (v[:, 1] - v[:, 1].min()) / height], axis=1)
    f = np.asarray(faces, dtype=np.int64).copy()
    fu = uv[f, 0]
    crossing = np.ptp(fu, axis=1) > UV_SEAM_SPREAD
    low = crossing[:, None] & (fu < 0.5)
    copies, where = np.unique(f[low], return_inverse=True)
    f[low] = len(v) + where.reshape(-1)
    verts = np.concatenate([v, v[copies]])
    uvs = np.concatenate([uv, uv[copies] + np.array([1.0, 0.0])])
    used = np.zeros(len(verts), dtype=bool)
    used[f.ravel()] = True  # a vertex whose every face crossed the seam lives on as its copy only
    remap = np.cumsum(used) - 1
    return verts[used], remap[f], np.round(uvs[used], UV_DIGITS)


def textured_obj_text(vertices: np.ndarray, faces: np.ndarray, uvs: np.ndarray, mtl_name: str, header: str) -> str:
    """OBJ text with `vt`, one per vertex (corners written i/i), and the MTL reference."""
    v = "\n".join("v " + " ".join(f"{c:.6f}" for c in row) for row in vertices)
    t = "\n".join("vt " + " ".join(f"{c:.6f}" for c in row) for row in uvs)
    f = "\n".join("f " + " ".join(f"{i + 1}/{i + 1}" for i in row) for row in faces)
    return f"# {header}\nmtllib {mtl_name}\n{v}\n{t}\nusemtl mannequin\n{f}\n"


def mtl_text(texture_name: str) -> str:
    """The MTL of the textured OBJ: white diffuse under the checker texture."""
    return f"# lazyrig sample material\nnewmtl mannequin\nKd 1.000000 1.000000 1.000000\nd 1.0\nmap_Kd {texture_name}\n"


def textured_gltf(vertices: np.ndarray, faces: np.ndarray, uvs: np.ndarray, png: bytes, *, binary: bool,
                  image_uri: str) -> bytes:
    """A static textured glTF of the mesh: GLB with the PNG embedded, or .gltf with an
    embedded buffer and the PNG referenced by `image_uri` beside it."""
    import pygltflib as g

    pos = np.asarray(vertices, dtype=np.float32)
    parts = [pos, vertex_normals(vertices, faces).astype(np.float32),
             np.stack([uvs[:, 0], 1.0 - uvs[:, 1]], axis=1).astype(np.float32),
             np.asarray(faces, dtype=np.uint32).reshape(-1)]
    blob, views = bytearray(), []
    for k, arr in enumerate(parts + ([np.frombuffer(png, dtype=np.uint8)] if binary else [])):
        while len(blob) % 4:
            blob.append(0)
        target = (g.ELEMENT_ARRAY_BUFFER if k == 3 else g.ARRAY_BUFFER) if k < 4 else None
        views.append(g.BufferView(buffer=0, byteOffset=len(blob), byteLength=arr.nbytes, target=target))
        blob.extend(arr.tobytes())
    while len(blob) % 4:
        blob.append(0)
    n = len(pos)
    accessors = [
        g.Accessor(bufferView=0, componentType=g.FLOAT, count=n, type=g.VEC3,
                   min=[float(x) for x in pos.min(axis=0)], max=[float(x) for x in pos.max(axis=0)]),
        g.Accessor(bufferView=1, componentType=g.FLOAT, count=n, type=g.VEC3),
        g.Accessor(bufferView=2, componentType=g.FLOAT, count=n, type=g.VEC2),
        g.Accessor(bufferView=3, componentType=g.UNSIGNED_INT, count=int(faces.size), type=g.SCALAR),
    ]
    image = g.Image(name="mannequin_texture", bufferView=4, mimeType="image/png") if binary else \
        g.Image(name="mannequin_texture", uri=image_uri)
    doc = g.GLTF2(
        asset=g.Asset(version="2.0", generator="lazyrig sample"), scene=0,
        scenes=[g.Scene(nodes=[0])], nodes=[g.Node(name="mannequin", mesh=0)],
        meshes=[g.Mesh(name="mannequin", primitives=[g.Primitive(
            attributes=g.Attributes(POSITION=0, NORMAL=1, TEXCOORD_0=2), indices=3, material=0)])],
        materials=[g.Material(name="mannequin", pbrMetallicRoughness=g.PbrMetallicRoughness(
            baseColorTexture=g.TextureInfo(index=0), metallicFactor=0.0, roughnessFactor=1.0))],
        textures=[g.Texture(sampler=0, source=0)], images=[image],
        samplers=[g.Sampler(magFilter=g.LINEAR, minFilter=g.LINEAR_MIPMAP_LINEAR, wrapS=g.REPEAT, wrapT=g.REPEAT)],
        accessors=accessors, bufferViews=views, buffers=[g.Buffer(byteLength=len(blob))],
    )
    if binary:
        doc.set_binary_blob(bytes(blob))
        return b"".join(doc.save_to_bytes())
    doc.buffers[0].uri = "data:application/octet-stream;base64," + base64.b64encode(bytes(blob)).decode("ascii")
    return doc.to_json(separators=(",", ":")).encode("utf-8")


def write_textured(out: Path, sample: "Sample") -> dict[str, Path]:
    """The textured variant's files in `out` (see the module docstring), each atomically."""
    paths = {"textured_mesh": out / "mannequin_textured.obj", "material": out / "mannequin_textured.mtl",
             "texture": out / "mannequin_texture.png", "textured_glb": out / "mannequin_textured.glb",
             "textured_gltf": out / "mannequin_textured.gltf"}
    verts, faces, uvs = textured_mesh(sample.vertices, sample.faces)
    png = encode_png(texture_image())
    header = f"lazyrig sample mannequin, textured, pose {sample.pose}, height {sample.height:g} m, Y up, facing +Z"
    write_bytes_atomic(paths["texture"], png)
    write_text_atomic(paths["material"], mtl_text(paths["texture"].name))
    write_text_atomic(paths["textured_mesh"], textured_obj_text(verts, faces, uvs, paths["material"].name, header))
    write_bytes_atomic(paths["textured_glb"], textured_gltf(verts, faces, uvs, png, binary=True, image_uri=""))
    write_bytes_atomic(paths["textured_gltf"], textured_gltf(verts, faces, uvs, png, binary=False,
                                                             image_uri=paths["texture"].name))
    return paths

