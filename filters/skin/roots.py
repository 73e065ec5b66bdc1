"""Where a limb's own segment starts (`limb_roots`): the shoulder joint among a rig's clavicle,
shoulder-blade and twist joints, found from the mesh (where the arm's tube begins), so the
Gaussian ATTACH (`lazyrig.skin.gaussian`) blends trunk and limb there as an artist does: at the
width of the limb's own contour, not narrowed as inside a limb nor capped by short rig bones. Where the
surface faces the limb (`facing_factors`: the flank under the armpit) the limb's bones count farther,
and the torso's labels reach the limb's root (`root_chain`); a head label where a neck contour spills over
the shoulder is the torso's (`head_near_roots`)."""
from __future__ import annotations

import numpy as np

from lazyrig.fit.arm_landmarks import arm_start_inward
from lazyrig.memo import remembered
from lazyrig.mesh.vec import dot3
from lazyrig.model.prepared import ROLE_INDEX
from lazyrig.model.skeleton import subtree_mask
from lazyrig.skin.thresholds import SKIN_THRESHOLDS


def limb_start(prepared, chain) -> tuple[np.ndarray, np.ndarray, float] | None:
    """(point, direction out along the limb, radius) where a limb chain's tube begins: its first
    contour, or for an arm inside a sleeve the innermost contour that continues it inward
    (`arm_start_inward`: the sleeve's cuts are two loops, so the chain's contours begin at its end)."""
    skel = prepared.skeleton
    ids = np.asarray(chain.candidate_ids, dtype=np.int64)
    if len(ids) < 2:
        return None
    cid = skel.contour_ids[ids]
    rad = np.where(cid >= 0, np.asarray(prepared.contours.radius, dtype=np.float64)[np.maximum(cid, 0)], 0.0)
    if not (rad > 0).any():
        return None
    i0 = min(int(np.argmax(rad > 0)), len(ids) - 2)
    poly = skel.positions[ids]
    ahead = poly[i0 + 1] - poly[i0]
    ahead = ahead / max(float(np.linalg.norm(ahead)), 1e-12)
    inward = arm_start_inward(poly, rad, prepared.contours) if chain.role in ("left_arm", "right_arm") else None
    if inward is not None:
        return np.asarray(inward[0], dtype=np.float64), ahead, float(inward[1])
    return poly[i0], ahead, float(rad[i0])


def limb_roots(prepared, positions: np.ndarray, joint_roles: np.ndarray) -> np.ndarray:
    """(J,) the arm's radius at each joint where an arm's own segment starts (the shoulder), 0
    elsewhere: of each arm's joints, the one nearest to where its tube begins (`limb_start`)
    stepped back root_back of its radius towards the trunk, among those at most root_past radii
    past that start: past any clavicle or shoulder-blade joint of the rig, before its twist
    joints (on every shared body's artist rig and fitted skeleton, the canonical shoulder)."""
    roles = np.asarray(joint_roles, dtype=np.int64)
    roots = np.zeros(len(roles))
    for role, (point, ahead, radius) in remembered(prepared, "limb_starts", lambda: _arm_starts(prepared)):
        mine = np.flatnonzero(roles == ROLE_INDEX[role])
        before = mine[(positions[mine] - point) @ ahead <= SKIN_THRESHOLDS.root_past * radius]  # not inside the tube (a robot's elbow near its start)
        if len(before):
            at = point - SKIN_THRESHOLDS.root_back * radius * ahead
            roots[before[np.argmin(np.linalg.norm(positions[before] - at, axis=1))]] = radius
    return roots


def _arm_starts(prepared) -> list:
    """(role, `limb_start`) of each arm chain with one: they depend on the mesh only, so a
    re-match reuses them. (Not the hips: their tubes begin at the crotch, level with the hip
    joints, pelvis joints beside them; makehuman_noisy's and sophia's pelvis joints were picked.)"""
    starts = [(c.role, limb_start(prepared, c)) for c in prepared.skeleton.chains if c.role in ("left_arm", "right_arm")]
    return [(role, start) for role, start in starts if start is not None]


