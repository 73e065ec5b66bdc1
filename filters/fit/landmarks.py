"""Anatomical landmarks of a prepared mesh, from its own evidence (working frame, unit = height).

MATCH settles the motion's landmark joints here. Evidence used, per chain of the candidate
skeleton (ordered from the attachment, with each candidate's contour radius):
* hips: above the crotch, i.e. the top of the thigh proper (the first leg contour about as wide
  as the leg: thin connectors under a robot's pelvis piece are skipped); when the legs join far
  below the motion's hips : shoulders proportion into a section much wider than a pelvis (a
  skirt's hem, `leg_landmarks.hidden_crotch`), at that proportion of the shoulders' height;
* hip: the top of the thigh's axis, lifted from the crotch to the hips' height;
* knee: halfway (height) between hip and ankle on the leg's polyline;
* ankle: the lowest leg contour before the chain turns from the shin into the foot (`foot_turn`; the
  one above it when it lies on the turn itself, cutting the foot's top: `ankle_turn_gap`),
  moved up past low contours that each widen steeply over the one above, or widen step by step far
  past the shin's narrowest above them (cuts into the heel, `heel_contours`), front-back on the
  shin's axis (`on_shin_axis`: the instep pulls a low contour's centre forward);
  when the contours stop well above that turn (a boot), midway between them;
* shoulder: where the arm's axis leaves the torso (the arm attachment), read back from the arm's first
  contour and a lateral prior, or from where its own cuts inside a sleeve end alone (`arm_start_inward`:
  no chain contours there);
* wrist: where the arm opens steeply into the hand just past its narrowest contour (a seam,
  `hand_rise`), else the narrowest contour before the widest contour of the arm's distal half (the hand,
  however long), or past it when the "hand" was a forearm's bulge (`distal_narrowing`: a later,
  clearly narrower contour followed by a wider part); on a mechanical arm (`forearm_piece`: a thin elbow connector opening into a
  rigid forearm piece) the end of that piece's steady section; past a cuff (`cuff`: the forearm
  flaring much wider, then tapering into a hand of steady width) the end of the cuff's taper;
* elbow: the connector's middle, else the bend or a clear narrowing between shoulder and wrist
  (before the cuff, when there is one)
  (of both, the one nearer the motion's upper-arm / forearm proportion, bounded to
  `elbow_frac_min`..`elbow_frac_max`), else that proportion;
* neck: where the torso's contours shrink above the shoulders (x, z: the median contour centre
  around that height), head: the skull's base, where the neck's contours widen into the head,
  head_top: the head chain's end.
Each landmark carries a confidence from the strength of its evidence (lower for a fixed offset
or a proportion than for evidence seen directly, halved for an arm whose upper arm : forearm is
far from the motion's). On a mesh whose surface mirrors around a limb pair (`lazyrig.mesh.symmetry`)
the pair's landmarks are fitted as mirror pairs and the axial ones put on the plane
(`lazyrig.fit.mirror_landmarks`); `MeshLandmarks.symmetry` says which.

Modules: one `Landmark` (point, confidence, evidence) per landmark from `leg_landmarks`
(hips, hip, knee, ankle, toe), `arm_landmarks` (shoulder, elbow, wrist, hand) and here (neck,
head, head_top), assembled by `find_landmarks` into `MeshLandmarks` (`lazyrig.fit.landmark`).
What does not depend on the motion (the chains, each leg's reading, the crotch, each arm's
`arm_profile`) is `mesh_evidence`, made once per prepared mesh: a re-match reads only the rest.
Tuning: `lazyrig.fit.thresholds.FitThresholds` (body heights).
"""
from __future__ import annotations

from dataclasses import dataclass, fields, is_dataclass

import numpy as np

from lazyrig.fit.arm_landmarks import arm_landmarks, arm_profile
from lazyrig.fit.landmark import Landmark, MeshLandmarks, chain_segments
from lazyrig.fit.leg_landmarks import crotch_apex, hidden_crotch, hip_landmark, hips_landmark, knee_landmark, read_leg
from lazyrig.fit.mirror_landmarks import mirror_landmarks
from lazyrig.fit.thresholds import FIT_THRESHOLDS, FitThresholds
from lazyrig.memo import remembered
from lazyrig.mesh.inside import prepared_inside_tester
from lazyrig.mesh.vec import median
from lazyrig.model.prepared import CHAIN_ROLES, PreparedMesh

