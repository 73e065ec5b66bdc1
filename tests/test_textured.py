"""The user's mesh as given is what gets skinned and exported, in each format's own frame:
the textured sample (OBJ + MTL + PNG, GLB, .gltf) keeps its vertices, UVs, material and
texture through GLB and FBX; the validator, three.js, Blender judge the result; a Z-up
centimetre body comes out of glTF Y-up in metres."""
from __future__ import annotations

import json
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pygltflib as g
import pytest

from lazyrig.pipeline.rig import rig_mesh
from lazyrig.pipeline.units import parse_unit, parse_up
from lazyrig.sample import build_sample, obj_text, write_sample
from lazyrig.sample.textured import TEXTURE_COLOURS
from lazyrig.formats.obj_read import read_obj

from conftest import JS, shared_path, validate_gltf
from local_server import serve_pages

HEIGHT = 1.75
PIXEL_SHARE = 0.01  # each texture colour covers at least this share of the rendered frame


def _accessor(doc: g.GLTF2, index: int) -> np.ndarray:
    acc = doc.accessors[index]
    view = doc.bufferViews[acc.bufferView]
    dtype = {g.FLOAT: np.float32, g.UNSIGNED_SHORT: np.uint16, g.UNSIGNED_INT: np.uint32}[acc.componentType]
    size = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}[acc.type]
    blob = doc.binary_blob()
    start = (view.byteOffset or 0) + (acc.byteOffset or 0)
    return np.frombuffer(blob, dtype=dtype, count=acc.count * size, offset=start).reshape(acc.count, size)


@pytest.fixture(scope="module")
def textured(tmp_path_factory, private_cache):
    """The textured sample rigged from its OBJ, its GLB and its .gltf (GLB + FBX each)."""
    d = tmp_path_factory.mktemp("textured")
    paths = write_sample(d / "sample", "A", HEIGHT, textured=True)
    runs = {}
    for kind in ("textured_mesh", "textured_glb", "textured_gltf"):
        glb, fbx = d / f"{kind}.glb", d / f"{kind}.fbx"
        runs[kind] = (rig_mesh(str(paths[kind]), str(paths["motion"]), outputs=[str(glb), str(fbx)],
                               report_path=str(d / f"{kind}.json")), glb, fbx)
    plain_glb = d / "plain.glb"
    plain = rig_mesh(str(paths["mesh"]), str(paths["motion"]), outputs=[str(plain_glb)])
    return d, paths, runs, (plain, plain_glb)


def test_textured_sample_is_deterministic_and_leaves_the_plain_files_alone(tmp_path):
    a = write_sample(tmp_path / "a", "A", HEIGHT, textured=True)
    b = write_sample(tmp_path / "b", "A", HEIGHT)
    c = write_sample(tmp_path / "c", "A", HEIGHT, textured=True)
    for role in ("mesh", "joints", "motion"):
        assert a[role].read_bytes() == b[role].read_bytes()
    assert set(b) == {"mesh", "joints", "motion"}
    for role in a:
        assert a[role].read_bytes() == c[role].read_bytes(), role
    src = read_obj(a["textured_mesh"])
    assert src.uvs is not None and len(src.materials) == 1
    assert src.materials[0].texture.mime == "image/png"
    assert src.materials[0].texture.data == a["texture"].read_bytes()
    # One vt per v (seam vertices are split in the file itself).
    text = a["textured_mesh"].read_text()
    assert text.count("\nv ") == text.count("\nvt ") == len(src.vertices)


