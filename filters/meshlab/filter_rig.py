"""LMSA filters of MATCH, ATTACH and export: the fitted skeleton as an edge layer, the skin
weights as per-vertex attributes, and the rigged mesh saved as `lazyrig rig` saves it."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from lazyrig.formats.mesh_read import transfer_map
from lazyrig.formats.registry import extensions, suffix as file_suffix
from lazyrig.mesh import DEFAULT_FACE_BUDGET
from lazyrig.meshlab.inputs import body_inputs, body_mesh_path, memo_fit, memo_rigged, motion_input
from lazyrig.meshlab.layers import (FITTED_SKELETON_LAYER, SKINNED_LAYER, attr_name, body_layer_index, layer_index,
                                    make_layer)
from lazyrig.meshlab.registry import FilterError
from lazyrig.palette import index_colours, ramp_colours
from lazyrig.pipeline.rig import rig_mesh


def _joint_table(prepared, loaded, fit) -> list[dict]:
    """[{name, parent, matched, candidate, position, confidence, reason}] of a fit."""
    names = list(fit.names)
    positions = prepared.frame.to_input(fit.positions)
    out = []
    for j, name in enumerate(names):
        p = int(fit.parents[j])
        out.append({"name": name, "parent": names[p] if p >= 0 else None, "matched": bool(fit.matched[j]),
                    "candidate": int(fit.candidate[j]) if fit.candidate[j] >= 0 else None,
                    "position": positions[j].tolist(), "confidence": float(fit.confidence[j]), "reason": fit.reasons[j]})
    return out


def compute_skeleton_match(layers, current, params) -> dict:
    """Fit the motion's own skeleton in the body; an edge layer named lmsa_skeleton."""
    _, path, prepared = body_inputs(layers, current, params)
    loaded = motion_input(params)
    fit = memo_fit(path, prepared, loaded, params)
    joints = _joint_table(prepared, loaded, fit)
    positions = np.array([j["position"] for j in joints], dtype=np.float64).reshape(-1, 3)
    parents = np.array([-1 if j["parent"] is None else [k["name"] for k in joints].index(j["parent"]) for j in joints], dtype=np.int64)
    child = np.flatnonzero(parents >= 0)
    matched = np.array([bool(j["matched"]) for j in joints])
    conf = np.array([float(j.get("confidence") or 0.0) for j in joints])
    cand = np.array([-1 if j.get("candidate") is None else int(j["candidate"]) for j in joints], dtype=np.float64)
    attrs = {"lmsa_matched": matched.astype(np.float64), "lmsa_confidence": conf, "lmsa_candidate": cand,
             "lmsa_joint_index": np.arange(len(joints), dtype=np.float64), "lmsa_parent": parents.astype(np.float64)}
    colors = np.where(matched[:, None], np.array([0.15, 0.8, 0.25, 1.0]), np.array([0.9, 0.15, 0.1, 1.0]))
    out = make_layer(FITTED_SKELETON_LAYER, positions, edges=np.stack([parents[child], child], axis=1),
                     attributes=attrs, quality=conf, colors=colors, replace=layer_index(layers, FITTED_SKELETON_LAYER))
    lines = [f"{path} + {loaded.path}: {len(joints)} joints, {int(matched.sum())} matched"]
    for i, j in enumerate(joints):
        p = j["position"]
        state = "matched" if j["matched"] else f"unmatched ({j.get('reason')})"
        lines.append(f"  v{i} {j['name']}: {state}, confidence {float(j.get('confidence') or 0):.2f}, "
                     f"at ({p[0]:.4g}, {p[1]:.4g}, {p[2]:.4g})")
    return {"layers": [out], "log": "\n".join(lines)}


def dense_weights(skin_joints: np.ndarray, skin_weights: np.ndarray, n_joints: int) -> np.ndarray:
    """(V, J) weight matrix from the 4-slot (joint index, weight) skin."""
    sj = np.asarray(skin_joints, dtype=np.int64)
    sw = np.asarray(skin_weights, dtype=np.float64)
    w = np.zeros((sj.shape[0], n_joints), dtype=np.float64)
    rows = np.broadcast_to(np.arange(sj.shape[0])[:, None], sj.shape)
    np.add.at(w, (rows.ravel(), sj.ravel()), sw.ravel())
    return w


