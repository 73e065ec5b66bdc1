"""Orchestration of the online steps: MATCH, ATTACH, COMPUTE_TRANS, export and report.

Used by `lazyrig rig` and by the MeshLab filters. Every output path is checked before any
work; nothing is written until every step has succeeded; then every output (GLB/glTF, FBX, PNG,
report) appears by an atomic rename. Several motions give one clip each on the skeleton fitted
from the first; ClipOptions (in place, frame range, frame rate, bind pose only) apply to each.
"""
from __future__ import annotations

import contextlib
import os
import tempfile
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from lazyrig.fit.motion_anatomy import analyse_motion
from lazyrig.errors import InputError, LazyrigError, OutputError
from lazyrig.formats.gltf_write import gltf_bytes, vertex_normals
from lazyrig.fit.match import SkeletonFit, fit_skeleton, motion_to_working
from lazyrig.model.prepared import PreparedMesh
from lazyrig.report.build import build_report, report_text
from lazyrig.outputs import (PNG_EXTENSIONS, REPORT_EXTENSIONS, RIG_EXTENSIONS, check_distinct, check_output_file,
                      check_output_name)
from lazyrig.animate.retarget import remove_ground_motion, resample_clip, retarget
from lazyrig.model.rigged import Clip, RiggedMesh
from lazyrig.skin.attach import DEFAULT_SKIN_METHOD, SKIN_METHODS, SkinWeights, skin_prepared

OUTPUT_FORMATS = {".glb": "glb", ".gltf": "gltf", ".fbx": "fbx"}


@dataclass(frozen=True, eq=False)
class RigRun:
    """Everything one rig run produced."""

    prepared: PreparedMesh
    loaded_motion: object  # lazyrig.formats.motion_io.LoadedMotion
    fit: SkeletonFit
    rigged: RiggedMesh
    skin: SkinWeights
    report: dict
    warnings: tuple[str, ...] = ()


def load_prepared(mesh_path: str, *, face_budget: int = 50000, cache_dir: str | None = None, use_cache: bool = True) -> PreparedMesh:
    """The mesh's offline preparation, from the cache when possible."""
    from lazyrig.mesh.prepare import prepare_cached, prepare_mesh

    if use_cache:
        return prepare_cached(mesh_path, cache_dir, face_budget=face_budget)
    return prepare_mesh(mesh_path, face_budget=face_budget)


def fit_motion_skeleton(prepared: PreparedMesh, loaded_motion, match: str = "default") -> SkeletonFit:
    """MATCH: the motion's own skeleton fitted inside the prepared mesh (match="seed": the paper's own)."""
    motion = loaded_motion.motion
    return fit_skeleton(prepared, motion.skeleton, motion, loaded_motion.path, match=match)


METRIC_UNITS_M = (1.0, 0.1, 0.01, 0.001)  # m, dm, cm, mm
MIN_LEG_SCALE = 1e-12  # motion units: guards the leg-length ratio of a further clip against a zero leg
TYPICAL_BODY_HEIGHT_M = 1.7


def guess_metres_per_unit(source_path: str, height: float) -> float:
    """Metres per input unit: glTF is metres by its spec, FBX says it (UnitScaleFactor); for
    formats that do not say (OBJ, PLY, STL, OFF, an FBX without it) the metric unit that makes
    the body closest to a typical human height."""
    suffix = Path(source_path).suffix.lower()
    if suffix in (".glb", ".gltf"):
        return 1.0
    if suffix == ".fbx":
        from lazyrig.formats.fbx_mesh_read import fbx_declared_frame

        with contextlib.suppress(LazyrigError, OSError):
            declared = fbx_declared_frame(source_path)[1]
            if declared:
                return declared
    if not (np.isfinite(height) and height > 0):
        return 1.0
    units = np.asarray(METRIC_UNITS_M)
    return float(units[np.argmin(np.abs(np.log(height * units / TYPICAL_BODY_HEIGHT_M)))])


def retarget_motion(prepared: PreparedMesh, fit: SkeletonFit, motion, anatomy) -> tuple[np.ndarray, np.ndarray, float]:
    """COMPUTE_TRANS of one motion onto the fitted skeleton: local rotations (F, J, 4),
    translations (F, J, 3) in input coordinates, and the motion-to-mesh length scale. `anatomy`
    is the motion's own analysis (its up, facing, hips and leg length), so a clip whose skeleton
    has the fitted one's joints but other bone lengths or axes still lands on the mesh."""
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
    rot, trans = retarget(joints_in, fit.parents, motion, m, scale, up, fork=fork, stand_height=stand,
                          reference_frame=reference)
    return rot, trans, scale