def test_glb_keeps_vertices_uvs_and_embeds_the_texture(textured):
    d, paths, runs, _ = textured
    src = read_obj(paths["textured_mesh"])
    png = paths["texture"].read_bytes()
    reports = validate_gltf([runs[k][1] for k in runs])
    assert all(r["errors"] == 0 and r["warnings"] == 0 for r in reports), reports
    for kind, (run, glb, _) in runs.items():
        doc = g.GLTF2.load(str(glb))
        prim = doc.meshes[0].primitives[0]
        uv = _accessor(doc, prim.attributes.TEXCOORD_0)
        assert len(uv) == len(src.vertices), kind
        # glTF's v runs down the image: the file's (u, v) is (u, 1 - v) in the GLB.
        np.testing.assert_allclose(uv, np.stack([src.uvs[:, 0], 1 - src.uvs[:, 1]], axis=1), atol=1e-6)
        pos = _accessor(doc, prim.attributes.POSITION)
        np.testing.assert_allclose(pos, src.vertices, atol=1e-5)  # Y-up metres already: unchanged
        assert len(doc.images) == 1 and doc.images[0].mimeType == "image/png"
        view = doc.bufferViews[doc.images[0].bufferView]
        blob = doc.binary_blob()
        assert blob[view.byteOffset:view.byteOffset + view.byteLength] == png, kind
        mat = doc.materials[prim.material]
        assert mat.pbrMetallicRoughness.baseColorTexture.index == 0
        assert run.report["export_mesh"]["mesh"] == "source"
        assert run.report["export_mesh"]["unmatched_vertices"] == 0


def test_seam_copies_get_identical_weights_and_the_fit_is_unchanged(textured):
    _, paths, runs, (plain, _) = textured
    run = runs["textured_mesh"][0]
    v = run.rigged.vertices
    _, first, inverse = np.unique(np.round(v, 9), axis=0, return_index=True, return_inverse=True)
    inverse = inverse.reshape(-1)
    split = np.flatnonzero(first[inverse] != np.arange(len(v)))
    assert len(split) > 50  # the seam at the back really split vertices
    np.testing.assert_array_equal(run.rigged.skin_joints[split], run.rigged.skin_joints[first[inverse[split]]])
    np.testing.assert_array_equal(run.rigged.skin_weights[split], run.rigged.skin_weights[first[inverse[split]]])
    # The analysis works on the welded mesh: the same body, textured or not, fits the same.
    for a, b in zip(plain.report["joints"], run.report["joints"]):
        assert a["position"] == b["position"], a["name"]
    assert plain.report["export_mesh"]["vertices"] == len(plain.prepared.input_vertices)


