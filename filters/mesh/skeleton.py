"""From the family-0 analysis to a labelled candidate skeleton, in named steps:
legs -> arms -> shoulders -> assembly (working frame: Y up, +Z front, +X left, unit = body
height, floor at y = 0).

1. Legs: each leg is re-cut perpendicular to its own axis from its family-0 seed
   (lazyrig.mesh.march), continued with family-0 loops where the re-cuts stop short.
2. Arms: coarse tubes (lazyrig.mesh.arms), re-cut like the legs; an arm of rigid parts is
   continued across its joint, an arm hanging against the body as a lobe (lazyrig.mesh.lobe).
3. Shoulders: the upper-arm axis continued into the shoulder cap, one arm radius short of
   where it leaves the surface; the arms' angles; plausibility; root and neck heights.
4. Assembly: the chains (lazyrig.mesh.assembly); what they leave unexplained (a tail, wings,
   a further pair of arms) is named as extra limbs (lazyrig.mesh.extra_limbs), not fitted.

Where this departs from the seed: the seed fits k-lines to all candidates and joins them;
here the chains come from tracking the sections (legs, torso, arms) and re-cutting each limb
perpendicular to its own axis, which gives one centre per 1 % of height with a meaningful
radius; k-lines (lazyrig.mesh.klines) are then fitted per chain and stored as the bones
(`CandidateSkeleton.lines`).
"""
from __future__ import annotations

import numpy as np

from lazyrig.mesh.arms import choose_arms
from lazyrig.mesh.assembly import BodyHeights, Built, assemble
from lazyrig.mesh.extra_limbs import find_extra_limbs
from lazyrig.mesh.nearest import nearest_candidates
from lazyrig.mesh.lobe import lobe_march
from lazyrig.mesh.march import LimbCut, chain_length, continue_across_joint, march_limb_gen, merge_store, pca_dir
from lazyrig.mesh.plausibility import check_arms_not_folded, check_hands_found, check_plausible
from lazyrig.mesh.pose import classify_arm_angle
from lazyrig.mesh.recut import Mesh, outcomes, run, side_by_side, value_of
from lazyrig.mesh.refusal import Refusal
from lazyrig.mesh.store import ContourStore
from lazyrig.mesh.thresholds import MESH_THRESHOLDS as TOL
from lazyrig.mesh.torso import Family0
from lazyrig.mesh.vec import face_areas, face_centres, norm_rows

PARALLEL_EPS = 1e-6  # not tuning: an upper-arm axis this close to parallel with the midline never reaches it


def _leg_above_recuts(fam: Family0, cuts: list, pd: np.ndarray, crotch_y: float) -> list:
    """The re-cuts stopped well below the crotch (a joint between separately modelled parts):
    the horizontal sections nearest the continued leg axis, which are nearly perpendicular to
    a standing leg, continue the leg upwards (returned top first)."""
    L = fam.loops
    top = cuts[0]
    top_y = top.centroid[1]
    axis = pd if pd[1] > TOL.thigh_min_vertical else np.array([0.0, 1.0, 0.0])
    above = []
    for k in range(int(np.searchsorted(fam.offsets, top_y + TOL.leg_extend_start)), fam.crotch_level,
                   TOL.leg_extend_level_step):
        y = fam.offsets[k]
        if y >= crotch_y - TOL.leg_extend_stop:
            break
        pred = top.centroid + (y - top_y) / axis[1] * axis
        ids = fam.by_level[k]
        if len(ids) == 0:
            continue
        dh = np.linalg.norm((L.centroid[ids] - pred)[:, [0, 2]], axis=1)
        i = int(np.argmin(dh))
        if dh[i] < max(top.radius, TOL.tube_min_reach):
            above.append(int(ids[i]))
    return [LimbCut(L.centroid[c], float(L.radius[c]), int(c)) for c in above[::-1]]


def _legs_gen(fam: Family0, spine_x: float):
    """Step 1's cuts: both legs re-cut from their seeds side by side, each on a store of its
    own (a cutting generator, lazyrig.mesh.recut): per key (0, 1) (cuts, axis, store)."""
    L = fam.loops
    crotch_c = L.centroid[fam.central[0]]
    stores = (ContourStore(), ContourStore())
    gens = []
    for key in (0, 1):
        seed = L.centroid[fam.leg_paths[key][0]]
        coarse = np.vstack([L.centroid[fam.leg_up[key]], L.centroid[fam.leg_paths[key]]])
        near = coarse[np.abs(coarse[:, 1] - seed[1]) < TOL.axis_window]
        d = pca_dir(near) if len(near) >= 3 else np.array([0.0, 1.0, 0.0])
        gens.append(march_limb_gen(stores[key], seed, d, crotch_c + np.array([0, TOL.leg_hint_above_crotch, 0]),
                                   distal_jump=TOL.foot_jump, combine_distal=False, midline=(spine_x, TOL.leg_midline)))
    results = yield from side_by_side(gens)
    return [(cuts, pd, part) for (cuts, pd), part in zip(results, stores)]