UNITS_M = {"m": 1.0, "dm": 0.1, "cm": 0.01, "mm": 0.001, "in": 0.0254, "ft": 0.3048}
AXES = {"x": (1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0), "z": (0.0, 0.0, 1.0)}
SOURCE_MATCH_TOLERANCE = 1e-6  # of body height: a source vertex this close to a welded one is that vertex


def parse_unit(text: str | float | None) -> float | None:
    """Metres per input unit from a unit name (m, dm, cm, mm, in, ft) or a positive number."""
    if text is None:
        return None
    key = str(text).strip().lower()
    if key in UNITS_M:
        return UNITS_M[key]
    try:
        value = float(key)
    except ValueError:
        raise ValueError(f"unknown unit {text!r}: use one of {', '.join(UNITS_M)} or metres per unit") from None
    if not (np.isfinite(value) and value > 0):
        raise ValueError(f"unit {text!r} must be a positive number of metres per unit")
    return value


def parse_up(text: str | None) -> tuple[float, float, float] | None:
    """An up axis from x, y, z with an optional sign (+z, -y)."""
    if text is None:
        return None
    key = str(text).strip().lower()
    sign = -1.0 if key.startswith("-") else 1.0
    axis = AXES.get(key.lstrip("+-"))
    if axis is None:
        raise ValueError(f"unknown up axis {text!r}: use x, y or z with an optional sign (+z, -y)")
    return tuple(sign * c for c in axis)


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


def export_surface(prepared: PreparedMesh, skin: SkinWeights) -> ExportSurface:
    """The user's mesh as given, with the weights (and, where the file has none, the smooth
    normals) of the welded mesh carried to every original vertex; the welded mesh itself when
    the source cannot be read again (moved, changed since preparing, or an in-memory layer)."""
    from lazyrig.mesh.io import file_sha256
    from lazyrig.formats.mesh_read import read_source_mesh, transfer_map

    welded_normals = vertex_normals(prepared.input_vertices, prepared.input_faces)
    source, why = None, ""
    try:
        if file_sha256(prepared.source_path) != prepared.sha256:
            why = "source file changed since it was prepared"
        else:
            source = read_source_mesh(prepared.source_path)
    except (OSError, LazyrigError, ValueError, IndexError, KeyError) as exc:
        # A file the preparation read but this reader cannot: export the welded mesh, say why.
        why = f"source not readable again ({exc})"
    if source is None:
        info = {"mesh": "welded", "reason": why, "vertices": int(len(prepared.input_vertices)),
                "faces": int(len(prepared.input_faces))}
        return ExportSurface(np.asarray(prepared.input_vertices, dtype=np.float64),
                             np.asarray(prepared.input_faces, dtype=np.int64), welded_normals,
                             skin.joints, skin.weights, None, info)
    moved = transfer_map(source.vertices, prepared.input_vertices)
    near = moved.nearest
    normals = source.normals if source.normals is not None else welded_normals[near]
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
                         skin.joints[near], skin.weights[near], source, info)


def build_rigged_mesh(prepared: PreparedMesh, loaded_motion, fit: SkeletonFit, skin: SkinWeights | None = None,
                      *, up: tuple[float, float, float] | None = None, unit_m: float | None = None) -> RiggedMesh:
    """ATTACH + COMPUTE_TRANS: the skinned, animated user's mesh in its own coordinates.
    `up` and `unit_m` (metres per unit) override the detected up and the guessed unit."""
    motion = loaded_motion.motion
    if skin is None:
        skin = skin_prepared(prepared, fit.positions, fit.parents, fit.roles)
    surface = export_surface(prepared, skin)
    frame = prepared.frame
    up_axis = tuple(float(x) for x in (up if up is not None else frame.up))
    up_source = "given" if up is not None else "detected"
    joints_in = frame.to_input(fit.positions)
    rot, trans, scale = retarget_motion(prepared, fit, motion, fit.anatomy)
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


