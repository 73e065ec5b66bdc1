"""Find the body's up axis (one of the six signed coordinate axes) and its facing.

Up: among the axes along which the body is (nearly) tallest, the signed axis whose low end
shows two separate legs (two substantial, similar, disjoint cross-sections at 10-30 % of the
extent) and whose top end is one blob (the head). A T-pose is as wide as it is tall, but its
lateral ends are single arms, so the test separates the two; a Z-up file is handled like any
other. Facing (any horizontal direction, so a body turned 30 degrees about the vertical is
fine): the left-right axis is the line between the two legs; the front is the side the feet
point to (toes reach forward of the shins), with the body's forward mass as a fallback.
All thresholds are fractions of the extent along the candidate up axis.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lazyrig.mesh.contours import Loops, join_loops
from lazyrig.model.prepared import BodyFrame
from lazyrig.mesh.slicing import slice_planes

LEG_LEVELS = (0.10, 0.15, 0.20, 0.25, 0.30)
TOP_LEVELS = (0.03, 0.06, 0.10)
MIN_LEG_LEVELS = 2


@dataclass(frozen=True)
class UpChoice:
    axis: int
    sign: int
    score: float
    scores: dict


def _face_areas(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    return 0.5 * np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]), axis=1)


LEG_AREA_RATIO = 0.35  # the smaller leg's section is at least this x the larger's
LEG_OUTER_MARGIN = 1.25  # other leg-sized blobs (hanging hands) lie this much farther out than the legs
LEG_CENTER_TOL = 0.12  # the legs' midpoint lies this close (x span) below the body's centroid


def _in_plane(loops: Loops, d: np.ndarray) -> np.ndarray:
    return d - np.outer(d @ loops.normal, loops.normal) if d.ndim == 2 else d - loops.normal * (d @ loops.normal)


def _inner_pair(loops: Loops, rep: np.ndarray, area: np.ndarray, span: float, center: np.ndarray | None) -> tuple[int, int] | None:
    """Legs among more blobs (hands hanging beside the thighs, separate rigid shells): the pair
    of similar blobs (LEG_AREA_RATIO) nearest the body's axis whose midpoint lies under the
    centroid, with every other blob as large lying farther out than they do. None otherwise."""
    if center is None or len(rep) < 3:
        return None
    cent = loops.centroid[rep]
    off = np.linalg.norm(_in_plane(loops, cent - center), axis=1)
    best = None
    for i in range(len(rep)):
        for j in range(i + 1, len(rep)):
            if min(area[i], area[j]) < LEG_AREA_RATIO * max(area[i], area[j]):
                continue
            mid = np.linalg.norm(_in_plane(loops, 0.5 * (cent[i] + cent[j]) - center))
            if mid > LEG_CENTER_TOL * span:
                continue
            reach = max(off[i], off[j])
            if best is None or reach < best[0]:
                best = (reach, i, j)
    if best is None:
        return None
    reach, i, j = best
    others = np.setdiff1d(np.arange(len(rep)), [i, j])
    big = others[area[others] > 0.6 * min(area[i], area[j])]
    if np.any(off[big] <= LEG_OUTER_MARGIN * reach):
        return None  # a third leg-sized blob between or beside the legs
    return int(rep[i]), int(rep[j])


def leg_pair(loops: Loops, idx: np.ndarray, span: float, center: np.ndarray | None = None) -> tuple[int, int] | None:
    """The two legs in one cross-section: the two largest substantial blobs, of similar size,
    nothing else as large, and (if `center` is given) their midpoint within LEG_CENTER_TOL of
    the body's centroid projected into the plane. Returns their loop ids or None."""
    if loops.outer is not None:
        idx = idx[loops.outer[idx]]
    if len(idx) < 2:
        return None
    sub = idx[loops.radius[idx] >= 0.015 * span]
    if len(sub) < 2:
        return None
    # Overlapping shells (a leg, its boot, a sock) form one blob: group loops whose centres
    # are closer than 0.9 of their summed radii (rotation invariant, unlike bounding boxes).
    cent = loops.centroid[sub]
    rad = loops.radius[sub]
    group = np.arange(len(sub))
    for i in range(len(sub)):
        for j in range(i + 1, len(sub)):
            if np.linalg.norm(cent[i] - cent[j]) < 0.9 * (rad[i] + rad[j]):
                group[group == group[j]] = group[i]
    labels = np.unique(group)
    blob_area = np.array([loops.area[sub[group == g]].sum() for g in labels])
    blob_rep = np.array([sub[group == g][np.argmax(loops.area[sub[group == g]])] for g in labels])
    if len(labels) < 2:
        return None
    order = np.argsort(-blob_area, kind="stable")
    a, b = int(blob_rep[order[0]]), int(blob_rep[order[1]])
    if blob_area[order[1]] < 0.35 * blob_area[order[0]]:
        return _inner_pair(loops, blob_rep, blob_area, span, center)
    # Anything else in the plane must be much smaller (not a third leg-sized blob).
    if len(order) > 2 and blob_area[order[2]] > 0.6 * blob_area[order[1]]:
        return _inner_pair(loops, blob_rep, blob_area, span, center)
    if center is not None:
        d = 0.5 * (loops.centroid[a] + loops.centroid[b]) - center
        d = d - loops.normal * (d @ loops.normal)
        if np.linalg.norm(d) > LEG_CENTER_TOL * span:
            return None  # e.g. a hand and a lock of hair at the end of a T-pose
    return a, b


