"""From cross-sections to a labelled candidate skeleton (working frame: Y up, +Z front, +X left,
unit = body height, floor at y = 0).

Steps (beyond the seed where it measurably helps, see the module notes in mesh_pipeline):
1. Family 0 (planes across up, 0.5 % of height apart): the two legs are tracked up from the
   shins until they merge (the crotch); the torso/head ("central") loop is tracked from the
   crotch to the top, preferring the loop that contains the previous centre.
2. Arms, coarse: either as tubes of family-0 loops beside the torso (V and A poses) or, with
   family 1 (planes across the left-right axis), as the tube followed inwards from each
   lateral extreme (T and A poses). The family whose tubes are longer relative to their radius
   wins (a limb cut across is long and thin; a limb cut along its length is short and fat).
3. Limb re-cuts: every arm and leg is marched with planes perpendicular to its current axis,
   one plane every 1 % of height, each plane's loop nearest the prediction giving one
   candidate (centre + radius); the axis follows the candidates (bends at elbows and knees).
   Marching towards the body stops where the loop suddenly widens (armpit, crotch); marching
   away stops past the fingertips, or at the foot for a leg (the sole widens the section).
   An arm hanging against the body is fused with it above its free part: there the arm is
   followed as the outer lobe of the one (torso + arm) section, by a circle of the arm's
   radius fitted to that outline (`lobe_march`).
4. Joints the sections cannot isolate are continued along the limb axis: the hip (thigh axis
   up to the root's height) and the shoulder (upper-arm axis into the shoulder cap, one arm
   radius short of where the axis leaves the surface); the feet are cut front-to-back.
5. Chains: root on the spine at the height of the surface centroid (the seed's "end nearest
   the vertex centroid"), clamped to 2-6 % of height above the crotch; neck junction on the
   spine at the mean height of the two shoulders ("neck where the arms join"); spine
   root->neck, head neck->top, each arm neck->shoulder->...->hand tip, each leg
   root->hip->...->ankle->toe. Gaps longer than 1.5 % of height are filled with synthetic
   candidates so every chain is sampled about every 1 %.
6. Plausibility (`check_plausible`): a result that is not a standing T/A/V humanoid (hands
   on the floor, feet off it, unequal sides, arms fused with the torso) is refused with the
   reason rather than returned.

Where this departs from the seed: the seed fits k-lines to all candidates and joins them;
here the chains come from tracking the sections (legs, torso, arms) and re-cutting each limb
perpendicular to its own axis, which gives one centre per 1 % of height with a meaningful
radius; k-lines (lazyrig.mesh.klines) are then fitted per chain and stored as the bones
(`CandidateSkeleton.lines`).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from lazyrig.mesh.contours import Loops, join_loops, point_in_loop
from lazyrig.errors import RefusedError
from lazyrig.mesh.slicing import slice_planes

K0_SPACING = 0.005  # family 0 / 1 plane spacing (fraction of height)
LIMB_STEP = 0.01  # limb re-cut spacing
GAP_TOL = 0.03  # bridge loose ends closer than this (holes)
F1_TORSO_RADIUS = 0.09  # a lengthwise cut through the torso is wider than any arm section
ARM_TOP_MAX = 0.85  # a family-0 arm tube (V/A pose) stays below this height
SHOULDER_MIN_OFFSET = 0.07
SHOULDER_MAX_EXTENSION = 2.0  # arm radii from the highest arm section to the shoulder point
ROOT_MAX_ABOVE_CROTCH = 0.06  # the pelvis root sits at most this far above the crotch
# Plausibility (fractions of height / degrees), see check_plausible.
HAND_MIN_HEIGHT = 0.05  # an arm ending this close to the floor stands on it (a front leg); hands hang higher, even below the knees
FOOT_MAX_HEIGHT = 0.25  # the sections may stop at a boot top
LIMB_RATIO_MIN = 0.6
ARM_LEG_RATIO_MIN = 0.4  # sectioned arm length / sectioned leg length (humans ~0.7-1.2)
SHOULDER_DY_MAX = 0.1
ARM_ANGLE_DIFF_MAX = 35.0  # an arm's sections stay at least this far from the midline


class Refusal(Exception):
    """Internal: the mesh is not a standing humanoid; carries the reason."""


# --------------------------------------------------------------------------- contour store
@dataclass
class ContourStore:
    """Accumulates every contour used (families 0, 1, limb re-cuts) for PreparedMesh.contours."""

    centroids: list = field(default_factory=list)
    normals: list = field(default_factory=list)
    radius: list = field(default_factory=list)
    perimeter: list = field(default_factory=list)
    area: list = field(default_factory=list)
    closed: list = field(default_factory=list)
    family: list = field(default_factory=list)
    faces: list = field(default_factory=list)
    offset: list = field(default_factory=list)
    count: int = 0

    def add_loops(self, loops: Loops, family: int, ids: np.ndarray | None = None) -> np.ndarray:
        ids = np.arange(loops.n) if ids is None else np.asarray(ids, dtype=np.int64)
        base = self.count
        for c in ids:
            self.centroids.append(loops.centroid[c])
            self.normals.append(loops.normal)
            self.radius.append(loops.radius[c])
            self.perimeter.append(loops.perimeter[c])
            self.area.append(loops.area[c])
            self.closed.append(bool(loops.closed[c]))
            self.family.append(family)
            self.faces.append(loops.face_ids[loops.face_ptr[c] : loops.face_ptr[c + 1]])
            self.offset.append(loops.offset[c])
        self.count += len(ids)
        return np.arange(base, self.count)


# --------------------------------------------------------------------------- geometry helpers
loop_contains = point_in_loop


TORSO_FOLLOW_WINDOW = 3  # torso loops whose median centre leads the path up (one off-centre merged loop is outvoted)

def _level_index(loops: Loops, n_planes: int) -> list[np.ndarray]:
    """Outer loops of each plane (nested shells dropped)."""
    starts = np.searchsorted(loops.plane, np.arange(n_planes + 1))
    return [np.arange(starts[k], starts[k + 1])[loops.outer[starts[k] : starts[k + 1]]] for k in range(n_planes)]


def _follow(loops: Loops, by_level: list[np.ndarray], prev: int, ids: np.ndarray, reach: float,
            prefer_large: bool = False, centre: np.ndarray | None = None) -> int | None:
    """Next loop of a tube: the loop containing the previous centre (nearest centre first, and
    not farther than 3 x reach: a sprawling loop that happens to enclose it is not the tube),
    else the nearest centre within `reach`. `centre` replaces the previous loop's centroid."""
    if len(ids) == 0:
        return None
    p = loops.centroid[prev] if centre is None else centre
    inside = [c for c in ids if loop_contains(loops, c, p)]
    if inside:
        best = min(inside, key=lambda c: float(np.linalg.norm(loops.centroid[c] - p)))
        if np.linalg.norm(loops.centroid[best] - p) <= 3.0 * reach:
            return int(best)
    d = np.linalg.norm(loops.centroid[ids] - p, axis=1)
    if prefer_large:  # the torso: relative distance, so a small part nearby does not win
        rel = np.where(d <= reach, d / (loops.radius[ids] + loops.radius[prev] + 1e-9), np.inf)
        i = int(np.argmin(rel))
        return int(ids[i]) if np.isfinite(rel[i]) else None
    i = int(np.argmin(d))
    return int(ids[i]) if d[i] <= reach else None