def root_pairs(parents: np.ndarray, roots: np.ndarray | None) -> np.ndarray | None:
    """(J, J) the limb's radius at each pair of a limb root's (`roots` > 0) subtree and its
    ancestors, both ways, 0 elsewhere: the pairs that blend at the limb's own width (`BoneSet.of`),
    the twist joints below a shoulder against the clavicle joints above it too; None without roots."""
    if roots is None or not np.any(roots > 0):
        return None
    parents = np.asarray(parents, dtype=np.int64)
    pairs = np.zeros((len(parents), len(parents)))
    for v in np.flatnonzero(roots > 0):
        above, j = [], parents[v]
        while j >= 0:
            above.append(j)
            j = parents[j]
        below = subtree_mask(parents, [v])
        pairs[np.ix_(above, below)] = pairs[np.ix_(below, above)] = roots[v]
    return pairs


def limb_of_joint(parents: np.ndarray, roots: np.ndarray | None) -> np.ndarray | None:
    """(J,) of each joint the limb root (`roots` > 0) whose subtree holds it, -1 elsewhere (the
    trunk, the head, a leg); None without roots."""
    if roots is None or not np.any(roots > 0):
        return None
    parents = np.asarray(parents, dtype=np.int64)
    limb = np.full(len(parents), -1, dtype=np.int64)
    for v in np.flatnonzero(roots > 0):
        limb[subtree_mask(parents, [v])] = v
    return limb