def _single_top(loops: Loops, idx: np.ndarray) -> bool:
    if loops.outer is not None:
        idx = idx[loops.outer[idx]]
    if len(idx) == 0:
        return False
    areas = loops.area[idx]
    return bool(areas.max() >= 0.6 * areas.sum())


def detect_up(vertices: np.ndarray, faces: np.ndarray) -> UpChoice | None:
    """Score each signed axis by legs-at-the-bottom and one-head-at-the-top; None if no axis
    shows two legs."""
    v = np.asarray(vertices, dtype=np.float64)
    lo, hi = v.min(axis=0), v.max(axis=0)
    ext = hi - lo
    best: UpChoice | None = None
    scores = {}
    areas = _face_areas(v, faces)
    centroid = (areas[:, None] * v[faces].mean(axis=1)).sum(axis=0) / max(areas.sum(), 1e-300)
    for axis in np.flatnonzero(ext >= 0.7 * ext.max()):
        span = float(ext[axis])
        normal = np.eye(3)[axis]
        fr = np.array(sorted(set(LEG_LEVELS) | set(TOP_LEVELS)))
        offs = np.unique(np.concatenate([lo[axis] + fr * span, hi[axis] - fr * span]))
        loops = join_loops(slice_planes(v, faces, normal, offs), gap_tol=0.02 * span)
        for sign in (1, -1):
            def level_ids(frac_from_bottom):
                off = lo[axis] + frac_from_bottom * span if sign > 0 else hi[axis] - frac_from_bottom * span
                k = int(np.argmin(np.abs(offs - off)))
                return loops.of_plane(k)

            n_leg = sum(leg_pair(loops, level_ids(f), span, centroid) is not None for f in LEG_LEVELS)
            n_top = sum(_single_top(loops, level_ids(1.0 - f)) for f in TOP_LEVELS)
            score = n_leg + 0.25 * n_top + 2.0 * (span / ext.max() - 1.0)
            # Convention tie-break: +Y, then +Z, preferred.
            score += 0.01 * (axis == 1 and sign > 0) + 0.005 * (axis == 2 and sign > 0)
            scores[(int(axis), sign)] = (n_leg, n_top)
            if n_leg >= MIN_LEG_LEVELS and (best is None or score > best.score):
                best = UpChoice(int(axis), sign, float(score), scores)
    if best is not None:
        best = UpChoice(best.axis, best.sign, best.score, scores)
    return best


def provisional_frame(vertices: np.ndarray, faces: np.ndarray, up: np.ndarray) -> BodyFrame:
    """Frame with the given up, an arbitrary horizontal basis, origin on the floor below the
    surface-area centroid, unit = extent along up."""
    up = np.asarray(up, dtype=np.float64)
    up = up / np.linalg.norm(up)
    helper = np.array([0.0, 0.0, 1.0]) if abs(up[2]) < 0.9 else np.array([0.0, -1.0, 0.0])
    helper = helper - up * (helper @ up)
    front = helper / np.linalg.norm(helper)
    left = np.cross(up, front)
    rot = np.stack([left, up, front])
    h = vertices @ up
    height = float(h.max() - h.min())
    areas = _face_areas(vertices, faces)
    centroid = (areas[:, None] * vertices[faces].mean(axis=1)).sum(axis=0) / max(areas.sum(), 1e-300)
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


def rotation_between(prov: BodyFrame, final: BodyFrame) -> np.ndarray:
    """3x3 M with final_working = provisional_working @ M.T (same origin and scale)."""
    return final.rotation @ prov.rotation.T
