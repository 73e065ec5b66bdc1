"""Scoring helpers for the mesh tests: GT joints vs candidate chains (distance / body height)."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

JOINT_CHAIN = {
    "l_shoulder": "left_arm", "l_elbow": "left_arm", "l_wrist": "left_arm",
    "r_shoulder": "right_arm", "r_elbow": "right_arm", "r_wrist": "right_arm",
    "l_hip": "left_leg", "l_knee": "left_leg", "l_ankle": "left_leg",
    "r_hip": "right_leg", "r_knee": "right_leg", "r_ankle": "right_leg",
}


def point_polyline_distance(p: np.ndarray, poly: np.ndarray) -> float:
    """Euclidean distance from p to the polyline (n, 3)."""
    if len(poly) == 1:
        return float(np.linalg.norm(p - poly[0]))
    a, b = poly[:-1], poly[1:]
    ab = b - a
    t = np.clip(((p - a) * ab).sum(1) / np.maximum((ab * ab).sum(1), 1e-300), 0, 1)
    return float(np.linalg.norm(a + t[:, None] * ab - p, axis=1).min())


def chain_points_input(prepared, role: str) -> np.ndarray | None:
    ch = prepared.skeleton.chain(role)
    if ch is None:
        return None
    return prepared.frame.to_input(prepared.skeleton.positions[ch.candidate_ids])


def score_body(prepared, mesh_dir: Path, canon: dict) -> dict:
    """{canonical joint: distance / height} for the 12 limb joints."""
    gt = json.loads((mesh_dir / "skeleton_gt.json").read_text())
    pos = {j["name"]: np.asarray(j["position"], dtype=float) for j in gt["joints"]}
    names = canon["bodies"][mesh_dir.name]
    out = {}
    for joint, role in JOINT_CHAIN.items():
        poly = chain_points_input(prepared, role)
        out[joint] = float("inf") if poly is None else point_polyline_distance(pos[names[joint]], poly) / prepared.height
    return out


def artist_rig(body: Path, canon_path: Path):
    """The artist's skeleton on `body`'s prepared mesh, for tests that skin on it (setting (a)):
    (prepared, joint names, parents, canonical key -> joint, positions in the working frame, roles)."""
    from lazyrig.mesh.prepare import prepare_cached
    from lazyrig.skin.metrics import joint_roles

    gt = json.loads((body / "skeleton_gt.json").read_text())
    names = [j["name"] for j in gt["joints"]]
    index = {n: i for i, n in enumerate(names)}
    parents = np.array([index.get(j["parent"], -1) for j in gt["joints"]])
    canon = json.loads(canon_path.read_text())["bodies"][body.name]
    keys = {k: index[v] for k, v in canon.items() if v in index}
    prepared = prepare_cached(body / "mesh.obj", None)
    pos = prepared.frame.to_working(np.array([j["position"] for j in gt["joints"]], dtype=np.float64))
    return prepared, names, parents, keys, pos, joint_roles(parents, keys)
