"""Measures along a chain polyline (attachment first) with its contour radii: arc length,
points at an arc position, the nearest point, narrowings and bends (MATCH's mesh evidence)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lazyrig.fit.thresholds import FIT_THRESHOLDS, FitThresholds
from lazyrig.mesh.vec import median, percentile


def arc_lengths(poly: np.ndarray) -> np.ndarray:
    """Cumulative arc length along a polyline, starting at 0 (the one polyline arc length)."""
    if len(poly) < 2:
        return np.zeros(len(poly))
    return np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(poly, axis=0), axis=1))]


def point_at_arc(poly: np.ndarray, arc: np.ndarray, s: float) -> np.ndarray:
    """The point at arc length `s` along the polyline (clamped)."""
    s = float(np.clip(s, 0.0, arc[-1]))
    return np.array([np.interp(s, arc, poly[:, k]) for k in range(3)])


def nearest_on_polyline(poly: np.ndarray, p: np.ndarray, radius: np.ndarray) -> tuple[np.ndarray, float, float]:
    """Nearest point of the polyline to `p`, its distance, and the contour radius there (interpolated)."""
    if len(poly) == 1:
        return poly[0], float(np.linalg.norm(poly[0] - p)), float(radius[0])
    a, b = poly[:-1], poly[1:]
    ab = b - a
    ll = np.einsum("ij,ij->i", ab, ab)
    t = np.clip(np.einsum("ij,ij->i", p - a, ab) / np.where(ll > 0, ll, 1.0), 0.0, 1.0)
    q = a + t[:, None] * ab
    d = np.linalg.norm(q - p, axis=1)
    i = int(np.argmin(d))
    return q[i], float(d[i]), float(radius[i] + t[i] * (radius[i + 1] - radius[i]))


def nearest_on_polyline_many(poly: np.ndarray, points: np.ndarray, radius: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """`nearest_on_polyline` of every point (P, 3) at once: nearest points (P, 3), distances (P,)
    and radii (P,); the same arithmetic element by element, so the same bits."""
    points = np.asarray(points, dtype=np.float64)
    if len(poly) == 1:
        return (np.broadcast_to(poly[0], points.shape).copy(), np.linalg.norm(poly[0][None, :] - points, axis=1),
                np.full(len(points), float(radius[0])))
    a, b = poly[:-1], poly[1:]
    ab = b - a
    ll = np.einsum("ij,ij->i", ab, ab)
    t = np.clip(np.einsum("pij,ij->pi", points[:, None, :] - a[None], ab) / np.where(ll > 0, ll, 1.0), 0.0, 1.0)
    q = a[None] + t[:, :, None] * ab[None]
    d = np.linalg.norm(q - points[:, None, :], axis=2)
    i = np.argmin(d, axis=1)
    rows = np.arange(len(points))
    ti = t[rows, i]
    return q[rows, i], d[rows, i], radius[i] + ti * (radius[i + 1] - radius[i])


def nearest_on_polylines(polys: list, radii: list, points: np.ndarray) -> list:
    """`nearest_on_polyline_many` of `points` on each polyline of `polys` (radii alike), every
    polyline's segments in one pass: the same arithmetic element by element, each polyline's own
    nearest segment (the first on ties), so the same bits as one call per polyline."""
    points = np.asarray(points, dtype=np.float64)
    out = [nearest_on_polyline_many(p, points, r) if len(p) == 1 else None for p, r in zip(polys, radii)]
    multi = [k for k, p in enumerate(polys) if len(p) > 1]
    if not multi:
        return out
    a = np.concatenate([polys[k][:-1] for k in multi])
    ab = np.concatenate([polys[k][1:] for k in multi]) - a
    ll = np.einsum("ij,ij->i", ab, ab)
    t = np.clip(np.einsum("pij,ij->pi", points[:, None, :] - a[None], ab) / np.where(ll > 0, ll, 1.0), 0.0, 1.0)
    q = a[None] + t[:, :, None] * ab[None]
    d = np.linalg.norm(q - points[:, None, :], axis=2)
    rows, s0 = np.arange(len(points)), 0
    for k in multi:
        n = len(polys[k]) - 1
        i = np.argmin(d[:, s0 : s0 + n], axis=1)
        at, ti, radius = s0 + i, t[rows, s0 + i], radii[k]
        out[k] = (q[rows, at], d[rows, at], radius[i] + ti * (radius[i + 1] - radius[i]))
        s0 += n
    return out


@dataclass(frozen=True, eq=False)
class PolylineSegments:
    """Every segment of some polylines, in their order (a one-point polyline: one segment of length
    0), a row per coordinate, for `nearest_on_segments`: made once per mesh for its chains."""

    polys: tuple  # the polylines (attachment first)
    radii: tuple  # their contour radii
    a: np.ndarray  # (3, S) each segment's start
    ab: np.ndarray  # (3, S) from its start to its end
    den: np.ndarray  # (S,) its squared length, 1 where 0 (`nearest_on_polylines`' divisor, the same bits)
    r0: np.ndarray  # (S,) the radius at its start
    dr: np.ndarray  # (S,) the radius's change along it
    single: np.ndarray  # (S,) bool: the segment of a one-point polyline


def polyline_segments(polys: list, radii: list) -> PolylineSegments:
    """`PolylineSegments` of `polys` (radii alike); the squared lengths as `nearest_on_polylines` makes them."""
    one = [len(p) == 1 for p in polys]
    a = np.concatenate([p if o else p[:-1] for p, o in zip(polys, one)])
    ab = np.concatenate([np.zeros((1, 3)) if o else p[1:] - p[:-1] for p, o in zip(polys, one)])
    single = np.concatenate([np.full(1 if o else len(p) - 1, o) for p, o in zip(polys, one)])
    ll = np.zeros(len(a))
    multi = [p for p, o in zip(polys, one) if not o]
    if multi:  # one einsum over the many-point polylines' segments, as nearest_on_polylines' own
        m_a = np.concatenate([p[:-1] for p in multi])
        m_ab = np.concatenate([p[1:] for p in multi]) - m_a
        ll[~single] = np.einsum("ij,ij->i", m_ab, m_ab)
    r0 = np.concatenate([r[:1] if o else r[:-1] for r, o in zip(radii, one)])
    dr = np.concatenate([np.zeros(1) if o else r[1:] - r[:-1] for r, o in zip(radii, one)])
    return PolylineSegments(polys=tuple(polys), radii=tuple(radii), a=np.ascontiguousarray(a.T),
                            ab=np.ascontiguousarray(ab.T), den=np.where(ll > 0, ll, 1.0), r0=r0, dr=dr, single=single)


def nearest_on_segments(seg: PolylineSegments, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """(nearest points (P, 3), distances (P,), radii there (P,)) of `points` on all of `seg`'s
    polylines at once: the nearest polyline's own answer (the first polyline and its first segment
    on a tie), the bits of `nearest_on_polylines`' (a coordinate per array, the sums in
    np.einsum's and np.linalg.norm's order); None when a distance is NaN (the caller's own rule)."""
    p = np.asarray(points, dtype=np.float64)
    px, py, pz = p[:, 0, None], p[:, 1, None], p[:, 2, None]
    a, ab = seg.a, seg.ab
    dot = ((px - a[0]) * ab[0] + (pz - a[2]) * ab[2]) + (py - a[1]) * ab[1]  # einsum("pij,ij->pi")'s order
    t = np.clip(dot / seg.den, 0.0, 1.0)
    e0, e1, e2 = (a[0] + t * ab[0]) - px, (a[1] + t * ab[1]) - py, (a[2] + t * ab[2]) - pz
    dist = np.sqrt((e0 * e0 + e1 * e1) + e2 * e2)  # np.linalg.norm's order
    at = np.argmin(dist, axis=1)  # a row with a NaN gives a NaN index
    rows = np.arange(len(p))
    d = dist[rows, at]
    if np.isnan(d).any():
        return None
    ta = t[rows, at]
    q = (a[:, at] + ta * ab[:, at]).T
    one = seg.single[at]
    q[one] = a[:, at[one]].T  # a one-point polyline's answer is its point
    return q, d, seg.r0[at] + ta * seg.dr[at]


def smooth(values: np.ndarray, width: int = 2) -> np.ndarray:
    """Moving average over 2 * width + 1 contours (edges padded), so one noisy contour is no narrowing."""
    if len(values) < 2 * width + 1:
        return values.copy()
    kernel = np.ones(2 * width + 1) / (2 * width + 1)
    padded = np.pad(values, width, mode="edge")
    return np.convolve(padded, kernel, mode="valid")


def first_contour(radius: np.ndarray) -> int:
    """Index of the chain's first contour (radius > 0), 0 if none."""
    nz = np.flatnonzero(radius > 0)
    return int(nz[0]) if len(nz) else 0


def narrowest(radius: np.ndarray, arc: np.ndarray, s_lo: float, s_hi: float,
              thresholds: FitThresholds = FIT_THRESHOLDS) -> tuple[float, float]:
    """Arc position of the smallest (smoothed) radius within [s_lo, s_hi], and a confidence
    from how pronounced the narrowing is (relative drop against the window's larger radii)."""
    th = thresholds
    sel = np.flatnonzero((arc >= s_lo) & (arc <= s_hi) & (radius > 0))
    if len(sel) < 3:
        return 0.5 * (s_lo + s_hi), th.c_narrow_min
    r = smooth(radius)[sel]
    i = int(np.argmin(r))
    ref = percentile(r, th.narrow_ref_percentile)
    drop = (ref - r[i]) / max(percentile(r, th.narrow_ref_percentile), 1e-9)
    return float(arc[sel][i]), float(np.clip(th.c_narrow_base + 2.0 * drop, th.c_narrow_min, th.c_narrow_max))


def deepest_near(radius: np.ndarray, arc: np.ndarray, s: float, reach: int, steady: float) -> float:
    """Arc position of the narrowest contour within `reach` contours of arc position `s` when it is a dip of
    the raw radii (both neighbours contours, neither narrower) among radii that vary by at most `steady`
    (widest / narrowest), else `s`: the smoothed radius finds a narrowing, this its deepest contour; on a
    taper, beside a gap (radius 0) or where the radii jump (a rod entering a joint ball) the smoothed pick stays."""
    i = int(np.argmin(np.abs(arc - s)))
    near = np.arange(max(i - reach, 1), min(i + reach + 1, len(radius) - 1))
    near = near[radius[near] > 0]
    if not len(near) or radius[near].max() > steady * radius[near].min():
        return float(s)
    k = int(near[np.argmin(radius[near])])
    dip = min(radius[k - 1], radius[k + 1]) >= radius[k] and radius[k - 1] > 0 and radius[k + 1] > 0
    return float(arc[k]) if dip else float(s)


def bend_angles(poly: np.ndarray, arc: np.ndarray, window: float) -> np.ndarray:
    """Angle (radians) at each polyline point between the directions `window` (arc length)
    before and after it: where two fitted k-lines meet, the angle peaks."""
    before = np.stack([np.interp(arc - window, arc, poly[:, k]) for k in range(3)], axis=1)
    after = np.stack([np.interp(arc + window, arc, poly[:, k]) for k in range(3)], axis=1)
    a = poly - before
    b = after - poly
    na = np.linalg.norm(a, axis=1)
    nb = np.linalg.norm(b, axis=1)
    ok = (na > 0.5 * window) & (nb > 0.5 * window)
    cos = np.einsum("ij,ij->i", a, b) / np.where(ok, na * nb, 1.0)
    return np.where(ok, np.arccos(np.clip(cos, -1.0, 1.0)), 0.0)


def rod_radius(rad: np.ndarray, arc: np.ndarray, thresholds: FitThresholds = FIT_THRESHOLDS) -> float | None:
    """The radius of the thin rod the chain starts with (median over `rod_reach` from its first
    contour, under `rod_ratio` x the chain's median: a mechanical pivot, whose joint is where the
    rod starts), or None for a limb of anatomical proportions."""
    th = thresholds
    has = rad > 0
    if not has.any():
        return None
    i0 = first_contour(rad)
    rod = float(median(rad[has & (arc >= arc[i0]) & (arc <= arc[i0] + th.rod_reach)]))
    return rod if rod < th.rod_ratio * float(median(rad[has])) else None


@dataclass(frozen=True)
class RodEnd:
    """Where a chain's first thin rod ends (chain indices): the mechanical joint's `pivot` (the
    ball's widest contour, or the rod's end when it opens into a part that widens on), and
    `part`, the first widest contour past the rod's end (the next part at its full width)."""

    pivot: int
    part: int


def rod_end(rad: np.ndarray, arc: np.ndarray, thresholds: FitThresholds = FIT_THRESHOLDS) -> RodEnd | None:
    """The end of a chain's first thin rod (`RodEnd`): the ball's centre where the widening past
    the rod's end slows below `ball_growth` a section, when within `ball_reach_rods` of it; None
    when the chain starts with no rod or the rod never ends."""
    th = thresholds
    rod = rod_radius(rad, arc, th)
    if rod is None:
        return None
    wide = np.flatnonzero((rad > th.rod_end_growth * rod) & (arc > arc[first_contour(rad)]))
    if not len(wide):
        return None
    k = int(wide[0])
    while k + 1 < len(rad) and rad[k + 1] >= (1.0 + th.ball_growth) * rad[k] > 0:
        k += 1  # a ball's profile flattens at its equator, where a shell that swallows it may go on widening
    pivot = k if arc[k] - arc[int(wide[0])] <= th.ball_reach_rods * rod else int(wide[0])
    while k + 1 < len(rad) and rad[k + 1] >= rad[k] > 0:
        k += 1
    return RodEnd(pivot=pivot, part=k)