def _render(glb: Path, tmp_path: Path, colours) -> dict:
    chromium = os.environ.get("CHROMIUM", "/usr/bin/chromium")
    if shutil.which("node") is None or not Path(chromium).exists() or not (JS / "node_modules" / "three").is_dir() \
            or not (JS / "node_modules" / "playwright-core").is_dir():
        pytest.skip("node, chromium, three or playwright-core missing (run .ci/install_consumers)")
    spec = ";".join(",".join(str(c) for c in rgb) for rgb in colours)
    with serve_pages(JS, glb.parent) as base:
        url = f"{base}/three_page/index.html?glb=/files/{glb.name}&times=0&keep=1&colours={spec}"
        proc = subprocess.run(["node", str(JS / "three_page" / "run.mjs"), str(tmp_path / f"profile_{glb.stem}"), url,
                               str(tmp_path / f"{glb.stem}.png")], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    result = json.loads(proc.stdout)
    assert result["ok"], result
    if not result.get("rendered"):
        pytest.skip(f"WebGL unavailable: {result.get('renderError')}")
    return result


def test_threejs_renders_the_texture(textured, tmp_path, artifacts_dir):
    _, _, runs, (_, plain_glb) = textured
    glb = runs["textured_mesh"][1]
    result = _render(glb, tmp_path, TEXTURE_COLOURS)
    shutil.copy(tmp_path / f"{glb.stem}.png", artifacts_dir / "threejs_textured.png")
    frame = 640 * 640
    print("texture-coloured pixels:", result["colourPixels"])
    assert result["skinnedMeshes"] == 1
    assert all(n > PIXEL_SHARE * frame for n in result["colourPixels"]), result["colourPixels"]
    # Without the texture the same body shows neither colour (the count measures the texture).
    plain = _render(plain_glb, tmp_path, TEXTURE_COLOURS)
    assert all(n < 0.1 * PIXEL_SHARE * frame for n in plain["colourPixels"]), plain["colourPixels"]


BLENDER_SCRIPT = r'''
import json, sys
import bpy
path = sys.argv[sys.argv.index("--") + 1]
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.import_scene.fbx(filepath=path)
mesh = [o for o in bpy.context.scene.objects if o.type == "MESH"][0]
me = mesh.data
uv = [0.0] * (2 * len(me.loops))
loops = [0] * len(me.loops)
if me.uv_layers:
    me.uv_layers[0].data.foreach_get("uv", uv)
me.loops.foreach_get("vertex_index", loops)
images = []
for m in me.materials:
    for n in m.node_tree.nodes:
        if n.type == "TEX_IMAGE" and n.image is not None:
            images.append({"size": list(n.image.size), "packed": n.image.packed_file is not None,
                           "pixel": list(n.image.pixels[:4])})
print("@@INFO " + json.dumps({"vertices": len(me.vertices), "uv_layers": [u.name for u in me.uv_layers],
                              "materials": [m.name for m in me.materials], "images": images,
                              "uv": uv, "loops": loops}), flush=True)
'''


def test_blender_loads_the_fbx_with_its_uv_layer_material_and_texture(textured, tmp_path):
    if shutil.which("blender") is None:
        pytest.skip("blender not installed")
    _, paths, runs, _ = textured
    src = read_obj(paths["textured_mesh"])
    fbx = tmp_path / "alone" / "textured.fbx"  # no PNG beside it: the texture must be embedded
    fbx.parent.mkdir()
    shutil.copy(runs["textured_mesh"][2], fbx)
    script = tmp_path / "check.py"
    script.write_text(BLENDER_SCRIPT)
    run = subprocess.run(["blender", "-b", "--factory-startup", "--python-exit-code", "1", "--python", str(script),
                          "--", str(fbx)], capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    info = next(json.loads(ln[7:]) for ln in run.stdout.splitlines() if ln.startswith("@@INFO "))
    assert info["vertices"] == len(src.vertices)
    assert info["uv_layers"] == ["UVMap"] and info["materials"] == ["mannequin"]
    assert len(info["images"]) == 1 and info["images"][0]["packed"] and info["images"][0]["size"] == [256, 256]
    uv = np.asarray(info["uv"]).reshape(-1, 2)
    np.testing.assert_allclose(uv, src.uvs[np.asarray(info["loops"])], atol=1e-6)


def _zup_cm_obj(path: Path) -> Path:
    """The sample turned Z up (facing -Y, as Blender users model) and scaled to centimetres."""
    s = build_sample("A", HEIGHT)
    turn = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])  # +90 deg about X
    path.write_text(obj_text(s.vertices @ turn.T * 100.0, s.faces, "sample, Z up, centimetres"))
    return path