def compute_skin_weights(layers, current, params) -> dict:
    """Per-vertex lmsa_w_<joint> on the body (or a new lmsa_skinned layer when cleaning changed
    the vertex count); quality and colour show `show_joint` or the dominant joint."""
    b, path, prepared = body_inputs(layers, current, params)
    loaded = motion_input(params)
    fit = memo_fit(path, prepared, loaded, params)
    rigged = memo_rigged(path, prepared, loaded, fit, params)
    names = list(rigged.joint_names)
    w = dense_weights(rigged.skin_joints, rigged.skin_weights, len(names))
    # The rig carries the user's own vertices (seams split, nothing welded); the layer may be
    # that mesh or MeshLab's cleaned copy. Each layer vertex at a rig vertex's position (within
    # a millionth of the height; co-located rig vertices carry identical weights) takes its weights.
    onto = transfer_map(np.asarray(layers[b]["vertices"], dtype=np.float64), rigged.vertices)
    same = bool(len(onto.distance)) and float(onto.distance.max()) <= 1e-6 * prepared.height
    if same:
        w = w[onto.nearest]
    attrs: dict[str, np.ndarray] = {}
    used: set[str] = set()
    for j, name in enumerate(names):
        key = f"lmsa_w_{attr_name(name)}"
        while key in used:
            key += "_"
        used.add(key)
        attrs[key] = w[:, j]
    show = params.get("show_joint") or ""
    dominant = np.argmax(w, axis=1)
    if show:
        if show not in names:
            raise FilterError(f"show_joint: no joint named {show!r} in {loaded.path} (joints: {', '.join(names)})")
        quality = w[:, names.index(show)]
        colors = ramp_colours(quality)
        shown = f"joint {show!r}"
    else:
        quality = w[np.arange(len(w)), dominant]
        colors = index_colours(dominant)
        shown = "dominant joint"
    attrs["lmsa_dominant_joint"] = dominant.astype(np.float64)
    body = layers[b]
    if same:
        merged = dict(body.get("vertex_attributes") or {})
        merged.update(attrs)
        out = make_layer(body.get("name", "body"), body["vertices"], faces=body["faces"], edges=body.get("edges"),
                         attributes=merged, quality=quality, colors=colors, source_path=body.get("source_path"), replace=b)
        where = f"layer {body.get('name')!r}"
    else:
        out = make_layer(SKINNED_LAYER, rigged.vertices, faces=rigged.faces, attributes=attrs, quality=quality,
                         colors=colors, replace=layer_index(layers, SKINNED_LAYER))
        where = f"new layer {SKINNED_LAYER!r} (the cleaned body has {len(rigged.vertices)} vertices, the layer {len(body['vertices'])})"
    log = (f"{path} + {loaded.path}: {len(names)} joint weight attributes lmsa_w_<joint> on {where}; "
           f"quality/colour show the {shown}")
    return {"layers": [out], "log": log}


def output_path_for(output_path: str, fmt: str) -> str:
    """The output file honouring `format` (auto = by extension); conflicts are an error."""
    p = Path(output_path)
    suffix = file_suffix(p)
    if fmt == "auto":
        if suffix not in extensions("rig"):
            raise FilterError(f"output_path {output_path!r}: extension must be .glb, .gltf or .fbx (or set format)")
        return str(p)
    want = f".{fmt}"
    if suffix == want:
        return str(p)
    if suffix in extensions("rig"):
        raise FilterError(f"output_path {output_path!r} has extension {suffix} but format is {fmt}")
    return str(p) + want


def save_rigged_mesh(layers, current, params) -> dict:
    """Rig the body with the motion (exactly as `lazyrig rig`) and write the file and report."""
    if not params.get("motion_path"):
        raise FilterError("parameter 'motion_path' is required: the motion file (BVH or ASF) to fit")
    out = output_path_for(params.get("output_path") or "rigged.glb", params.get("format", "auto"))
    b = body_layer_index(layers, current)
    path = body_mesh_path(layers[b], params.get("cache_dir", ""))
    report_path = params.get("report_path") or None
    run = rig_mesh(path, params["motion_path"], amc=params.get("amc_path") or None, outputs=(out,),
                   report_path=report_path, face_budget=int(params.get("face_budget", DEFAULT_FACE_BUDGET)),
                   cache_dir=params.get("cache_dir") or None)
    rep = run.report or {}
    unmatched = rep.get("unmatched") or []
    log = f"{path} + {params['motion_path']}: wrote {out}" + (f" and report {report_path}" if report_path else "")
    log += f"; {len(rep.get('joints') or [])} joints, {len(unmatched)} unmatched"
    return {"layers": [], "log": log}


