"""Orchestration of the online steps: MATCH, ATTACH, COMPUTE_TRANS, export and report.

Used by `lazyrig rig` and by the MeshLab filters. Nothing is written until every step has
succeeded; then every output (GLB/glTF, FBX, PNG, report) appears by an atomic rename.
"""
from __future__ import annotations

import contextlib
import os
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .anatomy import analyse_motion
from .errors import LazyrigError, OutputError
from .export_gltf import gltf_bytes, vertex_normals
from .match import SkeletonFit, fit_skeleton, motion_to_working
from .prepared import PreparedMesh
from .report import build_report, report_text
from .retarget import retarget
from .rig_model import RiggedMesh
from .skinning import SkinWeights, skin_prepared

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


def load_prepared(mesh_path: str, *, face_budget: int = 50000, cache_dir: str | None = None, use_cache: bool = True) -> PreparedMesh:
    """The mesh's offline preparation, from the cache when possible."""
    from .mesh_pipeline import prepare_cached, prepare_mesh

    if use_cache:
        return prepare_cached(mesh_path, cache_dir, face_budget=face_budget)
    return prepare_mesh(mesh_path, face_budget=face_budget)


def fit_motion_skeleton(prepared: PreparedMesh, loaded_motion) -> SkeletonFit:
    """MATCH: the motion's own skeleton fitted inside the prepared mesh."""
    motion = loaded_motion.motion
    return fit_skeleton(prepared, motion.skeleton, motion, loaded_motion.path)


METRIC_UNITS_M = (1.0, 0.1, 0.01, 0.001)  # m, dm, cm, mm
TYPICAL_BODY_HEIGHT_M = 1.7


def guess_metres_per_unit(source_path: str, height: float) -> float:
    """Metres per input unit: glTF is metres by its spec, FBX says it (UnitScaleFactor); for
    formats that do not say (OBJ, PLY, STL, OFF, an FBX without it) the metric unit that makes
    the body closest to a typical human height."""
    suffix = Path(source_path).suffix.lower()
    if suffix in (".glb", ".gltf"):
        return 1.0
    if suffix == ".fbx":
        from .source_mesh import fbx_declared_frame

        with contextlib.suppress(LazyrigError, OSError):
            declared = fbx_declared_frame(source_path)[1]
            if declared:
                return declared
    if not (np.isfinite(height) and height > 0):
        return 1.0
    units = np.asarray(METRIC_UNITS_M)
    return float(units[np.argmin(np.abs(np.log(height * units / TYPICAL_BODY_HEIGHT_M)))])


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
    source: object | None  # lazyrig.source_mesh.SourceMesh, None when the welded mesh is exported
    info: dict


def export_surface(prepared: PreparedMesh, skin: SkinWeights) -> ExportSurface:
    """The user's mesh as given, with the weights (and, where the file has none, the smooth
    normals) of the welded mesh carried to every original vertex; the welded mesh itself when
    the source cannot be read again (moved, changed since preparing, or an in-memory layer)."""
    from .mesh_io import file_sha256
    from .source_mesh import read_source_mesh, transfer_map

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
    m = frame.rotation.T @ motion_to_working(fit.anatomy)
    scale = fit.landmarks.scale_to_mesh * prepared.height
    anatomy = fit.anatomy
    up = anatomy.semantics.up
    fork = anatomy.keys["hips"]
    stand = float(anatomy.pose[fork] @ up - (anatomy.pose @ up).min())
    reference = 0 if anatomy.pose_source == "frame0" else None
    rot, trans = retarget(joints_in, fit.parents, motion, m, scale, up, fork=fork, stand_height=stand,
                          reference_frame=reference)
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
    from .render import encode_png, render_views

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


def _check_writable(path: str) -> None:
    directory = Path(path).parent if str(Path(path).parent) else Path(".")
    if not directory.is_dir():
        raise OutputError(path, f"directory {directory} does not exist")


def _temp_sibling(path: str) -> str:
    target = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".part" + target.suffix, dir=target.parent if str(target.parent) else ".")
    os.close(fd)
    return tmp


def rig_mesh(mesh_path: str, motion_path: str, *, amc: str | None = None, outputs=(), report_path: str | None = None,
             png_path: str | None = None, face_budget: int = 50000, cache_dir: str | None = None,
             use_cache: bool = True, up: tuple[float, float, float] | None = None,
             unit_m: float | None = None) -> RigRun:
    """Rig `mesh_path` with the skeleton and frames of `motion_path`; write the outputs.

    Outputs are chosen by extension (.glb/.gltf, .fbx); several may be given. They, the PNG
    and the report are staged as temporary siblings and renamed into place only when all of
    them succeeded, so a failing run leaves nothing behind. `up` and `unit_m` override the
    detected up axis and the guessed metres per unit (FBX declaration, glTF conversion)."""
    from .formats.motion_io import read_motion

    outputs = [str(o) for o in outputs]
    kinds = [_output_kind(o) for o in outputs]
    for path in outputs + [p for p in (report_path, png_path) if p]:
        _check_writable(path)
    timings: dict = {}
    t0 = time.perf_counter()
    loaded = read_motion(motion_path, amc)
    analyse_motion(loaded.motion.skeleton, loaded.motion, loaded.path)  # refuse a non-humanoid early
    t1 = time.perf_counter()
    prepared = load_prepared(mesh_path, face_budget=face_budget, cache_dir=cache_dir, use_cache=use_cache)
    t2 = time.perf_counter()
    hit = bool(prepared.timings_s.get("cache_hit", 0.0)) if use_cache else False
    timings["mesh_cache"] = ("hit" if hit else "miss") if use_cache else "off"
    timings["read_motion"] = t1 - t0
    timings["prepare"] = 0.0 if hit else t2 - t1
    timings["cache_load"] = t2 - t1 if hit else 0.0
    fit = fit_motion_skeleton(prepared, loaded)
    t3 = time.perf_counter()
    skin = skin_prepared(prepared, fit.positions, fit.parents, fit.roles)
    t4 = time.perf_counter()
    rigged = build_rigged_mesh(prepared, loaded, fit, skin, up=up, unit_m=unit_m)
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
                    from .export_fbx import save_fbx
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
    return RigRun(prepared=prepared, loaded_motion=loaded, fit=fit, rigged=rigged, skin=skin, report=report)