def render_fit_png(prepared: PreparedMesh, fit: SkeletonFit) -> bytes:
    """Front and side views of the input mesh with the fitted bones (PNG bytes)."""
    from lazyrig.report.render import encode_png, render_views

    frame = prepared.frame
    joints = frame.to_input(fit.positions)
    lines = []
    colours = {"spine": (240, 200, 40), "head": (240, 200, 40), "left_arm": (40, 120, 255), "left_leg": (40, 120, 255),
               "right_arm": (255, 60, 60), "right_leg": (255, 60, 60), "other": (200, 200, 200)}
    for j in range(1, len(fit.parents)):
        p = fit.parents[j]
        lines.append((joints[[p, j]], colours.get(fit.role_name(j), (200, 200, 200))))
    image = render_views(prepared.input_vertices, prepared.input_faces, polylines=lines,
                         points=[(joints, (20, 220, 20))], path=None, up=frame.up, front=frame.front)
    return encode_png(image)


def _output_kind(path: str) -> str:
    ext = Path(path).suffix.lower()
    if ext not in OUTPUT_FORMATS:
        raise OutputError(path, f"unknown output format {ext or '(none)'}; use .glb, .gltf or .fbx")
    return OUTPUT_FORMATS[ext]


@dataclass(frozen=True)
class ClipOptions:
    """What `lazyrig rig` does to every clip after retargeting (defaults: as the motion plays)."""

    in_place: bool = False  # root translation removed on the ground plane, vertical kept
    frames: tuple[int | None, int | None] | None = None  # [A, B) of the motion's frames, 0-based
    fps: float | None = None  # resample to this rate (slerp rotations, lerp translations)
    bind_pose_only: bool = False  # skin and skeleton, no animation

    @property
    def is_default(self) -> bool:
        return self == ClipOptions()


def parse_frame_range(text: str) -> tuple[int | None, int | None]:
    """'A:B' (0-based, B excluded; either side may be empty) as (A, B); InputError otherwise."""
    parts = str(text).split(":")
    try:
        if len(parts) != 2:
            raise ValueError
        a, b = (int(x) if x.strip() else None for x in parts)
    except ValueError:
        raise InputError(None, f"--frames {text!r}: expected A:B, two frame numbers (0-based, B excluded), "
                               f"e.g. 0:120, 30: or :60") from None
    if (a is not None and a < 0) or (b is not None and b < 0):
        raise InputError(None, f"--frames {text!r}: frame numbers start at 0")
    if a is not None and b is not None and b <= a:
        raise InputError(None, f"--frames {text!r}: the end must be after the start")
    return a, b


def check_fps(fps: float | None) -> None:
    """--fps must be a positive, finite rate."""
    if fps is not None and not (np.isfinite(fps) and fps > 0):
        raise InputError(None, f"--fps {fps!r}: must be a positive number of frames per second")


def frame_slice(frames: tuple[int | None, int | None] | None, n_frames: int, path: str) -> slice:
    """The frames kept of a clip of `n_frames`; InputError naming the motion when out of range."""
    if frames is None:
        return slice(0, n_frames)
    a = 0 if frames[0] is None else frames[0]
    b = n_frames if frames[1] is None else frames[1]
    if not (0 <= a < b <= n_frames):
        shown = f"{'' if frames[0] is None else frames[0]}:{'' if frames[1] is None else frames[1]}"
        raise InputError(path, f"--frames {shown} is outside its {n_frames} frames (valid: 0 <= A < B <= {n_frames})")
    return slice(a, b)


def same_skeleton_problem(first, other) -> str | None:
    """Why `other`'s skeleton cannot play on a rig fitted from `first` (joint names and
    hierarchy must be equal; bone lengths and axes may differ), or None."""
    a, b = first.motion.skeleton, other.motion.skeleton
    if tuple(a.names) != tuple(b.names):
        extra = [n for n in b.names if n not in set(a.names)][:3]
        missing = [n for n in a.names if n not in set(b.names)][:3]
        what = f"{b.n_joints} joints vs {a.n_joints}"
        if extra or missing:
            what += f"; not in the first: {extra}, missing: {missing}"
        else:
            what += "; same names in another order"
        return what
    if not np.array_equal(np.asarray(a.parents), np.asarray(b.parents)):
        j = int(np.flatnonzero(np.asarray(a.parents) != np.asarray(b.parents))[0])
        return f"joint {b.names[j]!r} has another parent"
    return None


