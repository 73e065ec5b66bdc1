"""Extra limbs: parts of the surface the humanoid chains do not explain (a tail, wings, a second
pair of arms), found after FITTING so they are left out of the fit and named instead of refused.

A working vertex is explained by the humanoid when it lies within `explain_radii` section radii
(plus `explain_margin`) of its nearest chain candidate; the unexplained vertices, joined through
the faces they share, form parts; a part reaching at least `extra_min_length` from where it
leaves the humanoid's envelope is an extra limb. It attaches where its proximal axis, followed
on from its tip through there, enters the torso (`_attachment`); its length is from there to
its tip. Kind, side and pairing are read where it leaves the envelope (its ring). Its kind comes from general geometric evidence, in this order:
- wings: a flat, broad lobe (its thinnest spread under `flat_ratio` of the middle one, the
  middle one over `broad_ratio` of the longest) attached behind the spine;
- tail: attached in the middle (`tail_max_offset` of the mirror plane) at the pelvis (between
  `tail_min_below_crotch` below the crotch and `tail_max_above_root` above the root), pointing
  backwards (`tail_min_backwards`);
- arms: a lateral part leaving the torso above the crotch whose ring mirrors another lateral
  part's (`pair_tol`): a further pair of arms;
- limb: anything else.
A part whose tip stays within `extra_min_torso_radii` torso radii of the spine hugs the torso
(armour, a loose inner shell, clothing) and is no limb either. Parts attached to the head (their attachment nearest a head candidate, or more than
`extra_max_above_neck` above the neck: hair, ears, horns, a hood) are head parts, not limbs:
they keep the head's skinning and are not named.
"""
from __future__ import annotations

import numpy as np

from lazyrig.mesh.loopgraph import components
from lazyrig.mesh.nearest import NearestCandidates, kd_tree, nearest_rows
from lazyrig.mesh.thresholds import MESH_THRESHOLDS as TOL
from lazyrig.model.prepared import ExtraLimb

MIN_SPREAD = 1e-12  # not tuning: guards the spread ratios of a degenerate part


def chain_radii(radius: np.ndarray, chains: list) -> tuple[np.ndarray, np.ndarray]:
    """Every chain candidate (ids) with a section radius: synthetic candidates (radius 0) take
    the radius interpolated along their chain between its sectioned ones."""
    ids, radii = [], []
    for _, _, chain in chains:
        chain = np.asarray(chain, dtype=np.int64)
        r = radius[chain]
        known = np.flatnonzero(r > 0)
        ids.append(chain)
        radii.append(np.interp(np.arange(len(chain)), known, r[known]) if known.size else r)
    return np.concatenate(ids), np.concatenate(radii)


def unexplained(v: np.ndarray, positions: np.ndarray, radius: np.ndarray, chains: list,
                nearest: NearestCandidates | None = None) -> np.ndarray:
    """Vertices farther from their nearest chain candidate than that candidate's chain explains
    (`nearest`: mesh.nearest's answer for these chains, when the caller has it)."""
    ids, r = chain_radii(radius, chains)
    points = positions[ids]
    if nearest is not None and np.array_equal(nearest.points, points):
        d, near = nearest_rows(nearest, points, np.arange(len(points)), v)
    else:
        d, near = kd_tree(points).query(v)
    return d > TOL.explain_radii * r[near] + TOL.explain_margin