def test_zup_centimetre_body_comes_out_of_gltf_y_up_in_metres(tmp_path, private_cache):
    paths = write_sample(tmp_path / "s", "A", HEIGHT)
    mesh = _zup_cm_obj(tmp_path / "zup_cm.obj")
    glb, fbx = tmp_path / "zup.glb", tmp_path / "zup.fbx"
    run = rig_mesh(str(mesh), str(paths["motion"]), outputs=[str(glb), str(fbx)])
    report = validate_gltf([glb])[0]
    assert report["errors"] == 0 and report["warnings"] == 0
    doc = g.GLTF2.load(str(glb))
    pos = _accessor(doc, doc.meshes[0].primitives[0].attributes.POSITION)
    lo, hi = pos.min(axis=0), pos.max(axis=0)
    assert hi[1] - lo[1] == pytest.approx(HEIGHT, abs=1e-4)  # the height, in metres, along +Y
    assert (hi - lo)[[0, 2]].max() < 0.9 * HEIGHT
    assert lo[1] == pytest.approx(0.0, abs=1e-4)  # the sample's feet were at z = 0
    frame = run.report["gltf_frame"]
    assert frame["source_up"] == [0.0, 0.0, 1.0] and frame["source_front"] == [0.0, -1.0, 0.0]
    assert frame["metres_per_unit"] == 0.01
    # The joints and the animation went the same way: the skinned root stays above the floor.
    anim = doc.animations[0]
    channel = next(c for c in anim.channels if c.target.path == "translation" and c.target.node == 0)
    root = _accessor(doc, anim.samplers[channel.sampler].output)
    assert 0.3 * HEIGHT < root[:, 1].min() and root[:, 1].max() < 0.7 * HEIGHT
    # FBX keeps its own coordinates and declares them (Z up, centimetres).
    from lazyrig.formats.fbx_write import build_document
    gs = next(n for n in build_document(run.rigged) if n.name == b"GlobalSettings")
    props = {p.props[0][1][4:].decode(): p.props[-1][1] for p in gs.children[1].children}
    assert int.from_bytes(props["UpAxis"], "little") == 2
    assert np.frombuffer(props["UnitScaleFactor"], "<f8")[0] == pytest.approx(1.0)


def test_up_and_unit_options_override_the_detection(tmp_path, private_cache):
    paths = write_sample(tmp_path / "s", "A", HEIGHT)
    mesh = _zup_cm_obj(tmp_path / "zup_cm.obj")
    glb = tmp_path / "mm.glb"
    run = rig_mesh(str(mesh), str(paths["motion"]), outputs=[str(glb)], up=parse_up("+z"), unit_m=parse_unit("mm"))
    doc = g.GLTF2.load(str(glb))
    pos = _accessor(doc, doc.meshes[0].primitives[0].attributes.POSITION)
    assert np.ptp(pos[:, 1]) == pytest.approx(HEIGHT / 10, abs=1e-5)  # said millimetres: a 17.5 cm body
    assert run.report["gltf_frame"]["unit_source"] == "given" and run.report["gltf_frame"]["up_source"] == "given"
    with pytest.raises(ValueError, match="unknown unit"):
        parse_unit("furlong")
    with pytest.raises(ValueError, match="unknown up axis"):
        parse_up("w")


def test_shared_zup_centimetre_body_stands_as_tall_as_its_decimetre_original(tmp_path, private_cache):
    zup = shared_path("meshes", "makehuman_zup_cm", "mesh.obj")
    base = shared_path("meshes", "makehuman_base", "mesh.obj")
    motion = write_sample(tmp_path / "s", "A", HEIGHT)["motion"]
    heights = []
    for name, mesh in (("zup", zup), ("base", base)):
        glb = tmp_path / f"{name}.glb"
        rig_mesh(str(mesh), str(motion), outputs=[str(glb)])
        r = validate_gltf([glb])[0]
        assert r["errors"] == 0 and r["warnings"] == 0, r
        doc = g.GLTF2.load(str(glb))
        pos = _accessor(doc, doc.meshes[0].primitives[0].attributes.POSITION)
        ext = np.ptp(pos, axis=0)
        assert ext[1] == ext.max()  # Y up
        heights.append(ext[1])
    assert 1.4 < heights[0] < 2.1  # a human height in metres
    assert heights[0] == pytest.approx(heights[1], rel=1e-4)


def test_a_skinned_glb_as_input_gets_its_old_skin_replaced(textured, tmp_path):
    _, paths, runs, _ = textured
    old = runs["textured_mesh"][1]  # a skinned, animated GLB
    glb = tmp_path / "again.glb"
    run = rig_mesh(str(old), str(paths["motion"]), outputs=[str(glb)])
    doc = g.GLTF2.load(str(glb))
    assert len(doc.skins) == 1 and len(doc.animations) == 1
    assert len(doc.nodes) == run.rigged.n_joints + 1  # the new joints and the mesh: nothing of the old rig
    src = read_obj(paths["textured_mesh"])
    assert run.report["export_mesh"]["vertices"] == len(src.vertices)
    assert run.report["export_mesh"]["unmatched_vertices"] == 0


