"""Leg and hips landmarks on the mesh: crotch, hips, hip, knee, ankle and toe, each with its
evidence (see `lazyrig.fit.landmarks` for the rules)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lazyrig.fit.landmark import Landmark
from lazyrig.fit.polyline import arc_lengths, first_contour, point_at_arc, rod_end, rod_radius
from lazyrig.fit.thresholds import FIT_THRESHOLDS, FitThresholds
from lazyrig.mesh.inside import InsideTester
from lazyrig.mesh.vec import median


@dataclass(frozen=True, eq=False)
class LegReading:
    """What one leg chain shows on its own: the crotch height (None if unseen), ankle and toe."""

    crotch: float | None
    ankle: Landmark
    toe: Landmark
    arc: np.ndarray
    heights: np.ndarray


def foot_turn(leg: np.ndarray, arc: np.ndarray, window: float | None = None,
              thresholds: FitThresholds = FIT_THRESHOLDS) -> float:
    """Arc position where a leg chain stops running down (the shin) and runs along the foot:
    the end of the last `window` (default `foot_turn_window`) stretch, scanning from the toe,
    that descends more steeply than `foot_turn_steepness` (feet slope at most ~45 degrees)."""
    th = thresholds
    window = th.foot_turn_window if window is None else window
    ahead = np.stack([np.interp(arc + window, arc, leg[:, k]) for k in range(3)], axis=1) - leg
    down = -ahead[:, 1]
    across = np.linalg.norm(ahead[:, [0, 2]], axis=1)
    steep = np.flatnonzero((down > th.foot_turn_steepness * across) & (down > th.foot_turn_min_descent * window)
                           & (arc + window <= arc[-1] + 1e-9))
    return float(arc[steep[-1]] + window) if len(steep) else float(arc[-1])


def _thigh_top(leg: np.ndarray, rad: np.ndarray, arc: np.ndarray, hips_x: float, s_turn: float,
               th: FitThresholds) -> int | None:
    """Index of the thigh proper's first contour: the first contour off the mid-plane, moved on
    to the first one about as wide as the leg (thin connectors between a pelvis piece and the
    thigh of mechanical bodies are not yet the leg); None when no contour leaves the mid-plane."""
    i0 = None
    for i in range(1, len(leg)):
        if rad[i] > 0 and abs(leg[i, 0] - hips_x) > 0.5 * rad[i]:
            i0 = i
            break
    if i0 is not None and rod_radius(rad, arc, th) is None:  # a thigh that is a thin rod tops at the rod's start
        leg_r = rad[(rad > 0) & (arc >= arc[i0]) & (arc <= s_turn + 1e-9)]
        if len(leg_r):
            wide = np.flatnonzero((rad >= th.thigh_top_radius * float(median(leg_r))) & (arc >= arc[i0]))
            if len(wide):
                i0 = int(wide[0])
    return i0


def ankle_landmark(leg: np.ndarray, rad: np.ndarray, arc: np.ndarray, s_turn: float,
                   thresholds: FitThresholds = FIT_THRESHOLDS) -> Landmark:
    """The ankle: the lowest leg contour before the chain turns from the shin into the foot (the one
    above it when it lies on the turn itself, `ankle_turn_gap`); midway to that turn when the
    contours stop well above it (a boot); else a fixed height."""
    th = thresholds
    heights = leg[:, 1]
    # Feet cut by limb re-cuts have contours of their own down to the toe: only those before the
    # chain turns from running down the shin to running along the foot count.
    contour_pts = np.flatnonzero((rad > 0) & (arc <= s_turn + 1e-9))
    low = contour_pts[(heights[contour_pts] > th.ankle_min_height) & (heights[contour_pts] < th.ankle_max_height)]
    if not len(low):
        s_a = float(np.interp(-th.ankle_fallback_height, -heights, arc))
        return Landmark(point_at_arc(leg, arc, s_a), th.c_ankle_fallback, "fixed height on the leg chain (no low contour)")
    a_idx = int(low[np.argmin(heights[low])])
    turn = point_at_arc(leg, arc, s_turn)
    if leg[a_idx, 1] - turn[1] > th.ankle_hidden_gap:
        # the leg's contours stop well above the foot's turn (a boot or wide shoe swallows
        # the ankle): the ankle lies between the last leg contour and the turn
        return Landmark(point_at_arc(leg, arc, 0.5 * (arc[a_idx] + s_turn)), th.c_ankle_hidden,
                        "between the last leg contour and the foot's turn (hidden ankle)")
    evidence = "lowest leg contour before the foot's turn"
    earlier = contour_pts[contour_pts < a_idx]
    if leg[a_idx, 1] - turn[1] < th.ankle_turn_gap and len(earlier):
        # the lowest contour lies on the foot's turn itself: its plane cuts the foot's top, the ankle is above it
        a_idx, evidence = int(earlier[-1]), "the contour above the one on the foot's turn"
    above = heel_contours(rad, contour_pts, a_idx, th, heights)
    evidence = "last shin contour above the cuts into the heel" if above != a_idx else evidence
    return Landmark(on_shin_axis(leg, rad, contour_pts, above, th), th.c_ankle_contour, evidence)


def on_shin_axis(leg: np.ndarray, rad: np.ndarray, contour_pts: np.ndarray, a_idx: int, th: FitThresholds) -> np.ndarray:
    """Contour `a_idx`'s centre, moved back onto the shin's axis at its height (never forward): the line
    through the shin's contour centres from `shin_axis_skip` to `shin_axis_skip + shin_axis_reach`
    above it, each within `shin_axis_spread` of their median radius (a low contour's centre is
    pulled forward by the instep it cuts, and so are wider cuts just above it); the contour's own
    centre when fewer than 3 such shin contours lie there."""
    y = leg[a_idx, 1]
    rise = leg[contour_pts, 1] - y
    shin = contour_pts[(rise > th.shin_axis_skip) & (rise <= th.shin_axis_skip + th.shin_axis_reach)]
    if len(shin):
        shin = shin[np.abs(rad[shin] / median(rad[shin]) - 1.0) <= th.shin_axis_spread]
    point = leg[a_idx].copy()
    if len(shin) >= 3:
        slope, icpt = np.polyfit(leg[shin, 1], leg[shin, 2], 1)
        point[2] = min(point[2], slope * y + icpt)  # the instep only ever pulls a centre forward
    return point


def heel_contours(rad: np.ndarray, contour_pts: np.ndarray, a_idx: int, th: FitThresholds,
                  heights: np.ndarray | None = None) -> int:
    """The lowest contour of the shin proper: from the lowest leg contour `a_idx`, up past every
    contour `ankle_heel_step` wider than the one above it, or (given `heights`) `ankle_heel_widen`
    wider than the shin's narrowest contour within `ankle_heel_reach` above it (the cut has entered
    the heel and instep, steeply or step by step, so the ankle is above it); `a_idx` itself when the
    shin runs down to it."""
    order = contour_pts[contour_pts <= a_idx]
    k = len(order) - 1
    while k > 0 and (rad[order[k]] > th.ankle_heel_step * rad[order[k - 1]]
                     or (heights is not None and widened(rad, heights, order, k, th))):
        k -= 1
    return int(order[k]) if len(order) else a_idx


def widened(rad: np.ndarray, heights: np.ndarray, order: np.ndarray, k: int, th: FitThresholds) -> bool:
    """Whether contour `order[k]` is `ankle_heel_widen` wider than the narrowest contour `order[:k]`
    within `ankle_heel_reach` above it (a cut that has widened into the heel over several steps)."""
    rise = heights[order[:k]] - heights[order[k]]
    near = order[:k][(rise > 0) & (rise <= th.ankle_heel_reach)]
    return bool(len(near)) and rad[order[k]] > th.ankle_heel_widen * float(rad[near].min())


def read_leg(leg: np.ndarray, rad: np.ndarray, hips_x: float, thresholds: FitThresholds = FIT_THRESHOLDS) -> LegReading:
    """Crotch height, ankle and toe of one leg chain (attachment first)."""
    th = thresholds
    arc = arc_lengths(leg)
    heights = leg[:, 1]
    s_turn = foot_turn(leg, arc, thresholds=th)
    i0 = _thigh_top(leg, rad, arc, hips_x, s_turn, th)
    crotch = None
    if i0 is not None and heights[0] - heights[i0] < th.crotch_max_drop:
        crotch = float(heights[i0])
    return LegReading(crotch=crotch, ankle=ankle_landmark(leg, rad, arc, s_turn, th),
                      toe=Landmark(leg[-1].copy(), th.c_toe, "end of the leg chain"), arc=arc, heights=heights)


def crotch_apex(tester: InsideTester, x: float, z: float) -> float | None:
    """Height of the lowest surface point straight above (x, z): between the legs, the crotch
    itself (a ray up from below the feet), or None when nothing lies above. Only the triangles
    the inside test bins with that vertical ray are tested (`InsideTester.cell_members`: without
    binning the vertical axis for this one ray)."""
    ids = tester.cell_members(1, np.array([x, 0.0, z]))
    tri = tester.tri[ids]
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    # barycentric coordinates of (x, z) in each triangle's projection onto the ground plane
    det = (b[:, 0] - a[:, 0]) * (c[:, 2] - a[:, 2]) - (c[:, 0] - a[:, 0]) * (b[:, 2] - a[:, 2])
    ok = np.abs(det) > 1e-15
    det = np.where(ok, det, 1.0)
    u = ((x - a[:, 0]) * (c[:, 2] - a[:, 2]) - (c[:, 0] - a[:, 0]) * (z - a[:, 2])) / det
    v = ((b[:, 0] - a[:, 0]) * (z - a[:, 2]) - (x - a[:, 0]) * (b[:, 2] - a[:, 2])) / det
    hit = ok & (u >= 0) & (v >= 0) & (u + v <= 1)
    if not hit.any():
        return None
    return float(np.min(a[hit, 1] + u[hit] * (b[hit, 1] - a[hit, 1]) + v[hit] * (c[hit, 1] - a[hit, 1])))


def hips_landmark(crotches: list, hips_height: float | None, root_pt: np.ndarray, spine: np.ndarray | None,
                  thresholds: FitThresholds = FIT_THRESHOLDS) -> Landmark:
    """The hips: at `hips_height` when given (a hidden crotch), else above the legs' crotch, else
    just below the candidate skeleton's root; across the body on the spine chain."""
    th = thresholds
    if hips_height is not None:  # a skirt's hem is no crotch: the motion's proportion
        hips_h, c_hips, evidence = float(hips_height), th.c_hidden_crotch, "the motion's hips : shoulders proportion (crotch hidden)"
    elif crotches:
        hips_h, c_hips, evidence = float(np.mean(crotches)) + th.hips_above_crotch, th.c_prior_offset, "fixed offset above the crotch"
    else:
        hips_h, c_hips, evidence = float(root_pt[1]) - th.hips_below_root, th.c_hips_root, "below the candidate root (no crotch)"
    hips = root_pt.copy()
    if spine is not None:
        rising = np.all(np.diff(spine[:, 1]) > 0)
        hips = np.array([np.interp(hips_h, spine[:, 1], spine[:, k]) if rising else root_pt[k] for k in range(3)])
    hips[1] = hips_h
    return Landmark(hips, c_hips, evidence)