def _finish_legs(store: ContourStore, fam: Family0, raw: list) -> dict:
    """Step 1's end: the legs' contours stored in order, per side (+1 left, -1 right): (cuts, axis)."""
    L = fam.loops
    crotch_y = float(fam.offsets[fam.crotch_level])
    legs = {}
    seeds_x = [float(L.centroid[fam.leg_paths[key][0]][0]) for key in (0, 1)]
    for key, (cuts, pd, part) in enumerate(raw):
        merge_store(store, part, cuts)
        seed = L.centroid[fam.leg_paths[key][0]]
        # The left leg is the one further to the body's left (+X, the line between the two legs
        # is the left-right axis): a torso path pulled aside (extra limbs, a prop) moves
        # spine_x, never which leg is which.
        side = 1 if seed[0] > seeds_x[1 - key] else -1
        if cuts[0].centroid[1] < crotch_y - TOL.leg_recut_short:
            cuts = _leg_above_recuts(fam, cuts, pd, crotch_y) + cuts
        legs[side] = (cuts, pd)
    if set(legs) != {1, -1}:
        raise Refusal("the two legs are not side by side (one stands behind the other)")
    return legs


def march_legs(mesh: Mesh, store: ContourStore, fam: Family0, spine_x: float) -> dict:
    """Step 1: both legs re-cut from their seeds, per side (+1 left, -1 right): (cuts, axis)."""
    return _finish_legs(store, fam, run(mesh, _legs_gen(fam, spine_x)))