def _check_fbx_input(fbx: Path, motion: Path, out: Path, src) -> None:
    glb = out / f"{fbx.stem}_again.glb"
    run = rig_mesh(str(fbx), str(motion), outputs=[str(glb)])
    r = validate_gltf([glb])[0]
    assert r["errors"] == 0 and r["warnings"] == 0, r
    info = run.report["export_mesh"]
    assert info["vertices"] == len(src.vertices) and info["unmatched_vertices"] == 0 and info["textures"] == 1
    doc = g.GLTF2.load(str(glb))
    prim = doc.meshes[0].primitives[0]
    pos = _accessor(doc, prim.attributes.POSITION)
    assert np.ptp(pos[:, 1]) == pytest.approx(HEIGHT, abs=1e-4)  # Y up, metres
    # Same UV per position as the OBJ (vertex order may differ between readers).
    from scipy.spatial import cKDTree
    uv = _accessor(doc, prim.attributes.TEXCOORD_0)
    expected = np.c_[src.vertices, src.uvs[:, 0], 1 - src.uvs[:, 1]]
    d, near = cKDTree(expected).query(np.c_[pos, uv])
    assert d.max() < 1e-4 and len(np.unique(near)) == len(src.vertices)  # one-to-one
    assert len(doc.images) == 1 and len(doc.skins) == 1 and len(doc.animations) == 1


def test_an_fbx_mesh_as_input_keeps_its_uvs_and_texture(textured, tmp_path):
    """lazyrig's own skinned FBX read back as a mesh (fbx_read): old skin dropped, UVs and the
    embedded texture kept."""
    _, paths, runs, _ = textured
    fbx = tmp_path / "own.fbx"  # no PNG beside it: the embedded Content is used
    shutil.copy(runs["textured_mesh"][2], fbx)
    _check_fbx_input(fbx, paths["motion"], tmp_path, read_obj(paths["textured_mesh"]))


def test_a_blender_exported_fbx_as_input(textured, tmp_path):
    """Blender's own FBX (Model scaled 100, centimetre units, texture embedded) as the mesh."""
    if shutil.which("blender") is None:
        pytest.skip("blender not installed")
    _, paths, _, _ = textured
    fbx = tmp_path / "from_blender.fbx"
    expr = ("import bpy; bpy.ops.wm.read_factory_settings(use_empty=True); "
            f"bpy.ops.import_scene.obj(filepath={str(paths['textured_mesh'])!r}); "
            f"bpy.ops.export_scene.fbx(filepath={str(fbx)!r}, path_mode='COPY', embed_textures=True)")
    run = subprocess.run(["blender", "-b", "--factory-startup", "--python-exit-code", "1", "--python-expr", expr],
                         capture_output=True, text=True, timeout=600)
    assert run.returncode == 0 and fbx.exists(), run.stdout[-2000:] + run.stderr[-2000:]
    _check_fbx_input(fbx, paths["motion"], tmp_path, read_obj(paths["textured_mesh"]))