SIDE_ROLES = {"l": ("left_leg", "left_arm"), "r": ("right_leg", "right_arm")}
EVIDENCE_KEPT = 2  # not tuning: motion-free evidence kept per prepared mesh (one per thresholds object in use)


def mesh_chains(prepared: PreparedMesh) -> tuple[dict, dict]:
    """Per role with at least two candidates: the chain's polyline (attachment first) and its contour radii."""
    chains, radii = {}, {}
    skel = prepared.skeleton
    for role in CHAIN_ROLES:
        chain = skel.chain(role)
        if chain is None or len(chain.candidate_ids) < 2:
            continue
        ids = np.asarray(chain.candidate_ids, dtype=np.int64)
        chains[role], radii[role] = skel.positions[ids], np.asarray(skel.radius, dtype=np.float64)[ids]
    return chains, radii


def fused_stretches(prepared: PreparedMesh) -> dict:
    """Per chain role: which of its points were followed as a lobe of the torso (an arm hanging
    against the body, `lazyrig.mesh.lobe`): synthetic points that carry a radius."""
    skel = prepared.skeleton
    out = {}
    for role in CHAIN_ROLES:
        chain = skel.chain(role)
        if chain is not None and len(chain.candidate_ids) >= 2:
            ids = np.asarray(chain.candidate_ids, dtype=np.int64)
            out[role] = (np.asarray(skel.contour_ids)[ids] < 0) & (np.asarray(skel.radius)[ids] > 0)
    return out


def _axial(chains: dict, radii: dict) -> tuple[np.ndarray, np.ndarray] | None:
    """The spine's and the head's chain points and contour radii, end to end (from the hips up),
    or None without either chain (`mesh_chains` gives both dicts the same roles)."""
    roles = [r for r in ("spine", "head") if r in chains]
    if not roles:
        return None
    return np.concatenate([chains[r] for r in roles]), np.concatenate([radii[r] for r in roles])


def _neck_from_contours(chains: dict, radii: dict, hips: np.ndarray, th: FitThresholds) -> np.ndarray | None:
    """Where the torso's contours shrink to the neck above the shoulders' widest contour
    (x, z: the median contour centre around that height), or None."""
    axial = _axial(chains, radii)
    if axial is None:
        return None
    poly, rr = axial
    junction = [chains[r][0][1] for r in ("left_arm", "right_arm") if r in chains]
    top = (max(junction) if junction else th.neck_top_default) + th.neck_above_arms
    torso = np.flatnonzero((poly[:, 1] > hips[1] + th.neck_above_hips) & (poly[:, 1] < top) & (rr > 0))
    upper = np.flatnonzero((poly[:, 1] > hips[1] + th.neck_above_hips) & (rr > 0))
    if not (len(torso) and len(upper)):
        return None
    peak = torso[np.argmax(rr[torso])]  # the shoulders' (or chest's) widest contour
    above = upper[(poly[upper, 1] > poly[peak, 1]) & (rr[upper] < th.neck_drop * rr[peak])]
    if not len(above):
        return None
    neck = poly[above[np.argmin(poly[above, 1])]].copy()
    # across the body: the mean contour centre around that height (a zigzagging axial chain
    # through a stylised head and collar must not pull it off-axis)
    near = upper[np.abs(poly[upper, 1] - neck[1]) <= th.neck_axis_band]
    neck[[0, 2]] = median(poly[near][:, [0, 2]], axis=0)
    return neck


def neck_landmark(chains: dict, radii: dict, hips: np.ndarray, thresholds: FitThresholds = FIT_THRESHOLDS) -> Landmark:
    """The neck: where the torso's contours shrink above the shoulders, else between the arm
    attachments, else a fixed rise above the hips."""
    th = thresholds
    neck = _neck_from_contours(chains, radii, hips, th)
    if neck is not None:
        return Landmark(neck, th.c_neck_contour, "torso contours shrinking above the shoulders")
    arms = [chains[r][0] for r in ("left_arm", "right_arm") if r in chains]
    if arms:
        return Landmark(np.mean(arms, axis=0), th.c_neck_fallback, "between the arm attachments")
    return Landmark(hips + np.array([0.0, th.neck_fallback_rise, 0.0]), th.c_neck_fallback, "fixed rise above the hips")


