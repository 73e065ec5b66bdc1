"""Family 0 (planes across up, 0.5 % of height apart): the legs tracked from the shins to the
crotch and down to the feet, and the central torso/head path from the crotch to the top."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lazyrig.mesh.contours import Loops
from lazyrig.mesh.legs import find_legs, legs_to_crotch
from lazyrig.mesh.refusal import Refusal
from lazyrig.mesh.thresholds import MESH_THRESHOLDS as TOL
from lazyrig.mesh.tubes import level_index, slice_family, track_tube


@dataclass
class Family0:
    """The family-0 cuts and the tubes tracked through them."""

    loops: Loops
    by_level: list
    offsets: np.ndarray
    leg_paths: dict  # side -> list of loop ids from seed level down to the foot (reversed later)
    leg_up: dict  # side -> loop ids from seed level up to below the crotch
    crotch_level: int
    central: list  # loop ids of the central path from the crotch upwards


def analyse_family0(v, f, spacing: float = TOL.family_spacing) -> tuple[Family0, np.ndarray]:
    """Legs (seed, crotch), the central torso/head path; also returns the raw lateral vector
    between the legs (working coordinates, for the facing)."""
    loops, offsets = slice_family(v, f, np.array([0.0, 1.0, 0.0]), 0.0, 1.0, spacing)
    by_level = level_index(loops, len(offsets))
    seed_level, (a, b) = find_legs(loops, by_level, offsets)
    up_a, up_b, crotch = legs_to_crotch(loops, by_level, seed_level, a, b)
    crotch_y = float(offsets[loops.plane[crotch]])
    if crotch_y > TOL.crotch_max_y:
        raise Refusal(f"the legs join at {crotch_y:.2f} of the height: no torso above them")
    down_a = track_tube(loops, by_level, a, -1, jump=TOL.leg_down_jump)
    down_b = track_tube(loops, by_level, b, -1, jump=TOL.leg_down_jump)
    central = track_tube(loops, by_level, crotch, +1, max_gap=TOL.torso_max_gap, prefer_large=True)
    top_y = float(offsets[loops.plane[central[-1]]])
    if top_y - crotch_y < TOL.torso_min_height:
        raise Refusal("nothing above the legs")
    lateral = loops.centroid[a] - loops.centroid[b]
    fam = Family0(loops, by_level, offsets, {0: down_a, 1: down_b}, {0: up_a, 1: up_b}, int(loops.plane[crotch]), central)
    return fam, lateral


def rotate_family0(fam: Family0, m: np.ndarray) -> Family0:
    """The same analysis in a frame turned about up: new = old @ m.T (m fixes +Y)."""
    L = fam.loops
    loops = Loops(**{**L.__dict__, "centroid": L.centroid @ m.T, "seg_p0": L.seg_p0 @ m.T, "seg_p1": L.seg_p1 @ m.T})
    return Family0(loops, fam.by_level, fam.offsets, fam.leg_paths, fam.leg_up, fam.crotch_level, fam.central)


def front_cue(fam: Family0) -> np.ndarray:
    """Horizontal vector from each shin to its foot (toes point forward), summed over legs."""
    L = fam.loops
    cue = np.zeros(3)
    shins = [L.centroid[fam.leg_paths[side][0]] for side in (0, 1)]
    bottom = min(float(L.offset[fam.leg_paths[side][-1]]) for side in (0, 1))
    low = np.flatnonzero(L.outer & (L.offset <= bottom + TOL.foot_floor_band))
    for side in (0, 1):
        shin, other = shins[side], shins[1 - side]
        # Everything near the floor closest to this leg (shoe, boot sole, toes).
        dh = np.linalg.norm((L.centroid[low] - shin)[:, [0, 2]], axis=1)
        do = np.linalg.norm((L.centroid[low] - other)[:, [0, 2]], axis=1)
        mine = low[(dh < do) & (dh < TOL.foot_reach)]
        if mine.size == 0:
            continue
        foot = np.average(L.centroid[mine], axis=0, weights=L.perimeter[mine])
        cue += foot - shin
    cue[1] = 0.0
    return cue


def mass_cue(fam: Family0, wv: np.ndarray) -> np.ndarray:
    """Fallback facing: the body's forward mass (chest, belly, feet) relative to the legs."""
    legs_mid = 0.5 * (fam.loops.centroid[fam.leg_paths[0][0]] + fam.loops.centroid[fam.leg_paths[1][0]])
    cue = wv.mean(axis=0) - legs_mid
    cue[1] = 0.0
    return cue


def trunk_centres(fam: Family0, half_width: float) -> np.ndarray:
    """Centres of the torso path's loops, an arm merged into a loop left out: a loop centred
    over `trunk_off_centre` off the body's mid-plane (one arm level or raised, cut along its
    length with the shoulder) is centred on its part within `half_width` of the mid-plane."""
    L = fam.loops
    ids = np.asarray(fam.central, dtype=np.int64)
    centres = L.centroid[ids].copy()
    mid_x = float(np.median(centres[:, 0]))
    for i in np.flatnonzero(np.abs(centres[:, 0] - mid_x) > TOL.trunk_off_centre):
        lo, hi = L.seg_ptr[ids[i]], L.seg_ptr[ids[i] + 1]
        mids = 0.5 * (L.seg_p0[lo:hi] + L.seg_p1[lo:hi])
        length = np.linalg.norm(L.seg_p1[lo:hi] - L.seg_p0[lo:hi], axis=1)
        keep = np.abs(mids[:, 0] - mid_x) <= half_width
        if length[keep].sum() > 0:
            centres[i] = np.average(mids[keep], axis=0, weights=length[keep])
    return centres


def central_point_at(fam: Family0, y: float, centres: np.ndarray | None = None) -> np.ndarray:
    """The torso path's centre at height y (interpolated between its loops' `centres`, by
    default their centroids)."""
    L = fam.loops
    ys = L.offset[fam.central]
    cs = L.centroid[fam.central] if centres is None else centres
    x = np.interp(y, ys, cs[:, 0])
    z = np.interp(y, ys, cs[:, 2])
    return np.array([x, y, z])
