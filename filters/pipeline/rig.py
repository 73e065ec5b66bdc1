"""Orchestration of the online steps: MATCH, ATTACH, COMPUTE_TRANS, export and report.

Used by `lazyrig rig` and by the MeshLab filters. Every output path is checked before any
work; nothing is written until every step has succeeded; then every output (GLB/glTF, FBX, PNG,
report) appears by an atomic rename (lazyrig.pipeline.staging). Several motions give one clip each on the
skeleton fitted from the first; ClipOptions (in place, frame range, frame rate, bind pose only)
apply to each (lazyrig.pipeline.clips). The steps themselves are put together in lazyrig.pipeline.assemble.
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from lazyrig.pipeline.assemble import build_rigged_mesh, fit_motion_skeleton, render_fit_png, retarget_motion, skinned_surface
from lazyrig.pipeline.clips import (ClipOptions, check_fps, clip_name, finish_clip, frame_slice, rest_pose_warning,
                           same_skeleton_problem, unique_clip_names, with_clips)
from lazyrig.errors import InputError, OutputError
from lazyrig.fit.match import SkeletonFit
from lazyrig.memo import forget, remembered
from lazyrig.formats.gltf_write import gltf_chunks
from lazyrig.formats.motion_io import read_motion
from lazyrig.mesh import DEFAULT_FACE_BUDGET
from lazyrig.mesh.nearest import WORK_TREE
from lazyrig.mesh.prepare import cache_entry, cache_folder, cache_key, prepare_cached, prepare_mesh
from lazyrig.model.prepared import PreparedMesh
from lazyrig.model.rigged import RiggedMesh
from lazyrig.report.build import build_report, report_number, report_text
from lazyrig.skin.attach import DEFAULT_SKIN_METHOD, SKIN_METHODS, SkinWeights, skin_prepared
from lazyrig.pipeline.skin_mesh_cache import skin_through_mesh_cache
from lazyrig.pipeline.retarget_cache import cached_pose, save_pose
from lazyrig.pipeline.fit_cache import cached_fit, save_fit
from lazyrig.pipeline.cache_limit import MTIME_SLACK_S, bound_cache, cache_limit_bytes, touch
from lazyrig.pipeline.online_cache import (cached_motion, cached_skin, motion_anatomy, save_export_surface,
                                          save_inside_tester, seed_export_surface, seed_inside_tester)
from lazyrig.pipeline.staging import Staging, check_rig_outputs
from lazyrig.ufunc_buffer import in_small_buffers


@dataclass(frozen=True, eq=False)
class RigRun:
    """Everything one rig run produced; `report` is built when first asked for (a run with
    --report has built it to write it; `lazyrig rig` without one never needs it, ~7 ms)."""

    prepared: PreparedMesh
    loaded_motion: object  # lazyrig.formats.motion_io.LoadedMotion
    fit: SkeletonFit
    rigged: RiggedMesh
    skin: SkinWeights
    make_report: Callable[[], dict]
    warnings: tuple[str, ...] = ()

    @property
    def report(self) -> dict:
        """The run's report (schema lazyrig.report/1), made once."""
        return remembered(self, "report", self.make_report)

    @property
    def unmatched(self) -> int:
        """How many motion joints have no candidate (the report's `unmatched` entries)."""
        return int(len(self.fit.matched) - np.count_nonzero(self.fit.matched))


@dataclass(frozen=True, eq=False)
class RigMotions:
    """The motions of a run, each read and analysed once: the first (which gives the skeleton)
    and the further ones with their own analysis."""

    first: object  # LoadedMotion
    anatomy: object  # MotionAnatomy of the first
    extra: tuple[tuple[object, object], ...]  # (LoadedMotion, MotionAnatomy) per further clip
    warnings: tuple[str, ...]
    cache: str = "off"  # "hit" when every motion's reading came from the cache, "miss" when one did not

    @property
    def all(self) -> list:
        """Every LoadedMotion, first one first."""
        return [self.first] + [lm for lm, _ in self.extra]