def head_top_landmark(chains: dict, radii: dict, neck: np.ndarray, thresholds: FitThresholds = FIT_THRESHOLDS) -> Landmark:
    """The head's top: the head chain's last contour, else a fixed rise above the neck."""
    th = thresholds
    head = chains.get("head")
    if head is not None and (radii["head"] > 0).any():
        return Landmark(head[np.flatnonzero(radii["head"] > 0)[-1]].copy(), th.c_head_top, "last contour of the head chain")
    return Landmark(neck + np.array([0.0, th.head_fallback_rise, 0.0]), th.c_head_top, "fixed rise above the neck")


def head_base_landmark(chains: dict, radii: dict, neck: np.ndarray, top: np.ndarray,
                       thresholds: FitThresholds = FIT_THRESHOLDS) -> Landmark | None:
    """The head's base (the skull on the neck): the first contour above the neck's narrowest that is
    `head_base_widening` x wider, within `head_base_reach` of the way up to the head's top; else the
    narrowest itself; None without axial contours there. A big stylised head starts right above the
    shoulders, a realistic one a neck's length higher: the motion's proportions tell neither."""
    th = thresholds
    axial = _axial(chains, radii)
    if axial is None:
        return None
    poly, rr = axial
    reach = neck[1] + th.head_base_reach * (top[1] - neck[1])
    band = np.flatnonzero((poly[:, 1] >= neck[1]) & (poly[:, 1] <= reach) & (rr > 0))
    if not len(band):
        return None
    band = band[np.argsort(poly[band, 1], kind="stable")]
    k = int(np.argmin(rr[band]))
    wider = np.flatnonzero(rr[band[k:]] > th.head_base_widening * rr[band[k]])
    if len(wider):
        return Landmark(poly[band[k + wider[0]]].copy(), th.c_head_base, "neck contours widening into the head")
    return Landmark(poly[band[k]].copy(), th.c_head_base_narrowest, "the neck's narrowest contour")


def _limb_marks(tag: str, ev: "MeshEvidence", hips: np.ndarray, hip_h: float, anatomy,
                th: FitThresholds) -> tuple[dict, dict]:
    """Landmarks (hip, knee, ankle, toe, shoulder, elbow, wrist, hand) and notes of side `tag`."""
    leg_role, arm_role = SIDE_ROLES[tag]
    chains, radii, leg = ev.chains, ev.radii, ev.legs[tag]
    hip = hip_landmark(chains[leg_role], radii[leg_role], leg, hips, hip_h, th)
    marks = {f"{tag}_hip": hip,
             f"{tag}_knee": knee_landmark(chains[leg_role], radii[leg_role], leg, hip.point, leg.ankle.point, th),
             f"{tag}_ankle": leg.ankle, f"{tag}_toe": leg.toe}
    arm, notes = arm_landmarks(chains[arm_role], radii[arm_role], anatomy, tag, ev.root_pt[0], th, ev.fused.get(arm_role),
                               profile=ev.arms[tag])
    return {**marks, **arm}, notes


@dataclass(frozen=True, eq=False)
class MeshEvidence:
    """What the prepared mesh shows whatever the motion (`mesh_evidence`); arrays read-only."""

    chains: dict  # role -> polyline (`mesh_chains`)
    radii: dict  # role -> contour radii
    fused: dict  # role -> fused points (`fused_stretches`)
    root_pt: np.ndarray  # the candidate skeleton's root
    legs: dict  # side tag -> `LegReading`
    crotches: list  # crotch heights seen (the surface's apex between the legs when it stands apart)
    arms: dict  # side tag -> `ArmProfile`
    segments: object  # `landmark.chain_segments` of the chains (None without contours): the nearest chain point's


def mesh_evidence(prepared: PreparedMesh, thresholds: FitThresholds = FIT_THRESHOLDS) -> MeshEvidence:
    """The motion-free part of `find_landmarks`, made once per prepared mesh (`lazyrig.memo`): a
    re-match with another motion reads the same chains, legs and arm profiles."""
    return remembered(prepared, ("landmark_evidence", thresholds), lambda: _read_evidence(prepared, thresholds),
                      limit=EVIDENCE_KEPT)


