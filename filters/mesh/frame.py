"""Find the body's up axis (one of the six signed coordinate axes) and its facing.

Up: among the axes along which the body is (nearly) tallest, the signed axis whose low end
shows two separate legs (two substantial, similar, disjoint cross-sections at 10-30 % of the
extent) and whose top end is one blob (the head). A T-pose is as wide as it is tall, but its
lateral ends are single arms, so the test separates the two; a Z-up file is handled like any
other. Facing (any horizontal direction, so a body turned 30 degrees about the vertical is
fine): the left-right axis is the line between the two legs; the front is the side the feet
point to (toes reach forward of the shins), with the body's forward mass as a fallback.
The up test's thresholds are fractions of the extent along the candidate up axis.
`orient_body` runs the whole step: up, provisional frame, family 0, facing, final frame.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lazyrig.mesh.contours import Loops, join_loops
from lazyrig.mesh.legs import leg_pair
from lazyrig.mesh.refusal import Refusal
from lazyrig.mesh.slicing import slice_planes
from lazyrig.mesh.thresholds import MESH_THRESHOLDS as TOL
from lazyrig.mesh.torso import Family0, analyse_family0, front_cue, mass_cue, rotate_family0
from lazyrig.mesh.vec import face_areas_and_centres, unique
from lazyrig.model.prepared import BodyFrame

HELPER_AXIS_COS = 0.9  # not tuning: the provisional frame's helper axis is any axis not near up


@dataclass(frozen=True)
class UpChoice:
    """The chosen signed up axis and its score."""

    axis: int
    sign: int
    score: float


def surface_centroid(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    """The area-weighted mean of the face centres."""
    areas, centres = face_areas_and_centres(v, f)
    return (areas[:, None] * centres).sum(axis=0) / max(areas.sum(), 1e-300)


def _single_top(loops: Loops, idx: np.ndarray) -> bool:
    """Whether one blob holds most of a top section's area (one head)."""
    if loops.outer is not None:
        idx = idx[loops.outer[idx]]
    if len(idx) == 0:
        return False
    areas = loops.area[idx]
    return bool(areas.max() >= TOL.head_area_share * areas.sum())


def _axis_cuts(v: np.ndarray, faces: np.ndarray, axis: int, lo: np.ndarray, hi: np.ndarray, span: float):
    """Loops of the up test's planes across `axis` (leg and top levels from both ends), and their offsets."""
    normal = np.eye(3)[axis]
    fr = np.array(sorted(set(TOL.up_leg_levels) | set(TOL.up_top_levels)))
    offs = unique(np.concatenate([lo[axis] + fr * span, hi[axis] - fr * span]))  # np.unique would load numpy.ma
    return join_loops(slice_planes(v, faces, normal, offs), gap_tol=TOL.up_gap_tol * span), offs


def find_up_axis(vertices: np.ndarray, faces: np.ndarray, centroid: np.ndarray | None = None) -> UpChoice | None:
    """Score each signed axis by legs-at-the-bottom and one-head-at-the-top; None if no axis
    shows two legs (`centroid`: the surface centroid when the caller has it)."""
    v = np.asarray(vertices, dtype=np.float64)
    # Column by column: a reduction along axis 0 over three columns is ~10x slower; min and max
    # are exact (only a zero's sign may differ, which the offsets and spans below add away).
    lo = np.array([v[:, i].min() for i in range(3)])
    hi = np.array([v[:, i].max() for i in range(3)])
    ext = hi - lo
    best: UpChoice | None = None
    centroid = surface_centroid(v, faces) if centroid is None else centroid
    for axis in np.flatnonzero(ext >= TOL.up_min_extent * ext.max()):
        span = float(ext[axis])
        loops, offs = _axis_cuts(v, faces, axis, lo, hi, span)
        for sign in (1, -1):
            def level_ids(frac_from_bottom):
                """Loops of the plane nearest `frac_from_bottom` of the span above this sign's low end."""
                off = lo[axis] + frac_from_bottom * span if sign > 0 else hi[axis] - frac_from_bottom * span
                k = int(np.argmin(np.abs(offs - off)))
                return loops.of_plane(k)

            n_leg = sum(leg_pair(loops, level_ids(f), span, centroid) is not None for f in TOL.up_leg_levels)
            n_top = sum(_single_top(loops, level_ids(1.0 - f)) for f in TOL.up_top_levels)
            score = n_leg + TOL.up_head_weight * n_top + TOL.up_extent_weight * (span / ext.max() - 1.0)
            # Convention tie-break: +Y, then +Z, preferred.
            score += TOL.up_tie_y * (axis == 1 and sign > 0) + TOL.up_tie_z * (axis == 2 and sign > 0)
            if n_leg >= TOL.up_min_leg_levels and (best is None or score > best.score):
                best = UpChoice(int(axis), sign, float(score))
    return best