def unique_clip_names(names: list[str]) -> list[str]:
    """Clip names made unique in order (a repeat gets _2, _3, ...)."""
    out, taken = [], set()
    for name in names:
        candidate, k = name or "motion", 1
        while candidate in taken:
            k += 1
            candidate = f"{name}_{k}"
        taken.add(candidate)
        out.append(candidate)
    return out


def clip_name(loaded) -> str:
    """A clip is named after its motion file's stem (the AMC's for an ASF with frames)."""
    return Path(str(loaded.amc_path or loaded.path)).stem


def finish_clip(rot: np.ndarray, trans: np.ndarray, frame_time: float, name: str, options: ClipOptions,
                up, path: str) -> Clip:
    """Frame range, in-place and resampling applied to one retargeted clip."""
    keep = frame_slice(options.frames, rot.shape[0], path)
    rot, trans = rot[keep], trans[keep].copy()
    if options.in_place:
        trans[:, 0] = remove_ground_motion(trans[:, 0], up)
    if options.fps is not None and rot.shape[0] > 1:
        rot, trans, frame_time = resample_clip(rot, trans, frame_time, options.fps)
    elif options.fps is not None:
        frame_time = 1.0 / float(options.fps)
    return Clip(name=name, frame_time=float(frame_time), rotations=rot, translations=trans)


def with_clips(rigged: RiggedMesh, clips: tuple[Clip, ...], bind_pose_only: bool) -> RiggedMesh:
    """`rigged` carrying `clips` (the single-clip fields mirror the first); bind pose only: no
    clips, and the single-clip fields hold one bind-pose frame."""
    if bind_pose_only:
        n = rigged.n_joints
        rot = np.tile(np.array([0.0, 0.0, 0.0, 1.0]), (1, n, 1))
        trans = rigged.bind_local_translations()[None].copy()
        return replace(rigged, anim_rotations=rot, anim_translations=trans, clips=())
    first = clips[0]
    return replace(rigged, frame_time=first.frame_time, anim_rotations=first.rotations,
                   anim_translations=first.translations, clips=tuple(clips),
                   metadata={**rigged.metadata, "clip": first.name})


def motion_pairs(motions: list[str], amcs: list[str]) -> list[tuple[str, str | None]]:
    """(motion, amc) per clip. One ASF with several --amc: one clip per AMC on that skeleton;
    several ASFs: as many --amc, paired in order; a BVH never takes an AMC."""
    asfs = [i for i, m in enumerate(motions) if Path(m).suffix.lower() == ".asf"]
    amcs = list(amcs or [])
    if not amcs:
        return [(m, None) for m in motions]
    if not asfs:
        raise InputError(amcs[0], "--amc needs an .asf skeleton among the motions")
    if len(asfs) == 1:
        i = asfs[0]
        return [(m, None) for m in motions[:i]] + [(motions[i], a) for a in amcs] + [(m, None) for m in motions[i + 1:]]
    if len(amcs) != len(asfs):
        raise InputError(amcs[0], f"{len(asfs)} .asf motions but {len(amcs)} --amc files: give one --amc per .asf, in order")
    pairs, k = [], 0
    for i, m in enumerate(motions):
        if i in asfs:
            pairs.append((m, amcs[k]))
            k += 1
        else:
            pairs.append((m, None))
    return pairs


def _temp_sibling(path: str) -> str:
    target = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".part" + target.suffix, dir=target.parent if str(target.parent) else ".")
    os.close(fd)
    return tmp


def check_rig_outputs(mesh_path: str, motion_paths: list[str], outputs: list[str], report_path: str | None,
                      png_path: str | None) -> list[str]:
    """Every output of a rig run checked before any work (extension, folder, writable, not an
    input, not given twice); returns each output's format."""
    wanted = [(p, RIG_EXTENSIONS, "-o") for p in outputs]
    wanted += [(p, ext, opt) for p, ext, opt in ((report_path, REPORT_EXTENSIONS, "--report"),
                                                 (png_path, PNG_EXTENSIONS, "--png")) if p]
    for path, extensions, option in wanted:  # every name first, so a bad one creates no folder
        check_output_name(path, extensions, option)
    check_distinct([p for p, _, _ in wanted], [mesh_path, *motion_paths])
    for path, extensions, option in wanted:  # every folder usable before any is created
        check_output_file(path, extensions, option, create=False)
    for path, extensions, option in wanted:
        check_output_file(path, extensions, option)
    return [_output_kind(p) for p in outputs]