def _proximal_axis(cuts: list) -> np.ndarray:
    """Upward axis of an arm's proximal third (at most axis_head_max sections)."""
    head = np.array([c.centroid for c in cuts[: max(3, min(TOL.axis_head_max, len(cuts) // 3))]])
    pd = pca_dir(head)
    return -pd if pd[1] < 0 else pd


def _tube_proximal_end(tube, spine_x: float) -> np.ndarray:
    """The end of a coarse arm tube that joins the body. A family-1 tube is followed inwards
    from the lateral extreme until the torso widens it, so its last point is the proximal end
    whatever the arm's angle (a raised hand is the higher and the outer end, never the last).
    A family-0 tube (hanging, A and V arms, kept below the head): the higher end nearer the
    midline."""
    pts = tube.points
    if tube.family == 1:
        return pts[-1]
    ends = pts[[0, -1]]
    score = ends[:, 1] - np.abs(ends[:, 0] - spine_x)
    return ends[int(np.argmax(score))]


def _recut_arm(store: ContourStore, tube, spine_x: float):
    """One arm re-cut from the middle of its coarse tube, the proximal end towards the body
    (a cutting generator returning (cuts, axis))."""
    pts = tube.points
    prox_end = _tube_proximal_end(tube, spine_x)
    mid = pts[len(pts) // 2]
    near = pts[np.linalg.norm(pts - mid, axis=1) < TOL.axis_window]
    d = pca_dir(near) if len(near) >= 3 else pca_dir(pts)
    return (yield from march_limb_gen(store, mid, d, prox_end, distal_jump=TOL.hand_jump, combine_distal=True,
                                      midline=(spine_x, TOL.shoulder_min_offset), is_arm=True))


def _lengthen_arms(mesh: Mesh, store: ContourStore, arms: dict, spine_x: float, leg_len: float, crotch_y: float) -> None:
    """Arms stopping short: an arm of rigid parts that turns at a joint (a robot's forearm
    reaching forward from a separate upper-arm shell) goes on along its next part; an arm
    hanging against the body (fused with it above the elbow or the wrist) is followed as a
    lobe of the torso section, and a hand lying against the hips downwards as a lobe of theirs."""
    for side in (1, -1):
        cuts, pd = arms[side]
        if chain_length(cuts) < TOL.arm_leg_ratio_min * leg_len:
            arms[side] = (continue_across_joint(mesh, store, cuts, spine_x), pd)
    short = min((1, -1), key=lambda s: chain_length(arms[s][0]))
    if chain_length(arms[short][0]) < TOL.limb_ratio_min * chain_length(arms[-short][0]):  # the other arm went on
        arms[short] = (continue_across_joint(mesh, store, arms[short][0], spine_x), arms[short][1])
    for side in (1, -1):
        cuts, pd = arms[side]
        if chain_length(cuts) < TOL.arm_leg_ratio_min * leg_len:
            extra = lobe_march(mesh, cuts, side)
            if extra:
                cuts = extra[::-1] + cuts
                arms[side] = (cuts, _proximal_axis(cuts))
        hangs = cuts[-1].centroid[1] < cuts[0].centroid[1]  # a raised arm's hand is above its shoulder
        if hangs and cuts[-1].centroid[1] > crotch_y + TOL.hanging_lobe_above_crotch:  # the hand lies against the hips
            arms[side] = (cuts + lobe_march(mesh, cuts, side, distal=True), arms[side][1])


def _arms_gen(v, f, fam: Family0, spine_x: float):
    """Step 2's cuts: the coarse arm tubes, then both arms re-cut side by side, each on a
    store of its own (a cutting generator): (family, family-1 loops, per side (cuts, axis, store))."""
    tubes, arm_family, loops1 = choose_arms(v, f, fam)
    stores = {1: ContourStore(), -1: ContourStore()}
    results = yield from side_by_side([_recut_arm(stores[side], tubes[side], spine_x) for side in (1, -1)])
    return arm_family, loops1, {side: (cuts, pd, stores[side]) for side, (cuts, pd) in zip((1, -1), results)}


def _finish_arms(mesh: Mesh, store: ContourStore, fam: Family0, spine_x: float, legs: dict, raw: tuple) -> tuple[dict, int]:
    """Step 2's end: the arms' contours stored in order, the arms lengthened: per side (cuts, axis); the family used."""
    arm_family, loops1, per_side = raw
    if arm_family == 1:
        store.add_loops(loops1, 1)
    arms = {}
    for side in (1, -1):
        cuts, pd, part = per_side[side]
        merge_store(store, part, cuts)
        arms[side] = (cuts, pd)
    _lengthen_arms(mesh, store, arms, spine_x, max(chain_length(legs[s][0]) for s in (1, -1)),
                   float(fam.offsets[fam.crotch_level]))
    return arms, arm_family


def march_arms(v, f, mesh: Mesh, store: ContourStore, fam: Family0, spine_x: float, legs: dict) -> tuple[dict, int]:
    """Step 2: both arms, coarse then re-cut and lengthened, per side: (cuts, axis); and the family used."""
    return _finish_arms(mesh, store, fam, spine_x, legs, run(mesh, _arms_gen(v, f, fam, spine_x)))


def shoulder_point(mesh: Mesh, top: np.ndarray, d: np.ndarray, r: float, spine_x: float) -> np.ndarray:
    """Continue the upper-arm axis from its highest section into the shoulder: stop one arm
    radius before the axis first leaves the surface (or at the midline)."""
    reach = TOL.shoulder_reach
    if abs(d[0]) > PARALLEL_EPS:
        t_mid = (spine_x - top[0]) / d[0]
        if t_mid > 0:
            reach = min(reach, TOL.shoulder_midline_share * t_mid)
    # Where the axis leaves the shoulder: sample the ray every r/2 and find the first two
    # consecutive samples with no surface (vertex or face centre) within 1.6 r -- the ray is
    # then in the open (V/A poses) or deep inside the torso (T pose).
    step = max(0.5 * r, TOL.shoulder_min_step)
    ts = np.arange(0.0, reach + step, step)
    samples = top + ts[:, None] * d
    # (the trees' counts: the same balls as their lists, without building the lists)
    near = mesh.vtree.query_ball_point(samples, TOL.shoulder_surface_gap * r, return_length=True) > 0
    near |= mesh.tree.query_ball_point(samples, TOL.shoulder_surface_gap * r, return_length=True) > 0
    empty = ~near
    run = np.flatnonzero(empty[:-1] & empty[1:])
    t_exit = float(ts[run[0]]) if run.size else float(ts[-1])
    t_exit = min(t_exit, TOL.shoulder_max_extension * r + r)  # the joint is near the top of the arm
    return top + max(t_exit - r, 0.0) * d


def _arm_angle(cuts: list) -> float:
    """Degrees below the horizontal of an arm's proximal third, pointing away from the body."""
    third = np.array([c.centroid for c in cuts[: max(3, len(cuts) // 3)]])
    down = pca_dir(third)
    if down @ (third[-1] - third[0]) < 0:
        down = -down
    return float(np.degrees(np.arcsin(np.clip(-down[1], -1, 1))))


def place_shoulders(mesh: Mesh, arms: dict, spine_x: float) -> tuple[dict, list]:
    """Step 3a: the shoulder point and the angle below the horizontal of each arm."""
    shoulders = {}
    angles = []
    for side, (cuts, pd) in arms.items():
        if len(cuts) < TOL.arm_min_cuts:
            raise Refusal("an arm is too short to be an arm")
        r = float(np.median([c.radius for c in cuts[:TOL.arm_radius_window]]))
        shoulders[side] = shoulder_point(mesh, cuts[0].centroid, pd, r, spine_x)
        angles.append(_arm_angle(cuts))
    return shoulders, angles


def body_heights(v, f, crotch_y: float, shoulders: dict, centres: np.ndarray | None = None,
                 areas: np.ndarray | None = None) -> BodyHeights:
    """Step 3b: neck at the shoulders' mean height; root at the surface centroid's height,
    kept in the lower half of crotch..neck for short torsos (robots, chibi figures);
    `centres`, `areas`: face_centres(v, f) and face_areas(v, f) when the caller has them."""
    neck_y = float(np.mean([shoulders[s][1] for s in (1, -1)]))
    areas = face_areas(v, f) if areas is None else areas
    centres = face_centres(v, f) if centres is None else centres
    centroid_y = float((areas * centres[:, 1]).sum() / max(areas.sum(), 1e-300))
    if neck_y < crotch_y + TOL.neck_min_above_crotch:
        raise Refusal("the arms join the body below the hips")
    root_y = float(np.clip(centroid_y, crotch_y + TOL.root_min_above_crotch,
                           min(crotch_y + TOL.root_max_above_crotch, 0.5 * (crotch_y + neck_y))))
    return BodyHeights(crotch_y, root_y, neck_y, centroid_y)


def build_skeleton(v: np.ndarray, f: np.ndarray, fam: Family0, mesh: Mesh | None = None) -> tuple[Built, ContourStore]:
    """Legs, arms, spine and head chains in the final working frame (see module docstring);
    `mesh`: Mesh.build(v, f) (its trees and face centres), when the caller has built it."""
    store = ContourStore()
    store.add_loops(fam.loops, 0)
    mesh = Mesh.build(v, f) if mesh is None else mesh
    crotch_y = float(fam.offsets[fam.crotch_level])
    spine_x = float(np.median(fam.loops.centroid[fam.central][:, 0]))
    # Legs and arms re-cut side by side (their cuts batched), finished in the order of steps 1, 2.
    legs_raw, arms_raw = run(mesh, outcomes([_legs_gen(fam, spine_x), _arms_gen(v, f, fam, spine_x)]))
    legs = _finish_legs(store, fam, value_of(legs_raw))
    arms, arm_family = _finish_arms(mesh, store, fam, spine_x, legs, value_of(arms_raw))
    shoulders, angles = place_shoulders(mesh, arms, spine_x)
    check_arms_not_folded(arms)
    check_plausible(arms, legs, shoulders, angles)
    check_hands_found(arms, angles, crotch_y)
    heights = body_heights(v, f, crotch_y, shoulders, mesh.centres, 0.5 * norm_rows(mesh.face_cross()))  # vec.face_areas' steps
    b, chains = assemble(mesh, fam, arms, legs, shoulders, heights)
    positions, radius = np.array(b.positions), np.array(b.radius)
    nearest = nearest_candidates(v, positions, chains)  # the extra limbs' and the mirror plane's one query
    extra = find_extra_limbs(v, f, positions, radius, chains, {"crotch_y": heights.crotch_y, "root_y": heights.root_y,
                                                                  "neck_y": heights.neck_y}, nearest)
    built = Built(
        positions=positions,
        parents=np.array(b.parents, dtype=np.int64),
        radius=radius,
        contour_ids=np.array(b.cids, dtype=np.int64),
        chains=chains,
        pose=classify_arm_angle(float(np.mean(angles))),
        arm_angles_deg=tuple(angles),
        arm_family=arm_family,
        landmarks={"crotch_y": heights.crotch_y, "root_y": heights.root_y, "neck_y": heights.neck_y,
                   "surface_centroid_y": heights.surface_centroid_y},
        extra_limbs=extra,
        nearest=nearest,
    )
    return built, store