# --------------------------------------------------------------------------- family 0: legs, torso
@dataclass
class Family0:
    loops: Loops
    by_level: list
    offsets: np.ndarray
    leg_paths: dict  # side -> list of loop ids from seed level down to the foot (reversed later)
    leg_up: dict  # side -> loop ids from seed level up to below the crotch
    crotch_level: int
    central: list  # loop ids of the central path from the crotch upwards
    seed_level: int


def slice_family(v, f, normal, lo, hi, spacing) -> tuple[Loops, np.ndarray]:
    offsets = np.arange(lo + spacing / 2, hi, spacing)
    return join_loops(slice_planes(v, f, normal, offsets), gap_tol=GAP_TOL), offsets


def find_legs(loops: Loops, by_level: list, offsets: np.ndarray):
    """Seed the two legs: a level near 15 % of height with a clean leg pair."""
    from lazyrig.mesh.frame import leg_pair

    best = None
    for k, y in enumerate(offsets):
        if not 0.06 <= y <= 0.45:
            continue
        pair = leg_pair(loops, by_level[k], 1.0, np.array([0.0, y, 0.0]))  # origin: below the centroid
        if pair is not None and (best is None or abs(y - 0.15) < abs(offsets[best[0]] - 0.15)):
            best = (k, pair)
    if best is None:
        raise Refusal("found no two separate legs at the bottom")
    return best


def track_tube(loops: Loops, by_level: list, start: int, step: int, max_gap: int = 2, jump: float | None = None,
               prefer_large: bool = False):
    """Follow a tube level by level from loop `start` in direction step (+1 up, -1 down)."""
    path = [start]
    k = int(loops.plane[start])
    gaps = 0
    while True:
        k += step
        if k < 0 or k >= len(by_level):
            break
        # The torso: follow from the median of the last three centres, so one section where the
        # neck merges with a shoulder (a coarse mesh cut right at the shoulder tops) does not
        # lead the path off into that shoulder instead of the neck.
        centre = np.median(loops.centroid[path[-TORSO_FOLLOW_WINDOW:]], axis=0) if prefer_large else None
        nxt = _follow(loops, by_level, path[-1], by_level[k], max(2.0 * loops.radius[path[-1]], 0.02), prefer_large, centre)
        if nxt is None:
            gaps += 1
            if gaps > max_gap:
                break
            continue
        if jump is not None and len(path) >= 3:
            ref = np.median(loops.area[path[-5:]])
            if loops.area[nxt] > jump * max(ref, 1e-12):
                break
        gaps = 0
        path.append(nxt)
    return path


def analyse_family0(v, f, spacing: float = K0_SPACING) -> tuple[Family0, np.ndarray]:
    """Legs (seed, crotch), the central torso/head path; also returns the raw lateral vector
    between the legs (working coordinates, for the facing)."""
    loops, offsets = slice_family(v, f, np.array([0.0, 1.0, 0.0]), 0.0, 1.0, spacing)
    by_level = _level_index(loops, len(offsets))
    seed_level, (a, b) = find_legs(loops, by_level, offsets)
    # Up from the seed until both legs reach the same loop (crotch).
    up_a = [a]
    up_b = [b]
    crotch = None
    gaps = 0
    for k in range(seed_level + 1, len(offsets)):
        ids = by_level[k]
        na = _follow(loops, by_level, up_a[-1], ids, max(2.0 * loops.radius[up_a[-1]], 0.02))
        nb = _follow(loops, by_level, up_b[-1], ids, max(2.0 * loops.radius[up_b[-1]], 0.02))
        if na is None or nb is None:
            gaps += 1  # a gap between separately modelled parts, or a hole
            if gaps > 6:
                raise Refusal("a leg ends before the legs join into a body")
            continue
        gaps = 0
        if na == nb:
            crotch = na
            break
        up_a.append(na)
        up_b.append(nb)
    if crotch is None:
        raise Refusal("the two legs never join into one body")
    crotch_y = float(offsets[loops.plane[crotch]])
    if crotch_y > 0.75:
        raise Refusal(f"the legs join at {crotch_y:.2f} of the height: no torso above them")
    down_a = track_tube(loops, by_level, a, -1, jump=3.0)
    down_b = track_tube(loops, by_level, b, -1, jump=3.0)
    central = track_tube(loops, by_level, crotch, +1, max_gap=4, prefer_large=True)
    top_y = float(offsets[loops.plane[central[-1]]])
    if top_y - crotch_y < 0.15:
        raise Refusal("nothing above the legs")
    lateral = loops.centroid[a] - loops.centroid[b]
    fam = Family0(loops, by_level, offsets, {0: down_a, 1: down_b}, {0: up_a, 1: up_b}, int(loops.plane[crotch]), central, seed_level)
    return fam, lateral