def _parts(f: np.ndarray, free: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """Connected parts of the free vertices (through faces whose corners are all free): (vertex ids, face ids)."""
    faces = np.flatnonzero(free[f[:, 0]] & free[f[:, 1]] & free[f[:, 2]])  # .all(axis=1), column by column (a reduction over three is slow)
    if faces.size == 0:
        return []
    tri = f[faces]
    rows = np.concatenate([tri[:, 0], tri[:, 1], tri[:, 2]])
    cols = np.concatenate([tri[:, 1], tri[:, 2], tri[:, 0]])
    _, label = components(rows, cols, len(free))  # scipy's undirected connected_components labels, without its set-up
    used = np.unique(tri)
    out = []
    for lab in np.unique(label[used]):
        verts = used[label[used] == lab]
        out.append((verts, faces[label[tri[:, 0]] == lab]))
    return out


def _bordering(f: np.ndarray, free: np.ndarray) -> np.ndarray:
    """(V,) the vertices that are a corner of a face with an explained corner: a part's vertex
    shares a face with explained ones exactly when it is one of them (the face then touches the
    part through that very vertex), so every part's ring is read from this one mask."""
    touching = ~(free[f[:, 0]] & free[f[:, 1]] & free[f[:, 2]])  # not .all(axis=1): column by column
    out = np.zeros(len(free), dtype=bool)
    out[np.compress(touching, f, axis=0).reshape(-1)] = True
    return out


def _ring_and_tip(v: np.ndarray, bordering: np.ndarray, verts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Where a part (its vertex ids, ascending) leaves the humanoid's envelope (mean of its
    vertices sharing a face with explained ones, `_bordering`) and its tip (its vertex farthest
    from there)."""
    ring = verts[bordering[verts]]  # ascending and unique, as np.intersect1d gives them
    start = v[ring].mean(axis=0) if ring.size else v[verts].mean(axis=0)
    tip = v[verts[int(np.argmax(np.linalg.norm(v[verts] - start, axis=1)))]]
    return start, tip


def _attachment(ring: np.ndarray, tip: np.ndarray, torso: np.ndarray, torso_r: np.ndarray) -> np.ndarray:
    """Where a part joins the torso: the line from its tip through the ring followed on towards
    the body until it comes within a torso radius of the spine (at most `attach_reach`); the
    ring itself when it is already there or the line misses the torso."""
    d = (ring - tip) / max(float(np.linalg.norm(ring - tip)), MIN_SPREAD)

    ray = ring + np.arange(0.0, TOL.attach_reach + TOL.limb_step, TOL.limb_step)[:, None] * d
    dist, idx = kd_tree(torso).query(ray)
    inside = np.flatnonzero(dist <= torso_r[idx])
    return ray[inside[0]] if inside.size else ring


def _spreads(points: np.ndarray) -> np.ndarray:
    """Standard deviations of a part's vertices along its principal axes, largest first."""
    return np.linalg.svd(points - points.mean(axis=0), compute_uv=False) / np.sqrt(max(len(points), 1))


def _side(attach: np.ndarray, mid_x: float) -> int:
    """+1 left, -1 right, 0 in the middle (working frame: +X is the character's left)."""
    dx = float(attach[0] - mid_x)
    return 0 if abs(dx) <= TOL.side_offset else (1 if dx > 0 else -1)


def _kind(points: np.ndarray, attach: np.ndarray, tip: np.ndarray, spine: np.ndarray, heights: dict) -> str:
    """wings, tail or limb, from the part's shape, where it attaches and where it points (the
    pairing into arms comes after)."""
    s = np.maximum(_spreads(points), MIN_SPREAD)
    flat = s[2] / s[1] < TOL.flat_ratio and s[1] / s[0] > TOL.broad_ratio
    spine_at = spine[int(np.argmin(np.abs(spine[:, 1] - attach[1])))]
    behind = attach[2] < spine_at[2]
    if flat and behind:
        return "wings"
    direction = (tip - attach) / max(float(np.linalg.norm(tip - attach)), MIN_SPREAD)
    pelvis = heights["crotch_y"] - TOL.tail_min_below_crotch <= attach[1] <= heights["root_y"] + TOL.tail_max_above_root
    middle = abs(attach[0] - spine_at[0]) <= TOL.tail_max_offset
    if pelvis and middle and -direction[2] >= TOL.tail_min_backwards:
        return "tail"
    return "limb"


def _pair_arms(limbs: list[dict], mid_x: float, crotch_y: float) -> None:
    """Lateral limbs leaving the body above the crotch whose rings mirror each other: a pair of arms."""
    lateral = [i for i, d in enumerate(limbs) if d["kind"] == "limb" and d["side"] != 0 and d["ring"][1] > crotch_y]
    for i in lateral:
        if limbs[i]["kind"] != "limb":
            continue
        mirrored = limbs[i]["ring"] * np.array([-1.0, 1.0, 1.0]) + np.array([2.0 * mid_x, 0.0, 0.0])
        for j in lateral:
            if j != i and limbs[j]["kind"] == "limb" and limbs[j]["side"] == -limbs[i]["side"] \
                    and np.linalg.norm(limbs[j]["ring"] - mirrored) <= TOL.pair_tol:
                limbs[i]["kind"] = limbs[j]["kind"] = "arms"
                break


def _on_head(attach: np.ndarray, positions: np.ndarray, chains: list, neck_y: float) -> bool:
    """Whether a part hangs from the head (hair, ears, horns) rather than from the body."""
    if attach[1] > neck_y + TOL.extra_max_above_neck:
        return True
    ids = np.concatenate([np.asarray(c, dtype=np.int64) for _, _, c in chains])
    head = np.concatenate([np.full(len(c), role == "head") for role, _, c in chains])
    nearest = int(np.argmin(np.linalg.norm(positions[ids] - attach, axis=1)))
    return bool(head[nearest]) and not np.any((ids == ids[nearest]) & ~head)  # the neck junction is the spine's too


def find_extra_limbs(v: np.ndarray, f: np.ndarray, positions: np.ndarray, radius: np.ndarray, chains: list,
                     heights: dict, nearest: NearestCandidates | None = None) -> tuple[ExtraLimb, ...]:
    """The extra limbs of a fitted body (working frame), ordered by kind, side and height."""
    free = unexplained(v, positions, radius, chains, nearest)
    spine = positions[[i for role, _, ids in chains if role in ("spine", "head") for i in ids]]
    torso_ids = np.concatenate([np.asarray(ids, dtype=np.int64) for role, _, ids in chains if role == "spine"])
    torso_rs = chain_radii(radius, [c for c in chains if c[0] == "spine"])[1]
    torso_r = float(np.median(torso_rs))
    mid_x = float(np.median(spine[:, 0]))
    limbs = []
    parts = _parts(f, free)
    bordering = _bordering(f, free) if parts else None
    for verts, faces in parts:
        ring, tip = _ring_and_tip(v, bordering, verts)
        length = float(np.linalg.norm(tip - ring))
        out = float(np.linalg.norm(positions[torso_ids] - tip, axis=1).min())
        if length < TOL.extra_min_length or len(faces) < TOL.extra_min_faces or out < TOL.extra_min_torso_radii * torso_r \
                or _on_head(ring, positions, chains, heights["neck_y"]):
            continue
        attach = _attachment(ring, tip, positions[torso_ids], torso_rs)
        limbs.append({"kind": _kind(v[verts], ring, tip, spine, heights), "side": _side(ring, mid_x), "ring": ring, "attach": attach,
                      "tip": tip, "length": float(np.linalg.norm(tip - attach)), "faces": int(len(faces)), "vertex_ids": verts})
    _pair_arms(limbs, mid_x, heights["crotch_y"])
    limbs.sort(key=lambda d: (d["kind"], -d["side"], -float(d["attach"][1])))
    return tuple(ExtraLimb(d["kind"], d["side"], d["attach"], d["tip"], d["length"], d["faces"], d["vertex_ids"]) for d in limbs)
