"""MATCH, ATTACH and COMPUTE_TRANS put together: the motion's skeleton fitted in the prepared
mesh, the user's own mesh skinned to it, the frames retargeted, and a picture of the fit."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lazyrig.errors import LazyrigError
from lazyrig.fit.match import SkeletonFit, fit_skeleton, motion_to_working
from lazyrig.fit.thresholds import FIT_THRESHOLDS
from lazyrig.mesh.normals import vertex_normals
from lazyrig.formats.mesh_read import Transfer, read_source_mesh, transfer_map
from lazyrig.formats.source_mesh import SourceMesh
from lazyrig.mesh.file_stamp import remembered_sha256
from lazyrig.mesh.io import read_as_exported
from lazyrig.memo import remembered
from lazyrig.model.prepared import PreparedMesh
from lazyrig.model.rigged import RiggedMesh
from lazyrig.model.skeleton import subtree_mask
from lazyrig.palette import JOINT_RGB, ROLE_RGB, WEAK_JOINT_RGB
from lazyrig.skin.attach import SkinWeights, skin_prepared
from lazyrig.pipeline.units import guess_metres_per_unit
from lazyrig.ufunc_buffer import in_small_buffers

MIN_LEG_SCALE = 1e-12  # motion units: guards the leg-length ratio of a further clip against a zero leg
SOURCE_MATCH_TOLERANCE = 1e-6  # of body height: a source vertex this close to a welded one is that vertex


@in_small_buffers
def fit_motion_skeleton(prepared: PreparedMesh, loaded_motion, match: str = "default", *,
                        anatomy=None) -> SkeletonFit:
    """MATCH: the motion's own skeleton fitted inside the prepared mesh (match="seed": the paper's own);
    `anatomy`: the motion's analysis when it was already made (it is made once per motion)."""
    motion = loaded_motion.motion
    return fit_skeleton(prepared, motion.skeleton, motion, loaded_motion.path, match=match, anatomy=anatomy)


LIMB_ROOTS = ("l_shoulder", "r_shoulder", "l_hip", "r_hip")  # the joints that start each arm and leg
LIMB_ENDS = ("l_wrist", "r_wrist", "l_ankle", "r_ankle")  # where the turned part of each limb ends
STANDING_ROOTS = ("l_knee", "r_knee")  # the lower legs, knees down, stand the body on the floor


def aligned_joints(parents: np.ndarray, keys: dict, feet: bool = False) -> np.ndarray | None:
    """(J,) bool: the joints whose bones COMPUTE_TRANS turns onto the motion's: the upper arm and
    forearm (shoulder joint up to the wrist), the thigh and shin (hip joint up to the ankle), whose
    rest directions are a pose (an A- or a T-pose), and with `feet` the feet and toes too; None
    (all joints) when a limb is not known. The trunk, hands, fingers, face (and feet) keep the
    body's own rest angles."""
    if not all(k in keys for k in LIMB_ROOTS + LIMB_ENDS):
        return None
    ends = [keys[k] for k in LIMB_ENDS if not (feet and k.endswith("ankle"))]
    return subtree_mask(parents, [keys[k] for k in LIMB_ROOTS]) & ~subtree_mask(parents, ends)


def retarget_motion(prepared: PreparedMesh, fit: SkeletonFit, motion, anatomy,
                    surface: tuple | None = None) -> tuple[np.ndarray, np.ndarray, float]:
    """COMPUTE_TRANS of one motion onto the fitted skeleton: local rotations (F, J, 4),
    translations (F, J, 3) in input coordinates, and the motion-to-mesh length scale; with the
    `surface` (`skinned_surface`) its feet stand on its floor. `anatomy`
    is the motion's own analysis (its up, facing, hips and leg length), so a clip whose skeleton
    has the fitted one's joints but other bone lengths or axes still lands on the mesh."""
    from lazyrig.animate.retarget import retarget  # here: a cached rig's frames come from pipeline.retarget_cache

    frame = prepared.frame
    joints_in = frame.to_input(fit.positions)
    m = frame.rotation.T @ motion_to_working(anatomy)
    scale = fit.landmarks.scale_to_mesh * prepared.height
    if anatomy is not fit.anatomy:
        scale *= fit.anatomy.leg_scale / max(anatomy.leg_scale, MIN_LEG_SCALE)
    up = anatomy.semantics.up
    fork = anatomy.keys["hips"]
    stand = float(anatomy.pose[fork] @ up - (anatomy.pose @ up).min())
    reference = 0 if anatomy.pose_source == "frame0" else None
    # A clip frame is no neutral stance for a foot (Bandai's frame 0 lifts one): feet then follow the motion's.
    aligned = aligned_joints(fit.parents, anatomy.keys, feet=reference is not None)
    rot, trans = retarget(joints_in, fit.parents, motion, m, scale, up, fork=fork, stand_height=stand,
                          reference_frame=reference, aligned=aligned, surface=surface)
    return rot, trans, scale