def check_rig_options(face_budget, options: ClipOptions, skin_method: str) -> None:
    """The run's settings checked before any work (InputError naming the option)."""
    if face_budget is None or int(face_budget) <= 0:
        raise InputError(None, f"--face-budget {face_budget!r}: must be a positive number of faces")
    check_fps(options.fps)
    if skin_method not in SKIN_METHODS:
        raise InputError(None, f"--skin {skin_method!r}: use one of {', '.join(SKIN_METHODS)}")


def read_motions(motion_path, amc, further: list[tuple[str, str | None]], options: ClipOptions,
                 strict: bool, cache_dir: str | None = None, use_cache: bool = False) -> RigMotions:
    """Every motion read (through the motion cache when `use_cache`) and analysed (a
    non-humanoid is refused before the mesh is touched); further motions must have the first
    one's joints; every frame range must fit."""
    hits, saves = [], []

    def read(path, amc_path):
        if not use_cache:
            return read_motion(path, amc_path, strict=strict)
        loaded, hit, save = cached_motion(path, amc_path, strict=strict, cache_dir=cache_dir)
        hits.append(hit)
        saves.append(save)
        return loaded

    loaded = read(motion_path, amc)
    anatomy = motion_anatomy(loaded)
    extra = []
    for m, a in further:
        other = read(m, a)
        problem = same_skeleton_problem(loaded, other)
        if problem:
            raise InputError(other.path, f"its skeleton differs from the first motion's ({loaded.path}): {problem}; "
                                         f"the skeleton is fitted from the first motion, so every motion must "
                                         f"have its joint names and hierarchy")
        extra.append((other, motion_anatomy(other)))
    for lm in [loaded] + [lm for lm, _ in extra]:
        frame_slice(options.frames, lm.motion.n_frames, str(lm.amc_path or lm.path))
    warnings = tuple(w for w in (rest_pose_warning(lm) for lm in [loaded] + [lm for lm, _ in extra]) if w)
    warnings += tuple(w for lm, _ in extra for w in lm.warnings)  # the first motion's are in the report
    for save in filter(None, saves):  # every motion accepted: their readings go to the cache
        save()
    cache = ("hit" if all(h == "hit" for h in hits) else "miss") if use_cache else "off"
    return RigMotions(loaded, anatomy, tuple(extra), warnings, cache)


def prepare_body(mesh_path: str, face_budget: int, cache_dir: str | None, use_cache: bool) -> PreparedMesh:
    """The mesh's offline preparation, from the cache when allowed (a hit refreshes its entry's
    time: the cache's size bound evicts the least recently used first)."""
    if not use_cache:
        return prepare_mesh(mesh_path, face_budget=face_budget)
    prepared = prepare_cached(mesh_path, cache_dir, face_budget=face_budget)
    if prepared.timings_s.get("cache_hit"):
        touch(cache_entry(cache_dir, cache_key(prepared.sha256, face_budget)))
    return prepared


def bound_after_run(timings: dict, cache_dir: str | None, limit: int | None, started: float) -> None:
    """After a run that wrote a cache entry (a miss), the cache folder brought under `limit`
    bytes, the least recently used entries first, none this run used or wrote."""
    if any(timings.get(k) == "miss" for k in ("mesh_cache", "motion_cache", "skin_cache", "skin_mesh_cache", "surface_cache",
                                          "inside_cache", "retarget_cache", "fit_cache")):
        bound_cache(cache_folder(cache_dir), limit, keep_since=started - MTIME_SLACK_S)


def skin_weights(prepared: PreparedMesh, fit: SkeletonFit, method: str, face_budget: int, cache_dir: str | None,
                 use_cache: bool, timings: dict) -> SkinWeights:
    """ATTACH, through the skin cache and, on its miss, the skin's mesh-only pieces through
    theirs when `use_cache` (timings' "skin_cache": hit, miss or off; "skin_mesh_cache": hit,
    miss, off or unused: the weights were cached, or the method or the process needs none)."""
    if not use_cache:
        timings["skin_cache"] = timings["skin_mesh_cache"] = "off"
        return skin_prepared(prepared, fit.positions, fit.parents, fit.roles, method=method)
    state = ["unused"]

    def make() -> SkinWeights:
        skin, state[0] = skin_through_mesh_cache(prepared, fit, method, face_budget, cache_dir)
        return skin

    skin, timings["skin_cache"] = cached_skin(prepared, fit, method, face_budget, cache_dir, make=make)
    timings["skin_mesh_cache"] = state[0]
    return skin


