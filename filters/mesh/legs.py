"""The two legs: found in one cross-section (a pair of similar, separate blobs under the body),
seeded in family 0 near 15 % of height and tracked up until they merge (the crotch)."""
from __future__ import annotations

import numpy as np

from lazyrig.mesh.contours import Loops
from lazyrig.mesh.inloop import loops_holding
from lazyrig.mesh.refusal import Refusal
from lazyrig.mesh.thresholds import MESH_THRESHOLDS as TOL
from lazyrig.mesh.tubes import follow, tube_reach


def _in_plane(loops: Loops, d: np.ndarray) -> np.ndarray:
    """The part of vectors d lying in the loops' plane."""
    return d - np.outer(d @ loops.normal, loops.normal) if d.ndim == 2 else d - loops.normal * (d @ loops.normal)


def _inner_pair(loops: Loops, rep: np.ndarray, area: np.ndarray, span: float, center: np.ndarray | None) -> tuple[int, int] | None:
    """Legs among more blobs (hands hanging beside the thighs, separate rigid shells): the pair
    of similar blobs (leg_area_ratio) nearest the body's axis whose midpoint lies under the
    centroid, with every other blob as large lying farther out than they do. None otherwise."""
    if center is None or len(rep) < 3:
        return None
    cent = loops.centroid[rep]
    off = np.linalg.norm(_in_plane(loops, cent - center), axis=1)
    best = None
    for i in range(len(rep)):
        for j in range(i + 1, len(rep)):
            if min(area[i], area[j]) < TOL.leg_area_ratio * max(area[i], area[j]):
                continue
            mid = np.linalg.norm(_in_plane(loops, 0.5 * (cent[i] + cent[j]) - center))
            if mid > TOL.leg_center_tol * span:
                continue
            reach = max(off[i], off[j])
            if best is None or reach < best[0]:
                best = (reach, i, j)
    if best is None:
        return None
    reach, i, j = best
    others = np.setdiff1d(np.arange(len(rep)), [i, j])
    big = others[area[others] > TOL.third_blob_ratio * min(area[i], area[j])]
    if np.any(off[big] <= TOL.leg_outer_margin * reach):
        return None  # a third leg-sized blob between or beside the legs
    return int(rep[i]), int(rep[j])


def _blobs(loops: Loops, sub: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Overlapping shells (a leg, its boot, a sock) form one blob: group loops whose centres
    are closer than blob_overlap of their summed radii (rotation invariant, unlike bounding
    boxes). Returns each blob's area and its largest loop."""
    cent = loops.centroid[sub]
    rad = loops.radius[sub]
    group = np.arange(len(sub))
    for i in range(len(sub)):
        for j in range(i + 1, len(sub)):
            if np.linalg.norm(cent[i] - cent[j]) < TOL.blob_overlap * (rad[i] + rad[j]):
                group[group == group[j]] = group[i]
    labels = np.unique(group)
    blob_area = np.array([loops.area[sub[group == g]].sum() for g in labels])
    blob_rep = np.array([sub[group == g][np.argmax(loops.area[sub[group == g]])] for g in labels])
    return blob_area, blob_rep


def leg_pair(loops: Loops, idx: np.ndarray, span: float, center: np.ndarray | None = None) -> tuple[int, int] | None:
    """The two legs in one cross-section: the two largest substantial blobs, of similar size,
    nothing else as large, and (if `center` is given) their midpoint within leg_center_tol of
    the body's centroid projected into the plane. Returns their loop ids or None."""
    if loops.outer is not None:
        idx = idx[loops.outer[idx]]
    if len(idx) < 2:
        return None
    sub = idx[loops.radius[idx] >= TOL.leg_min_radius * span]
    if len(sub) < 2:
        return None
    blob_area, blob_rep = _blobs(loops, sub)
    if len(blob_area) < 2:
        return None
    order = np.argsort(-blob_area, kind="stable")
    a, b = int(blob_rep[order[0]]), int(blob_rep[order[1]])
    if blob_area[order[1]] < TOL.leg_area_ratio * blob_area[order[0]]:
        return _inner_pair(loops, blob_rep, blob_area, span, center)
    # Anything else in the plane must be much smaller (not a third leg-sized blob).
    if len(order) > 2 and blob_area[order[2]] > TOL.third_blob_ratio * blob_area[order[1]]:
        return _inner_pair(loops, blob_rep, blob_area, span, center)
    if center is not None:
        d = 0.5 * (loops.centroid[a] + loops.centroid[b]) - center
        d = d - loops.normal * (d @ loops.normal)
        if np.linalg.norm(d) > TOL.leg_center_tol * span:
            return None  # e.g. a hand and a lock of hair at the end of a T-pose
    return a, b


def find_legs(loops: Loops, by_level: list, offsets: np.ndarray):
    """Seed the two legs: a level near 15 % of height with a clean leg pair."""
    # The level nearest leg_seed_y with a pair (the lower level on a tie): levels tried nearest
    # first, so the first pair found is that one.
    levels = [k for k, y in enumerate(offsets) if TOL.leg_seed_min_y <= y <= TOL.leg_seed_max_y]
    for k in sorted(levels, key=lambda k: abs(offsets[k] - TOL.leg_seed_y)):
        pair = leg_pair(loops, by_level[k], 1.0, np.array([0.0, offsets[k], 0.0]))  # origin: below the centroid
        if pair is not None:
            return k, pair
    raise Refusal("found no two separate legs at the bottom")


def _joined_loop(loops: Loops, a: int, b: int, ids: np.ndarray) -> int | None:
    """The loop among `ids` (the level's loops, or the one leg's next loop) that holds both legs'
    last centres when a leg cannot be followed into it: thin legs entering a wide pelvis from
    below (a robot's rods), whose centroid lies too far from a leg for a tube's next loop."""
    held = loops_holding(loops, loops_holding(loops, ids, loops.centroid[a]), loops.centroid[b])
    return int(held[0]) if held else None


def legs_to_crotch(loops: Loops, by_level: list, seed_level: int, a: int, b: int) -> tuple[list, list, int]:
    """Up from the seed until both legs reach the same loop: (left path, right path, crotch loop)."""
    up_a = [a]
    up_b = [b]
    gaps = 0
    for k in range(seed_level + 1, len(by_level)):
        ids = by_level[k]
        na = follow(loops, up_a[-1], ids, tube_reach(loops, up_a[-1]))
        nb = follow(loops, up_b[-1], ids, tube_reach(loops, up_b[-1]))
        if na is None or nb is None:
            joined = _joined_loop(loops, up_a[-1], up_b[-1], ids if na is None and nb is None else [na if nb is None else nb])
            if joined is not None:
                return up_a, up_b, joined
            gaps += 1  # a gap between separately modelled parts, or a hole
            if gaps > TOL.leg_max_gaps:
                raise Refusal("a leg ends before the legs join into a body")
            continue
        gaps = 0
        if na == nb:
            return up_a, up_b, na
        up_a.append(na)
        up_b.append(nb)
    raise Refusal("the two legs never join into one body")