def hip_landmark(leg: np.ndarray, rad: np.ndarray, reading: LegReading, hips: np.ndarray, hip_h: float,
                 thresholds: FitThresholds = FIT_THRESHOLDS) -> Landmark:
    """A hip joint: the top of the thigh's axis lifted from the crotch to the hips' height (the
    femoral head over the thigh's top), else a fixed fraction out toward the first leg contour."""
    th = thresholds
    heights = reading.heights
    top = reading.crotch if reading.crotch is not None else hip_h - th.thigh_top_below_hip
    thigh = np.flatnonzero((rad > 0) & (heights <= top + 1e-9) & (heights > top - th.thigh_band))
    if len(thigh) >= 3:
        a, b = leg[thigh[0]], leg[thigh[-1]]
        d = (b - a) / (np.linalg.norm(b - a) or 1.0)
        t = (hip_h - a[1]) / (d[1] if abs(d[1]) > th.flat_axis else -1.0)
        hip = a + t * d
        # the femoral head sits over the top of the thigh, not on the axis's inward slant
        hip[0] = hips[0] + max(abs(hip[0] - hips[0]), abs(a[0] - hips[0])) * np.sign(a[0] - hips[0] or 1.0)
        c_hip, evidence = th.c_prior_offset, "thigh axis lifted to the hips' height"
    else:
        first = leg[first_contour(rad)]
        hip = np.array([hips[0] + th.hip_fallback_lateral * (first[0] - hips[0]), hip_h, first[2]])
        c_hip, evidence = th.c_hip_fallback, "toward the first leg contour (no thigh seen)"
    hip[1] = hip_h
    return Landmark(hip, c_hip, evidence)