def _read_evidence(prepared: PreparedMesh, th: FitThresholds) -> MeshEvidence:
    """`mesh_evidence` made: chains, legs, crotch and arm profiles, every array made read-only
    (it is shared by every fit of the mesh)."""
    chains, radii = mesh_chains(prepared)
    fused = fused_stretches(prepared)
    skel = prepared.skeleton
    root_pt = skel.positions[int(np.flatnonzero(skel.parents < 0)[0])].copy()
    legs = {tag: read_leg(chains[leg_role], radii[leg_role], root_pt[0], th) for tag, (leg_role, _) in SIDE_ROLES.items()}
    crotches = [v.crotch for v in legs.values() if v.crotch is not None]
    apex = crotch_apex(prepared_inside_tester(prepared), float(root_pt[0]), float(root_pt[2])) if crotches else None
    if apex is not None and th.crotch_apex_min <= abs(float(np.mean(crotches)) - apex) <= th.crotch_apex_reach:
        crotches = [apex]  # the surface between the legs, not where the thigh's contours start: that is the crotch
    arms = {tag: arm_profile(chains[arm_role], radii[arm_role], root_pt[0], th, fused.get(arm_role), prepared.contours)
            for tag, (_, arm_role) in SIDE_ROLES.items()}
    ev = MeshEvidence(chains, radii, fused, root_pt, legs, crotches, arms, chain_segments(chains, radii))
    _read_only(ev)
    return ev


def _read_only(item) -> None:
    """Every array reachable from `item` (dataclasses, dicts, tuples, lists) made read-only."""
    if isinstance(item, np.ndarray):
        item.setflags(write=False)
    elif is_dataclass(item):
        for f in fields(item):
            _read_only(getattr(item, f.name))
    elif isinstance(item, dict):
        for v in item.values():
            _read_only(v)
    elif isinstance(item, (tuple, list)):
        for v in item:
            _read_only(v)


def find_landmarks(prepared: PreparedMesh, anatomy, hips_height: float | None = None, *,
                   thresholds: FitThresholds = FIT_THRESHOLDS) -> MeshLandmarks:
    """Landmark points of the mesh for the motion's landmark joints (see module docstring).
    `hips_height`: where the hips go when the crotch is hidden (see `hidden_crotch`)."""
    th = thresholds
    ev = mesh_evidence(prepared, th)
    chains, radii, root_pt, crotches = dict(ev.chains), dict(ev.radii), ev.root_pt, list(ev.crotches)
    notes = {"crotch_hidden": True} if hips_height is not None else {}
    marks = {"hips": hips_landmark(crotches, hips_height, root_pt, chains.get("spine"), th)}
    hips = marks["hips"].point
    for tag in SIDE_ROLES:
        side, side_notes = _limb_marks(tag, ev, hips, hips[1] - th.hip_below_hips, anatomy, th)
        marks.update(side)
        notes.update(side_notes)
    marks["neck"] = neck_landmark(chains, radii, hips, th)
    marks["head_top"] = head_top_landmark(chains, radii, marks["neck"].point, th)
    head = head_base_landmark(chains, radii, marks["neck"].point, marks["head_top"].point, th)
    if head is not None:
        marks["head"] = head
    pts = {name: m.point for name, m in marks.items()}
    conf = {name: m.confidence for name, m in marks.items()}
    if hips_height is None and crotches:
        hidden = hidden_crotch(anatomy, pts, chains, radii, float(np.mean(crotches)), th)
        if hidden is not None:
            return find_landmarks(prepared, anatomy, hidden, thresholds=th)
    symmetry = mirror_landmarks(prepared, pts, conf, notes, chains, th)
    legs_len = np.mean([np.linalg.norm(pts[f"{t}_knee"] - pts[f"{t}_hip"]) + np.linalg.norm(pts[f"{t}_ankle"] - pts[f"{t}_knee"])
                        for t in SIDE_ROLES])
    scale = legs_len / max(anatomy.leg_scale, 1e-12)
    return MeshLandmarks(points=pts, confidence=conf, chains=chains, radii=radii, scale_to_mesh=float(scale), notes=notes,
                         symmetry=symmetry, evidence={name: m.evidence for name, m in marks.items()}, segments=ev.segments)
