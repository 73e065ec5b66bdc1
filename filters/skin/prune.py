"""Fewer (bone, point) pairs for the Gaussian ATTACH (`gaussian.skin_vertices`): a label's points in
spatially compact cells, each measuring only the owners (joints) whose Gaussian can matter there. An
owner is left out of a cell only where a bound puts its weight below e^-prune_exponent of the nearest's
(the nearest weighs exp(0) = 1, so such a weight never moves a float64 sum of the top weights, and
`final_weights` drops it): the weights' bits are those of every owner measured. The bound: a lower
bound on the owner's distance (the cell's ball about its centre), an upper bound on the nearest's with
every term that only adds distance (past_end, tie_past_end, `face_limbs`' facing_most) at its largest."""
from __future__ import annotations

from typing import Callable, Iterator

import numpy as np

from lazyrig.mesh.vec import dot3, unique
from lazyrig.skin.thresholds import SKIN_THRESHOLDS
from lazyrig.skin.weights import MAX_INFLUENCES

MORTON_BITS = 10  # not tuning: per axis of the spatial key
SPREAD = sum(((np.arange(2 ** MORTON_BITS, dtype=np.uint32) >> i) & 1) << (3 * i) for i in range(MORTON_BITS)).astype(np.uint32)  # bit i -> bit 3i


def spatial_order(points: np.ndarray) -> np.ndarray:
    """(P,) the points by their Morton (Z-order) key on a 2^10 grid over their box (each axis' bits
    spread by a table): runs of consecutive points lie near each other (a mesh-only order, so a
    prepared mesh remembers it; equal keys in index order)."""
    if len(points) == 0:
        return np.zeros(0, dtype=np.int64)
    lo = points.min(axis=0)
    span = max(float((points.max(axis=0) - lo).max()), 1e-300)
    q = np.minimum(((points - lo) * ((2 ** MORTON_BITS - 1) / span)).astype(np.intp), 2 ** MORTON_BITS - 1)
    key = SPREAD[q[:, 0]]
    key |= SPREAD[q[:, 1]] << 1
    key |= SPREAD[q[:, 2]] << 2
    return np.argsort(key, kind="stable")