def provisional_frame(vertices: np.ndarray, faces: np.ndarray, up: np.ndarray, centroid: np.ndarray | None = None) -> BodyFrame:
    """Frame with the given up, an arbitrary horizontal basis, origin on the floor below the
    surface-area centroid (`centroid`, when the caller has it), unit = extent along up."""
    up = np.asarray(up, dtype=np.float64)
    up = up / np.linalg.norm(up)
    helper = np.array([0.0, 0.0, 1.0]) if abs(up[2]) < HELPER_AXIS_COS else np.array([0.0, -1.0, 0.0])
    helper = helper - up * (helper @ up)
    front = helper / np.linalg.norm(helper)
    left = np.cross(up, front)
    rot = np.stack([left, up, front])
    h = vertices @ up
    height = float(h.max() - h.min())
    centroid = surface_centroid(vertices, faces) if centroid is None else centroid
    origin = centroid - up * (centroid @ up) + up * h.min()
    return BodyFrame(rot, origin, height)


def final_frame(prov: BodyFrame, lateral_work: np.ndarray, front_sign_vec: np.ndarray) -> BodyFrame:
    """Rotate the provisional frame about up so +X is the character's left and +Z its front.

    `lateral_work`: a horizontal left-right direction in provisional working coordinates (sign
    irrelevant); `front_sign_vec`: a horizontal vector pointing roughly forward."""
    lat = np.array([lateral_work[0], 0.0, lateral_work[2]])
    lat /= np.linalg.norm(lat)
    front = np.array([-lat[2], 0.0, lat[0]])  # perpendicular to lat, horizontal
    if front @ np.asarray(front_sign_vec) < 0:
        front = -front
    up = np.array([0.0, 1.0, 0.0])
    left = np.cross(up, front)
    m = np.stack([left, up, front])  # rows: new axes in provisional working coords
    return BodyFrame(m @ prov.rotation, prov.origin.copy(), prov.scale)


def turn_about_up(prov: BodyFrame, final: BodyFrame) -> np.ndarray:
    """3x3 M with final_working = provisional_working @ M.T (same origin and scale)."""
    return final.rotation @ prov.rotation.T


@dataclass(frozen=True, eq=False)
class Orientation:
    """The body's frame and what finding it measured (family 0 in the final frame)."""

    up: UpChoice
    frame: BodyFrame
    family0: Family0
    work_vertices: np.ndarray  # the mesh in the final working frame
    facing_source: str  # "feet" or "mass"


def orient_body(dv: np.ndarray, df: np.ndarray) -> Orientation:
    """Up axis, provisional frame, family 0 (legs, crotch, torso), facing and the final frame."""
    centroid = surface_centroid(dv, df)
    up = find_up_axis(dv, df, centroid)
    if up is None:
        raise Refusal("not a standing figure: no axis shows two separate legs at the bottom")
    prov = provisional_frame(dv, df, np.eye(3)[up.axis] * up.sign, centroid)
    wv = prov.to_working(dv)
    fam, lateral = analyse_family0(wv, df)
    cue = front_cue(fam)
    facing_source = "feet"
    if np.linalg.norm(cue) < TOL.facing_cue_min:
        cue = mass_cue(fam, wv)
        facing_source = "mass"
    frame = final_frame(prov, lateral, cue)
    # The family-0 analysis only depends on the up axis: turn it into the final frame
    # instead of cutting again (every test it uses is invariant under turns about up).
    fam = rotate_family0(fam, turn_about_up(prov, frame))
    return Orientation(up, frame, fam, frame.to_working(dv), facing_source)
