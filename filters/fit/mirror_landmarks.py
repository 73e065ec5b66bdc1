"""Landmarks of a symmetric mesh as mirror pairs: where the surface mirrors a limb pair
(`lazyrig.mesh.symmetry`), the two sides' fits become one reading, mirrored."""
from __future__ import annotations

import numpy as np

from lazyrig.fit.thresholds import FIT_THRESHOLDS, FitThresholds
from lazyrig.mesh.symmetry import MirrorPlane
from lazyrig.model.prepared import PreparedMesh

LIMB_PAIRS = (("legs", ("left_leg", "right_leg"), ("hip", "knee", "ankle", "toe")),
              ("arms", ("left_arm", "right_arm"), ("shoulder", "elbow", "wrist", "hand")))
AXIAL = ("hips", "neck", "head", "head_top")  # landmarks on the mirror plane


def _mirror_pair(plane: MirrorPlane, name: str, pts: dict, conf: dict, notes: dict, th: FitThresholds) -> bool:
    """Make l_/r_ `name` one mirrored reading; True when the two sides disagreed."""
    a, b = f"l_{name}", f"r_{name}"
    ma = plane.reflect(pts[b])  # the right fit, seen on the left
    disagreed = float(np.linalg.norm(pts[a] - ma)) > th.pair_agree
    if not disagreed:
        left = 0.5 * (pts[a] + ma)
        c = max(conf[a], conf[b])
    else:  # the two sides read the mesh differently: trust the stronger evidence, less
        dev_a, dev_b = notes.get(f"{a}_prior_dev"), notes.get(f"{b}_prior_dev")
        use_a = dev_a <= dev_b if dev_a is not None and dev_b is not None else conf[a] >= conf[b]
        left = pts[a] if use_a else ma
        c = th.pair_disagree_conf * max(conf[a], conf[b])
    pts[a], pts[b] = left, plane.reflect(left)
    conf[a] = conf[b] = c
    return disagreed


def mirror_landmarks(prepared: PreparedMesh, pts: dict, conf: dict, notes: dict, chains: dict,
                     thresholds: FitThresholds = FIT_THRESHOLDS) -> dict:
    """Where the mesh mirrors a limb pair (the surface around its chains has a mirror image
    across the body's plane, `lazyrig.mesh.symmetry`), fit that pair's landmarks as mirror pairs: the two fits mirrored
    and averaged; when they disagree by more than `pair_agree`, the side with the stronger
    evidence - nearer the motion's own proportion where one is used - mirrored, at a lower
    confidence. The axial landmarks go on the plane when both limb pairs mirror. A raised arm
    or a scan keeps per-side fits for what does not mirror. Updates pts/conf/notes in place;
    returns the report's `symmetry`."""
    params = prepared.params.get("symmetry") if isinstance(prepared.params, dict) else None
    if not params:
        return {"symmetric": False, "mirrored": [], "reason": "no mirror plane recorded"}
    plane = MirrorPlane.from_params(params)
    out = {**plane.to_params(), "mirrored": []}
    disagree = []
    for limb, (role_l, role_r), names in LIMB_PAIRS:
        if role_l not in chains or role_r not in chains or not plane.limb_mirrored(limb):
            continue
        out["mirrored"].append(limb)
        for name in names:
            if f"l_{name}" in pts and f"r_{name}" in pts and _mirror_pair(plane, name, pts, conf, notes, thresholds):
                disagree.append(name)
    if len(out["mirrored"]) == len(LIMB_PAIRS):
        for name in AXIAL:
            if name in pts:
                pts[name] = plane.project(pts[name])
    if disagree:
        notes["mirror_disagree"] = disagree
        out["sides_disagreed"] = disagree
    return out
