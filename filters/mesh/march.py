"""Limb re-cuts: march along a limb with planes perpendicular to its current axis, one plane
every 1 % of height, each plane's loop nearest the prediction giving one candidate (centre +
radius); the axis follows the candidates (bends at elbows and knees). Marching towards the
body stops where the loop suddenly widens (armpit, crotch); marching away stops past the
fingertips, or at the foot for a leg (the sole widens the section)."""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from lazyrig.mesh.contours import Loops
from lazyrig.mesh.recut import Mesh, run, side_by_side
from lazyrig.mesh.refusal import Refusal
from lazyrig.mesh.store import ContourStore
from lazyrig.mesh.thresholds import MESH_THRESHOLDS as TOL
from lazyrig.mesh.vec import FEW_ROWS, average, distances_to, median, norm, norm_rows


@dataclass
class LimbCut:
    """One re-cut section of a limb: its centre, radius and contour (-1: none of its own)."""

    centroid: np.ndarray
    radius: float
    contour: int  # id in the store


def pca_dir(points: np.ndarray) -> np.ndarray:
    """Principal direction of a point set (sign arbitrary)."""
    c = points.mean(axis=0)
    _, _, vt = np.linalg.svd(points - c, full_matrices=False)
    return vt[0]


def chain_length(cuts: list) -> float:
    """Length of the polyline through the sections' centres."""
    pts = np.array([c.centroid for c in cuts])
    return float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum()) if len(pts) > 1 else 0.0


def _nearest_sections(loops: Loops, pred: np.ndarray, r_ref: float, combine: bool):
    """The section(s) of one plane that continue the limb: (nearest loop, chosen loops) or
    None for a miss; the string "off" when the nearest loop jumped sideways."""
    if loops.n == 0:
        return None
    if loops.n <= FEW_ROWS:  # a list of Python floats: norm_rows' bits with fewer calls
        dist = [d if o else np.inf for d, o in zip(distances_to(loops.centroid, pred), loops.outer.tolist())]
        i = min(range(loops.n), key=dist.__getitem__)  # the first nearest, as np.argmin
    else:
        dist = norm_rows(loops.centroid - pred)
        dist[~loops.outer] = np.inf  # a shell inside another section is part of it
        i = int(np.argmin(dist))
    reach = max(TOL.reach_factor * r_ref, TOL.reach_min)
    if dist[i] > reach:
        return None
    chosen = [i]
    if combine:  # fingers/toes: merge nearby small loops into one section
        chosen = [j for j in range(loops.n) if dist[j] <= reach and loops.radius[j] <= TOL.combine_radius * r_ref]
        if not chosen:
            chosen = [i]
            if dist[i] > max(TOL.sideways_factor * r_ref, TOL.sideways_min):
                return "off"  # no small loops, only a big one far off the axis: the limb merged into the body
    elif dist[i] > max(TOL.sideways_factor * r_ref, TOL.sideways_min):
        return "off"  # the section jumped sideways: this limb merged into something else
    return i, chosen


def _measure(loops: Loops, i: int, chosen: list) -> tuple[np.ndarray, float]:
    """Centre and radius of the chosen loops as one section (perimeter-weighted)."""
    if len(chosen) == 1:  # one loop: np.average's steps on one weight, (0 + x p) / (0 + p), without its overhead
        j = chosen[0]
        p = loops.perimeter[j]
        if p > 0:
            return (loops.centroid[j] * p + 0.0) / p, float((loops.radius[j] * p + 0.0) / p)
        return loops.centroid[i], float(loops.radius[i])
    w = loops.perimeter[chosen]
    c = average(loops.centroid[chosen], w, axis=0) if w.sum() > 0 else loops.centroid[i]
    r = float(average(loops.radius[chosen], w)) if w.sum() > 0 else float(loops.radius[i])
    if len(chosen) > 1:
        # Spread of several loops counts into the section's radius.
        r = float(average(norm_rows(loops.centroid[chosen] - c) + loops.radius[chosen], w))
    return c, r


@dataclass(frozen=True)
class MarchStops:
    """When a march ends besides running out of sections (see march)."""

    jump: float  # x r: a section this much wider ends it (after min_steps_before_jump sections)
    shrink: float | None = None  # x r: a section this much thinner ends it
    midline: tuple[float, float] | None = None  # (x, margin): a section this close to the midline ends it
    min_rise: float | None = None  # a step rising less than this (sine) ends it
    inwards_of: float | None = None  # midline x: a much wider section whose centre jumped towards it ends it
    max_rise: float | None = None  # a step rising more than this (sine) ends it