def rotate_family0(fam: Family0, m: np.ndarray) -> Family0:
    """The same analysis in a frame turned about up: new = old @ m.T (m fixes +Y)."""
    L = fam.loops
    loops = Loops(**{**L.__dict__, "centroid": L.centroid @ m.T, "seg_p0": L.seg_p0 @ m.T, "seg_p1": L.seg_p1 @ m.T})
    return Family0(loops, fam.by_level, fam.offsets, fam.leg_paths, fam.leg_up, fam.crotch_level, fam.central, fam.seed_level)


def front_cue(fam: Family0) -> np.ndarray:
    """Horizontal vector from each shin to its foot (toes point forward), summed over legs."""
    L = fam.loops
    cue = np.zeros(3)
    shins = [L.centroid[fam.leg_paths[side][0]] for side in (0, 1)]
    bottom = min(float(L.offset[fam.leg_paths[side][-1]]) for side in (0, 1))
    low = np.flatnonzero(L.outer & (L.offset <= bottom + 0.03))
    for side in (0, 1):
        shin, other = shins[side], shins[1 - side]
        # Everything near the floor closest to this leg (shoe, boot sole, toes).
        dh = np.linalg.norm((L.centroid[low] - shin)[:, [0, 2]], axis=1)
        do = np.linalg.norm((L.centroid[low] - other)[:, [0, 2]], axis=1)
        mine = low[(dh < do) & (dh < 0.2)]
        if mine.size == 0:
            continue
        foot = np.average(L.centroid[mine], axis=0, weights=L.perimeter[mine])
        cue += foot - shin
    cue[1] = 0.0
    return cue


# --------------------------------------------------------------------------- limb re-cuts
@dataclass
class Mesh:
    v: np.ndarray
    f: np.ndarray
    tree: cKDTree  # face centres
    face_reach: float
    vtree: cKDTree  # vertices

    @classmethod
    def build(cls, v, f):
        cent = v[f].mean(axis=1)
        reach = float(np.linalg.norm(v[f] - cent[:, None], axis=2).max()) if len(f) else 0.0
        return cls(v, f, cKDTree(cent), reach, cKDTree(v))


def cut_at(mesh: Mesh, point: np.ndarray, normal: np.ndarray, ball: float) -> Loops:
    """Loops of the plane through `point` with `normal`, using only faces within `ball`."""
    ids = np.asarray(mesh.tree.query_ball_point(point, ball + mesh.face_reach), dtype=np.int64)
    if ids.size == 0:
        return join_loops(slice_planes(mesh.v, mesh.f, normal, [float(point @ normal)], face_subset=ids))
    return join_loops(slice_planes(mesh.v, mesh.f, normal, [float(point @ normal)], face_subset=ids), gap_tol=GAP_TOL * 0.5)


@dataclass
class LimbCut:
    centroid: np.ndarray
    radius: float
    contour: int  # id in the store


def march(mesh: Mesh, store: ContourStore, start: np.ndarray, direction: np.ndarray, r0: float, *,
          max_steps: int, jump: float, combine: bool = False, min_steps_before_jump: int = 3,
          shrink: float | None = None, midline: tuple[float, float] | None = None,
          min_rise: float | None = None) -> list[LimbCut]:
    """March along a limb with perpendicular planes from `start` along `direction`."""
    d = direction / np.linalg.norm(direction)
    p = start.copy()
    cuts: list[LimbCut] = []
    history = [start.copy()]
    radii = [r0]
    misses = 0
    for _ in range(max_steps):
        pred = p + LIMB_STEP * (1 + misses) * d
        r_ref = float(np.median(radii[-5:]))
        ball = float(np.clip(2.2 * r_ref, 0.04, 0.2))
        loops = cut_at(mesh, pred, d, ball)
        dist = np.linalg.norm(loops.centroid - pred, axis=1) if loops.n else np.zeros(0)
        if loops.n:
            dist[~loops.outer] = np.inf  # a shell inside another section is part of it
        reach = max(1.5 * r_ref, 0.02)
        if loops.n == 0 or dist.min() > reach:
            misses += 1  # a gap between separately modelled parts: look a little further
            if misses > 3:
                break
            continue
        misses = 0
        i = int(np.argmin(dist))
        chosen = [i]
        if combine:  # fingers/toes: merge nearby small loops into one section
            chosen = [j for j in range(loops.n) if dist[j] <= reach and loops.radius[j] <= 2 * r_ref]
            if not chosen:
                chosen = [i]
        elif dist[i] > max(0.75 * r_ref, 0.012):
            break  # the section jumped sideways: this limb merged into something else
        w = loops.perimeter[chosen]
        c = np.average(loops.centroid[chosen], axis=0, weights=w) if w.sum() > 0 else loops.centroid[i]
        r = float(np.average(loops.radius[chosen], weights=w)) if w.sum() > 0 else float(loops.radius[i])
        if len(chosen) > 1:
            # Spread of several loops counts into the section's radius.
            r = float(np.average(np.linalg.norm(loops.centroid[chosen] - c, axis=1) + loops.radius[chosen], weights=w))
        if len(cuts) >= min_steps_before_jump and r > jump * r_ref:
            break
        if shrink is not None and len(cuts) >= min_steps_before_jump and r < shrink * r_ref:
            break  # dived into an inner part of a separately modelled body
        if midline is not None and abs(c[0] - midline[0]) < midline[1]:
            break  # reached the body's middle
        if min_rise is not None and (c - p)[1] < min_rise * np.linalg.norm(c - p):
            break  # towards the shoulder an arm never goes down; towards the hip a leg goes up
        ids = store.add_loops(loops, 2, [i])
        cuts.append(LimbCut(c, r, int(ids[0])))
        radii.append(r)
        history.append(c)
        if len(history) >= 4:
            nd = history[-1] - history[-4]
            if np.linalg.norm(nd) > 1e-9:
                nd = nd / np.linalg.norm(nd)
                if nd @ d > 0.5:
                    d = 0.6 * d + 0.4 * nd
                    d /= np.linalg.norm(d)
        p = c
    return cuts


