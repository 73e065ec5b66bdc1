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
from .errors import OutputError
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
    """Metres per input unit: glTF is metres by its spec; for formats that do not say (OBJ,
    PLY, STL, OFF) the metric unit that makes the body closest to a typical human height."""
    if Path(source_path).suffix.lower() in (".glb", ".gltf"):
        return 1.0
    if not (np.isfinite(height) and height > 0):
        return 1.0
    units = np.asarray(METRIC_UNITS_M)
    return float(units[np.argmin(np.abs(np.log(height * units / TYPICAL_BODY_HEIGHT_M)))])


def build_rigged_mesh(prepared: PreparedMesh, loaded_motion, fit: SkeletonFit, skin: SkinWeights | None = None) -> RiggedMesh:
    """ATTACH + COMPUTE_TRANS: the skinned, animated input mesh in its own coordinates."""
    motion = loaded_motion.motion
    if skin is None:
        skin = skin_prepared(prepared, fit.positions, fit.parents, fit.roles)
    frame = prepared.frame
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
    return RiggedMesh(
        vertices=np.asarray(prepared.input_vertices, dtype=np.float64),
        faces=np.asarray(prepared.input_faces, dtype=np.int64),
        normals=vertex_normals(prepared.input_vertices, prepared.input_faces),
        joint_names=tuple(fit.names),
        joint_parents=fit.parents.copy(),
        joint_positions=joints_in,
        skin_joints=skin.joints,
        skin_weights=skin.weights,
        frame_time=float(motion.frame_time),
        anim_rotations=rot,
        anim_translations=trans,
        up_axis=tuple(float(x) for x in frame.up),
        unit_scale_m=guess_metres_per_unit(prepared.source_path, prepared.height),
        name=Path(prepared.source_path).stem or "lazyrig",
        metadata={"clip": Path(str(loaded_motion.path)).stem, "root_scale": scale},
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
             use_cache: bool = True, strict: bool = False) -> RigRun:
    """Rig `mesh_path` with the skeleton and frames of `motion_path`; write the outputs.

    Outputs are chosen by extension (.glb/.gltf, .fbx); several may be given. They, the PNG
    and the report are staged as temporary siblings and renamed into place only when all of
    them succeeded, so a failing run leaves nothing behind."""
    from .formats.motion_io import read_motion

    outputs = [str(o) for o in outputs]
    kinds = [_output_kind(o) for o in outputs]
    for path in outputs + [p for p in (report_path, png_path) if p]:
        _check_writable(path)
    timings: dict = {}
    t0 = time.perf_counter()
    loaded = read_motion(motion_path, amc, strict=strict)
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
    rigged = build_rigged_mesh(prepared, loaded, fit, skin)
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