def _stop_reason(stops: MarchStops, n_cuts: int, c: np.ndarray, r: float, r_ref: float, p: np.ndarray) -> str | None:
    """Why the section (c, r) ends the march instead of extending it, or None."""
    if n_cuts >= TOL.min_steps_before_jump and r > stops.jump * r_ref:
        return "wider"
    if stops.shrink is not None and n_cuts >= TOL.min_steps_before_jump and r < stops.shrink * r_ref:
        return "thinner"  # dived into an inner part of a separately modelled body
    if stops.midline is not None and abs(c[0] - stops.midline[0]) < stops.midline[1]:
        return "midline"  # reached the body's middle
    if stops.min_rise is not None and (c - p)[1] < stops.min_rise * norm(c - p):
        return "turned"  # towards the shoulder an arm never goes down; towards the hip a leg goes up
    if stops.max_rise is not None and (c - p)[1] > stops.max_rise * norm(c - p):
        return "flattened"  # a raised arm's sections curving round its shoulder into the torso
    return None


def _turn(d: np.ndarray, history: list) -> np.ndarray:
    """The marching axis bent towards the last sections' direction (elbows, knees)."""
    if len(history) >= 4:
        nd = history[-1] - history[-4]
        length = norm(nd)  # once: the same value both times
        if length > 1e-9:
            nd = nd / length
            if nd @ d > TOL.axis_turn_cos:
                d = TOL.axis_keep * d + TOL.axis_follow * nd
                d /= norm(d)
    return d


@dataclass(frozen=True)
class PartAhead:
    """The section that ended a march (`reason`: "wider", "thinner", "midline", "turned",
    "flattened" as `_stop_reason`; "off" at the prediction where the nearest section jumped
    sideways, merged into the body): where, how wide, along which axis, how far off it."""

    centre: np.ndarray
    radius: float
    axis: np.ndarray
    off_axis: float
    reason: str


def march(mesh: Mesh, store: ContourStore, start: np.ndarray, direction: np.ndarray, r0: float, *,
          max_steps: int, stops: MarchStops, combine: bool = False) -> list[LimbCut]:
    """March along a limb with perpendicular planes from `start` along `direction`."""
    return march_to_end(mesh, store, start, direction, r0, max_steps=max_steps, stops=stops, combine=combine)[0]


def march_to_end(mesh: Mesh, store: ContourStore, start: np.ndarray, direction: np.ndarray, r0: float, *,
                 max_steps: int, stops: MarchStops, combine: bool = False) -> tuple[list[LimbCut], PartAhead | None]:
    """`march`, also returning the part that ended it (`PartAhead`; None when the sections ran out)."""
    return run(mesh, march_gen(store, start, direction, r0, max_steps=max_steps, stops=stops, combine=combine))


def march_gen(store: ContourStore, start: np.ndarray, direction: np.ndarray, r0: float, *,
              max_steps: int, stops: MarchStops, combine: bool = False):
    """`march_to_end` as a cutting generator (lazyrig.mesh.recut): yields each plane it cuts."""
    d = direction / np.linalg.norm(direction)
    p = start.copy()
    cuts: list[LimbCut] = []
    history = [start.copy()]
    radii = [r0]
    misses = 0
    for _ in range(max_steps):
        pred = p + TOL.limb_step * (1 + misses) * d
        r_ref = median(radii[-TOL.radius_window:])
        ball = float(min(max(TOL.ball_factor * r_ref, TOL.ball_min), TOL.ball_max))  # np.clip's value, without its array round trip
        loops, = yield [(pred, d, ball)]
        found = _nearest_sections(loops, pred, r_ref, combine)
        if found is None:
            misses += 1  # a gap between separately modelled parts: look a little further
            if misses > TOL.max_misses:
                break
            continue
        misses = 0
        if found == "off":  # the limb merged into a part beside its axis (the body)
            return cuts, PartAhead(pred, 0.0, d, float("inf"), "off")
        i, chosen = found
        c, r = _measure(loops, i, chosen)
        if stops.inwards_of is not None and r > TOL.merge_growth * r_ref and \
                abs(p[0] - stops.inwards_of) - abs(c[0] - stops.inwards_of) > max(TOL.sideways_factor * r_ref, TOL.sideways_min):
            break  # the section grew and its centre jumped towards the midline: the hand merged into the body beside it
        reason = _stop_reason(stops, len(cuts), c, r, r_ref, p)
        if reason is not None:
            return cuts, PartAhead(c, r, d, norm(loops.centroid[i] - pred), reason)
        ids = store.add_loops(loops, 2, [i])
        cuts.append(LimbCut(c, r, int(ids[0])))
        radii.append(r)
        history.append(c)
        d = _turn(d, history)
        p = c
    return cuts, None