def rig_surface(prepared: PreparedMesh, loaded, fit: SkeletonFit, skin: SkinWeights, up, unit_m, face_budget: int,
                cache_dir: str | None, use_cache: bool, timings: dict) -> RiggedMesh:
    """ATTACH's export surface + COMPUTE_TRANS (build_rigged_mesh), the re-read source mesh
    through the surface cache and the first motion's frames through the retarget cache when
    `use_cache` (timings' "surface_cache" and "retarget_cache": hit, miss or off)."""
    state = seed_export_surface(prepared, face_budget, cache_dir) if use_cache else "off"
    pose, posed = cached_pose(prepared, loaded, fit, skin.method, face_budget, cache_dir) if use_cache else (None, "off")
    rigged = build_rigged_mesh(prepared, loaded, fit, skin, up=up, unit_m=unit_m, source_checked=True, pose=pose)
    if state == "miss":
        save_export_surface(prepared, face_budget, cache_dir)
    if posed == "miss":
        save_pose(prepared, loaded, fit, skin.method, face_budget,
                  (rigged.anim_rotations, rigged.anim_translations, rigged.metadata["root_scale"]), cache_dir)
    timings["surface_cache"], timings["retarget_cache"] = state, posed
    return rigged


def fit_through_cache(prepared: PreparedMesh, motions: RigMotions, match: str, face_budget: int,
                      cache_dir: str | None, use_cache: bool, timings: dict) -> SkeletonFit:
    """MATCH through the fit cache, and on its miss with its inside test's bins through theirs,
    when `use_cache` (timings' "fit_cache": hit, miss or off; "inside_cache": hit, miss, off or
    unused: the fit was a hit)."""
    if use_cache:
        fit = cached_fit(prepared, motions.first, motions.anatomy, match, face_budget, cache_dir)
        if fit is not None:
            timings["fit_cache"], timings["inside_cache"] = "hit", "unused"
            return fit
    state = seed_inside_tester(prepared, face_budget, cache_dir) if use_cache else "off"
    fit = fit_motion_skeleton(prepared, motions.first, match, anatomy=motions.anatomy)
    if state == "miss":
        save_inside_tester(prepared, face_budget, cache_dir)
    if use_cache:
        save_fit(prepared, motions.first, match, face_budget, fit, cache_dir)
    timings["fit_cache"], timings["inside_cache"] = ("miss" if use_cache else "off"), state
    return fit


def preparation_timings(prepared: PreparedMesh, use_cache: bool, read_s: float, prepare_s: float) -> dict:
    """The report's timings of reading the motions and preparing (or loading) the mesh."""
    hit = bool(prepared.timings_s.get("cache_hit", 0.0)) if use_cache else False
    return {"mesh_cache": ("hit" if hit else "miss") if use_cache else "off", "read_motion": read_s,
            "prepare": 0.0 if hit else prepare_s, "cache_load": prepare_s if hit else 0.0}


def clips_of_run(rigged: RiggedMesh, prepared: PreparedMesh, fit: SkeletonFit, motions: RigMotions,
                 options: ClipOptions) -> RiggedMesh:
    """The rig with one clip per motion, each finished by the clip options."""
    loaded = motions.first
    names = unique_clip_names([clip_name(loaded)] + [clip_name(lm) for lm, _ in motions.extra])
    ground_up = np.asarray(rigged.up_axis, dtype=np.float64)  # the input's up: the ground plane's normal
    clips = [finish_clip(rigged.anim_rotations, rigged.anim_translations, rigged.frame_time, names[0], options,
                         ground_up, str(loaded.amc_path or loaded.path))]
    for (lm, anatomy), name in zip(motions.extra, names[1:]):
        rot, trans, _ = retarget_motion(prepared, fit, lm.motion, anatomy, skinned_surface(rigged, fit))
        clips.append(finish_clip(rot, trans, float(lm.motion.frame_time), name, options, ground_up,
                                 str(lm.amc_path or lm.path)))
    return with_clips(rigged, tuple(clips), options.bind_pose_only)