def facing_factors(pts: np.ndarray, normals: np.ndarray, dist: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(P,) how much farther a limb's bones count from each point: 1 + facing_gain x (facing_cos - cos)
    where cos, between the point's normal and the direction to it from its nearest bone (of the limb's
    bones a -> b, their (B, P) distances `dist`), is below facing_cos: the limb is then outside the surface
    there (the flank under the armpit faces the arm), as bone heat's rays to that bone would cross
    the arm's own skin; 1 elsewhere (the limb's own surface faces away from its bone, cos near 1)."""
    near = np.argmin(dist, axis=0)
    start = [a[:, k].take(near) for k in range(3)]  # (P,) planes an axis each, not (P, 3) rows: the same operations, in the same order
    ab = [b[:, k].take(near) - start[k] for k in range(3)]
    ll = dot3(ab, ab)
    t = np.clip(dot3([pts[:, k] - start[k] for k in range(3)], ab) / np.where(ll > 0, ll, 1.0), 0.0, 1.0)
    out = [pts[:, k] - (start[k] + t * ab[k]) for k in range(3)]
    cos = dot3(out, [normals[:, k] for k in range(3)]) / np.maximum(np.sqrt(dot3(out, out, in_order=True)), SKIN_THRESHOLDS.facing_min_distance)
    return np.minimum(1.0 + SKIN_THRESHOLDS.facing_gain * np.maximum(SKIN_THRESHOLDS.facing_cos - cos, 0.0), SKIN_THRESHOLDS.facing_most)


def root_chain(parents: np.ndarray, roots: np.ndarray | None, joint_roles: np.ndarray) -> np.ndarray:
    """(J,) each limb root (`roots` > 0) and its ancestors of the limb's own role (a rig's clavicle
    and shoulder-blade joints): the bones a torso-labelled vertex may follow besides the trunk's, so
    the torso's contours that reach over the arm's start (a scan's shoulder) still blend into it there."""
    parents = np.asarray(parents, dtype=np.int64)
    roles = np.asarray(joint_roles, dtype=np.int64)
    chain = np.zeros(len(parents), dtype=bool)
    for v in np.flatnonzero(np.asarray(roots) > 0) if roots is not None else ():
        j = v
        while j >= 0 and roles[j] == roles[v]:
            chain[j] = True
            j = parents[j]
    return chain


def face_limbs(dj: np.ndarray, dist: np.ndarray, pts: np.ndarray, normals: np.ndarray, bones) -> None:
    """Where the surface faces a limb whose owners `bones` (a `gaussian.BoneSet`) holds beside
    others: its nearest owner's distance in `dj` (owners, P) `facing_factors` times as far, the same
    square added to its other owners' (the limb's own blends stay), in place. Only at points where
    the limb and the others are within facing_most of each other (`dist` (B, P) squared distances, the
    roots taken of those points' only): elsewhere one side
    keeps the point whatever the factor (and the limb's own surface is not measured)."""
    for v in sorted(set(bones.limb.tolist()) - {-1}):  # (a few owners: a set, not a sort's calls; np.unique would load numpy.ma)
        mine = bones.limb == v
        if mine.all():
            continue
        near, other = _split_minima(dj, mine)
        at = ((other < SKIN_THRESHOLDS.facing_most * near) & (near < SKIN_THRESHOLDS.facing_most * other)).nonzero()[0]
        if not len(at):
            continue
        rows = np.repeat(mine, bones.widths).nonzero()[0]
        factor = facing_factors(pts.take(at, axis=0), normals.take(at, axis=0), np.sqrt(dist[rows[:, None], at]), bones.a[rows], bones.b[rows])
        own = mine.nonzero()[0][:, None]  # (an outer index with `at`: np.ix_'s, without its call)
        sub = dj[own, at]
        dj[own, at] = np.sqrt(sub * sub + (factor * factor - 1.0) * near[at] * near[at])


def _split_minima(dj: np.ndarray, mine: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per column of `dj` (rows, P) the least of the rows `mine` and of the others (both some): on
    views of the rows when `mine` is one run (a limb's subtree in the joints' depth-first order),
    else of the rows taken (a minimum is exact in any order and grouping: the same bits as a
    masked one, without its copies)."""
    rows = mine.nonzero()[0]
    lo, hi = int(rows[0]), int(rows[-1]) + 1
    if hi - lo != len(rows):
        return dj.take(rows, axis=0).min(axis=0), dj.take((~mine).nonzero()[0], axis=0).min(axis=0)
    near = dj[lo:hi].min(axis=0)
    parts = [dj[part].min(axis=0) for part in (slice(0, lo), slice(hi, len(dj))) if part.stop > part.start]
    return near, parts[0] if len(parts) == 1 else np.minimum(parts[0], parts[1], out=parts[0])


def near_roots(points: np.ndarray, positions: np.ndarray, roots: np.ndarray | None) -> np.ndarray:
    """(P,) points within head_root_reach of a limb's radius from a limb root joint (`roots` > 0):
    where a head-labelled point is a neck contour spilling over the shoulder (a box figure's chest top,
    the artist's half-and-half blend there), not the head itself (four or more radii away)."""
    near = np.zeros(len(points), dtype=bool)
    for v in np.flatnonzero(np.asarray(roots) > 0) if roots is not None else ():
        near |= np.linalg.norm(points - positions[v], axis=1) <= SKIN_THRESHOLDS.head_root_reach * roots[v]
    return near


def head_near_roots(labels: np.ndarray, pts: np.ndarray, joint_positions: np.ndarray, roots: np.ndarray | None) -> np.ndarray:
    """Labels with the head-labelled points near a limb's root (`near_roots`: a neck contour spilling over
    the shoulder, a box figure's chest top) made torso: they may then follow the limb's root chain
    (`root_chain`) as the torso's do, and blend there half and half as the artists paint them."""
    head = np.flatnonzero(labels == ROLE_INDEX["head"])
    if roots is None or not np.any(roots > 0) or not len(head):
        return labels
    near = head[near_roots(pts[head], joint_positions, roots)]
    if not len(near):
        return labels
    labels = labels.copy()
    labels[near] = ROLE_INDEX["spine"]
    return labels
