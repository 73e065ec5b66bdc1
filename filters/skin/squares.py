"""Squared distances of points to bones for the Gaussian ATTACH (`lazyrig.skin.gaussian`): (bones, points)
planes one axis at a time, in the order np.linalg.norm and np.einsum sum them (their bits), with past_end's
term beyond a bone's joined ends."""
from __future__ import annotations

import numpy as np


def segment_distance(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(P, B) distance of each point to each segment a_b -> b_b (a view of `bone_distances`)."""
    return bone_distances(points, a, b).T


def bone_distances(points: np.ndarray, a: np.ndarray, b: np.ndarray, past: np.ndarray | None = None,
                   ends: np.ndarray | None = None, squared: bool = False, uniform: bool | None = None) -> np.ndarray:
    """(B, P) distance of each segment a_b -> b_b to each point. The closest points and their
    distances are taken one axis at a time ((B, P) planes, not (P, B, 3) stacks), summed in
    the order np.linalg.norm sums them; the projections' dot products too, in the order
    np.einsum("pbk,bk->pb") sums three terms, (x + z) + y: the same bits, no (P, B, 3) array.
    Bones by rows and points along them: long inner loops, written in place (4x faster than
    (P, B) planes of short rows, for the same values). Given `past` (P,) and `ends` (B, 2), a
    point's distance beyond a bone's joined end (its projection t outside [ends[0], ends[1]];
    -inf / inf: a free end) counts 1 + past times in the square (past_end). `squared`: the squares,
    whose square roots are the distances' bits (a caller takes them only of the minima it keeps:
    a correctly rounded sqrt is monotonic, so the root of a minimum is the minimum of the roots).
    `uniform` False: past_end's mixed rounding, whatever the pasts (`_past_end_squares`)."""
    ab = b - a
    ll = np.einsum("bk,bk->b", ab, ab)
    pt = np.ascontiguousarray(np.asarray(points, dtype=np.float64).T)
    ak, abk = a.T[:, :, None], ab.T[:, :, None]  # (3, B, 1)
    t = np.subtract(pt[0], ak[0])
    t *= abk[0]
    tmp = np.subtract(pt[2], ak[2])
    tmp *= abk[2]
    t += tmp
    np.subtract(pt[1], ak[1], out=tmp)
    tmp *= abk[1]
    t += tmp  # (x + z) + y
    t /= np.where(ll > 0, ll, 1.0)[:, None]
    past = past if past is not None and past.any() else None  # (a coarse mesh's points: none)
    raw, t = (t, np.maximum(t, 0.0)) if past is not None else (None, np.maximum(t, 0.0, out=t))  # the projections kept for past_end
    np.minimum(t, 1.0, out=t)  # np.clip(t, 0, 1), in two passes half as slow
    total = np.multiply(t, abk[0])  # the first square written in place: 0 + d0 is d0, so the
    total += ak[0]                   # sum of the three squares in order, without a zeroed array
    np.subtract(pt[0], total, out=total)
    total *= total
    for k in (1, 2):
        np.multiply(t, abk[k], out=tmp)
        tmp += ak[k]
        np.subtract(pt[k], tmp, out=tmp)
        tmp *= tmp
        total += tmp
    if past is not None:
        total += _past_end_squares(raw, t, ll, past, ends, uniform)
    return total if squared else np.sqrt(total, out=total)


def _past_end_squares(raw: np.ndarray, t: np.ndarray, ll: np.ndarray, past: np.ndarray, ends: np.ndarray,
                      uniform: bool | None = None) -> np.ndarray:
    """(B, P) past x the squared distance of each point beyond each bone's joined ends: (raw - t)^2
    |ab|^2 from the projections before (`raw`) and after the clamp to the bone, in place in `raw`;
    a free end's side (`ends` -inf / inf) is zeroed row by row (a few bones). Pasts all alike
    (unless `uniform` is False) are rounded as one factor in the root: a block's own bits."""
    raw -= t
    uniform = bool((past == past[0]).all()) if uniform is None else uniform
    raw *= np.sqrt(ll * (past[0] if uniform else 1.0))[:, None]
    for r in np.isinf(ends[:, 0]).nonzero()[0]:
        np.maximum(raw[r], 0.0, out=raw[r])
    for r in np.isinf(ends[:, 1]).nonzero()[0]:
        np.minimum(raw[r], 0.0, out=raw[r])
    raw *= raw
    if not uniform:
        raw *= past[None, :]
    return raw
