"""MATCH's result on disk, beside the mesh cache (`pipeline.online_cache`'s rules).

A cached rig (mesh, motion reading, skin and frames from the cache) still fitted the skeleton
again: the landmarks, the placement and the inside test, about a tenth of a cached command. It
depends only on the prepared mesh, the motion and the match mode, so it is one more entry:

  fit-KEY.arrays  the SkeletonFit (names, parents, positions, matched, candidate, confidence,
                  reasons, roles, pulled inside, its timings) with its MeshLandmarks (points,
                  confidences, chain polylines and radii, mesh scale, notes, symmetry,
                  evidence); keyed by the prepared mesh (the mesh cache's key, faces used,
                  vertex and working-face counts), the motion (its bytes' sha256, its path and
                  AMC's: the analysis names the file) and the match mode. The motion's analysis
                  is the run's own (`online_cache.motion_anatomy`), as a miss is given it.

Arrays are stored exactly; the landmarks' small dicts go through JSON (floats by their shortest
repr, which reads back to the same bits); a fit whose dicts JSON cannot hold is not cached.
"""
from __future__ import annotations

import json

import numpy as np

from lazyrig.fit.landmark import MeshLandmarks
from lazyrig.fit.match import SkeletonFit
from lazyrig.pipeline.online_cache import find_entry, keep_entry, mesh_fields, motion_fields

KIND = "fit"  # the entry's kind: fit-KEY.arrays (`cache_limit.ENTRY_NAME` matches it)
FIT_ARRAYS = ("parents", "positions", "matched", "candidate", "confidence", "roles", "pulled_inside")
LANDMARK_TABLES = ("points", "chains", "radii")  # MeshLandmarks' dicts of arrays
LANDMARK_DICTS = ("confidence", "notes", "symmetry", "evidence")  # its JSON-able dicts


def _fields(prepared, loaded, match: str, face_budget: int) -> dict:
    """What MATCH depends on (see the module's docstring)."""
    return {**mesh_fields(prepared, face_budget), "work_faces": int(len(prepared.work_faces)),
            **motion_fields(loaded), "match": match}


def _fit_parts(fit: SkeletonFit) -> tuple[dict, dict]:
    """The fit as exact arrays plus JSON metadata (TypeError when a dict is not JSON's)."""
    marks = fit.landmarks
    arrays = {name: getattr(fit, name) for name in FIT_ARRAYS}
    meta = {"names": list(fit.names), "reasons": list(fit.reasons), "timings": dict(fit.timings_s),
            "scale_to_mesh": float(marks.scale_to_mesh).hex()}
    for table in LANDMARK_TABLES:
        values = getattr(marks, table)
        meta[table] = list(values)
        arrays.update({f"{table}_{i}": np.asarray(v) for i, v in enumerate(values.values())})
    meta.update({name: getattr(marks, name) for name in LANDMARK_DICTS})
    json.dumps(meta, allow_nan=True)  # raises TypeError on anything JSON would not give back
    return arrays, meta


def _fit_from(arrays: dict, meta: dict, anatomy, n_joints: int) -> SkeletonFit:
    """The fit back from `_fit_parts` (KeyError, TypeError or ValueError when it is not one)."""
    tables = {table: {k: arrays[f"{table}_{i}"] for i, k in enumerate(meta[table])} for table in LANDMARK_TABLES}
    marks = MeshLandmarks(points=tables["points"], confidence=meta["confidence"], chains=tables["chains"],
                          radii=tables["radii"], scale_to_mesh=float.fromhex(meta["scale_to_mesh"]),
                          notes=meta["notes"], symmetry=meta["symmetry"], evidence=meta["evidence"])
    fit = SkeletonFit(names=tuple(meta["names"]), reasons=tuple(meta["reasons"]), anatomy=anatomy, landmarks=marks,
                      timings_s=dict(meta["timings"]), **{name: arrays[name] for name in FIT_ARRAYS})
    if len(fit.names) != n_joints or any(len(arrays[name]) != n_joints for name in FIT_ARRAYS):
        raise ValueError("a fit of another skeleton")
    return fit


def cached_fit(prepared, loaded, anatomy, match: str, face_budget: int, cache_dir=None) -> SkeletonFit | None:
    """The fit from the cache (with the run's `anatomy`), or None."""
    found = find_entry(cache_dir, KIND, _fields(prepared, loaded, match, face_budget))
    if found is None:
        return None
    try:
        return _fit_from(*found, anatomy, loaded.motion.skeleton.n_joints)
    except (KeyError, TypeError, ValueError):  # a damaged entry: fitted again
        return None


def save_fit(prepared, loaded, match: str, face_budget: int, fit: SkeletonFit, cache_dir=None) -> None:
    """After a miss, the fit written to the cache (not when its landmarks' dicts are not JSON's)."""
    try:
        arrays, meta = _fit_parts(fit)
    except (TypeError, ValueError):
        return
    keep_entry(cache_dir, KIND, _fields(prepared, loaded, match, face_budget), arrays, meta)