JOINT_REACH = 0.06  # body heights beyond a limb's last section searched for its next rigid part
JOINT_CONE_COS = 0.3  # ... within this cone (cosine) around the limb's direction: a joint turns less than ~70 degrees
JOINT_MAX_PARTS = 2  # forearm and hand: at most this many further parts are followed


def continue_across_joint(mesh: Mesh, store: ContourStore, cuts: list, spine_x: float) -> list:
    """Extend a limb's distal re-cuts into the next part when they stop at a turn: the surface
    within JOINT_REACH ahead of the last section (a cone around the limb's direction, away from
    the midline) gives the new direction; re-cut from there (fingers' loops combined)."""
    for _ in range(JOINT_MAX_PARTS):
        if len(cuts) < 4:
            return cuts
        pts = np.array([c.centroid for c in cuts[-4:]])
        d = pts[-1] - pts[0]
        if np.linalg.norm(d) < 1e-9:
            return cuts
        d /= np.linalg.norm(d)
        last = pts[-1]
        near = np.asarray(mesh.vtree.query_ball_point(last, JOINT_REACH), dtype=np.int64)
        if near.size < 8:
            return cuts
        rel = mesh.v[near] - last
        dist = np.linalg.norm(rel, axis=1)
        side = np.sign(last[0] - spine_x) or 1.0
        keep = (dist > 0.5 * JOINT_REACH) & (rel @ d > JOINT_CONE_COS * dist) & (side * (mesh.v[near, 0] - spine_x) > 0)
        if keep.sum() < 8:
            return cuts
        nd = rel[keep].mean(axis=0)
        nd /= np.linalg.norm(nd)
        r = float(np.median([c.radius for c in cuts[-4:]]))
        more = march(mesh, store, last, nd, r, max_steps=80, jump=2.0, combine=True)
        if len(more) < 3:
            return cuts
        cuts = cuts + more
    return cuts


def _pca_dir(points: np.ndarray) -> np.ndarray:
    c = points.mean(axis=0)
    _, _, vt = np.linalg.svd(points - c, full_matrices=False)
    return vt[0]