def knee_landmark(leg: np.ndarray, rad: np.ndarray, reading: LegReading, hip: np.ndarray, ankle: np.ndarray,
                  thresholds: FitThresholds = FIT_THRESHOLDS) -> Landmark:
    """The knee: the ball ending the thigh's thin rod on a mechanical leg (between `knee_frac_min`
    and `knee_frac_max` of the way down from hip to ankle), else halfway (height) between them."""
    heights = reading.heights
    end = rod_end(rad, reading.arc, thresholds)
    if end is not None:
        frac = (hip[1] - heights[end.pivot]) / max(hip[1] - ankle[1], 1e-12)
        if thresholds.knee_frac_min <= frac <= thresholds.knee_frac_max:
            return Landmark(leg[end.pivot].copy(), thresholds.c_joint_ball, "end of the thigh's thin rod (a mechanical knee)")
    k_h = 0.5 * (hip[1] + ankle[1])
    order = np.argsort(heights)
    knee = np.array([np.interp(k_h, heights[order], leg[order, k]) for k in range(3)])
    knee[1] = k_h
    return Landmark(knee, thresholds.c_knee, "halfway between hip and ankle on the leg chain")


def hidden_crotch(anatomy, pts: dict, chains: dict, radii: dict, crotch: float,
                  thresholds: FitThresholds = FIT_THRESHOLDS) -> float | None:
    """The hips' height by the motion's own hips : shoulders proportion when the legs join far
    below it into a section much wider than a pelvis (a skirt or robe's hem), else None."""
    th = thresholds
    spine, rad = chains.get("spine"), radii.get("spine")
    legs = [radii[r][radii[r] > 0] for r in ("left_leg", "right_leg") if r in radii]
    if spine is None or not legs or not (rad > 0).any() or not all(len(x) for x in legs):
        return None
    ok = rad > 0
    joined = float(np.interp(crotch + th.hem_probe, spine[ok, 1], rad[ok]))
    leg_r = float(median(np.concatenate(legs)))
    h = anatomy.pose @ anatomy.semantics.up
    h = h - h.min()
    k = anatomy.keys
    ratio = h[k["hips"]] / max(0.5 * (h[k["l_shoulder"]] + h[k["r_shoulder"]]), 1e-9)
    expected = ratio * 0.5 * (pts["l_shoulder"][1] + pts["r_shoulder"][1])
    if joined > th.hem_section_ratio * leg_r and crotch + th.hips_above_crotch < expected - th.hem_drop:
        return float(expected)
    return None