def label_blocks(rows: np.ndarray, spatial: Callable[[], np.ndarray], pts: np.ndarray, sigma: np.ndarray,
                 past: np.ndarray | None, bones, normals: bool,
                 ties: list) -> Iterator[tuple[np.ndarray, object, bool | None, bool]]:
    """The blocks (rows, bones, uniform, collect) that weigh a label's `rows` (index order) against its
    `bones` (a `gaussian.BoneSet`): the plain blocks (gaussian_block entries, rows in order) on a label
    too small to gain, else per run of cells the owners it keeps (`bones.of_owners`: their
    BoneSet), then the rows in `ties` (appended by the caller from the blocks marked `collect`: a fourth
    weight equal to a fifth, whose joint is argpartition's over every owner) against every owner. `uniform`: False where a block must
    take past_end's mixed rounding (`gaussian._past_end_squares`), so every row has its plain block's
    bits. `spatial()`: the points in spatial order; `past` (P,): each point's past_end factor
    (`gaussian.skin_vertices`'; None: no floor, so neither past_end nor tie_past_end); `normals`: given
    (`face_limbs` may act)."""
    plain = max(1, SKIN_THRESHOLDS.gaussian_block // len(bones.cols))
    if len(bones.owners) < SKIN_THRESHOLDS.prune_owners or len(rows) * len(bones.cols) < SKIN_THRESHOLDS.prune_pairs:
        for s in range(0, len(rows), plain):
            yield rows[s : s + plain], bones, None, False
        return
    reach = 0.0 if past is None else max(SKIN_THRESHOLDS.past_end, SKIN_THRESHOLDS.tie_past_end)  # the most a distance grows past an end
    mixed = _mixed_rows(rows, past, plain, len(pts))
    order = spatial()
    mine = np.zeros(len(pts), dtype=bool)
    mine[rows] = True
    near = order[mine[order]]  # the label's rows in spatial order
    facing = normals and bool((bones.limb >= 0).any())
    for cut, keep in _runs(pts.take(near, axis=0), sigma[near], bones, facing, reach):
        kept = bones.of_owners(keep)  # each kept owner with all its bones
        yield from _split(np.sort(near[cut]), mixed, kept, max(1, SKIN_THRESHOLDS.gaussian_block // len(kept.cols)), True)
    if ties:
        yield from _split(unique(np.concatenate(ties)), mixed, bones, plain, False)  # (np.unique loads numpy.ma: ~30 M instructions of a new motion's command)


def _split(rows: np.ndarray, mixed: np.ndarray, bones, block: int, collect: bool):
    """Blocks of `rows` by past_end's rounding: the rows of mixed plain blocks (forced mixed), the others."""
    for part, uniform in ((rows[mixed[rows]], False), (rows[~mixed[rows]], None)):
        for s in range(0, len(part), block):
            yield part[s : s + block], bones, uniform, collect


def _mixed_rows(rows: np.ndarray, past: np.ndarray | None, plain: int, n: int) -> np.ndarray:
    """(n,) the rows whose plain block (`plain` rows in index order) holds pasts that differ: there
    `_past_end_squares` rounds by its mixed form (a row of past 0 adds 0 either way)."""
    out = np.zeros(n, dtype=bool)
    if past is None or len(rows) == 0:
        return out
    p = past[rows]
    starts = np.arange(0, len(rows), plain)
    differ = np.minimum.reduceat(p, starts) != np.maximum.reduceat(p, starts)
    out[rows] = np.repeat(differ, np.diff(np.append(starts, len(rows))))
    return out


def _runs(pts: np.ndarray, sigma: np.ndarray, bones, facing: bool, reach: float) -> list[tuple[np.ndarray, np.ndarray]]:
    """Runs of cells (prune_cell points consecutive in spatial order) and the owners each keeps: the
    cells ordered by their owner sets (alike sets side by side), then merged while one block of their
    union costs less than two (`_merged`). Each run: its points' positions, its owner mask."""
    starts = np.arange(0, len(pts), SKIN_THRESHOLDS.prune_cell)
    keep = _kept_owners(pts, sigma, starts, bones, facing, reach)
    count = np.diff(np.append(starts, len(pts)))
    masks = [int.from_bytes(c.tobytes(), "big") for c in np.packbits(keep, axis=0).T]
    by_set = sorted(range(len(masks)), key=masks.__getitem__)
    cuts = _merged([masks[i] for i in by_set], count[by_set].tolist(), SKIN_THRESHOLDS.prune_call_pairs)
    run = np.empty(len(masks), dtype=np.int64)
    for k, (s, e) in enumerate(cuts):
        run[by_set[s:e]] = k
    of_point = np.repeat(run, count)
    at = np.argsort(of_point, kind="stable")
    ends = np.cumsum(np.bincount(run, count, minlength=len(cuts)).astype(np.int64))
    return [(at[e - n : e], keep[:, run == k].any(axis=1)) for k, (e, n) in enumerate(zip(ends, np.diff(ends, prepend=0)))]


def _merged(masks: list[int], count: list[int], overhead: int) -> list[tuple[int, int]]:
    """Greedy runs (first, end) of the cells with owner bit masks `masks` in their order: a cell joins the run
    before it while (owners of the union) x (points) costs no more than apart plus one call's `overhead`."""
    cuts, start, union, n, cost = [], 0, masks[0], count[0], masks[0].bit_count() * count[0]
    for i in range(1, len(masks)):
        both = union | masks[i]
        own = masks[i].bit_count() * count[i]
        if both.bit_count() * (n + count[i]) <= cost + own + overhead:
            union, n = both, n + count[i]
            cost = union.bit_count() * n
        else:
            cuts.append((start, i))
            start, union, n, cost = i, masks[i], count[i], own
    cuts.append((start, len(masks)))
    return cuts


def _kept_owners(pts: np.ndarray, sigma: np.ndarray, starts: np.ndarray, bones, facing: bool, reach: float) -> np.ndarray:
    """(owners, cells) the owners a cell must measure: all but those whose least distance there (to
    the cell's centre less its radius) is beyond the bound on the nearest's (its distance at the centre
    plus the radius, past_end and facing_most at their most) by prune_exponent Gaussian widths (the widest
    the cell's points and the caps next to its possible nearest owners allow); at
    least the MAX_INFLUENCES + 1 least far (`top_of_exponents`' argmax path, as every owner takes)."""
    count = np.diff(np.append(starts, len(pts)))
    centre, radius = _cells(pts, starts, count)
    widest = np.maximum.reduceat(sigma, starts)
    plain, beyond = _centre_distances(centre, bones.a, bones.b)
    slack = SKIN_THRESHOLDS.prune_slack
    low = np.minimum.reduceat(np.maximum(plain - radius - slack, 0.0), bones.starts, axis=0)
    near_bone = np.argmin(plain * plain + reach * beyond * beyond, axis=0)  # (cells,) the likely nearest bone at the centre
    nearest = _most_distance(pts, bones.a[near_bone], bones.b[near_bone], count, reach) + slack  # each cell's nearest at most this far
    grows, reads = _facing_reach(low <= nearest, bones.limb, facing)
    width = np.minimum(widest, _widest_cap(bones.cap, low <= grows * nearest))  # the blend's width s is at most the point's and the cap's
    keep = (low <= reads * nearest) | (low * low <= (grows * nearest) ** 2 + 2.0 * SKIN_THRESHOLDS.prune_exponent * width ** 2)
    least = min(len(low) - 1, MAX_INFLUENCES)
    keep |= low <= np.partition(low, least, axis=0)[least]
    return keep


def _cells(pts: np.ndarray, starts: np.ndarray, count: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(cells, 3) each cell's centre (its points' mean) and (cells,) its radius about it: an axis at a time ((P,)
    planes, not (P, 3) rows through the buffered loop), the sums in the order of the row forms (the same bits)."""
    centre = np.stack([np.add.reduceat(pts[:, k], starts) for k in range(3)], axis=1)
    centre /= count[:, None]
    x = [pts[:, k] - np.repeat(centre[:, k], count) for k in range(3)]
    return centre, np.sqrt(np.maximum.reduceat(dot3(x, x, in_order=True), starts))  # (((pts - centre) ** 2).sum(axis=1)'s order)


def _facing_reach(may_be_nearest: np.ndarray, limb: np.ndarray, facing: bool) -> tuple[np.ndarray, np.ndarray]:
    """(cells,) how far `face_limbs` may push a cell's nearest distance out (facing_most where an owner of a
    limb may be the nearest, `may_be_nearest` (owners, cells); 1 elsewhere: an owner off the limbs is never
    moved), and within what multiple of the nearest an owner may decide whether it acts (the limb's and the
    others' least distances within facing_most of the least, which may have grown so: kept, it acts alike)."""
    f = SKIN_THRESHOLDS.facing_most
    if not facing:
        return np.ones(may_be_nearest.shape[1]), np.ones(may_be_nearest.shape[1])
    grows = np.where((may_be_nearest & (limb >= 0)[:, None]).any(axis=0), f, 1.0)
    return grows, grows * f


def _centre_distances(c: np.ndarray, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(B, C) each centre's distance to each segment a -> b, and its distance beyond the segment's
    ends along it (0 beside it): the terms past_end and tie_past_end weigh."""
    ab = b - a
    ll = np.einsum("bk,bk->b", ab, ab)
    t = ((c @ ab.T) - np.einsum("bk,bk->b", a, ab)).T / np.where(ll > 0, ll, 1.0)[:, None]
    inside = np.clip(t, 0.0, 1.0)
    x = [c[None, :, k] - (a[:, k, None] + inside * ab[:, k, None]) for k in range(3)]  # (B, C) planes an axis each, not (B, C, 3)
    plain = np.sqrt(dot3(x, x, in_order=True))  # (((c - closest) ** 2).sum(axis=2)'s order)
    return plain, np.abs(t - inside) * np.sqrt(ll)[:, None]


def _widest_cap(cap: np.ndarray, nearest: np.ndarray) -> np.ndarray:
    """(owners, cells) the widest blend `cap` (owners, owners) allows each owner next to any owner that may
    be a cell's nearest (`nearest` (owners, cells)): `_falloff_exponent` caps s by cap[u, nearest]."""
    return np.where(nearest[None, :, :], cap[:, :, None], 0.0).max(axis=1)


def _most_distance(pts: np.ndarray, a: np.ndarray, b: np.ndarray, count: np.ndarray, reach: float) -> np.ndarray:
    """(cells,) the farthest any of a cell's points (`count` each, in order) is from the cell's bone
    a -> b, its distance beyond the bone's ends counted 1 + `reach` times in the square (the most
    past_end or tie_past_end add): a bound on each point's nearest distance."""
    ab = b - a
    x = [pts[:, k] - np.repeat(a[:, k], count) for k in range(3)]  # (P,) planes an axis each, not (P, 3) rows
    d = [np.repeat(ab[:, k], count) for k in range(3)]
    ll = dot3(d, d)
    t = dot3(x, d)
    t /= np.where(ll > 0, ll, 1.0)
    inside = np.clip(t, 0.0, 1.0)
    e2 = None
    for k in range(3):  # ((pts - a - inside x ab) ** 2).sum(axis=1): its columns added in order
        x[k] -= inside * d[k]
        x[k] *= x[k]
        e2 = x[k] if e2 is None else np.add(e2, x[k], out=e2)
    e2 += reach * (t - inside) ** 2 * ll
    return np.sqrt(np.maximum.reduceat(e2, np.cumsum(count) - count))