@dataclass(frozen=True, eq=False)
class ExportSurface:
    """The mesh that is exported (the user's own, or the welded one) with its skin."""

    vertices: np.ndarray
    faces: np.ndarray
    normals: np.ndarray
    skin_joints: np.ndarray
    skin_weights: np.ndarray
    source: object | None  # lazyrig.formats.mesh_read.SourceMesh, None when the welded mesh is exported
    info: dict


def export_surface(prepared: PreparedMesh, skin: SkinWeights, *, source_checked: bool = False) -> ExportSurface:
    """The user's mesh as given, with the weights (and, where the file has none, the smooth
    normals) of the welded mesh carried to every original vertex; the welded mesh itself when
    the source cannot be read again (moved, changed since preparing, or an in-memory layer).
    `source_checked`: the caller has just hashed the source as prepared (no second hash)."""

    welded_normals = remembered(prepared, "welded_normals",
                                lambda: vertex_normals(prepared.input_vertices, prepared.input_faces))
    source, why = None, ""
    try:
        if not source_checked and remembered_sha256(prepared, prepared.source_path) != prepared.sha256:  # unchanged file: not read again
            why = "source file changed since it was prepared"
        else:  # read and mapped once per prepared mesh (its hash says the file is that one)
            source = remembered(prepared, "export_source", lambda: source_again(prepared))
    except (OSError, LazyrigError, ValueError, IndexError, KeyError) as exc:
        # A file the preparation read but this reader cannot: export the welded mesh, say why.
        why = f"source not readable again ({exc})"
    if source is None:
        info = {"mesh": "welded", "reason": why, "vertices": int(len(prepared.input_vertices)),
                "faces": int(len(prepared.input_faces))}
        return ExportSurface(np.asarray(prepared.input_vertices, dtype=np.float64),
                             np.asarray(prepared.input_faces, dtype=np.int64), welded_normals,
                             skin.joints, skin.weights, None, info)
    moved = remembered(prepared, "export_map", lambda: source_transfer(source, prepared))
    near = moved.nearest
    # rows gathered by np.take (the values of fancy indexing, several times faster on (V, k) rows)
    normals = source.normals if source.normals is not None else np.take(welded_normals, near, axis=0)
    info = {
        "mesh": "source",
        "vertices": int(len(source.vertices)),
        "faces": int(len(source.faces)),
        "welded_vertices": int(len(prepared.input_vertices)),
        "unmatched_vertices": int((moved.distance > SOURCE_MATCH_TOLERANCE * prepared.height).sum()),
        "uvs": source.uvs is not None,
        "colors": source.colors is not None,
        "normals": "source" if source.normals is not None else "welded",
        "materials": len(source.materials),
        "textures": sum(1 for m in source.materials if m.texture is not None and m.texture.mime),
    }
    return ExportSurface(source.vertices, source.faces, np.asarray(normals, dtype=np.float64),
                         np.take(skin.joints, near, axis=0), np.take(skin.weights, near, axis=0), source, info)


def source_again(prepared: PreparedMesh) -> SourceMesh:
    """The source mesh as its file gives it: the prepared input arrays themselves when they are
    what reading the file again gives (`mesh.io.read_as_exported`: a plain OBJ read in this
    process, nothing cleaned away, unchanged since), else the file read again."""
    if read_as_exported(prepared.source_path, prepared.input_vertices, prepared.input_faces):
        return SourceMesh(prepared.input_vertices, prepared.input_faces)
    return read_source_mesh(prepared.source_path)


def source_transfer(source: SourceMesh, prepared: PreparedMesh) -> Transfer:
    """transfer_map of the source onto the welded mesh; each vertex its own at distance 0 when
    the source is the welded mesh itself (its vertices are distinct and finite: what
    transfer_map finds for each, by its coordinates or its cKDTree)."""
    if source.vertices is prepared.input_vertices:
        n = len(source.vertices)
        return Transfer(np.arange(n, dtype=np.int64), np.zeros(n))
    return transfer_map(source.vertices, prepared.input_vertices)


