"""Anatomical landmarks of a prepared mesh, from its own evidence (working frame, unit = height).

MATCH settles the motion's landmark joints here. Evidence used, per chain of the candidate
skeleton (ordered from the attachment, with each candidate's contour radius):
* hips: the legs' branch point (the candidate skeleton's root region);
* hip: the top of the thigh's axis, lifted from the crotch to the hips' height;
* knee: the narrowest contour between thigh and calf, around the middle of the leg;
* ankle: the narrowest contour above the foot (the foot's contours widen and run forward);
* shoulder: where the arm's axis leaves the torso (the arm attachment);
* elbow: the bend/narrowing around the middle of the arm;
* wrist: the narrowest contour before the hand;
* neck: the junction where the arms attach to the spine, head_top: the head chain's end.
Each landmark carries a confidence from the strength of its evidence.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .prepared import CHAIN_ROLES, PreparedMesh

SIDE_ROLES = {"l": ("left_leg", "left_arm"), "r": ("right_leg", "right_arm")}


@dataclass(frozen=True, eq=False)
class MeshLandmarks:
    points: dict  # name -> (3,) working frame
    confidence: dict  # name -> float in [0, 1]
    chains: dict  # role -> (n, 3) polyline, attachment first
    radii: dict  # role -> (n,) contour radius along the polyline
    scale_to_mesh: float  # motion length * scale = mesh length (working units)
    notes: dict = field(default_factory=dict)

    def nearest_chain_point(self, points: np.ndarray, roles: np.ndarray) -> np.ndarray:
        """For each point, the nearest point on the polyline of its role (any chain if none)."""
        out = np.empty_like(points)
        for i, (p, r) in enumerate(zip(points, roles)):
            name = CHAIN_ROLES[int(r)]
            polys = [self.chains[name]] if name in self.chains else list(self.chains.values())
            best, bd = p, np.inf
            for poly in polys:
                q, d = _nearest_on_polyline(poly, p)
                if d < bd:
                    best, bd = q, d
            out[i] = best
        return out


def _nearest_on_polyline(poly: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, float]:
    if len(poly) == 1:
        return poly[0], float(np.linalg.norm(poly[0] - p))
    a, b = poly[:-1], poly[1:]
    ab = b - a
    ll = np.einsum("ij,ij->i", ab, ab)
    t = np.clip(np.einsum("ij,ij->i", p - a, ab) / np.where(ll > 0, ll, 1.0), 0.0, 1.0)
    q = a + t[:, None] * ab
    d = np.linalg.norm(q - p, axis=1)
    i = int(np.argmin(d))
    return q[i], float(d[i])


def arc_lengths(poly: np.ndarray) -> np.ndarray:
    """Cumulative arc length along a polyline, starting at 0."""
    if len(poly) < 2:
        return np.zeros(len(poly))
    return np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(poly, axis=0), axis=1))]


def point_at_arc(poly: np.ndarray, arc: np.ndarray, s: float) -> np.ndarray:
    """The point at arc length `s` along the polyline (clamped)."""
    s = float(np.clip(s, 0.0, arc[-1]))
    return np.array([np.interp(s, arc, poly[:, k]) for k in range(3)])


def _smooth(values: np.ndarray, width: int = 2) -> np.ndarray:
    if len(values) < 2 * width + 1:
        return values.copy()
    kernel = np.ones(2 * width + 1) / (2 * width + 1)
    padded = np.pad(values, width, mode="edge")
    return np.convolve(padded, kernel, mode="valid")


def narrowest(poly: np.ndarray, radius: np.ndarray, arc: np.ndarray, s_lo: float, s_hi: float) -> tuple[float, float]:
    """Arc position of the smallest (smoothed) radius within [s_lo, s_hi], and a confidence
    from how pronounced the narrowing is (relative drop against the window's larger radii)."""
    sel = np.flatnonzero((arc >= s_lo) & (arc <= s_hi) & (radius > 0))
    if len(sel) < 3:
        return 0.5 * (s_lo + s_hi), 0.3
    r = _smooth(radius)[sel]
    i = int(np.argmin(r))
    drop = (np.percentile(r, 80) - r[i]) / max(np.percentile(r, 80), 1e-9)
    return float(arc[sel][i]), float(np.clip(0.4 + 2.0 * drop, 0.3, 0.95))


def _chain_arrays(prepared: PreparedMesh, role: str) -> tuple[np.ndarray, np.ndarray] | None:
    chain = prepared.skeleton.chain(role)
    if chain is None or len(chain.candidate_ids) < 2:
        return None
    ids = np.asarray(chain.candidate_ids, dtype=np.int64)
    return prepared.skeleton.positions[ids], np.asarray(prepared.skeleton.radius, dtype=np.float64)[ids]


def find_landmarks(prepared: PreparedMesh, anatomy) -> MeshLandmarks:
    """Landmark points of the mesh for the motion's landmark joints (see module docstring)."""
    chains, radii = {}, {}
    for role in CHAIN_ROLES:
        got = _chain_arrays(prepared, role)
        if got is not None:
            chains[role], radii[role] = got
    pts, conf, notes = {}, {}, {}
    skel = prepared.skeleton
    root = int(np.flatnonzero(skel.parents < 0)[0])
    legs = [chains[r] for r in ("left_leg", "right_leg") if r in chains]
    hips = skel.positions[root].copy()
    if legs:
        hips = np.mean([leg[0] for leg in legs], axis=0)
    pts["hips"], conf["hips"] = hips, 0.8

    for tag, (leg_role, arm_role) in SIDE_ROLES.items():
        leg, rad = chains[leg_role], radii[leg_role]
        arc = arc_lengths(leg)
        total = arc[-1]
        heights = leg[:, 1]
        top_h = float(heights[0])
        # ankle: narrowest contour between 3% and 12% of body height above the floor
        low = np.flatnonzero((heights > 0.03) & (heights < 0.14))
        if len(low) >= 3:
            s_a, c_a = narrowest(leg, rad, arc, arc[low].min(), arc[low].max())
        else:
            s_a, c_a = float(np.interp(-0.06, -heights, arc)), 0.3
        ankle = point_at_arc(leg, arc, s_a)
        # hip: on the thigh at the hips' height (top of the leg chain below the branch point)
        thigh = np.flatnonzero((heights < top_h - 0.03) & (heights > top_h - 0.15))
        if len(thigh) >= 2:
            axis_pt = leg[thigh].mean(axis=0)
            d = leg[thigh[-1]] - leg[thigh[0]]
            d = d / (np.linalg.norm(d) or 1.0)
            t = (top_h - axis_pt[1]) / (d[1] if abs(d[1]) > 1e-6 else -1.0)
            hip = axis_pt + t * d
            hip[1] = top_h
        else:
            hip = leg[min(1, len(leg) - 1)].copy()
        s_h = float(arc[np.argmin(np.linalg.norm(leg - hip, axis=1))])
        # knee: narrowest contour in the middle of hip..ankle (by height)
        h_hip, h_ank = hip[1], ankle[1]
        mid = np.flatnonzero((heights < h_ank + 0.65 * (h_hip - h_ank)) & (heights > h_ank + 0.35 * (h_hip - h_ank)))
        if len(mid) >= 3:
            s_k, c_k = narrowest(leg, rad, arc, arc[mid].min(), arc[mid].max())
        else:
            s_k, c_k = 0.5 * (s_h + s_a), 0.3
        pts[f"{tag}_hip"], conf[f"{tag}_hip"] = hip, 0.6
        pts[f"{tag}_knee"], conf[f"{tag}_knee"] = point_at_arc(leg, arc, s_k), c_k
        pts[f"{tag}_ankle"], conf[f"{tag}_ankle"] = ankle, c_a
        pts[f"{tag}_toe"], conf[f"{tag}_toe"] = leg[-1].copy(), 0.5

        arm, rad = chains[arm_role], radii[arm_role]
        arc = arc_lengths(arm)
        total = arc[-1]
        lateral = np.abs(arm[:, 0] - hips[0])
        s_s = float(np.interp(0.1, lateral, arc)) if np.all(np.diff(lateral) > -1e-3) else float(arc[np.argmin(np.abs(lateral - 0.1))])
        s_s = min(s_s, 0.4 * total)
        s_w, c_w = narrowest(arm, rad, arc, s_s + 0.6 * (total - s_s), s_s + 0.9 * (total - s_s))
        s_e, c_e = narrowest(arm, rad, arc, s_s + 0.35 * (s_w - s_s), s_s + 0.65 * (s_w - s_s))
        pts[f"{tag}_shoulder"], conf[f"{tag}_shoulder"] = point_at_arc(arm, arc, s_s), 0.6
        pts[f"{tag}_elbow"], conf[f"{tag}_elbow"] = point_at_arc(arm, arc, s_e), c_e
        pts[f"{tag}_wrist"], conf[f"{tag}_wrist"] = point_at_arc(arm, arc, s_w), c_w
        pts[f"{tag}_hand"], conf[f"{tag}_hand"] = arm[-1].copy(), 0.5

    arms = [chains[r][0] for r in ("left_arm", "right_arm") if r in chains]
    neck = np.mean(arms, axis=0) if arms else hips + np.array([0.0, 0.3, 0.0])
    neck[0] = hips[0] if "spine" not in chains else neck[0]
    pts["neck"], conf["neck"] = neck, 0.7
    head = chains.get("head")
    pts["head_top"], conf["head_top"] = (head[-1].copy() if head is not None else neck + np.array([0.0, 0.12, 0.0])), 0.5
    legs_len = np.mean([np.linalg.norm(pts[f"{t}_knee"] - pts[f"{t}_hip"]) + np.linalg.norm(pts[f"{t}_ankle"] - pts[f"{t}_knee"]) for t in SIDE_ROLES])
    scale = legs_len / max(anatomy.leg_scale, 1e-12)
    return MeshLandmarks(points=pts, confidence=conf, chains=chains, radii=radii, scale_to_mesh=float(scale), notes=notes)