def test_a_ply_keeps_its_vertex_colours_and_uvs(tmp_path, private_cache):
    import pymeshlab

    paths = write_sample(tmp_path / "s", "A", HEIGHT, textured=True)
    src = read_obj(paths["textured_mesh"])
    colours = np.c_[(src.vertices - src.vertices.min(0)) / np.ptp(src.vertices, 0), np.ones(len(src.vertices))]
    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(vertex_matrix=src.vertices, face_matrix=src.faces.astype(np.int32),
                               v_color_matrix=colours, v_tex_coords_matrix=src.uvs))
    ply = tmp_path / "coloured.ply"
    ms.save_current_mesh(str(ply), save_vertex_color=True, save_vertex_coord=True, binary=True)
    glb, fbx = tmp_path / "coloured.glb", tmp_path / "coloured.fbx"
    run = rig_mesh(str(ply), str(paths["motion"]), outputs=[str(glb), str(fbx)])
    r = validate_gltf([glb])[0]
    assert r["errors"] == 0 and r["warnings"] == 0, r
    doc = g.GLTF2.load(str(glb))
    prim = doc.meshes[0].primitives[0]
    np.testing.assert_allclose(_accessor(doc, prim.attributes.POSITION), src.vertices, atol=1e-5)
    np.testing.assert_allclose(_accessor(doc, prim.attributes.COLOR_0), colours, atol=1 / 255)  # 8-bit in the PLY
    np.testing.assert_allclose(_accessor(doc, prim.attributes.TEXCOORD_0)[:, 0], src.uvs[:, 0], atol=1e-6)
    assert run.report["export_mesh"]["colors"] and run.report["export_mesh"]["vertices"] == len(src.vertices)


def test_obj_reader_keeps_corners_polygons_groups_and_colours(tmp_path):
    (tmp_path / "m.mtl").write_text("newmtl red\nKd 1 0 0\nnewmtl half # comment\nKd 0 0 1\nd 0.5\n")
    (tmp_path / "m.obj").write_text(
        "mtllib m.mtl\n"
        "v 0 0 0 1 0 0\nv 1 0 0 0 1 0\nv 1 1 0 0 0 1\nv 0 1 0 1 1 1\r\n"
        "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nvt 0.5 0.5\n"
        "vn 0 0 1\n"
        "usemtl red\nf 1/1/1 2/2/1 3/3/1 4/4/1\n"       # a quad: two triangles
        "usemtl half\nf -4/5/1 -2/3/1 -1/4/1  # vertex 1 again with another vt: a split corner\n")
    src = read_obj(tmp_path / "m.obj")
    assert len(src.vertices) == 5 and len(src.faces) == 3  # 4 corners + vertex 1 with vt 5
    np.testing.assert_allclose(src.vertices[src.faces].sum(axis=1)[0], [2, 1, 0])
    assert [m.name for m in src.materials] == ["red", "half"]
    assert src.materials[1].base_color == (0.0, 0.0, 1.0, 0.5)
    np.testing.assert_array_equal(src.face_materials, [0, 0, 1])
    np.testing.assert_allclose(src.colors[:, :3][np.argsort(src.uvs[:, 0] + 10 * src.uvs[:, 1])][0], [1, 0, 0])
    assert src.normals is not None and np.allclose(src.normals, [0, 0, 1])
    split = np.flatnonzero((src.vertices == 0).all(axis=1))
    assert len(split) == 2 and {tuple(src.uvs[k]) for k in split} == {(0.0, 0.0), (0.5, 0.5)}


def test_a_changed_source_falls_back_to_the_welded_mesh_and_says_so(tmp_path, private_cache):
    from lazyrig.pipeline.assemble import build_rigged_mesh, export_surface, fit_motion_skeleton
    from lazyrig.mesh.prepare import prepare_cached
    from lazyrig.formats.motion_io import read_motion
    from lazyrig.skin.attach import skin_prepared

    paths = write_sample(tmp_path / "s", "A", HEIGHT, textured=True)
    prepared = prepare_cached(str(paths["textured_mesh"]))
    fit = fit_motion_skeleton(prepared, read_motion(paths["motion"]))
    skin = skin_prepared(prepared, fit.positions, fit.parents, fit.roles)
    paths["textured_mesh"].write_text(paths["textured_mesh"].read_text() + "# edited\n")
    surface = export_surface(prepared, skin)
    assert surface.info["mesh"] == "welded" and "changed" in surface.info["reason"]
    assert len(surface.vertices) == len(prepared.input_vertices)
    rig = build_rigged_mesh(prepared, read_motion(paths["motion"]), fit, skin)
    assert rig.uvs is None and rig.materials == ()
