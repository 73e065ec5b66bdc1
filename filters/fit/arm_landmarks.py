"""Arm landmarks on the mesh: shoulder, wrist, elbow and hand of one arm chain, each with its
evidence (see `lazyrig.fit.landmarks` for the rules). Wrist and elbow are read as arc positions
along the chain (`wrist_on_profile`, `elbow_on_profile`: position, confidence, evidence) because
the forearm-piece and arm-ratio checks weigh both; `arm_landmarks` turns them into `Landmark`s."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lazyrig.fit.forearm_piece import forearm_piece
from lazyrig.fit.landmark import Landmark
from lazyrig.fit.polyline import (arc_lengths, bend_angles, deepest_near, first_contour, narrowest, point_at_arc, rod_end,
                                   rod_radius, smooth)
from lazyrig.fit.thresholds import FIT_THRESHOLDS, FitThresholds


def distal_narrowing(rad: np.ndarray, arc: np.ndarray, s_from: float, s_to: float,
                     thresholds: FitThresholds = FIT_THRESHOLDS) -> float | None:
    """Arc position of the deepest narrowing beyond `s_from` (up to `s_to`) that is at least
    `wrist_deeper` narrower than the (smoothed) radius at `s_from` and followed by a part at least
    `hand_widens` wider (the hand), or None: the wrist lies past a forearm's bulge."""
    th = thresholds
    ok = np.flatnonzero(rad > 0)  # contours only: a gap (r = 0) between parts is no narrowing
    if len(ok) < 3:
        return None
    sm, a = smooth(rad[ok]), arc[ok]
    r_ref = float(np.interp(s_from, a, sm))
    best, best_r = None, np.inf
    for i in np.flatnonzero((a > s_from) & (a < s_to))[:-1]:
        if i == 0 or sm[i] > sm[i - 1] or sm[i] > sm[i + 1]:
            continue
        after = sm[(a > a[i]) & (a <= s_to)]
        if (sm[i] <= (1.0 - th.wrist_deeper) * r_ref and len(after) and after.max() >= (1.0 + th.hand_widens) * sm[i]
                and sm[i] < best_r):
            best, best_r = float(a[i]), float(sm[i])
    return best


def cuff(rad: np.ndarray, arc: np.ndarray, s_from: float,
         thresholds: FitThresholds = FIT_THRESHOLDS) -> tuple[float, float] | None:
    """Arc positions (where a cuff starts, where it ends and the hand begins), or None: past `s_from` the arm bulges
    `cuff_bulge` wider than its narrowest contour before the bulge (a gauntlet, a flared sleeve, a robot's forearm
    shell), tapers by `cuff_taper`, and a hand at least as wide as the taper's end follows for
    `cuff_hand_min_length`. A big hand tapering to its tip, or an arm widening into a hand, is no cuff."""
    th = thresholds
    ok = np.flatnonzero(rad > 0)
    if len(ok) < 3:
        return None
    sm, a = smooth(rad[ok]), arc[ok]
    past = np.flatnonzero(a > s_from)
    if not len(past):
        return None
    i_b = int(past[np.argmax(sm[past])])
    i_n = int(past[0] + np.argmin(sm[past[0]:i_b + 1]))
    if sm[i_b] < th.cuff_bulge * float(sm[i_n]):
        return None
    i_t = i_b
    while i_t + 1 < len(sm) and sm[i_t + 1] < sm[i_t]:
        i_t += 1
    if sm[i_t] > (1.0 - th.cuff_taper) * sm[i_b]:
        return None
    hand = i_t
    while hand + 1 < len(sm) and sm[hand + 1] >= th.cuff_hand_keep * sm[i_t]:
        hand += 1
    return (float(a[i_n]), float(a[i_t])) if a[hand] - a[i_t] >= th.cuff_hand_min_length else None


