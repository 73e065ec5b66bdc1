"""Render skinned, animated FBX files at given points of their clip with Blender's workbench, headless.

Run: blender -b --factory-startup --python bench/blender_sheet.py -- JOBS.json
JOBS.json: {"size": pixels, "jobs": [{"fbx": A.fbx, "shares": [0..1 of the clip...], "out": [B.bmp...]}]}.
Each FBX is imported with Blender's own FBX importer (its armature, skin and action; Debian's
Blender has no numpy, which its glTF importer needs) and
seen from the front (-Y, Blender's Z up) by an orthographic camera that frames the posed mesh;
one uncompressed BMP per time (the bench assembles them into its contact sheet).
"""
import json
import sys

import bpy
from mathutils import Vector

MARGIN = 1.15  # the camera frames the posed mesh's bounding box with this much room


def load(fbx):
    """Empty scene, the FBX imported, workbench set up; the mesh objects."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.import_scene.fbx(filepath=fbx)
    scene = bpy.context.scene
    scene.render.engine = "BLENDER_WORKBENCH"
    scene.display.shading.light = "STUDIO"
    scene.display.shading.color_type = "SINGLE"
    scene.display.shading.single_color = (0.8, 0.75, 0.7)
    scene.display.shading.show_cavity = True
    scene.render.film_transparent = False
    scene.world = bpy.data.worlds.new("white")
    scene.world.color = (1.0, 1.0, 1.0)
    scene.render.image_settings.file_format = "BMP"
    scene.render.image_settings.color_mode = "RGB"
    return [o for o in scene.objects if o.type == "MESH"]


def posed_box(meshes):
    """Centre and largest half extent of the evaluated (posed) meshes' world bounding box."""
    deps = bpy.context.evaluated_depsgraph_get()
    pts = []
    for o in meshes:
        ev = o.evaluated_get(deps)
        pts += [ev.matrix_world @ Vector(c) for c in ev.bound_box]
    lo = Vector([min(p[i] for p in pts) for i in range(3)])
    hi = Vector([max(p[i] for p in pts) for i in range(3)])
    return (lo + hi) / 2, max(hi[0] - lo[0], hi[2] - lo[2]) / 2


def camera(centre, half, size):
    """An orthographic camera on -Y looking at `centre`, square image of `size` pixels."""
    scene = bpy.context.scene
    cam = bpy.data.objects.get("sheet_cam")
    if cam is None:
        cam = bpy.data.objects.new("sheet_cam", bpy.data.cameras.new("sheet_cam"))
        scene.collection.objects.link(cam)
    cam.data.type = "ORTHO"
    cam.data.ortho_scale = 2 * half * MARGIN
    cam.location = centre + Vector((0.0, -10.0 * max(half, 1e-3), 0.0))
    cam.rotation_euler = (1.5707963, 0.0, 0.0)
    cam.data.clip_end = 100.0 * max(half, 1e-3)
    scene.camera = cam
    scene.render.resolution_x = scene.render.resolution_y = size
    scene.render.resolution_percentage = 100


def main():
    spec = json.load(open(sys.argv[sys.argv.index("--") + 1]))
    for job in spec["jobs"]:
        meshes = load(job["fbx"])
        scene = bpy.context.scene
        start, end = bpy.data.actions[0].frame_range if bpy.data.actions else (0.0, 0.0)
        for share, out in zip(job["shares"], job["out"]):
            scene.frame_set(int(round(start + share * (end - start))))
            camera(*posed_box(meshes), spec["size"])
            scene.render.filepath = out
            bpy.ops.render.render(write_still=True)
        print("rendered", job["fbx"], flush=True)


main()