def stage_rigs(staging: Staging, rigged: RiggedMesh, outputs: list[str], kinds: list[str], timings: dict) -> dict:
    """Each rig output (GLB/glTF/FBX) staged; their report entries (the FBX writer imported only
    for an FBX: a GLB-only rig does not load it)."""
    out_info = {}
    for path, kind in zip(outputs, kinds):
        if kind in ("glb", "gltf"):
            seconds = staging.write(path, lambda tmp, k=kind: write_chunks(tmp, gltf_chunks(rigged, binary=k == "glb")))
        else:
            from lazyrig.formats.fbx_write import save_fbx

            seconds = staging.write(path, lambda tmp: save_fbx(rigged, tmp))
        timings[f"export_{kind}"] = timings.get(f"export_{kind}", 0.0) + seconds
        out_info[path] = {"format": kind}
    return out_info


def write_chunks(path: str, chunks: list) -> None:
    """Write the buffers `chunks` one after the other to `path` (a staged file), not joined first."""
    with open(path, "wb") as handle:
        for chunk in chunks:
            handle.write(chunk)


@in_small_buffers
def rig_mesh(mesh_path: str, motion_path: str, *, amc: str | None = None, outputs=(), report_path: str | None = None,
             png_path: str | None = None, face_budget: int = DEFAULT_FACE_BUDGET, cache_dir: str | None = None,
             use_cache: bool = True, extra_motions=(), options: ClipOptions | None = None,
             up: tuple[float, float, float] | None = None, unit_m: float | None = None, match: str = "default",
             skin_method: str = DEFAULT_SKIN_METHOD, strict: bool = False, cache_limit_mb: float | None = None,
             keep_memo: bool = True) -> RigRun:
    """Rig `mesh_path` with the skeleton and frames of `motion_path`; write the outputs.

    Outputs are chosen by extension (.glb/.gltf, .fbx); several may be given, with the PNG and
    the report staged and renamed into place only when all succeeded. `up` and `unit_m`
    override the detected up axis and the guessed metres per unit. `extra_motions`: further
    (motion, amc) pairs, one clip each, with the first motion's joint names and hierarchy (else
    InputError naming it). `options` (ClipOptions): in place, frame range, frame rate, bind pose
    only. `match`: "default" or "seed" (the paper's own); `skin_method`: "gaussian" or "heat";
    `strict`: a motion reader's warning is an error (InputError) instead. `cache_limit_mb`: the
    cache folder's size bound (`lazyrig.pipeline.cache_limit`; None: $LAZYRIG_CACHE_LIMIT_MB or
    the default). `keep_memo` False (a caller that matches no further motion on the returned
    prepared mesh: `lazyrig rig`): what MATCH, ATTACH and the export surface remember on the
    prepared mesh for a re-match (`lazyrig.memo`) is let go once each is done (`let_go`)."""
    started = time.time()
    options = options or ClipOptions()
    check_rig_options(face_budget, options, skin_method)
    limit = cache_limit_bytes(cache_limit_mb) if use_cache else None
    outputs = [str(o) for o in outputs]
    sources = [(str(motion_path), amc)] + [(str(m), a) for m, a in extra_motions]
    kinds = check_rig_outputs(str(mesh_path), [m for m, _ in sources] + [a for _, a in sources if a],
                              outputs, report_path, png_path)
    t0 = time.perf_counter()
    motions = read_motions(motion_path, amc, sources[1:], options, strict, cache_dir, use_cache)
    t1 = time.perf_counter()
    prepared = prepare_body(mesh_path, face_budget, cache_dir, use_cache)
    t2 = time.perf_counter()
    timings = preparation_timings(prepared, use_cache, t1 - t0, t2 - t1)
    fit = fit_through_cache(prepared, motions, match, face_budget, cache_dir, use_cache, timings)
    t3 = time.perf_counter()
    let_go(prepared, keep_memo, keep=(WORK_TREE,))  # prepare's tree of the working vertices serves ATTACH
    skin = skin_weights(prepared, fit, skin_method, face_budget, cache_dir, use_cache, timings)
    timings["motion_cache"] = motions.cache
    t4 = time.perf_counter()
    let_go(prepared, keep_memo)
    rigged = rig_surface(prepared, motions.first, fit, skin, up, unit_m, face_budget, cache_dir, use_cache, timings)
    several = bool(motions.extra) or not options.is_default
    if several:
        rigged = clips_of_run(rigged, prepared, fit, motions, options)
    let_go(prepared, keep_memo)
    timings.update(match=t3 - t2, skin=t4 - t3, retarget=time.perf_counter() - t4)
    make_report = write_outputs(RigRun(prepared, motions.first, fit, rigged, skin, dict, motions.warnings), motions.all,
                                options, several, mesh_path=mesh_path, motion_path=motion_path, outputs=outputs,
                                kinds=kinds, report_path=report_path, png_path=png_path, timings=timings, t0=t0)
    if use_cache:
        bound_after_run(timings, cache_dir, limit, started)
    return RigRun(prepared=prepared, loaded_motion=motions.first, fit=fit, rigged=rigged, skin=skin,
                  make_report=make_report, warnings=motions.warnings)