def motion_arc(anatomy, a: str, b: str) -> float:
    """Arc length (motion units, analysed pose) from landmark joint `a` down to landmark `b`."""
    pos, par = anatomy.pose, anatomy.parents
    ja, jb = anatomy.keys[a], anatomy.keys[b]
    total, k = 0.0, jb
    while k != ja and par[k] >= 0:
        total += float(np.linalg.norm(pos[k] - pos[par[k]]))
        k = int(par[k])
    return total


def _sleeved(contours, ids: np.ndarray, th: FitThresholds) -> np.ndarray:
    """(len(ids),) whether each contour lies inside a wider closed loop of its own cutting plane
    (a sleeve, a shirt or a pad around the arm: two loops a plane, so no chain contour there)."""
    cen, rad = np.asarray(contours.centroids), np.asarray(contours.radius)
    offset = np.einsum("ij,ij->i", cen, np.asarray(contours.normals))
    same = np.abs(offset[ids][:, None] - offset[None, :]) < th.sleeve_plane  # (len(ids), C)
    gap = np.linalg.norm(cen[None, :, :] - cen[ids][:, None, :], axis=2)
    return np.any(same & (rad[None, :] > rad[ids][:, None]) & (gap + rad[ids][:, None] <= rad[None, :]), axis=1)


def arm_start_inward(arm: np.ndarray, rad: np.ndarray, contours, thresholds: FitThresholds = FIT_THRESHOLDS):
    """(centroid, radius) of the innermost contour across the arms (family 1, closed) that continues the
    arm chain's first contour inward along its attachment stretch inside a sleeve (`_sleeved`): on the
    stretch's axis (within `contour_inside` x the first contour's radius), each within `arm_inward_steady`
    x the radius of the one outward of it, none more than `arm_inward_gap` from it; None when no such
    contour continues it `arm_inward_min` or more. An arm modelled inside a sleeve has such cuts up to
    where the sleeve ends (two loops a plane: the chain has no contours there); an arm's own cuts into
    the armpit are single loops."""
    th = thresholds
    i0 = first_contour(rad)
    if i0 < 1 or contours is None or not (rad > 0).any():
        return None
    u = arm[i0] - arm[0]
    u = u / (np.linalg.norm(u) or 1.0)
    ids = np.flatnonzero((np.asarray(contours.family) == 1) & np.asarray(contours.closed, dtype=bool))
    cen = np.asarray(contours.centroids)[ids]
    off = np.linalg.norm(np.cross(cen - arm[0], u), axis=1)  # distance from the stretch's axis
    s = (cen - arm[0]) @ u
    s0 = s_cur = float((arm[i0] - arm[0]) @ u)
    r_cur, best = float(rad[i0]), None
    keep = (off < th.contour_inside * r_cur) & (s < s_cur)
    ids, s = ids[keep], s[keep]
    sleeved = _sleeved(contours, ids, th)
    ids, s = ids[sleeved], s[sleeved]
    for k in np.argsort(-s, kind="stable"):
        if s_cur - s[k] > th.arm_inward_gap:
            break
        r = float(contours.radius[ids[k]])
        if s[k] < s_cur and r_cur / th.arm_inward_steady <= r <= r_cur * th.arm_inward_steady:
            s_cur, r_cur, best = float(s[k]), r, int(ids[k])
    if best is None or s0 - s_cur < th.arm_inward_min:
        return None
    return np.asarray(contours.centroids)[best].copy(), r_cur