def _next_part_direction(mesh: Mesh, cuts: list, spine_x: float) -> np.ndarray | None:
    """Direction into the next rigid part past a limb's last section: the mean of the surface
    within joint_reach ahead (a cone around the limb's direction, away from the midline)."""
    pts = np.array([c.centroid for c in cuts[-4:]])
    d = pts[-1] - pts[0]
    if np.linalg.norm(d) < 1e-9:
        return None
    d /= np.linalg.norm(d)
    last = pts[-1]
    near = np.asarray(mesh.vtree.query_ball_point(last, TOL.joint_reach), dtype=np.int64)
    if near.size < TOL.joint_min_vertices:
        return None
    rel = mesh.v[near] - last
    dist = np.linalg.norm(rel, axis=1)
    side = np.sign(last[0] - spine_x) or 1.0
    keep = (dist > 0.5 * TOL.joint_reach) & (rel @ d > TOL.joint_cone_cos * dist) & (side * (mesh.v[near, 0] - spine_x) > 0)
    if keep.sum() < TOL.joint_min_vertices:
        return None
    nd = rel[keep].mean(axis=0)
    nd /= np.linalg.norm(nd)
    return nd


def continue_across_joint(mesh: Mesh, store: ContourStore, cuts: list, spine_x: float) -> list:
    """Extend a limb's distal re-cuts into the next part when they stop at a turn: re-cut from
    the last section along the next part's direction (fingers' loops combined)."""
    for _ in range(TOL.joint_max_parts):
        if len(cuts) < 4:
            return cuts
        nd = _next_part_direction(mesh, cuts, spine_x)
        if nd is None:
            return cuts
        r = median([c.radius for c in cuts[-4:]])
        more = march(mesh, store, cuts[-1].centroid, nd, r, max_steps=TOL.distal_max_steps,
                     stops=MarchStops(jump=TOL.hand_jump, inwards_of=spine_x), combine=True)
        if len(more) < 3:
            return cuts
        cuts = cuts + more
    return cuts


def _through_wider_parts(store: ContourStore, cuts: list, wider: PartAhead | None, c0: np.ndarray,
                         jump: float, combine: bool, inwards_of: float | None = None):
    """An arm that runs into a much wider part straight ahead (a robot's forearm shell, a
    glove) goes on through it, re-cut with that part's own radius as the reference; at most
    joint_max_parts parts, each centred on the arm's axis (within wider_axis_offset x its radius).
    A cutting generator (lazyrig.mesh.recut) returning the cuts."""
    for _ in range(TOL.joint_max_parts):
        if wider is None or wider.reason != "wider" or wider.off_axis > TOL.wider_axis_offset * wider.radius:
            break
        start = cuts[-1].centroid if cuts else c0
        if inwards_of is not None and abs(start[0] - inwards_of) - abs(wider.centre[0] - inwards_of) > TOL.wider_axis_offset * wider.radius:
            break  # the wider part lies towards the midline: the body beside a hanging hand, not a forearm's shell
        more, wider = yield from march_gen(store, start, wider.axis, wider.radius, max_steps=TOL.distal_max_steps,
                                           stops=MarchStops(jump=jump, inwards_of=inwards_of), combine=combine)
        if not more:
            break
        cuts = cuts + more
    return cuts


def _rod_radii(radii: list) -> list:
    """The radii of a thin rod's steady stretch: past the leading sections still narrowing into
    it (more than `rod_spread` x the median), or [] when a later one leaves that spread of it."""
    med = median(radii) if radii else 0.0
    k = 0
    while k < len(radii) and radii[k] > TOL.rod_spread * med:
        k += 1
    core = radii[k:]
    return core if core and med <= TOL.rod_spread * min(core) and max(core) <= TOL.rod_spread * med else []


def _through_rod(store: ContourStore, cuts: list, ahead: PartAhead | None, stops: MarchStops):
    """A limb whose sections drop to a thin rod on the way to the body (a robot's or a jointed
    doll's upper arm or thigh) goes on along the rod: sections under `rod_ratio` of the limb's
    radius, steady (`rod_spread`) for at least `rod_min_cuts`, not thinning again. Otherwise the
    thinner part is an inner piece of a separately modelled body (a connector 0.5-0.85 x its
    limb) and the limb ends before it. Tried on a scratch store first, so a refusal keeps nothing.
    A cutting generator (lazyrig.mesh.recut) returning the cuts."""
    if ahead is None or ahead.reason != "thinner" or not cuts:
        return cuts
    start = cuts[-1].centroid
    stops = replace(stops, shrink=None)  # the rod's sections narrow from the limb's: its steadiness is checked instead
    trial, end = yield from march_gen(ContourStore(), start, ahead.axis, ahead.radius, max_steps=TOL.proximal_max_steps, stops=stops)
    rod = _rod_radii([c.radius for c in trial])
    if (end is not None and end.reason == "thinner") or len(rod) < TOL.rod_min_cuts:
        return cuts
    if median(rod) > TOL.rod_ratio * median([c.radius for c in cuts]):
        return cuts
    rod_cuts, _ = yield from march_gen(store, start, ahead.axis, ahead.radius, max_steps=TOL.proximal_max_steps, stops=stops)
    return cuts + rod_cuts


