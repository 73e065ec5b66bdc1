"""The rig report (schema "lazyrig.report/1"): what was fitted, matched, skinned and written.

Deterministic: the same inputs give a byte-identical file (sorted keys, floats rounded to 6
decimals, paths exactly as the user gave them). Everything that varies between runs (timings,
whether the mesh preparation came from the cache) lives under "timings_s" only.
"""
from __future__ import annotations

import json

import numpy as np

from lazyrig import __version__
from lazyrig.formats.gltf_write import gltf_frame_info

SCHEMA = "lazyrig.report/1"
DIGITS = 6


def report_number(x) -> float:
    """`x` rounded to the report's DIGITS, -0.0 written as 0.0 (reports are compared as bytes)."""
    v = round(float(x), DIGITS)
    return 0.0 if v == 0 else v


def _vec(v) -> list[float]:
    return [report_number(x) for x in np.asarray(v, dtype=np.float64).reshape(-1)]


def _symmetry(fit) -> dict:
    """The mesh's mirror plane (working frame) and which limb pairs were fitted as mirror pairs."""
    sym = dict(getattr(fit.landmarks, "symmetry", {}) or {})
    out = {"symmetric": bool(sym.get("symmetric", False)), "mirrored": list(sym.get("mirrored", [])),
           "fit": "mirror pairs" if sym.get("mirrored") else "per side"}
    if "normal" in sym:
        out["plane_normal"] = [report_number(x) for x in sym["normal"]]
        out["plane_offset"] = report_number(sym["offset"])
        out["unmirrored_share"] = report_number(sym["residual"])
        out["limbs_unmirrored_share"] = {k: report_number(v) for k, v in sorted(sym.get("limbs", {}).items())}
    if sym.get("sides_disagreed"):
        out["sides_disagreed"] = list(sym["sides_disagreed"])
    return out


def build_report(prepared, loaded_motion, fit, rigged, skin, *, mesh_path: str, motion_path: str,
                 outputs: dict, timings: dict) -> dict:
    """The report dict (see the module docstring and issue 4 for the fields)."""
    names = list(loaded_motion.motion.skeleton.names)
    return {
        "schema": SCHEMA,
        "tool_version": __version__,
        "mesh": _mesh(prepared, mesh_path),
        "motion": _motion(loaded_motion, fit, motion_path),
        "landmarks": {k: names[j] for k, j in sorted(fit.anatomy.keys.items())},
        "symmetry": _symmetry(fit),
        "extra_limbs": extra_limbs(prepared),
        "joints": _joints(prepared, loaded_motion.motion.skeleton, fit),
        "unmatched": [{"name": names[j], "reason": fit.reasons[j]} for j in range(len(names)) if not fit.matched[j]],
        "skin": {
            "max_influences": int(skin.max_influences),
            "vertices": int(len(skin.weights)),
            "unweighted_vertices": int(skin.unweighted),
        },
        "skinning": _skinning(fit, skin, timings),
        "animation": {
            "frames": int(rigged.n_frames),
            "frame_time": report_number(rigged.frame_time),
            "root_scale": report_number(rigged.metadata.get("root_scale", 1.0)),
        },
        "outputs": outputs,
        "export_mesh": rigged.metadata.get("export_mesh", {}),
        "gltf_frame": gltf_frame_info(rigged),
        "timings_s": {k: (report_number(v) if isinstance(v, (int, float)) else v) for k, v in timings.items()},
    }


SIDE_NAMES = {1: "left", -1: "right", 0: "middle"}  # the character's own sides


def extra_limbs(prepared) -> list[dict]:
    """The limbs left out of the fit (tail, wings, further arms; lazyrig.mesh.extra_limbs): kind,
    side, where they attach and end (input coordinates), length (body heights), working faces."""
    frame = prepared.frame
    return [{"kind": e.kind, "side": SIDE_NAMES[int(e.side)], "attach": _vec(frame.to_input(e.attach)),
             "tip": _vec(frame.to_input(e.tip)), "length": report_number(e.length), "faces": int(e.faces)}
            for e in getattr(prepared, "extra_limbs", ())]


def _mesh(prepared, mesh_path: str) -> dict:
    """What was read and how it was prepared: the file, its size before and after, the body frame."""
    frame = prepared.frame
    return {
        "path": str(mesh_path),
        "sha256": prepared.sha256,
        "faces_in": int(prepared.faces_in),
        "faces_used": int(prepared.faces_used),
        "up": _vec(frame.up),
        "front": _vec(frame.front),
        "pose": prepared.pose,
        "height": report_number(prepared.height),
    }


def _motion(loaded_motion, fit, motion_path: str) -> dict:
    """The motion file, its skeleton and frames, and the frame the semantics read from it."""
    motion = loaded_motion.motion
    sem = fit.anatomy.semantics
    return {
        "path": str(motion_path),
        "sha256": loaded_motion.sha256,
        "format": loaded_motion.format,
        "joints": int(motion.skeleton.n_joints),
        "frames": int(motion.n_frames),
        "frame_time": report_number(motion.frame_time),
        "analysed_pose": fit.anatomy.pose_source,
        "up": _vec(sem.up),
        "facing": _vec(sem.facing),
        "warnings": list(getattr(loaded_motion, "warnings", ())),
    }


def _joints(prepared, skel, fit) -> list[dict]:
    """One entry per motion joint: its semantics, whether and where it was matched, and why."""
    sem = fit.anatomy.semantics
    names = list(skel.names)
    positions = prepared.frame.to_input(fit.positions)
    inv_keys = {j: k for k, j in fit.anatomy.keys.items()}
    joints = []
    for j, name in enumerate(names):
        p = int(skel.parents[j])
        joints.append({
            "name": name,
            "parent": names[p] if p >= 0 else None,
            "role": fit.role_name(j),
            "landmark": inv_keys.get(j),
            "semantics": {
                "orientation": int(sem.orientation[j]),
                "degree": int(sem.degree[j]),
                "distance": report_number(sem.distance[j]),
                "magic_number": int(sem.magic_number[j]),
            },
            "matched": bool(fit.matched[j]),
            "candidate": int(fit.candidate[j]) if fit.candidate[j] >= 0 else None,
            "position": _vec(positions[j]),
            "confidence": report_number(fit.confidence[j]),
            "reason": fit.reasons[j],
            "pulled_inside": bool(fit.pulled_inside[j]),
        })
    return joints


def _skinning(fit, skin, timings: dict) -> dict:
    """Influences per vertex and leaks across body segments (issue 11); the time is timings_s.skin."""
    from lazyrig.skin.metrics import skin_summary  # here: only a run whose report is asked for measures the skin

    out = skin_summary(skin.joints, skin.weights, fit.parents, fit.anatomy.keys)
    out["method"] = "bone_heat" if skin.method == "heat" else "gaussian"
    out["time_key"] = "timings_s.skin" if "skin" in timings else None
    return out


def report_text(report: dict) -> str:
    """Canonical JSON text of a report (sorted keys, 1-space indent, trailing newline)."""
    return json.dumps(report, sort_keys=True, indent=1, ensure_ascii=False) + "\n"