def let_go(prepared: PreparedMesh, keep_memo: bool, keep: tuple = ()) -> None:
    """Unless `keep_memo`, what the steps so far remembered on `prepared` dropped: each step's
    pieces (MATCH's inside test and landmark evidence, ATTACH's labels and smoothing, the export's
    re-read source) are made and used within that step, so a run matching no further motion
    holds none of them into the next (a cold makehuman_base rig peaked 6.5 MB lower). `keep`: the
    memo kinds a later step still asks."""
    if not keep_memo:
        forget(prepared, keep=keep)


def write_outputs(run: RigRun, loaded: list, options: ClipOptions, several: bool, *, mesh_path, motion_path,
                  outputs: list[str], kinds: list[str], report_path: str | None, png_path: str | None,
                  timings: dict, t0: float) -> Callable[[], dict]:
    """Every output staged (rigs, PNG, then the report that lists them) and renamed into place
    together; what makes the report (built here only when it is written: its inputs, the
    timings included, do not change after). An OSError is an OutputError naming the output,
    nothing left behind."""
    staging = Staging()
    try:
        out_info = stage_rigs(staging, run.rigged, outputs, kinds, timings)
        if png_path:
            timings["png"] = staging.write(png_path, lambda tmp: Path(tmp).write_bytes(render_fit_png(run.prepared, run.fit)))
            out_info[png_path] = {"format": "png"}
        timings["total"] = time.perf_counter() - t0

        def make_report() -> dict:
            report = build_report(run.prepared, run.loaded_motion, run.fit, run.rigged, run.skin, mesh_path=mesh_path,
                                  motion_path=motion_path, outputs=out_info, timings=timings)
            report.update(report_additions(run.rigged, loaded, options, run.warnings, several))
            return report

        if report_path:
            report = make_report()
            staging.write(report_path, lambda tmp: Path(tmp).write_text(report_text(report), encoding="utf-8"))
            make_report = lambda: report  # noqa: E731 (the one written)
        staging.commit()
    except OSError as exc:
        raise OutputError(staging.failed_path(outputs[0] if outputs else "."), exc.strerror or str(exc)) from None
    finally:
        staging.discard()
    return make_report


def report_additions(rigged: RiggedMesh, loaded: list, options: ClipOptions, warnings: tuple[str, ...],
                     several: bool) -> dict:
    """Report keys beyond a plain single-motion run (absent then, so its report stays as it was):
    `clips` (one entry per exported clip), `options` and `warnings`."""
    out: dict = {}
    if warnings:
        out["warnings"] = list(warnings)
    if not several:
        return out
    out["options"] = {
        "in_place": options.in_place,
        "root_motion": "in_place" if options.in_place else "keep",
        "frames": None if options.frames is None else list(options.frames),
        "fps": None if options.fps is None else report_number(options.fps),
        "bind_pose_only": options.bind_pose_only,
    }
    out["clips"] = [
        {"name": c.name, "motion": str(lm.path), "amc": lm.amc_path, "frames": c.n_frames,
         "frame_time": report_number(c.frame_time), "duration_s": report_number((c.n_frames - 1) * c.frame_time)}
        for c, lm in zip(rigged.animation_clips(), loaded)
    ]
    return out
