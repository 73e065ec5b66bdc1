"""Anatomical landmarks of a prepared mesh, from its own evidence (working frame, unit = height).

MATCH settles the motion's landmark joints here. Evidence used, per chain of the candidate
skeleton (ordered from the attachment, with each candidate's contour radius):
* hips: above the crotch, i.e. the top of the thigh proper (the first leg contour about as wide
  as the leg: thin connectors under a robot's pelvis piece are skipped); when the legs join far
  below the motion's hips : shoulders proportion into a section much wider than a pelvis (a
  skirt's hem, `_hidden_crotch`), at that proportion of the shoulders' height;
* hip: the top of the thigh's axis, lifted from the crotch to the hips' height;
* knee: halfway (height) between hip and ankle on the leg's polyline;
* ankle: the lowest leg contour before the chain turns from the shin into the foot (`foot_turn`);
  when the contours stop well above that turn (a boot), midway between them;
* shoulder: where the arm's axis leaves the torso (the arm attachment);
* wrist: the narrowest contour before the widest contour of the arm's distal half (the hand,
  however long), or past it when the "hand" was a forearm's bulge (`distal_narrowing`: a later,
  clearly narrower contour followed by a wider part); on a mechanical arm (`forearm_piece`: a thin elbow connector opening into a
  rigid forearm piece) the end of that piece's steady section;
* elbow: the connector's middle, else the bend or a clear narrowing between shoulder and wrist
  (of both, the one nearer the motion's upper-arm / forearm proportion, bounded to
  ELBOW_FRAC_MIN..MAX), else that proportion;
* neck: where the torso's contours shrink above the shoulders (x, z: the median contour centre
  around that height), head_top: the head chain's end.
Each landmark carries a confidence from the strength of its evidence (lower for a fixed offset
or a proportion than for evidence seen directly, halved for an arm whose upper arm : forearm is
far from the motion's). On a mesh whose surface mirrors around a limb pair (`lazyrig.mesh.symmetry`)
the pair's landmarks are fitted as mirror pairs and the axial ones put on the plane
(`_mirror_landmarks`); `MeshLandmarks.symmetry` says which.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from lazyrig.model.prepared import CHAIN_ROLES, PreparedMesh

HIPS_ABOVE_CROTCH = 0.045  # body heights: the hip joints' line sits above the crotch
HIP_BELOW_HIPS = 0.015
SHOULDER_BACK_RADII = 1.0  # shoulder: back along the upper-arm axis from the first arm contour
SHOULDER_LATERAL = 0.1
NECK_DROP = 0.55
WRIST_BEYOND_RADII = 0.8  # neck: first contour above the shoulders narrower than this x the widest
THIGH_TOP_RADIUS = 0.75  # x the leg's median contour radius: the first contour this wide tops the thigh
FOREARM_PIECE_LENGTH = 0.05  # body heights: a rigid forearm piece is at least this long ...
FOREARM_PIECE_SPREAD = 0.1  # ... with contour radii within this fraction of their median ...
CONNECTOR_RATIO = 0.5  # ... entered from an elbow connector at most this x its radius
ANKLE_HIDDEN_GAP = 0.045  # body heights between the last leg contour and the foot's turn
NECK_AXIS_BAND = 0.03  # body heights either side of the neck whose contour centres set its x, z
FOOT_TURN_WINDOW = 0.03  # body heights of chain over which the foot's turn is judged
FOOT_TURN_STEEPNESS = 1.5  # descent / horizontal run above which the chain still runs down the shin
WRIST_DEEPER = 0.12  # a later narrowing this much narrower than the first pick is the true wrist
HAND_WIDENS = 0.12  # ... when the arm widens again beyond it by this fraction (the hand); a
# forearm's muscle bulge can be wider than a flat hand, so "widest contour = hand" picks the elbow
ELBOW_FRAC_MIN, ELBOW_FRAC_MAX = 0.45, 0.62  # upper arm / (upper arm + forearm) of real and stylised
# bodies; a motion's ratio outside it counts a clavicle or a hand bone into the arm
ARM_RATIO_TOL = float(np.log(1.8))  # fitted upper arm : forearm beyond 1.8x the bounded motion
# proportion (either way): the elbow or the wrist is off (stylised arms stay within ~1.5x)
PROPORTION_CONF = 0.5  # confidence factor for the elbow and wrist of such an arm
C_PRIOR_OFFSET = 0.5  # confidence of a landmark set by a fixed offset from evidence (hips above the
# crotch, hip joints at the hips' height): weaker than a landmark seen directly
HEM_PROBE = 0.03  # body heights above the legs' join where the joined section is measured
HEM_SECTION_RATIO = 3.5  # a pelvis is at most ~3x a leg's radius across; a skirt's bell is wider
HEM_DROP = 0.12  # body heights: a crotch this far below the motion's hips : shoulders proportion
# is a hem (bodies' own crotches lie within ~0.11 of it, over every shared motion)
C_HIDDEN_CROTCH = 0.35  # confidence of hips placed by proportion (the crotch is hidden)
ELBOW_MIN_BEND_DEG = 8.0  # an arm chain bending less than this has no visible elbow bend
LIMB_PAIRS = (("legs", ("left_leg", "right_leg"), ("hip", "knee", "ankle", "toe")),
              ("arms", ("left_arm", "right_arm"), ("shoulder", "elbow", "wrist", "hand")))
AXIAL = ("hips", "neck", "head_top")  # landmarks on the mirror plane
PAIR_AGREE = 0.03  # body heights: mirrored left and right fits closer than this are one reading, averaged
PAIR_DISAGREE_CONF = 0.6  # confidence factor when the two sides of a symmetric body read differently
SIDE_ROLES = {"l": ("left_leg", "left_arm"), "r": ("right_leg", "right_arm")}


@dataclass(frozen=True, eq=False)
class MeshLandmarks:
    points: dict  # name -> (3,) working frame
    confidence: dict  # name -> float in [0, 1]
    chains: dict  # role -> (n, 3) polyline, attachment first
    radii: dict  # role -> (n,) contour radius along the polyline
    scale_to_mesh: float  # motion length * scale = mesh length (working units)
    notes: dict = field(default_factory=dict)
    symmetry: dict = field(default_factory=dict)  # mirror plane and whether pairs were mirrored

    @property
    def inner_radii(self) -> dict:
        return {role: r[r > 0] for role, r in self.radii.items() if (r > 0).any()}

    @property
    def inner(self) -> dict:
        """Per role, only the polyline's contour centroids (inside the body)."""
        out = {}
        for role, poly in self.chains.items():
            keep = self.radii[role] > 0
            if keep.any():
                out[role] = poly[keep]
        return out

    def nearest_chain_point(self, points: np.ndarray, roles: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """For each point, the nearest contour-centroid polyline point (of its role's chain when
        roles are given and that chain exists, else of any chain) and the contour radius there."""
        out = np.empty_like(points)
        rad = np.zeros(len(points))
        inner = self.inner
        for i, p in enumerate(points):
            name = CHAIN_ROLES[int(roles[i])] if roles is not None else None
            pool = [name] if name in inner else list(inner)
            best, bd, br = p, np.inf, 0.0
            for role in pool:
                q, d, r = _nearest_on_polyline(inner[role], p, self.inner_radii[role])
                if d < bd:
                    best, bd, br = q, d, r
            out[i], rad[i] = best, br
        return out, rad


def _nearest_on_polyline(poly: np.ndarray, p: np.ndarray, radius: np.ndarray) -> tuple[np.ndarray, float, float]:
    if len(poly) == 1:
        return poly[0], float(np.linalg.norm(poly[0] - p)), float(radius[0])
    a, b = poly[:-1], poly[1:]
    ab = b - a
    ll = np.einsum("ij,ij->i", ab, ab)
    t = np.clip(np.einsum("ij,ij->i", p - a, ab) / np.where(ll > 0, ll, 1.0), 0.0, 1.0)
    q = a + t[:, None] * ab
    d = np.linalg.norm(q - p, axis=1)
    i = int(np.argmin(d))
    return q[i], float(d[i]), float(radius[i] + t[i] * (radius[i + 1] - radius[i]))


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


def bend_angles(poly: np.ndarray, arc: np.ndarray, window: float) -> np.ndarray:
    """Angle (radians) at each polyline point between the directions `window` (arc length)
    before and after it: where two fitted k-lines meet, the angle peaks."""
    before = np.stack([np.interp(arc - window, arc, poly[:, k]) for k in range(3)], axis=1)
    after = np.stack([np.interp(arc + window, arc, poly[:, k]) for k in range(3)], axis=1)
    a = poly - before
    b = after - poly
    na = np.linalg.norm(a, axis=1)
    nb = np.linalg.norm(b, axis=1)
    ok = (na > 0.5 * window) & (nb > 0.5 * window)
    cos = np.einsum("ij,ij->i", a, b) / np.where(ok, na * nb, 1.0)
    return np.where(ok, np.arccos(np.clip(cos, -1.0, 1.0)), 0.0)


def forearm_piece(arm: np.ndarray, rad: np.ndarray, arc: np.ndarray, bends: np.ndarray, s_from: float,
                  s_to: float) -> tuple[float, float] | None:
    """Arc positions (elbow connector's middle, rigid piece's end) or None: the first rigid tube
    (contours of steady radius, FOREARM_PIECE_SPREAD, along a straight stretch at least
    FOREARM_PIECE_LENGTH long) between `s_from` and `s_to` entered from a run of contours at
    most CONNECTOR_RATIO of its radius. Anatomical arms taper or widen gradually instead."""
    idx = np.flatnonzero((rad > 0) & (arc >= s_from) & (arc < s_to))
    for j in idx:
        win = np.flatnonzero((arc >= arc[j]) & (arc <= arc[j] + FOREARM_PIECE_LENGTH))
        if len(win) < 4 or arc[win[-1]] - arc[j] < 0.8 * FOREARM_PIECE_LENGTH or (rad[win] <= 0).any():
            continue
        med = float(np.median(rad[win]))
        if (rad[win].max() - rad[win].min()) > FOREARM_PIECE_SPREAD * med or bends[win[arc[win] <= arc[j] + 0.8 * FOREARM_PIECE_LENGTH]].max() > np.radians(15.0):
            continue
        k = j - 1
        while k >= 0 and rad[k] > CONNECTOR_RATIO * med and arc[j] - arc[k] < 0.03:
            k -= 1
        if k < 0 or not (0 < rad[k] <= CONNECTOR_RATIO * med) or arc[k] < s_from:
            continue
        end = k
        while k - 1 >= 0 and 0 < rad[k - 1] <= CONNECTOR_RATIO * med:
            k -= 1
        if arc[end] - arc[k] < 0.02:  # a single thin contour is noise, not a connector
            continue
        last = win[-1]
        while last + 1 < len(rad) and rad[last + 1] > 0 and abs(rad[last + 1] - med) <= FOREARM_PIECE_SPREAD * med:
            last += 1
        return float(0.5 * (arc[k] + arc[end])), float(arc[last])
    return None


def distal_narrowing(rad: np.ndarray, arc: np.ndarray, s_from: float, s_to: float) -> float | None:
    """Arc position of the deepest narrowing beyond `s_from` (up to `s_to`) that is at least
    WRIST_DEEPER narrower than the (smoothed) radius at `s_from` and followed by a part at least
    HAND_WIDENS wider (the hand), or None: the wrist lies past a forearm's bulge."""
    ok = np.flatnonzero(rad > 0)  # contours only: a gap (r = 0) between parts is no narrowing
    if len(ok) < 3:
        return None
    sm, a = _smooth(rad[ok]), arc[ok]
    r_ref = float(np.interp(s_from, a, sm))
    best, best_r = None, np.inf
    for i in np.flatnonzero((a > s_from) & (a < s_to))[:-1]:
        if i == 0 or sm[i] > sm[i - 1] or sm[i] > sm[i + 1]:
            continue
        after = sm[(a > a[i]) & (a <= s_to)]
        if sm[i] <= (1.0 - WRIST_DEEPER) * r_ref and len(after) and after.max() >= (1.0 + HAND_WIDENS) * sm[i] and sm[i] < best_r:
            best, best_r = float(a[i]), float(sm[i])
    return best


def _first_contour(radius: np.ndarray) -> int:
    nz = np.flatnonzero(radius > 0)
    return int(nz[0]) if len(nz) else 0


def foot_turn(leg: np.ndarray, arc: np.ndarray, window: float = FOOT_TURN_WINDOW) -> float:
    """Arc position where a leg chain stops running down (the shin) and runs along the foot:
    the end of the last `window` stretch, scanning from the toe, that descends more steeply than
    FOOT_TURN_STEEPNESS (feet slope at most ~45 degrees)."""
    ahead = np.stack([np.interp(arc + window, arc, leg[:, k]) for k in range(3)], axis=1) - leg
    down = -ahead[:, 1]
    across = np.linalg.norm(ahead[:, [0, 2]], axis=1)
    steep = np.flatnonzero((down > FOOT_TURN_STEEPNESS * across) & (down > 0.3 * window) & (arc + window <= arc[-1] + 1e-9))
    return float(arc[steep[-1]] + window) if len(steep) else float(arc[-1])


def _leg_landmarks(leg: np.ndarray, rad: np.ndarray, hips_x: float) -> dict:
    """hip/knee/ankle/toe and the crotch height of one leg chain (attachment first)."""
    arc = arc_lengths(leg)
    heights = leg[:, 1]
    out = {}
    i0 = None
    for i in range(1, len(leg)):
        if rad[i] > 0 and abs(leg[i, 0] - hips_x) > 0.5 * rad[i]:
            i0 = i
            break
    # the thigh proper begins with the first contour about as wide as the leg: thin connectors
    # between a pelvis piece and the thigh (mechanical bodies) are not yet the leg
    s_turn = foot_turn(leg, arc)
    if i0 is not None:
        leg_r = rad[(rad > 0) & (arc >= arc[i0]) & (arc <= s_turn + 1e-9)]
        if len(leg_r):
            wide = np.flatnonzero((rad >= THIGH_TOP_RADIUS * float(np.median(leg_r))) & (arc >= arc[i0]))
            if len(wide):
                i0 = int(wide[0])
    crotch = None
    if i0 is not None and heights[0] - heights[i0] < 0.16:
        crotch = float(heights[i0])
    # ankle: the last contour above the foot's own (flat, forward-running) part. Feet cut by
    # limb re-cuts have contours of their own down to the toe: only those before the chain turns
    # from running down the shin to running along the foot count.
    contour_pts = np.flatnonzero((rad > 0) & (arc <= s_turn + 1e-9))
    low = contour_pts[(heights[contour_pts] > 0.025) & (heights[contour_pts] < 0.14)]
    if len(low):
        a_idx = int(low[np.argmin(heights[low])])
        ankle, c_a = leg[a_idx].copy(), 0.7
        turn = point_at_arc(leg, arc, s_turn)
        if ankle[1] - turn[1] > ANKLE_HIDDEN_GAP:
            # the leg's contours stop well above the foot's turn (a boot or wide shoe swallows
            # the ankle): the ankle lies between the last leg contour and the turn
            ankle, c_a = point_at_arc(leg, arc, 0.5 * (arc[a_idx] + s_turn)), 0.5
    else:
        s_a = float(np.interp(-0.06, -heights, arc))
        ankle, c_a = point_at_arc(leg, arc, s_a), 0.3
    out["crotch"] = crotch
    out["ankle"], out["c_ankle"] = ankle, c_a
    out["toe"] = leg[-1].copy()
    out["arc"], out["heights"] = arc, heights
    return out


def motion_arc(anatomy, a: str, b: str) -> float:
    """Arc length (motion units, analysed pose) from landmark joint `a` down to landmark `b`."""
    pos, par = anatomy.pose, anatomy.parents
    ja, jb = anatomy.keys[a], anatomy.keys[b]
    total, k = 0.0, jb
    while k != ja and par[k] >= 0:
        total += float(np.linalg.norm(pos[k] - pos[par[k]]))
        k = int(par[k])
    return total


def _hidden_crotch(anatomy, pts: dict, chains: dict, radii: dict, crotch: float) -> float | None:
    """The hips' height by the motion's own hips : shoulders proportion when the legs join far
    below it into a section much wider than a pelvis (a skirt or robe's hem), else None."""
    spine, rad = chains.get("spine"), radii.get("spine")
    legs = [radii[r][radii[r] > 0] for r in ("left_leg", "right_leg") if r in radii]
    if spine is None or not legs or not (rad > 0).any() or not all(len(x) for x in legs):
        return None
    ok = rad > 0
    joined = float(np.interp(crotch + HEM_PROBE, spine[ok, 1], rad[ok]))
    leg_r = float(np.median(np.concatenate(legs)))
    h = anatomy.pose @ anatomy.semantics.up
    h = h - h.min()
    k = anatomy.keys
    ratio = h[k["hips"]] / max(0.5 * (h[k["l_shoulder"]] + h[k["r_shoulder"]]), 1e-9)
    expected = ratio * 0.5 * (pts["l_shoulder"][1] + pts["r_shoulder"][1])
    if joined > HEM_SECTION_RATIO * leg_r and crotch + HIPS_ABOVE_CROTCH < expected - HEM_DROP:
        return float(expected)
    return None


def find_landmarks(prepared: PreparedMesh, anatomy, hips_height: float | None = None) -> MeshLandmarks:
    """Landmark points of the mesh for the motion's landmark joints (see module docstring).
    `hips_height`: where the hips go when the crotch is hidden (see `_hidden_crotch`)."""
    chains, radii = {}, {}
    for role in CHAIN_ROLES:
        got = _chain_arrays(prepared, role)
        if got is not None:
            chains[role], radii[role] = got
    pts, conf, notes = {}, {}, {}
    skel = prepared.skeleton
    root = int(np.flatnonzero(skel.parents < 0)[0])
    root_pt = skel.positions[root].copy()

    legs = {tag: _leg_landmarks(chains[leg_role], radii[leg_role], root_pt[0]) for tag, (leg_role, _) in SIDE_ROLES.items()}
    crotches = [v["crotch"] for v in legs.values() if v["crotch"] is not None]
    if hips_height is not None:  # a skirt's hem is no crotch: the motion's proportion
        hips_h, c_hips = float(hips_height), C_HIDDEN_CROTCH
        notes["crotch_hidden"] = True
    elif crotches:
        hips_h, c_hips = float(np.mean(crotches)) + HIPS_ABOVE_CROTCH, C_PRIOR_OFFSET
    else:
        hips_h, c_hips = float(root_pt[1]) - 0.03, 0.4
    spine = chains.get("spine")
    hips = root_pt.copy()
    if spine is not None:
        hips = np.array([np.interp(hips_h, spine[:, 1], spine[:, k]) if np.all(np.diff(spine[:, 1]) > 0) else root_pt[k] for k in range(3)])
    hips[1] = hips_h
    pts["hips"], conf["hips"] = hips, c_hips
    hip_h = hips_h - HIP_BELOW_HIPS

    for tag, (leg_role, arm_role) in SIDE_ROLES.items():
        leg = chains[leg_role]
        info = legs[tag]
        heights = info["heights"]
        top = info["crotch"] if info["crotch"] is not None else hip_h - 0.05
        thigh = np.flatnonzero((radii[leg_role] > 0) & (heights <= top + 1e-9) & (heights > top - 0.12))
        if len(thigh) >= 3:
            a, b = leg[thigh[0]], leg[thigh[-1]]
            d = (b - a) / (np.linalg.norm(b - a) or 1.0)
            t = (hip_h - a[1]) / (d[1] if abs(d[1]) > 1e-6 else -1.0)
            hip = a + t * d
            # the femoral head sits over the top of the thigh, not on the axis's inward slant
            hip[0] = hips[0] + max(abs(hip[0] - hips[0]), abs(a[0] - hips[0])) * np.sign(a[0] - hips[0] or 1.0)
            c_hip = C_PRIOR_OFFSET
        else:
            first = leg[_first_contour(radii[leg_role])]
            hip = np.array([hips[0] + 0.75 * (first[0] - hips[0]), hip_h, first[2]])
            c_hip = 0.35
        hip[1] = hip_h
        ankle = info["ankle"]
        # knee: halfway (height) between hip and ankle, on the leg's polyline
        k_h = 0.5 * (hip[1] + ankle[1])
        order = np.argsort(heights)
        knee = np.array([np.interp(k_h, heights[order], leg[order, k]) for k in range(3)])
        knee[1] = k_h
        pts[f"{tag}_hip"], conf[f"{tag}_hip"] = hip, c_hip
        pts[f"{tag}_knee"], conf[f"{tag}_knee"] = knee, 0.6
        pts[f"{tag}_ankle"], conf[f"{tag}_ankle"] = ankle, info["c_ankle"]
        pts[f"{tag}_toe"], conf[f"{tag}_toe"] = info["toe"], 0.5

        arm, rad = chains[arm_role], radii[arm_role]
        arc = arc_lengths(arm)
        total = arc[-1]
        i0 = _first_contour(rad)
        p0 = arm[i0]
        s_ahead = min(arc[i0] + 0.08, total)
        axis = point_at_arc(arm, arc, s_ahead) - p0
        axis = axis / (np.linalg.norm(axis) or 1.0)
        back = p0 - SHOULDER_BACK_RADII * rad[i0] * axis
        # prior: a shoulder sits about 0.1 body heights off the mid-plane, on the arm's chain
        lateral = np.abs(arm[:, 0] - root_pt[0])
        near = int(np.argmin(np.abs(lateral[: max(i0 + 1, 1) + int(np.searchsorted(arc[i0:], arc[i0] + 0.1))] - SHOULDER_LATERAL)))
        prior = arm[near]
        shoulder = 0.5 * (back + prior)
        pts[f"{tag}_shoulder"], conf[f"{tag}_shoulder"] = shoulder, 0.6
        s0 = arc[i0]
        # hand: the widest contour of the distal half of the arm's contours (beyond it only the
        # fingers taper); wrist: the narrowest contour between the upper arm and that widest
        # point. No fixed hand length: chibi and mitten hands are as long as the forearm.
        s_last = float(arc[np.flatnonzero(rad > 0)[-1]]) if (rad > 0).any() else total
        tail = np.flatnonzero((arc >= s0 + 0.5 * (s_last - s0)) & (rad > 0))
        s_hand = float(arc[tail[np.argmax(rad[tail])]]) if len(tail) else total
        s_w, c_w = narrowest(arm, rad, arc, s0 + 0.3 * (s_hand - s0), s_hand)
        later = distal_narrowing(rad, arc, s_w, s_last)
        if later is not None:  # the "hand" was the forearm's bulge: the wrist lies beyond it
            s_w = later
            beyond = np.flatnonzero((arc > s_w) & (rad > 0))
            s_hand = float(arc[beyond[np.argmax(rad[beyond])]]) if len(beyond) else total
        # the wrist joint lies just beyond the forearm's narrowest contour, where the hand starts
        s_w = min(s_w + WRIST_BEYOND_RADII * float(np.interp(s_w, arc, rad)), s_hand)
        bends = bend_angles(arm, arc, 0.035)
        s_sh = float(arc[np.argmin(np.linalg.norm(arm - shoulder, axis=1))])
        win = np.flatnonzero((arc >= s_sh + 0.25 * (s_w - s_sh)) & (arc <= s_sh + 0.75 * (s_w - s_sh)))
        upper = motion_arc(anatomy, f"{tag}_shoulder", f"{tag}_elbow")
        fore = motion_arc(anatomy, f"{tag}_elbow", f"{tag}_wrist")
        frac = float(np.clip(upper / max(upper + fore, 1e-12), ELBOW_FRAC_MIN, ELBOW_FRAC_MAX))
        s_prior = s_sh + frac * (s_w - s_sh)
        piece = forearm_piece(arm, rad, arc, bends, s_sh, s_hand)
        if piece is not None:
            # a mechanical arm: a thin connector (the elbow) opens into a rigid forearm piece; the
            # wrist is where that piece's steady section ends and the hand's parts begin
            s_e, s_end = piece
            c_e = 0.75
            s_w, c_w = min(s_end, s_hand), 0.5
        else:
            # evidence: the bend where two k-lines meet, a clear narrowing between upper arm and
            # forearm; when both are seen, the one nearer the motion's own upper-arm / forearm
            # proportion (a deltoid's kink on a T-pose arm is a bend too); else that proportion
            found = []
            if len(win) and bends[win].max() > np.radians(ELBOW_MIN_BEND_DEG):
                found.append((float(arc[win[np.argmax(bends[win])]]), float(np.clip(0.5 + bends[win].max(), 0.5, 0.95))))
            lo_n, hi_n = s_sh + 0.3 * (s_w - s_sh), s_sh + 0.7 * (s_w - s_sh)
            s_n, c_n = narrowest(arm, rad, arc, lo_n, hi_n)
            interior = lo_n + 0.15 * (hi_n - lo_n) < s_n < hi_n - 0.15 * (hi_n - lo_n)
            if c_n >= 0.55 and interior:  # a clear narrowing (not just a taper)
                found.append((s_n, c_n))
            if found:
                s_e, c_e = min(found, key=lambda sc: abs(sc[0] - s_prior))
            else:  # a straight, featureless arm: the motion's own upper-arm / forearm proportion
                s_e, c_e = s_prior, 0.4
        notes[f"{tag}_elbow_prior_dev"] = abs(s_e - s_prior) / max(s_w - s_sh, 1e-9)
        pts[f"{tag}_elbow"], conf[f"{tag}_elbow"] = point_at_arc(arm, arc, s_e), c_e
        pts[f"{tag}_wrist"], conf[f"{tag}_wrist"] = point_at_arc(arm, arc, s_w), c_w
        # the motion's own bone lengths as a check: an upper arm : forearm far from the
        # (bounded) proportion means the elbow or the wrist is off
        ratio = (s_e - s_sh) / max(s_w - s_e, 1e-9)
        dev = abs(float(np.log(max(ratio, 1e-9) * (1.0 - frac) / frac)))
        notes[f"{tag}_arm_ratio_dev"] = dev
        if dev > ARM_RATIO_TOL:
            conf[f"{tag}_elbow"] *= PROPORTION_CONF
            conf[f"{tag}_wrist"] *= PROPORTION_CONF
        pts[f"{tag}_hand"], conf[f"{tag}_hand"] = arm[-1].copy(), 0.5

    # neck: where the torso's contours shrink to the neck above the shoulders
    axial = [chains[r] for r in ("spine", "head") if r in chains]
    axial_r = [radii[r] for r in ("spine", "head") if r in radii]
    neck, c_neck = None, 0.4
    if axial:
        poly = np.concatenate(axial)
        rr = np.concatenate(axial_r)
        junction = [chains[r][0][1] for r in ("left_arm", "right_arm") if r in chains]
        top = (max(junction) if junction else 0.9) + 0.03
        torso = np.flatnonzero((poly[:, 1] > hips[1] + 0.1) & (poly[:, 1] < top) & (rr > 0))
        upper = np.flatnonzero((poly[:, 1] > hips[1] + 0.1) & (rr > 0))
        if len(torso) and len(upper):
            peak = torso[np.argmax(rr[torso])]  # the shoulders' (or chest's) widest contour
            above = upper[(poly[upper, 1] > poly[peak, 1]) & (rr[upper] < NECK_DROP * rr[peak])]
            if len(above):
                neck, c_neck = poly[above[np.argmin(poly[above, 1])]].copy(), 0.75
                # across the body: the mean contour centre around that height (a zigzagging
                # axial chain through a stylised head and collar must not pull it off-axis)
                near = upper[np.abs(poly[upper, 1] - neck[1]) <= NECK_AXIS_BAND]
                neck[[0, 2]] = np.median(poly[near][:, [0, 2]], axis=0)
    if neck is None:
        arms = [chains[r][0] for r in ("left_arm", "right_arm") if r in chains]
        neck = np.mean(arms, axis=0) if arms else hips + np.array([0.0, 0.3, 0.0])
    pts["neck"], conf["neck"] = neck, c_neck
    head = chains.get("head")
    if head is not None and (radii["head"] > 0).any():
        top = head[np.flatnonzero(radii["head"] > 0)[-1]].copy()
    else:
        top = neck + np.array([0.0, 0.12, 0.0])
    pts["head_top"], conf["head_top"] = top, 0.5
    if hips_height is None and crotches:
        hidden = _hidden_crotch(anatomy, pts, chains, radii, float(np.mean(crotches)))
        if hidden is not None:
            return find_landmarks(prepared, anatomy, hidden)
    symmetry = _mirror_landmarks(prepared, pts, conf, notes, chains, radii)
    legs_len = np.mean([np.linalg.norm(pts[f"{t}_knee"] - pts[f"{t}_hip"]) + np.linalg.norm(pts[f"{t}_ankle"] - pts[f"{t}_knee"]) for t in SIDE_ROLES])
    scale = legs_len / max(anatomy.leg_scale, 1e-12)
    return MeshLandmarks(points=pts, confidence=conf, chains=chains, radii=radii, scale_to_mesh=float(scale), notes=notes,
                         symmetry=symmetry)


def _mirror_landmarks(prepared: PreparedMesh, pts: dict, conf: dict, notes: dict, chains: dict, radii: dict) -> dict:
    """Where the mesh mirrors a limb pair (the surface around its chains has a mirror image
    across the body's plane, `lazyrig.mesh.symmetry`), fit that pair's landmarks as mirror pairs: the two fits mirrored
    and averaged; when they disagree by more than PAIR_AGREE, the side with the stronger
    evidence - nearer the motion's own proportion where one is used - mirrored, at a lower
    confidence. The axial landmarks go on the plane when both limb pairs mirror. A raised arm
    or a scan keeps per-side fits for what does not mirror. Returns the report's `symmetry`."""
    from lazyrig.mesh.symmetry import MirrorPlane

    params = prepared.params.get("symmetry") if isinstance(prepared.params, dict) else None
    if not params:
        return {"symmetric": False, "mirrored": [], "reason": "no mirror plane recorded"}
    plane = MirrorPlane.from_params(params)
    out = {**plane.to_params(), "mirrored": []}
    disagree = []
    for limb, (role_l, role_r), names in LIMB_PAIRS:
        if role_l not in chains or role_r not in chains:
            continue
        if not plane.limb_mirrored(limb):
            continue
        out["mirrored"].append(limb)
        for name in names:
            a, b = f"l_{name}", f"r_{name}"
            if a not in pts or b not in pts:
                continue
            ma = plane.reflect(pts[b])  # the right fit, seen on the left
            if float(np.linalg.norm(pts[a] - ma)) <= PAIR_AGREE:
                left = 0.5 * (pts[a] + ma)
                c = max(conf[a], conf[b])
            else:  # the two sides read the mesh differently: trust the stronger evidence, less
                dev_a, dev_b = notes.get(f"{a}_prior_dev"), notes.get(f"{b}_prior_dev")
                use_a = dev_a <= dev_b if dev_a is not None and dev_b is not None else conf[a] >= conf[b]
                left = pts[a] if use_a else ma
                c = PAIR_DISAGREE_CONF * max(conf[a], conf[b])
                disagree.append(name)
            pts[a], pts[b] = left, plane.reflect(left)
            conf[a] = conf[b] = c
    if len(out["mirrored"]) == len(LIMB_PAIRS):
        for name in AXIAL:
            if name in pts:
                pts[name] = plane.project(pts[name])
    if disagree:
        notes["mirror_disagree"] = disagree
        out["sides_disagreed"] = disagree
    return out