def shoulder_landmark(arm: np.ndarray, rad: np.ndarray, arc: np.ndarray, mid_x: float,
                      thresholds: FitThresholds = FIT_THRESHOLDS, inward=None) -> Landmark:
    """Where the arm's axis leaves the torso: halfway between a point back along the upper arm's
    axis from the first arm contour and the chain point nearest a shoulder's lateral offset (the
    first contour of a bare arm lies somewhere in the armpit); for an arm inside a sleeve
    (`inward`: where its own cuts start, `arm_start_inward`), that point back from the arm's start
    alone."""
    th = thresholds
    i0 = first_contour(rad)
    p0 = arm[i0]
    s_ahead = min(arc[i0] + th.shoulder_axis_reach, arc[-1])
    axis = point_at_arc(arm, arc, s_ahead) - p0
    axis = axis / (np.linalg.norm(axis) or 1.0)
    start, r0 = (p0, rad[i0]) if inward is None else inward
    back = start - th.shoulder_back_radii * r0 * axis
    if rod_radius(rad, arc, th) is not None:  # a mechanical shoulder pivots where the arm's rod leaves the torso
        return Landmark(back, th.c_shoulder, "top of the arm's thin rod (a mechanical shoulder)")
    if inward is not None:  # the arm's own surface is seen starting inside its sleeve: no proportion needed
        return Landmark(back, th.c_shoulder, "just inside where the arm starts within its sleeve")
    # prior: a shoulder sits about 0.1 body heights off the mid-plane, on the arm's chain
    lateral = np.abs(arm[:, 0] - mid_x)
    reach = max(i0 + 1, 1) + int(np.searchsorted(arc[i0:], arc[i0] + th.shoulder_prior_reach))
    near = int(np.argmin(np.abs(lateral[:reach] - th.landmark_shoulder_lateral)))
    return Landmark(0.5 * (back + arm[near]), th.c_shoulder, "arm axis leaving the torso, by the lateral prior")


def hand_contour(tail: np.ndarray, rad: np.ndarray) -> int:
    """Index of the hand among the distal contours `tail`: the widest past the window's leading
    descent (a widest contour at the window's start is the forearm or the elbow tapering into
    it, not a hand); the widest overall when the whole window descends."""
    rises = np.flatnonzero(np.diff(rad[tail]) > 0)
    past = tail[rises[0]:] if len(rises) else tail
    return int(past[np.argmax(rad[past])])


def hand_rise(rad: np.ndarray, arc: np.ndarray, s_from: float, s_to: float, th: FitThresholds) -> float | None:
    """Arc position of the first steep widening between `s_from` (the forearm's narrowest, smoothed)
    and `s_to` (the hand), at most `wrist_rise_reach` past `s_from`: midway between two consecutive
    contours the second of which is `wrist_rise` x wider (a wrist's seam or crease opening into
    the hand), or None (a hand that widens gradually, or fingers and thumb parting further on)."""
    s_to = min(s_to, s_from + th.wrist_rise_reach)
    ok = np.flatnonzero((rad > 0) & (arc >= s_from - 1e-9) & (arc <= s_to + 1e-9))
    if len(ok) < 2:
        return None
    a, b = ok[:-1], ok[1:]
    steep = np.flatnonzero((b == a + 1) & (rad[b] > th.wrist_rise * rad[a]))
    return float(0.5 * (arc[a[steep[0]]] + arc[b[steep[0]]])) if len(steep) else None


def wrist_on_profile(rad: np.ndarray, arc: np.ndarray, th: FitThresholds, s_min: float = 0.0) -> tuple[float, float, float, str, float]:
    """(wrist arc position, confidence, hand's arc position, evidence, forearm's end for the
    elbow search): the narrowest contour between the upper arm and the widest contour of the
    arm's distal half (the hand, however long), or past it when that "hand" was a forearm's
    bulge, or at a cuff's end; then just beyond that contour. The elbow lies before a cuff.
    `s_min`: no wrist before it (past an arm's thin rod, where the forearm reaches its width)."""
    total = arc[-1]
    s0 = arc[first_contour(rad)]
    # No fixed hand length: chibi and mitten hands are as long as the forearm.
    s_last = float(arc[np.flatnonzero(rad > 0)[-1]]) if (rad > 0).any() else total
    tail = np.flatnonzero((arc >= s0 + 0.5 * (s_last - s0)) & (rad > 0))
    s_hand = float(arc[hand_contour(tail, rad)]) if len(tail) else total
    s_lo = max(s0 + th.wrist_search_from * (s_hand - s0), s_min)
    s_w, c_w = narrowest(rad, arc, s_lo, s_hand, th)
    evidence = "narrowest contour before the hand"
    later = distal_narrowing(rad, arc, s_w, s_last, th)
    sleeve = cuff(rad, arc, s_lo, th) if later is None else None
    if later is not None or sleeve is not None:
        if later is not None:  # the "hand" was the forearm's bulge: the wrist lies beyond it
            s_w, evidence = later, "narrowing past a forearm's bulge, before the hand"
        else:  # the narrowest contour was the forearm before a cuff: the wrist is at the cuff's end
            s_w, c_w, evidence = sleeve[1], th.c_wrist_cuff, "end of a cuff's taper, where the hand begins"
        beyond = np.flatnonzero((arc > s_w) & (rad > 0))
        s_hand = float(arc[beyond[np.argmax(rad[beyond])]]) if len(beyond) else total
    s_forearm = sleeve[0] if sleeve is not None else None
    rise = hand_rise(rad, arc, s_w, s_hand, th) if later is None and sleeve is None else None
    if rise is not None:  # the hand starts where the arm widens steeply past its narrowest: the wrist's seam
        return rise, c_w, s_hand, "where the arm widens steeply into the hand", rise
    # the wrist joint lies just beyond the forearm's narrowest contour, where the hand starts
    s_w = min(s_w + th.wrist_beyond_radii * float(np.interp(s_w, arc, rad)), s_hand)
    return s_w, c_w, s_hand, evidence, s_w if s_forearm is None else s_forearm