def rest_pose_warning(loaded) -> str | None:
    """The warning for an ASF skeleton read without AMC frames (rest pose only), or None."""
    if loaded.format == "asf" and loaded.amc_path is None:
        return (f"{loaded.path}: an ASF skeleton without --amc has no frames: the rig holds the rest pose only "
                f"(1 frame); give the motion with --amc FILE.amc")
    return None


def rig_mesh(mesh_path: str, motion_path: str, *, amc: str | None = None, outputs=(), report_path: str | None = None,
             png_path: str | None = None, face_budget: int = 50000, cache_dir: str | None = None,
             use_cache: bool = True, extra_motions=(), options: ClipOptions | None = None,
             up: tuple[float, float, float] | None = None, unit_m: float | None = None, match: str = "default",
             skin_method: str = DEFAULT_SKIN_METHOD, strict: bool = False) -> RigRun:
    """Rig `mesh_path` with the skeleton and frames of `motion_path`; write the outputs.

    Outputs are chosen by extension (.glb/.gltf, .fbx); several may be given. They, the PNG
    and the report are staged as temporary siblings and renamed into place only when all of
    them succeeded, so a failing run leaves nothing behind. `up` and `unit_m` override the
    detected up axis and the guessed metres per unit (FBX declaration, glTF conversion).

    `extra_motions`: further (motion, amc) pairs, one clip each after the first. The skeleton
    is fitted from the first motion; every other motion must have the same joint names and
    hierarchy (else InputError naming it) and is retargeted onto the fitted skeleton.
    `options` (ClipOptions): in place, frame range, frame rate, bind pose only.
    `match`: "default" or "seed" (the paper's own match); `skin_method`: "gaussian" or "heat";
    `strict`: a motion reader's warning is an error (InputError) instead."""
    from lazyrig.formats.motion_io import read_motion

    options = options or ClipOptions()
    if face_budget is None or int(face_budget) <= 0:
        raise InputError(None, f"--face-budget {face_budget!r}: must be a positive number of faces")
    check_fps(options.fps)
    if skin_method not in SKIN_METHODS:
        raise InputError(None, f"--skin {skin_method!r}: use one of {', '.join(SKIN_METHODS)}")
    outputs = [str(o) for o in outputs]
    sources = [(str(motion_path), amc)] + [(str(m), a) for m, a in extra_motions]
    kinds = check_rig_outputs(str(mesh_path), [m for m, _ in sources] + [a for _, a in sources if a],
                              outputs, report_path, png_path)
    timings: dict = {}
    t0 = time.perf_counter()
    loaded = read_motion(motion_path, amc, strict=strict)
    analyse_motion(loaded.motion.skeleton, loaded.motion, loaded.path)  # refuse a non-humanoid early
    extra = []
    for m, a in sources[1:]:
        other = read_motion(m, a, strict=strict)
        problem = same_skeleton_problem(loaded, other)
        if problem:
            raise InputError(other.path, f"its skeleton differs from the first motion's ({loaded.path}): {problem}; "
                                         f"the skeleton is fitted from the first motion, so every motion must "
                                         f"have its joint names and hierarchy")
        extra.append((other, analyse_motion(other.motion.skeleton, other.motion, other.path)))
    for lm in [loaded] + [lm for lm, _ in extra]:
        frame_slice(options.frames, lm.motion.n_frames, str(lm.amc_path or lm.path))
    warnings = tuple(w for w in (rest_pose_warning(lm) for lm in [loaded] + [lm for lm, _ in extra]) if w)
    warnings += tuple(w for lm, _ in extra for w in lm.warnings)  # the first motion's are in the report
    t1 = time.perf_counter()
    prepared = load_prepared(mesh_path, face_budget=face_budget, cache_dir=cache_dir, use_cache=use_cache)
    t2 = time.perf_counter()
    hit = bool(prepared.timings_s.get("cache_hit", 0.0)) if use_cache else False
    timings["mesh_cache"] = ("hit" if hit else "miss") if use_cache else "off"
    timings["read_motion"] = t1 - t0
    timings["prepare"] = 0.0 if hit else t2 - t1
    timings["cache_load"] = t2 - t1 if hit else 0.0
    fit = fit_motion_skeleton(prepared, loaded, match)
    t3 = time.perf_counter()
    skin = skin_prepared(prepared, fit.positions, fit.parents, fit.roles, method=skin_method)
    t4 = time.perf_counter()
    rigged = build_rigged_mesh(prepared, loaded, fit, skin, up=up, unit_m=unit_m)
    several = bool(extra) or not options.is_default
    if several:
        names = unique_clip_names([clip_name(loaded)] + [clip_name(lm) for lm, _ in extra])
        ground_up = np.asarray(rigged.up_axis, dtype=np.float64)  # the input's up: the ground plane's normal
        clips = [finish_clip(rigged.anim_rotations, rigged.anim_translations, rigged.frame_time, names[0], options,
                             ground_up, str(loaded.amc_path or loaded.path))]
        for (lm, anatomy), name in zip(extra, names[1:]):
            rot, trans, _ = retarget_motion(prepared, fit, lm.motion, anatomy)
            clips.append(finish_clip(rot, trans, float(lm.motion.frame_time), name, options, ground_up,
                                     str(lm.amc_path or lm.path)))
        rigged = with_clips(rigged, tuple(clips), options.bind_pose_only)
    t5 = time.perf_counter()
    timings.update(match=t3 - t2, skin=t4 - t3, retarget=t5 - t4)

    staged: list[tuple[str, str]] = []
    try:
        out_info = {}
        for path, kind in zip(outputs, kinds):
            tmp = _temp_sibling(path)
            staged.append((tmp, path))
            ts = time.perf_counter()
            if kind in ("glb", "gltf"):
                Path(tmp).write_bytes(gltf_bytes(rigged, binary=kind == "glb"))
            else:
                try:
                    from lazyrig.formats.fbx_write import save_fbx
                except ImportError as exc:
                    raise OutputError(path, f"FBX export is not available in this build ({exc})") from None
                save_fbx(rigged, tmp)
            timings[f"export_{kind}"] = timings.get(f"export_{kind}", 0.0) + time.perf_counter() - ts
            out_info[path] = {"format": kind}
        if png_path:
            ts = time.perf_counter()
            tmp = _temp_sibling(png_path)
            staged.append((tmp, png_path))
            Path(tmp).write_bytes(render_fit_png(prepared, fit))
            timings["png"] = time.perf_counter() - ts
            out_info[png_path] = {"format": "png"}
        timings["total"] = time.perf_counter() - t0
        report = build_report(prepared, loaded, fit, rigged, skin, mesh_path=mesh_path, motion_path=motion_path,
                              outputs=out_info, timings=timings)
        report.update(report_additions(rigged, [loaded] + [lm for lm, _ in extra], options, warnings, several))
        if report_path:
            tmp = _temp_sibling(report_path)
            staged.append((tmp, report_path))
            Path(tmp).write_text(report_text(report), encoding="utf-8")
        for tmp, _ in staged:
            os.chmod(tmp, 0o644)
        for tmp, final in staged:
            os.replace(tmp, final)
        staged = []
    except OSError as exc:
        raise OutputError(staged[-1][1] if staged else (outputs[0] if outputs else "."), exc.strerror or str(exc)) from None
    finally:
        for tmp, _ in staged:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
    return RigRun(prepared=prepared, loaded_motion=loaded, fit=fit, rigged=rigged, skin=skin, report=report,
                  warnings=warnings)


def report_additions(rigged: RiggedMesh, loaded: list, options: ClipOptions, warnings: tuple[str, ...],
                     several: bool) -> dict:
    """Report keys beyond a plain single-motion run (absent then, so its report stays as it was):
    `clips` (one entry per exported clip), `options` and `warnings`."""
    from lazyrig.report.build import _r

    out: dict = {}
    if warnings:
        out["warnings"] = list(warnings)
    if not several:
        return out
    out["options"] = {
        "in_place": options.in_place,
        "root_motion": "in_place" if options.in_place else "keep",
        "frames": None if options.frames is None else list(options.frames),
        "fps": None if options.fps is None else _r(options.fps),
        "bind_pose_only": options.bind_pose_only,
    }
    out["clips"] = [
        {"name": c.name, "motion": str(lm.path), "amc": lm.amc_path, "frames": c.n_frames,
         "frame_time": _r(c.frame_time), "duration_s": _r((c.n_frames - 1) * c.frame_time)}
        for c, lm in zip(rigged.animation_clips(), loaded)
    ]
    return out