def march_limb(mesh: Mesh, store: ContourStore, seed: np.ndarray, direction: np.ndarray, proximal_hint: np.ndarray,
               *, distal_jump: float, combine_distal: bool,
               midline: tuple[float, float] | None = None, is_arm: bool = False) -> tuple[list[LimbCut], np.ndarray]:
    """Re-cut a limb both ways from `seed`. Returns cuts ordered proximal -> distal and the
    unit proximal direction at the proximal end."""
    d = direction / np.linalg.norm(direction)
    if (proximal_hint - seed) @ d < 0:
        d = -d  # d points proximally
    first = cut_at(mesh, seed, d, 0.15)
    if first.n == 0:
        raise Refusal("a limb seed lies outside the mesh")
    i = int(np.argmin(np.where(first.outer, np.linalg.norm(first.centroid - seed, axis=1), np.inf)))
    c0 = first.centroid[i]
    r0 = float(first.radius[i])
    cid = int(store.add_loops(first, 2, [i])[0])
    # Standing T/A/V poses: an arm rises (or stays level) towards the shoulder, a leg rises
    # steeply (within 60 degrees of vertical) towards the hip.
    prox = march(mesh, store, c0, d, r0, max_steps=60, jump=1.45, shrink=0.5, midline=midline,
                 min_rise=-0.4 if is_arm else 0.5)
    dist = march(mesh, store, c0, -d, r0, max_steps=80, jump=distal_jump, combine=combine_distal)
    cuts = prox[::-1] + [LimbCut(c0, r0, cid)] + dist
    pts = np.array([c.centroid for c in cuts])
    head = pts[: max(4, min(10, len(pts) // 3))]
    pd = _pca_dir(head) if len(head) >= 3 else d
    if pd @ d < 0:
        pd = -pd
    return cuts, pd


# --------------------------------------------------------------------------- arms, coarse
@dataclass
class ArmTube:
    points: np.ndarray  # coarse centres (n, 3)
    radius: float
    quality: float
    family: int


MIN_LIMB_RADIUS = 0.01  # a finger or a strand of hair is thinner than any arm


def _tube_quality(points: np.ndarray, radii: np.ndarray) -> float:
    """Length over radius of a tube (long and thin = a limb cut across); 0 for finger-thin tubes."""
    if len(points) < 3:
        return 0.0
    r = float(np.median(radii))
    if r < MIN_LIMB_RADIUS:
        return 0.0
    span = float(np.linalg.norm(points[-1] - points[0]))  # end to end: zigzags do not count
    return span / r


def arms_family0(fam: Family0) -> dict:
    """Tubes of family-0 loops beside the torso (V and A poses), per side (+1 left, -1 right)."""
    L = fam.loops
    used = set(fam.central) | {c for p in fam.leg_paths.values() for c in p} | {c for p in fam.leg_up.values() for c in p}
    central_at = {int(L.plane[c]): c for c in fam.central}
    crotch_y = fam.offsets[fam.crotch_level]
    tubes: dict[int, list] = {1: [], -1: []}
    active: dict[int, list] = {1: [], -1: []}
    for k in range(len(fam.by_level)):
        y = fam.offsets[k]
        if y < crotch_y - 0.3:
            continue
        cen = central_at.get(k)
        for c in fam.by_level[k]:
            if c in used or L.radius[c] < 0.004:
                continue
            if cen is not None:
                if loop_contains(L, cen, L.centroid[c]):
                    continue
                dx = L.centroid[c][0] - L.centroid[cen][0]
                if abs(dx) < 0.8 * L.radius[cen]:
                    continue  # in front of or behind the torso, not beside it
                side = 1 if dx > 0 else -1
            else:
                legs_here = [q for q in fam.by_level[k] if q in used]
                if any(loop_contains(L, q, L.centroid[c]) for q in legs_here):
                    continue
                # Beside the legs, not between them: outside the outermost leg on its side.
                xs = L.centroid[c][0]
                side = 1 if xs > 0 else -1
                if any(side * xs < side * L.centroid[q][0] + L.radius[q] for q in legs_here):
                    continue
            best, bd = None, None
            for t in active[side]:
                last = t[-1]
                if k - L.plane[last] > 3:
                    continue
                dd = np.linalg.norm(L.centroid[c] - L.centroid[last])
                if dd <= 2.5 * max(L.radius[c], L.radius[last]) and (bd is None or dd < bd):
                    best, bd = t, dd
            if best is None:
                t = [c]
                active[side].append(t)
                tubes[side].append(t)
            elif L.plane[best[-1]] == k:
                continue
            else:
                best.append(c)
    out = {}
    pools = {}
    for side in (1, -1):
        # Hanging arms end below the head: tubes reaching the top of the figure are hair,
        # ears or head parts.
        cands = [t for t in tubes[side] if len(t) >= 3 and L.centroid[t][:, 1].max() < ARM_TOP_MAX]
        if not cands:
            continue
        pts = [L.centroid[t] for t in cands]
        q = [_tube_quality(p, L.radius[t]) for p, t in zip(pts, cands)]
        # Prefer the longest tube; hair hangs higher than hands, so break near-ties downwards.
        score = [qq - 2.0 * p[:, 1].min() for qq, p in zip(q, pts)]
        pools[side] = (cands, pts, q, score)
        i = int(np.argmax(score))
        out[side] = ArmTube(pts[i], float(np.median(L.radius[cands[i]])), q[i], 0)
    if len(pools) == 2:
        pair = _mirror_pair(pools[1][1], pools[-1][1], float(np.median(L.centroid[fam.central][:, 0])), pools[1][3], pools[-1][3])
        if pair is not None:  # a mirror-symmetric body: its arms are mirror images of each other
            for side, i in zip((1, -1), pair):
                cands, pts, q, _ = pools[side]
                out[side] = ArmTube(pts[i], float(np.median(L.radius[cands[i]])), q[i], 0)
    return out


ARM_MIRROR_TOL = 0.03  # body heights: a tube and the other side's mirrored tube this close are a pair


def _mirror_pair(left: list, right: list, mid_x: float, s_left: list, s_right: list) -> tuple[int, int] | None:
    """Best-scoring (left, right) tube pair that mirror each other across x = mid_x (mean
    distance of each tube's mirrored points to the other tube within ARM_MIRROR_TOL), or None."""
    from scipy.spatial import cKDTree

    best = None
    for i, a in enumerate(left):
        tree = cKDTree(a)
        for j, b in enumerate(right):
            m = b * np.array([-1.0, 1.0, 1.0]) + np.array([2.0 * mid_x, 0.0, 0.0])
            d1 = float(tree.query(m)[0].mean())
            d2 = float(cKDTree(m).query(a)[0].mean())
            if max(d1, d2) <= ARM_MIRROR_TOL and (best is None or s_left[i] + s_right[j] > best[0]):
                best = (s_left[i] + s_right[j], i, j)
    return None if best is None else (best[1], best[2])


def arms_family1(v, f, fam: Family0, store: ContourStore | None = None) -> dict:
    """Per side, the tube followed inwards from the lateral extreme with planes across X."""
    x = v[:, 0]
    crotch_y = fam.offsets[fam.crotch_level]
    loops, offsets = slice_family(v, f, np.array([1.0, 0.0, 0.0]), float(x.min()), float(x.max()), K0_SPACING)
    by_level = _level_index(loops, len(offsets))
    out = {}
    for side in (1, -1):
        order = range(len(offsets) - 1, -1, -1) if side > 0 else range(len(offsets))
        path: list[int] = []
        misses = 0
        for k in order:
            ids = [c for c in by_level[k] if loops.centroid[c][1] > crotch_y + 0.02]
            if not path:
                if ids:
                    path.append(int(max(ids, key=lambda c: loops.area[c])))
                continue
            if side * offsets[k] < 0:
                break
            nxt = _follow(loops, by_level, path[-1], np.array(ids, dtype=np.int64), max(2.5 * loops.radius[path[-1]], 0.03))
            if nxt is None:
                misses += 1  # a gap between separately modelled parts
                if misses > 4:
                    break
                continue
            misses = 0
            # Fingers widen into the palm; only a much wider section (the torso) ends the arm.
            if len(path) >= 6 and loops.radius[nxt] > max(2.0 * np.median(loops.radius[path[-6:]]), F1_TORSO_RADIUS):
                break
            path.append(nxt)
        if len(path) >= 3:
            pts = loops.centroid[path]
            out[side] = ArmTube(pts, float(np.median(loops.radius[path])), _tube_quality(pts, loops.radius[path]), 1)
    return out, loops


# --------------------------------------------------------------------------- assembly
@dataclass
class ChainBuild:
    role: str
    side: int
    points: list  # list of (position, radius, contour_id)


def central_point_at(fam: Family0, y: float) -> np.ndarray:
    L = fam.loops
    ys = L.offset[fam.central]
    cs = L.centroid[fam.central]
    x = np.interp(y, ys, cs[:, 0])
    z = np.interp(y, ys, cs[:, 2])
    return np.array([x, y, z])


def shoulder_point(mesh: Mesh, top: np.ndarray, d: np.ndarray, r: float, spine_x: float) -> np.ndarray:
    """Continue the upper-arm axis from its highest section into the shoulder: stop one arm
    radius before the axis first leaves the surface (or at the midline)."""
    reach = 0.25
    if abs(d[0]) > 1e-6:
        t_mid = (spine_x - top[0]) / d[0]
        if t_mid > 0:
            reach = min(reach, 0.8 * t_mid)
    # Where the axis leaves the shoulder: sample the ray every r/2 and find the first two
    # consecutive samples with no surface (vertex or face centre) within 1.6 r -- the ray is
    # then in the open (V/A poses) or deep inside the torso (T pose).
    step = max(0.5 * r, 1e-4)
    ts = np.arange(0.0, reach + step, step)
    samples = top + ts[:, None] * d
    near = np.array([len(x) > 0 for x in mesh.vtree.query_ball_point(samples, 1.6 * r)])
    near |= np.array([len(x) > 0 for x in mesh.tree.query_ball_point(samples, 1.6 * r)])
    empty = ~near
    run = np.flatnonzero(empty[:-1] & empty[1:])
    t_exit = float(ts[run[0]]) if run.size else float(ts[-1])
    t_exit = min(t_exit, SHOULDER_MAX_EXTENSION * r + r)  # the joint is near the top of the arm
    return top + max(t_exit - r, 0.0) * d


def _fit_circle_fixed_radius(q: np.ndarray, r: float, c0: np.ndarray, iters: int = 10) -> tuple[np.ndarray, float]:
    """2-D centre c minimising sum (|q - c| - r)^2 (Gauss-Newton from c0); returns (c, mean |residual|)."""
    c = c0.astype(np.float64).copy()
    for _ in range(iters):
        dv = c[None, :] - q
        dist = np.maximum(np.linalg.norm(dv, axis=1), 1e-12)
        res = dist - r
        jac = dv / dist[:, None]
        step, *_ = np.linalg.lstsq(jac, -res, rcond=None)
        c += step
        if np.linalg.norm(step) < 1e-7:
            break
    return c, float(np.mean(np.abs(np.linalg.norm(q - c, axis=1) - r)))


def lobe_march(mesh: Mesh, cuts: list, side: int, max_steps: int = 45) -> list:
    """Follow an arm that hangs against the torso and is fused with it: above the free part,
    each plane across the arm cuts one loop (torso + arm); the arm is the lobe on the outer
    side, whose outline is fitted by a circle of the arm's radius. Returns new proximal
    candidates (nearest the free part first); radius = the arm radius, no contour of their own."""
    from lazyrig.mesh.contours import plane_basis

    head = np.array([c.centroid for c in cuts[: max(3, min(8, len(cuts)))]])
    if len(head) < 3:
        return []
    d = _pca_dir(head)
    if d[1] < 0:
        d = -d
    if d[1] < 0.85:  # only near-vertical arms hang against the body
        return []
    r = float(np.median([c.radius for c in cuts[:6]]))
    p = cuts[0].centroid.copy()
    out = []
    for _ in range(max_steps):
        pred = p + LIMB_STEP * d
        loops = cut_at(mesh, pred, d, max(6 * r, 0.1))
        if loops.n == 0:
            break
        mids = 0.5 * (loops.seg_p0 + loops.seg_p1)
        rel = mids - pred
        u, w = plane_basis(d)
        lateral = np.array([1.0, 0.0, 0.0]) * side
        sel = (np.linalg.norm(rel, axis=1) < 1.8 * r) & (rel @ lateral > -0.2 * r)
        if sel.sum() < 6:
            break
        q2 = np.stack([rel[sel] @ u, rel[sel] @ w], axis=1)
        c2, resid = _fit_circle_fixed_radius(q2, r, np.zeros(2))
        if resid > 0.35 * r or np.linalg.norm(c2) > 0.8 * r:
            break
        c = pred + c2[0] * u + c2[1] * w
        out.append(LimbCut(c, r, -1))
        p = c
    return out


def _length(cuts: list) -> float:
    pts = np.array([c.centroid for c in cuts])
    return float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum()) if len(pts) > 1 else 0.0


def check_plausible(arms: dict, legs: dict, shoulders: dict, angles: list) -> None:
    """Refuse instead of returning a wrong skeleton: a standing humanoid in a T, A or V pose
    has hands well above the floor, feet on it, left and right limbs of similar length, arms
    not much shorter than legs and shoulders at similar heights. (Statues with props, arms
    fused with the torso, animals, furniture fail here.)"""
    for side, (cuts, _) in arms.items():
        if cuts[-1].centroid[1] < HAND_MIN_HEIGHT:
            raise Refusal("an arm reaches the floor: not a standing humanoid in a T, A or V pose")
    for side, (cuts, _) in legs.items():
        if cuts[-1].centroid[1] > FOOT_MAX_HEIGHT:
            raise Refusal("a leg does not reach the floor")
    la, ra = _length(arms[1][0]), _length(arms[-1][0])
    ll, rl = _length(legs[1][0]), _length(legs[-1][0])
    if min(la, ra) < LIMB_RATIO_MIN * max(la, ra) or min(ll, rl) < LIMB_RATIO_MIN * max(ll, rl):
        raise Refusal(f"left and right limbs differ too much in length (arms {la:.2f}/{ra:.2f}, legs {ll:.2f}/{rl:.2f} of the height)")
    if min(la, ra) < ARM_LEG_RATIO_MIN * max(ll, rl):
        raise Refusal("the arms are too short next to the legs: arms hanging against the body are fused "
                      "with it and cannot be separated by cross-sections (pose the arms away from the body)")
    if abs(shoulders[1][1] - shoulders[-1][1]) > SHOULDER_DY_MAX:
        raise Refusal("the two shoulders are at very different heights")
    if abs(angles[0] - angles[1]) > ARM_ANGLE_DIFF_MAX:
        raise Refusal(f"the arms are not posed alike ({angles[0]:.0f} and {angles[1]:.0f} degrees below the horizontal)")


def hip_point(cuts: list, crotch_y: float, root_y: float) -> np.ndarray | None:
    """Continue the thigh axis up to the root's height. The axis is fitted to the thigh
    sections 3-15 % of height below the crotch, away from the flesh of the groin."""
    pts = np.array([c.centroid for c in cuts])
    band = pts[(pts[:, 1] < crotch_y - 0.03) & (pts[:, 1] > crotch_y - 0.15)]
    if len(band) < 4:
        band = pts[: max(4, min(10, len(pts)))]
    if len(band) < 2:
        return None
    d = _pca_dir(band)
    if d[1] < 0:
        d = -d
    if d[1] < 0.5:
        return None
    c = band.mean(axis=0)
    return c + (root_y - c[1]) / d[1] * d


def foot_points(mesh: Mesh, ankle: np.ndarray, other_ankle: np.ndarray) -> list[np.ndarray]:
    """Centres of the foot, cut front to back below the ankle (synthetic candidates)."""
    v, f = mesh.v, mesh.f
    fc = v[f].mean(axis=1)
    mine = np.linalg.norm((fc - ankle)[:, [0, 2]], axis=1) < np.linalg.norm((fc - other_ankle)[:, [0, 2]], axis=1)
    sel = np.flatnonzero(mine & (fc[:, 1] < ankle[1]) & (np.linalg.norm((fc - ankle)[:, [0, 2]], axis=1) < 0.25))
    if sel.size == 0:
        return []
    z = v[f[sel]].reshape(-1, 3)[:, 2]
    z_toe = float(z.max())
    if z_toe - ankle[2] < 0.02:
        return []
    offs = np.arange(ankle[2] + 0.02, z_toe - 0.004, LIMB_STEP)
    if offs.size == 0:
        return []
    seg = slice_planes(v, f, np.array([0.0, 0.0, 1.0]), offs, face_subset=sel)
    pts = []
    for k in range(len(offs)):
        m = seg.plane == k
        if not m.any():
            continue
        ln = np.linalg.norm(seg.p1[m] - seg.p0[m], axis=1)
        if ln.sum() <= 0:
            continue
        pts.append(np.average(0.5 * (seg.p0[m] + seg.p1[m]), axis=0, weights=ln))
    return pts


@dataclass
class Built:
    positions: np.ndarray
    parents: np.ndarray
    radius: np.ndarray
    contour_ids: np.ndarray
    chains: list  # (role, side, ids)
    pose: str
    arm_angles_deg: tuple
    arm_family: int
    landmarks: dict


def _choose_arms(v, f, fam: Family0, store: ContourStore) -> tuple[dict, int, Loops]:
    a0 = arms_family0(fam)
    a1, loops1 = arms_family1(v, f, fam)
    q0 = sum(a0[s].quality for s in (1, -1)) if all(s in a0 for s in (1, -1)) else 0.0
    q1 = sum(a1[s].quality for s in (1, -1)) if all(s in a1 for s in (1, -1)) else 0.0
    if max(q0, q1) < 6.0:
        raise Refusal("could not find two arms (no long, thin lateral limbs on both sides)")
    return (a0, 0, loops1) if q0 >= q1 else (a1, 1, loops1)


def _classify_pose(angle_deg: float) -> str:
    from lazyrig.mesh.pose import classify_arm_angle

    return classify_arm_angle(angle_deg)


def build_skeleton(v: np.ndarray, f: np.ndarray, fam: Family0) -> tuple[Built, ContourStore]:
    """Legs, arms, spine and head chains in the final working frame (see module docstring)."""
    store = ContourStore()
    store.add_loops(fam.loops, 0)
    mesh = Mesh.build(v, f)
    L = fam.loops
    crotch_y = float(fam.offsets[fam.crotch_level])
    crotch_c = L.centroid[fam.central[0]]
    spine_x = float(np.median(L.centroid[fam.central][:, 0]))

    # ---- legs
    legs = {}
    for key in (0, 1):
        seed_loop = fam.leg_paths[key][0]
        seed = L.centroid[seed_loop]
        coarse = np.vstack([L.centroid[fam.leg_up[key]], L.centroid[fam.leg_paths[key]]])
        near = coarse[np.abs(coarse[:, 1] - seed[1]) < 0.12]
        d = _pca_dir(near) if len(near) >= 3 else np.array([0.0, 1.0, 0.0])
        cuts, pd = march_limb(mesh, store, seed, d, crotch_c + np.array([0, 0.1, 0]), distal_jump=1.45, combine_distal=False,
                              midline=(spine_x, 0.015))
        side = 1 if seed[0] > spine_x else -1
        top_y = cuts[0].centroid[1]
        if top_y < crotch_y - 0.08:
            # The re-cuts stopped well below the crotch (a joint between separately modelled
            # parts): continue with the horizontal sections nearest the continued leg axis, which are
            # nearly perpendicular to a standing leg.
            top = cuts[0]
            axis = pd if pd[1] > 0.5 else np.array([0.0, 1.0, 0.0])
            above = []
            for k in range(int(np.searchsorted(fam.offsets, top_y + 0.005)), fam.crotch_level, 2):
                y = fam.offsets[k]
                if y >= crotch_y - 0.01:
                    break
                pred = top.centroid + (y - top_y) / axis[1] * axis
                ids = fam.by_level[k]
                if len(ids) == 0:
                    continue
                dh = np.linalg.norm((L.centroid[ids] - pred)[:, [0, 2]], axis=1)
                i = int(np.argmin(dh))
                if dh[i] < max(top.radius, 0.02):
                    above.append(int(ids[i]))
            cuts = [LimbCut(L.centroid[c], float(L.radius[c]), int(c)) for c in above[::-1]] + cuts
        legs[side] = (cuts, pd)
    if set(legs) != {1, -1}:
        raise Refusal("both legs are on the same side of the body")

    # ---- arms
    tubes, arm_family, loops1 = _choose_arms(v, f, fam, store)
    if arm_family == 1:
        store.add_loops(loops1, 1)
    arms = {}
    for side in (1, -1):
        t = tubes[side]
        pts = t.points
        ends = pts[[0, -1]]
        score = ends[:, 1] - np.abs(ends[:, 0] - spine_x)
        prox_end = ends[int(np.argmax(score))]
        mid = pts[len(pts) // 2]
        near = pts[np.linalg.norm(pts - mid, axis=1) < 0.12]
        d = _pca_dir(near) if len(near) >= 3 else _pca_dir(pts)
        cuts, pd = march_limb(mesh, store, mid, d, prox_end, distal_jump=2.0, combine_distal=True,
                              midline=(spine_x, SHOULDER_MIN_OFFSET), is_arm=True)
        arms[side] = (cuts, pd)
    # An arm of rigid parts that turns at a joint (a robot's forearm reaching forward from a
    # separate upper-arm shell): if the re-cuts stop short, continue along the next part.
    leg_len = max(_length(legs[s][0]) for s in (1, -1))
    for side in (1, -1):
        cuts, pd = arms[side]
        if _length(cuts) < ARM_LEG_RATIO_MIN * leg_len:
            arms[side] = (continue_across_joint(mesh, store, cuts, spine_x), pd)
    short = min((1, -1), key=lambda s: _length(arms[s][0]))
    if _length(arms[short][0]) < LIMB_RATIO_MIN * _length(arms[-short][0]):  # the other arm went on
        arms[short] = (continue_across_joint(mesh, store, arms[short][0], spine_x), arms[short][1])
    # Arms hanging against the body (fused with it above the elbow or the wrist): if the free
    # part is short next to the legs, follow the fused part as a lobe of the torso section.
    for side in (1, -1):
        cuts, pd = arms[side]
        if _length(cuts) < ARM_LEG_RATIO_MIN * leg_len:
            extra = lobe_march(mesh, cuts, side)
            if extra:
                cuts = extra[::-1] + cuts
                head = np.array([c.centroid for c in cuts[: max(3, min(10, len(cuts) // 3))]])
                pd = _pca_dir(head)
                if pd[1] < 0:
                    pd = -pd
                arms[side] = (cuts, pd)

    # ---- shoulders, neck, root
    shoulders = {}
    angles = []
    for side, (cuts, pd) in arms.items():
        if len(cuts) < 8:
            raise Refusal("an arm is too short to be an arm")
        r = float(np.median([c.radius for c in cuts[:6]]))
        shoulders[side] = shoulder_point(mesh, cuts[0].centroid, pd, r, spine_x)
        third = np.array([c.centroid for c in cuts[: max(3, len(cuts) // 3)]])
        down = _pca_dir(third)
        if down @ (third[-1] - third[0]) < 0:
            down = -down
        angles.append(float(np.degrees(np.arcsin(np.clip(-down[1], -1, 1)))))
    check_plausible(arms, legs, shoulders, angles)
    if np.mean(angles) > 62.5 and max(arms[s][0][-1].centroid[1] for s in (1, -1)) > crotch_y + 0.1:
        # Hanging arms end near the crotch; ending this high, the hand was not found (an arm
        # fused with the hips, for instance).
        raise Refusal("a hanging arm ends far above the crotch: the hand could not be separated from the body")
    neck_y = float(np.mean([shoulders[s][1] for s in (1, -1)]))
    areas = 0.5 * np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]), axis=1)
    centroid_y = float((areas * v[f].mean(axis=1)[:, 1]).sum() / max(areas.sum(), 1e-300))
    if neck_y < crotch_y + 0.03:
        raise Refusal("the arms join the body below the hips")
    # Short torsos (robots, chibi figures): keep the root in the lower half of crotch..neck.
    root_y = float(np.clip(centroid_y, crotch_y + 0.02, min(crotch_y + ROOT_MAX_ABOVE_CROTCH, 0.5 * (crotch_y + neck_y))))
    root = central_point_at(fam, root_y)
    neck = central_point_at(fam, neck_y)

    # ---- assemble
    positions, parents, radius, cids = [], [], [], []

    def add(p, parent, r=0.0, cid=-1):
        positions.append(np.asarray(p, dtype=np.float64))
        parents.append(parent)
        radius.append(float(r))
        cids.append(int(cid))
        return len(positions) - 1

    def extend(ids: list, p, r=0.0, cid=-1) -> None:
        """Append p to the chain, first filling gaps longer than 1.5 steps with synthetic
        candidates every LIMB_STEP (so every chain is sampled about every 1 % of height)."""
        a = positions[ids[-1]]
        gap = float(np.linalg.norm(np.asarray(p) - a))
        n_fill = int(np.floor(gap / LIMB_STEP + 1e-9)) - 1 if gap > 1.5 * LIMB_STEP else 0
        for k in range(1, n_fill + 1):
            ids.append(add(a + (np.asarray(p) - a) * (k / (n_fill + 1)), ids[-1]))
        ids.append(add(p, ids[-1], r, cid))

    chains = []
    root_id = add(root, -1)
    spine_ids = [root_id]
    cen = [c for c in fam.central[::2] if root_y + 0.005 < L.offset[c] < neck_y - 0.005]
    for c in cen:
        extend(spine_ids, L.centroid[c], L.radius[c], c)
    extend(spine_ids, neck)
    neck_id = spine_ids[-1]
    chains.append(("spine", 0, spine_ids))
    head_ids = [neck_id]
    for c in [c for c in fam.central[::2] if L.offset[c] > neck_y + 0.005]:
        extend(head_ids, L.centroid[c], L.radius[c], c)
    top = positions[head_ids[-1]].copy()
    top[1] = float(v[:, 1].max())
    if top[1] - positions[head_ids[-1]][1] > 1e-4:
        extend(head_ids, top)
    chains.append(("head", 0, head_ids))
    for side, role in ((1, "left_arm"), (-1, "right_arm")):
        cuts, _ = arms[side]
        ids = [neck_id]
        if np.linalg.norm(shoulders[side] - cuts[0].centroid) > 1e-4:
            extend(ids, shoulders[side])
        for c in cuts:
            extend(ids, c.centroid, c.radius, c.contour)
        chains.append((role, side, ids))
    ankles = {s: legs[s][0][-1].centroid for s in (1, -1)}
    for side, role in ((1, "left_leg"), (-1, "right_leg")):
        cuts, pd = legs[side]
        ids = [root_id]
        hip = hip_point(cuts, crotch_y, root_y)
        if hip is not None:
            extend(ids, hip)
        for c in cuts:
            extend(ids, c.centroid, c.radius, c.contour)
        for p in foot_points(mesh, ankles[side], ankles[-side]):
            extend(ids, p)
        chains.append((role, side, ids))
    angle = float(np.mean(angles))
    built = Built(
        positions=np.array(positions),
        parents=np.array(parents, dtype=np.int64),
        radius=np.array(radius),
        contour_ids=np.array(cids, dtype=np.int64),
        chains=chains,
        pose=_classify_pose(angle),
        arm_angles_deg=tuple(angles),
        arm_family=arm_family,
        landmarks={"crotch_y": crotch_y, "root_y": root_y, "neck_y": neck_y, "surface_centroid_y": centroid_y},
    )
    return built, store