def elbow_on_profile(rad: np.ndarray, arc: np.ndarray, bends: np.ndarray, s_sh: float, s_w: float, s_prior: float,
                      th: FitThresholds) -> tuple[float, float, str]:
    """(elbow arc position, confidence, evidence) of an anatomical arm: the bend where two
    k-lines meet and a clear narrowing between upper arm and forearm; when both are seen, the
    one nearer the motion's own proportion (a deltoid's kink on a T-pose arm is a bend too);
    else that proportion."""
    span = s_w - s_sh
    win = np.flatnonzero((arc >= s_sh + th.elbow_bend_lo * span) & (arc <= s_sh + th.elbow_bend_hi * span))
    found = []
    if len(win) and bends[win].max() > np.radians(th.elbow_min_bend_deg):
        c_bend = float(np.clip(th.c_bend_min + bends[win].max(), th.c_bend_min, th.c_bend_max))
        found.append((float(arc[win[np.argmax(bends[win])]]), c_bend, "bend of the arm chain"))
    lo_n, hi_n = s_sh + th.elbow_narrow_lo * span, s_sh + th.elbow_narrow_hi * span
    s_n, c_n = narrowest(rad, arc, lo_n, hi_n, th)
    s_n = deepest_near(rad, arc, s_n, th.narrow_snap, th.narrow_snap_steady)
    margin = th.elbow_narrow_margin * (hi_n - lo_n)
    if c_n >= th.elbow_narrow_min_conf and lo_n + margin < s_n < hi_n - margin:  # a clear narrowing (not just a taper)
        found.append((s_n, c_n, "narrowing between upper arm and forearm"))
    if found:
        return min(found, key=lambda sc: abs(sc[0] - s_prior))
    return s_prior, th.c_elbow_prior, "the motion's upper arm : forearm proportion (featureless arm)"


def fused_wrist(rad: np.ndarray, arc: np.ndarray, fused: np.ndarray, s_sh: float, anatomy, tag: str,
                th: FitThresholds) -> tuple[float, float, float, str, float] | None:
    """`wrist_on_profile`'s answer for an arm hanging against the body: with the hand itself
    followed as a lobe of the hips (`fused` up to the chain's end), the motion's hand share of
    the arm back from the hand's tip; with only the hand free past the fused stretch, where the
    arm leaves the body; None when the free part is long enough to read its own profile."""
    total = float(arc[-1])
    if fused[-1]:
        arm = motion_arc(anatomy, f"{tag}_shoulder", f"{tag}_hand") if f"{tag}_hand" in anatomy.keys else 0.0
        hand = motion_arc(anatomy, f"{tag}_wrist", f"{tag}_hand") if arm > 0 else 0.0
        share = float(np.clip(hand / arm if arm > 0 else th.fused_hand_share_min, th.fused_hand_share_min,
                              th.fused_hand_share_max))
        s_w = total - share * (total - s_sh)
        return s_w, th.c_wrist_fused_hand, total, "the motion's hand share back from the tip of a hand lying against the body", s_w
    free = np.flatnonzero(~fused & (rad > 0) & (np.arange(len(rad)) > np.flatnonzero(fused)[-1]))
    if not len(free):
        return None
    s_free = float(arc[free[0]])
    if total - s_free >= th.fused_hand_share * (total - s_sh):
        return None
    s_w = min(s_free + th.wrist_beyond_radii * float(rad[free[0]]), total)
    return s_w, th.c_wrist_fused, total, "where the arm hanging against the body leaves it", s_w


