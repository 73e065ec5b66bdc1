"""Binary FBX 7.4 writer for a RiggedMesh (numpy + zlib; no Autodesk SDK, no Blender).

Layout written (one file, version 7400, 32-bit record headers):
header, FBXHeaderExtension, FileId/CreationTime/Creator, GlobalSettings (axes and unit scale
of the input), Documents, References, Definitions, Objects (mesh Model + Geometry, an armature
Null, one LimbNode Model + NodeAttribute per joint, Skin Deformer with one Cluster per joint,
BindPose, per clip an AnimationStack/Layer/CurveNodes/Curves), Connections, Takes (one Take
per clip), footer. A bind-pose-only rig has no stack and no take.
Positions stay in the input's own coordinates and units; GlobalSettings says what they are.
The user's surface goes with the mesh: a UV layer ("UVMap", by polygon vertex, indexed), vertex
colours, a material layer (by polygon) and one Phong Material per material, its base-colour
texture a Texture + Video with the image bytes embedded (Content) and its file name beside.
Each section has its builder: fbx_header (header, GlobalSettings, Documents, Definitions,
Takes), fbx_geometry (mesh, materials, textures), fbx_skeleton (armature, joints, skin, bind
pose), fbx_animation (stacks and curves); fbx_objects links them, fbx_nodes encodes the records.
"""
from __future__ import annotations

import os

import numpy as np

from lazyrig.atomic import write_bytes_atomic
from lazyrig.errors import LazyrigError, OutputError
from lazyrig.formats.fbx_animation import add_animation, clip_keys
from lazyrig.formats.fbx_convert import nominal_rate
from lazyrig.formats.fbx_geometry import add_geometry, add_materials
from lazyrig.formats.fbx_header import definitions, documents, global_settings, header_nodes, takes
from lazyrig.formats.fbx_nodes import Node, encode_document
from lazyrig.formats.fbx_objects import ObjectGraph
from lazyrig.formats.fbx_skeleton import add_bind_pose, add_skeleton, add_skin, unique_names
from lazyrig.model.rigged import RiggedMesh

DEFAULT_TAKE = "Take 001"  # the clip name of a rig whose motion has none
MIN_QUATERNION_NORM = 1e-12  # a rotation quaternion shorter than this has no direction


def _check(rigged: RiggedMesh) -> None:
    """ValueError listing every way `rigged` is inconsistent (shapes, indices, finite values)."""
    v, t, j, f = len(rigged.vertices), len(rigged.faces), rigged.n_joints, rigged.n_frames
    problems = []
    if rigged.vertices.shape != (v, 3) or rigged.normals.shape != (v, 3):
        problems.append("vertices/normals must be (V, 3)")
    if rigged.faces.shape != (t, 3) or (t and (rigged.faces.min() < 0 or rigged.faces.max() >= v)):
        problems.append("faces must be (T, 3) indices into the vertices")
    if j == 0 or rigged.joint_parents.shape != (j,) or rigged.joint_positions.shape != (j, 3):
        problems.append("joint names/parents/positions disagree")
    elif rigged.joint_parents[0] != -1 or np.any(rigged.joint_parents[1:] >= np.arange(1, j)) \
            or np.any(rigged.joint_parents[1:] < 0):
        problems.append("joint parents must be topologically ordered with one root first")
    if rigged.skin_joints.shape != (v, 4) or rigged.skin_weights.shape != (v, 4):
        problems.append("skin must be (V, 4)")
    elif v and rigged.skin_joints.max() >= j:
        problems.append("skin joint index out of range")
    if f < 1 or rigged.anim_rotations.shape != (f, j, 4) or rigged.anim_translations.shape != (f, j, 3):
        problems.append("animation must be (F, J, 4) rotations and (F, J, 3) translations")
    if not rigged.frame_time > 0:
        problems.append("frame_time must be positive")
    if not (np.isfinite(rigged.unit_scale_m) and rigged.unit_scale_m > 0):
        problems.append("unit_scale_m must be a positive number of metres")
    for clip in rigged.clips or ():
        cf = clip.n_frames
        if cf < 1 or clip.rotations.shape != (cf, j, 4) or clip.translations.shape != (cf, j, 3):
            problems.append(f"clip {clip.name!r} must be (F, J, 4) rotations and (F, J, 3) translations")
        elif not clip.frame_time > 0:
            problems.append(f"clip {clip.name!r}: frame_time must be positive")
        elif not (np.isfinite(clip.rotations).all() and np.isfinite(clip.translations).all()):
            problems.append(f"non-finite values in clip {clip.name!r}")
    if rigged.uvs is not None and np.shape(rigged.uvs) != (v, 2):
        problems.append("uvs must be (V, 2)")
    if rigged.colors is not None and np.shape(rigged.colors) != (v, 4):
        problems.append("colors must be (V, 4)")
    if rigged.face_materials is not None and np.shape(rigged.face_materials) != (t,):
        problems.append("face_materials must be (T,)")
    if not problems:
        arrays = (rigged.vertices, rigged.normals, rigged.joint_positions, rigged.skin_weights,
                  rigged.anim_rotations, rigged.anim_translations)
        if not all(np.isfinite(np.asarray(a, dtype=np.float64)).all() for a in arrays):
            problems.append("non-finite values in the rig")
        elif (np.linalg.norm(rigged.anim_rotations, axis=-1) < MIN_QUATERNION_NORM).any():
            problems.append("zero-length rotation quaternion")
    if problems:
        raise ValueError("; ".join(problems))


def build_document(rigged: RiggedMesh) -> list[Node]:
    """The FBX node tree (top-level nodes) for a rigged, animated mesh, section by section."""
    _check(rigged)
    graph = ObjectGraph()
    clips = [clip_keys(c) for c in rigged.animation_clips(default_name=DEFAULT_TAKE)]
    fps = clips[0].fps if clips else nominal_rate(1.0 / rigged.frame_time)
    stop = max((c.stop for c in clips), default=0)
    clip_name = clips[0].name if clips else ""
    mesh_name = str(rigged.name or "lazyrig")
    armature_name = f"{mesh_name}_armature"
    joint_names = unique_names(rigged.joint_names, reserved=(mesh_name, armature_name))
    top = header_nodes() + [global_settings(rigged, fps, stop)] + documents(graph.new_id(), clip_name)
    geom_id, mesh_id = add_geometry(graph, rigged, mesh_name)
    add_materials(graph, rigged, mesh_id)
    skeleton = add_skeleton(graph, rigged, armature_name, joint_names)
    add_skin(graph, rigged, mesh_name, geom_id, joint_names, skeleton.joints)
    add_bind_pose(graph, rigged, mesh_name, mesh_id, skeleton)
    add_animation(graph, rigged, clips, skeleton)
    return top + [definitions(graph.objects), graph.objects, graph.connections, takes(clips, clip_name)]


def fbx_bytes(rigged: RiggedMesh) -> bytes:
    """The complete binary FBX 7.4 file for `rigged`, in memory."""
    return encode_document(build_document(rigged))


def save_fbx(rigged: RiggedMesh, path: str | os.PathLike) -> None:
    """Write `rigged` as binary FBX 7.4 to `path`, atomically (no partial file on failure);
    an unwritable path or an inconsistent rig raises OutputError."""
    try:
        data = fbx_bytes(rigged)
    except (ValueError, OverflowError) as exc:
        raise OutputError(str(path), f"cannot encode FBX: {exc}") from None
    try:
        write_bytes_atomic(path, data)
    except LazyrigError:
        raise
    except OSError as exc:
        raise OutputError(str(path), exc.strerror or str(exc)) from None