def skinned_surface(mesh, fit: SkeletonFit) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(vertices, skin joints, skin weights, standing joints) of an export surface or a rigged
    mesh: what COMPUTE_TRANS stands on the floor, by its lower legs (the knees down)."""
    knees = [fit.anatomy.keys[k] for k in STANDING_ROOTS if k in fit.anatomy.keys]
    standing = subtree_mask(fit.parents, knees) if knees else np.ones(len(fit.parents), dtype=bool)
    return mesh.vertices, mesh.skin_joints, mesh.skin_weights, standing


@in_small_buffers
def build_rigged_mesh(prepared: PreparedMesh, loaded_motion, fit: SkeletonFit, skin: SkinWeights | None = None,
                      *, up: tuple[float, float, float] | None = None, unit_m: float | None = None,
                      source_checked: bool = False, pose: tuple | None = None) -> RiggedMesh:
    """ATTACH + COMPUTE_TRANS: the skinned, animated user's mesh in its own coordinates.
    `up` and `unit_m` (metres per unit) override the detected up and the guessed unit;
    `source_checked` as export_surface's; `pose`: retarget_motion's (rotations, translations,
    scale) when they are known already (`pipeline.retarget_cache`)."""
    motion = loaded_motion.motion
    if skin is None:
        skin = skin_prepared(prepared, fit.positions, fit.parents, fit.roles)
    surface = export_surface(prepared, skin, source_checked=source_checked)
    frame = prepared.frame
    up_axis = tuple(float(x) for x in (up if up is not None else frame.up))
    up_source = "given" if up is not None else "detected"
    joints_in = frame.to_input(fit.positions)
    rot, trans, scale = pose if pose is not None else \
        retarget_motion(prepared, fit, motion, fit.anatomy, skinned_surface(surface, fit))
    src = surface.source
    return RiggedMesh(
        vertices=surface.vertices,
        faces=surface.faces,
        normals=surface.normals,
        joint_names=tuple(fit.names),
        joint_parents=fit.parents.copy(),
        joint_positions=joints_in,
        skin_joints=surface.skin_joints,
        skin_weights=surface.skin_weights,
        frame_time=float(motion.frame_time),
        anim_rotations=rot,
        anim_translations=trans,
        up_axis=up_axis,
        unit_scale_m=unit_m if unit_m is not None else guess_metres_per_unit(prepared.source_path, prepared.height),
        name=Path(prepared.source_path).stem or "lazyrig",
        metadata={"clip": Path(str(loaded_motion.path)).stem, "root_scale": scale, "export_mesh": surface.info,
                  "up_source": up_source,
                  "unit_source": "given" if unit_m is not None else "guessed"},
        front_axis=tuple(float(x) for x in frame.front),
        uvs=src.uvs if src is not None else None,
        colors=src.colors if src is not None else None,
        face_materials=src.face_materials if src is not None else None,
        materials=src.materials if src is not None else (),
    )


WEAK_JOINT_RADIUS = 6  # pixels: a joint of low confidence is drawn larger, ringed in the joint colour


def render_fit_png(prepared: PreparedMesh, fit: SkeletonFit) -> bytes:
    """Front and side views of the input mesh with the fitted bones (PNG bytes); joints of low
    confidence (below FIT_THRESHOLDS.low_confidence) drawn as large yellow dots, so a glance
    says which parts of the rig to check."""
    from lazyrig.report.render import encode_png, render_views  # here: only a run with --png draws

    frame = prepared.frame
    joints = frame.to_input(fit.positions)
    lines = []
    for j in range(1, len(fit.parents)):
        p = fit.parents[j]
        lines.append((joints[[p, j]], ROLE_RGB.get(fit.role_name(j), ROLE_RGB["other"])))
    image = render_views(prepared.input_vertices, prepared.input_faces, polylines=lines,
                         points=_joint_dots(joints, fit.confidence), path=None, up=frame.up, front=frame.front)
    return encode_png(image)


def _joint_dots(joints: np.ndarray, confidence: np.ndarray) -> list[tuple]:
    """Dots for render_views: every joint small and dark, the weak ones large and yellow on a ring."""
    weak = np.asarray(confidence) < FIT_THRESHOLDS.low_confidence
    return [(joints[~weak], JOINT_RGB), (joints[weak], JOINT_RGB, WEAK_JOINT_RADIUS + 1),
            (joints[weak], WEAK_JOINT_RGB, WEAK_JOINT_RADIUS - 1)]