@dataclass(frozen=True, eq=False)
class ArmProfile:
    """What one arm chain shows whatever the motion (`arm_profile`): kept with the prepared mesh."""

    arc: np.ndarray  # arc lengths along the chain
    rad: np.ndarray  # contour radii; zero on a fused stretch (assumed there, not measured)
    bends: np.ndarray  # bend angles; zero within a window of a fused point
    inward: tuple | None  # `arm_start_inward`: where the arm starts inside a sleeve
    shoulder: Landmark
    s_sh: float  # the shoulder's arc position
    rod: object | None  # `rod_end`: an arm hung on a thin rod
    wrist: tuple | None  # `wrist_on_profile`'s answer; None for a hand lying against the body (the motion's share)
    piece: tuple | None  # `forearm_piece` up to the wrist's hand (when `wrist` is known)
    fused: bool  # whether any chain point was followed as a lobe of the torso


def arm_profile(arm: np.ndarray, rad: np.ndarray, mid_x: float, thresholds: FitThresholds = FIT_THRESHOLDS,
                fused: np.ndarray | None = None, contours=None) -> ArmProfile:
    """The motion-free part of `arm_landmarks`: shoulder, bends, rod, wrist and forearm piece."""
    th = thresholds
    arc = arc_lengths(arm)
    inward = arm_start_inward(arm, rad, contours, th)
    shoulder = shoulder_landmark(arm, rad, arc, mid_x, th, inward)
    bends = bend_angles(arm, arc, th.bend_window)
    s_sh = float(arc[np.argmin(np.linalg.norm(arm - shoulder.point, axis=1))])
    wrist = None
    is_fused = fused is not None and bool(fused.any())
    hand_fused = is_fused and bool(fused[-1])
    if is_fused:
        # bends within a window of a fused point are the lobe's own turns, not the elbow's
        near_fused = np.abs(arc[:, None] - arc[fused][None, :]).min(axis=1) <= th.bend_window
        rad, bends = np.where(fused, 0.0, rad), np.where(near_fused, 0.0, bends)
        wrist = None if hand_fused else fused_wrist(rad, arc, fused, s_sh, None, "", th)  # no motion needed there
    rod = rod_end(rad, arc, th)
    # on an arm hung on a thin rod the rod is no wrist's narrowing: the wrist lies past the forearm's widening
    if wrist is None and not hand_fused:
        wrist = wrist_on_profile(rad, arc, th, 0.0 if rod is None else float(arc[rod.part]))
    piece = None if wrist is None else _piece(rad, arc, bends, s_sh, rod, wrist[2], th)
    return ArmProfile(arc, rad, bends, inward, shoulder, s_sh, rod, wrist, piece, is_fused)


def _piece(rad: np.ndarray, arc: np.ndarray, bends: np.ndarray, s_sh: float, rod, s_hand: float, th: FitThresholds):
    """`forearm_piece` before the hand: an arm's thin rod is its upper arm, not an elbow connector,
    so a forearm piece starts past the rod."""
    return forearm_piece(rad, arc, bends, s_sh if rod is None else float(arc[rod.pivot]), s_hand, th)