def march_limb(mesh: Mesh, store: ContourStore, seed: np.ndarray, direction: np.ndarray, proximal_hint: np.ndarray,
               *, distal_jump: float, combine_distal: bool,
               midline: tuple[float, float] | None = None, is_arm: bool = False) -> tuple[list[LimbCut], np.ndarray]:
    """Re-cut a limb both ways from `seed`. Returns cuts ordered proximal -> distal and the
    unit proximal direction at the proximal end."""
    return run(mesh, march_limb_gen(store, seed, direction, proximal_hint, distal_jump=distal_jump,
                                    combine_distal=combine_distal, midline=midline, is_arm=is_arm))


def _towards_body(d: np.ndarray, midline: tuple[float, float] | None, is_arm: bool) -> MarchStops:
    """When a march from the seed towards the body (along d) ends."""
    # Standing T/A/V poses: an arm rises (or stays level) towards the shoulder, a leg rises
    # steeply (within 60 degrees of vertical) towards the hip.
    # A raised arm (its axis going down towards the body) may go down that much more.
    # It ends where its sections flatten out of that descent (round the shoulder into the torso).
    raised = is_arm and d[1] < -TOL.raised_arm_sine
    rise = (TOL.arm_min_rise + min(float(d[1]), 0.0) if raised else TOL.arm_min_rise) if is_arm else TOL.leg_min_rise
    return MarchStops(jump=TOL.proximal_jump, shrink=TOL.proximal_shrink, midline=midline, min_rise=rise,
                      max_rise=float(d[1]) + TOL.raised_arm_flatten if raised else None)


def _proximal_gen(store: ContourStore, c0: np.ndarray, d: np.ndarray, r0: float, stops: MarchStops):
    """The march from the seed towards the body, through a thin rod (cutting generator)."""
    prox, ahead = yield from march_gen(store, c0, d, r0, max_steps=TOL.proximal_max_steps, stops=stops)
    return (yield from _through_rod(store, prox, ahead, stops))


def _distal_gen(store: ContourStore, c0: np.ndarray, d: np.ndarray, r0: float, distal_jump: float, combine: bool,
                inwards: float | None, is_arm: bool):
    """The march from the seed away from the body, an arm's through wider parts (cutting generator)."""
    dist, wider = yield from march_gen(store, c0, -d, r0, max_steps=TOL.distal_max_steps,
                                       stops=MarchStops(jump=distal_jump, inwards_of=inwards), combine=combine)
    if is_arm:
        dist = yield from _through_wider_parts(store, dist, wider, c0, distal_jump, combine, inwards)
    return dist


def merge_store(store: ContourStore, part: ContourStore, cuts: list) -> None:
    """Append `part` (the contours of `cuts`, a march of its own) to `store` and renumber the cuts."""
    base = store.extend(part)
    for c in cuts:
        c.contour += base


def march_limb_gen(store: ContourStore, seed: np.ndarray, direction: np.ndarray, proximal_hint: np.ndarray,
                   *, distal_jump: float, combine_distal: bool,
                   midline: tuple[float, float] | None = None, is_arm: bool = False):
    """`march_limb` as a cutting generator (lazyrig.mesh.recut): the marches towards the body
    and away from it side by side, each on a store of its own, joined in that order."""
    d = direction / np.linalg.norm(direction)
    if (proximal_hint - seed) @ d < 0:
        d = -d  # d points proximally
    first, = yield [(seed, d, TOL.seed_ball)]
    if first.n == 0:
        raise Refusal("a limb seed lies outside the mesh")
    i = int(np.argmin(np.where(first.outer, norm_rows(first.centroid - seed), np.inf)))
    c0 = first.centroid[i]
    r0 = float(first.radius[i])
    cid = int(store.add_loops(first, 2, [i])[0])
    inwards = midline[0] if is_arm and midline is not None else None
    parts = ContourStore(), ContourStore()
    prox, dist = yield from side_by_side([_proximal_gen(parts[0], c0, d, r0, _towards_body(d, midline, is_arm)),
                                          _distal_gen(parts[1], c0, d, r0, distal_jump, combine_distal, inwards, is_arm)])
    merge_store(store, parts[0], prox)
    merge_store(store, parts[1], dist)
    cuts = prox[::-1] + [LimbCut(c0, r0, cid)] + dist
    pts = np.array([c.centroid for c in cuts])
    head = pts[: max(TOL.axis_head_min, min(TOL.axis_head_max, len(pts) // 3))]
    pd = pca_dir(head) if len(head) >= 3 else d
    if pd @ d < 0:
        pd = -pd
    return cuts, pd
