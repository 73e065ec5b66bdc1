"""Blender's automatic weights (bone heat) for meshes and skeletons given as arrays.

Run headless: blender -b --factory-startup --python bench/blender_bone_heat.py -- JOBS.json
JOBS.json is a list of {"in": A.json, "out": B.json} (JSON: Debian's Blender runs on the system
Python, which has no numpy). A.json holds vertices (V, 3), faces (F, 3), heads (J, 3), tails
(J, 3) and parents (J,); B.json gets joint_index (V, 4) and weight (V, 4) in the input vertex order (the mesh is built from the arrays with from_pydata, never through
an importer, so no vertex is reordered or split). Rows with no weight are all zero (bone heat
failed there, as Blender reports).
"""
import json
import os
import sys

import bpy

MAX_INFLUENCES = 4


def build(verts, faces, heads, tails, parents):
    """The mesh object and an armature with one bone per joint (bone j named j%05d)."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    mesh = bpy.data.meshes.new("body")
    mesh.from_pydata(verts, [], faces)
    mesh.update()
    body = bpy.data.objects.new("body", mesh)
    scene.collection.objects.link(body)
    arm_data = bpy.data.armatures.new("rig")
    rig = bpy.data.objects.new("rig", arm_data)
    scene.collection.objects.link(rig)
    bpy.context.view_layer.objects.active = rig
    bpy.ops.object.mode_set(mode="EDIT")
    bones = []
    for j in range(len(heads)):
        eb = arm_data.edit_bones.new("j%05d" % j)
        eb.head = heads[j]
        eb.tail = tails[j]
        bones.append(eb)
    for j, p in enumerate(parents):
        if p >= 0:
            bones[j].parent = bones[int(p)]
            bones[j].use_connect = False
    bpy.ops.object.mode_set(mode="OBJECT")
    return body, rig


def bone_heat(body, rig):
    """Parent with automatic weights, as a user would (Ctrl+P > With Automatic Weights)."""
    bpy.ops.object.select_all(action="DESELECT")
    body.select_set(True)
    rig.select_set(True)
    bpy.context.view_layer.objects.active = rig
    bpy.ops.object.parent_set(type="ARMATURE_AUTO")


def read_weights(body, n_joints):
    """Top-4 vertex-group weights per vertex, in the mesh's (= input) vertex order."""
    group_joint = {g.index: int(g.name[1:]) for g in body.vertex_groups}
    v = len(body.data.vertices)
    joints = [[0] * MAX_INFLUENCES for _ in range(v)]
    weights = [[0.0] * MAX_INFLUENCES for _ in range(v)]
    for vert in body.data.vertices:
        pairs = sorted(((g.weight, group_joint[g.group]) for g in vert.groups if g.weight > 0), reverse=True)[:MAX_INFLUENCES]
        for k, (w, j) in enumerate(pairs):
            joints[vert.index][k] = j
            weights[vert.index][k] = w
    return joints, weights


def main():
    jobs = json.load(open(sys.argv[sys.argv.index("--") + 1]))
    for job in jobs:
        with open(job["in"]) as f:
            d = json.load(f)
        body, rig = build(d["vertices"], d["faces"], d["heads"], d["tails"], d["parents"])
        bone_heat(body, rig)
        joints, weights = read_weights(body, len(d["heads"]))
        with open(job["out"] + ".part", "w") as f:
            json.dump({"joint_index": joints, "weight": weights}, f)
        os.replace(job["out"] + ".part", job["out"])
        print("bone heat done:", job["out"], flush=True)


main()