def arm_landmarks(arm: np.ndarray, rad: np.ndarray, anatomy, tag: str, mid_x: float,
                  thresholds: FitThresholds = FIT_THRESHOLDS, fused: np.ndarray | None = None,
                  contours=None, profile: ArmProfile | None = None) -> tuple[dict, dict]:
    """Shoulder, elbow, wrist and hand `Landmark`s of side `tag`'s arm chain, and the notes
    (elbow's deviation from the motion's proportion, arm ratio deviation, an arm inside a sleeve).
    `fused`: the chain points followed as a lobe of the torso (an arm hanging against the body):
    their radius is the arm's assumed one, not measured, so the profile's evidence is read past
    them only. `contours`: the mesh's, for an arm inside a sleeve (`arm_start_inward`).
    `profile`: this chain's `arm_profile` (made here when not given)."""
    th = thresholds
    p = profile if profile is not None else arm_profile(arm, rad, mid_x, th, fused, contours)
    arc, rad, bends, s_sh, rod, shoulder = p.arc, p.rad, p.bends, p.s_sh, p.rod, p.shoulder
    s_w, c_w, s_hand, ev_w, s_fore = p.wrist if p.wrist is not None else \
        fused_wrist(rad, arc, fused, s_sh, anatomy, tag, th)
    upper = motion_arc(anatomy, f"{tag}_shoulder", f"{tag}_elbow")
    fore = motion_arc(anatomy, f"{tag}_elbow", f"{tag}_wrist")
    frac = float(np.clip(upper / max(upper + fore, 1e-12), th.elbow_frac_min, th.elbow_frac_max))
    s_prior = s_sh + frac * (s_w - s_sh)
    piece = p.piece if p.wrist is not None else _piece(rad, arc, bends, s_sh, rod, s_hand, th)
    if piece is not None:
        # a mechanical arm: a thin connector (the elbow) opens into a rigid forearm piece; the
        # wrist is where that piece's steady section ends and the hand's parts begin
        s_e, c_e, ev_e = piece[0], th.c_elbow_connector, "thin connector opening into a rigid forearm piece"
        s_w, c_w, ev_w = min(piece[1], s_hand), th.c_wrist_piece_end, "end of the rigid forearm piece"
    elif rod is not None and th.elbow_bend_lo <= (arc[rod.pivot] - s_sh) / max(s_w - s_sh, 1e-9) <= th.elbow_bend_hi:
        s_e, c_e, ev_e = float(arc[rod.pivot]), th.c_joint_ball, "end of the upper arm's thin rod (a mechanical elbow)"
    else:
        # beside a fused stretch the profile's edges are no narrowing (the smoothed radius drops into it)
        along = np.zeros_like(rad) if p.fused else rad
        s_e, c_e, ev_e = elbow_on_profile(along, arc, bends, s_sh, s_fore, s_prior, th)
    notes = {f"{tag}_elbow_prior_dev": abs(s_e - s_prior) / max(s_w - s_sh, 1e-9)}
    if p.inward is not None:
        notes[f"{tag}_sleeved"] = True  # the upper arm lies inside a sleeve: MATCH keeps its joints on the arm's axis
    # the motion's own bone lengths as a check: an upper arm : forearm far from the
    # (bounded) proportion means the elbow or the wrist is off
    ratio = (s_e - s_sh) / max(s_w - s_e, 1e-9)
    dev = abs(float(np.log(max(ratio, 1e-9) * (1.0 - frac) / frac)))
    notes[f"{tag}_arm_ratio_dev"] = dev
    if dev > float(np.log(th.arm_ratio_max)):
        c_e, c_w = c_e * th.proportion_conf, c_w * th.proportion_conf
        ev_e, ev_w = ev_e + "; arm ratio far from the motion's", ev_w + "; arm ratio far from the motion's"
    marks = {f"{tag}_shoulder": shoulder,
             f"{tag}_elbow": Landmark(point_at_arc(arm, arc, s_e), c_e, ev_e),
             f"{tag}_wrist": Landmark(point_at_arc(arm, arc, s_w), c_w, ev_w),
             f"{tag}_hand": Landmark(arm[-1].copy(), th.c_hand, "end of the arm chain")}
    return marks, notes
