"""The re-cuts' face search without Python lists: of each (point, radius, plane) request, the
faces whose centre lies within the radius of the point (as the face-centre k-d tree's
`query_ball_point` gives them, in its order) that the plane may cross.

The k-d tree lists a ball's points in the order of its `indices` (a depth-first walk, the
lesser child first, visits the points by their position there), so the same faces in the same
order are the positions within the radius, ascending. Here those positions are found in
numpy: the centres in the tree's order, in blocks of BLOCK consecutive positions (a block's
points lie close together); a block is looked at when its bounding sphere reaches the ball and
the plane, and each of its faces is kept when its centre is within the radius (the tree's test,
d <= r * r with d = (dx * dx + dy * dy) + dz * dz, the same IEEE steps) and the plane passes
within the face's own reach of its centre (farther, no corner can lie on the other side: the
face is not crossed and gives no segment, so dropping it changes no cut). One numpy pass per
batch instead of a list of Python ints per face (the lists and their conversion were 3/4 of
the search), and the slicer then sees a twelfth of the faces.

Where a centre's distance is within GUARD of the radius (the tree's running box distances
could then decide otherwise, by rounding), or a request is not finite, `near_crossed` returns
None and the caller asks the tree itself.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

BLOCK = 16  # not tuning: consecutive tree positions per block (the tree's leaves hold 8-16)
GUARD = 1e-12  # not tuning: |d - r * r| (in squared body heights) below which the tree's own test decides
SLACK = 1e-9  # not tuning: relative margin of the conservative block and reach tests (rounding is ~1e-16)


@dataclass(frozen=True, eq=False)
class FaceBlocks:
    """Face centres in a k-d tree's order, with their blocks' bounding spheres."""

    order: np.ndarray  # (F,) the tree's indices: face of each position
    centres: np.ndarray  # (B * BLOCK, 3) face centres by position, padded with NaN (never kept)
    reach: np.ndarray  # (B * BLOCK,) each face's largest corner distance from its centre, inflated; padding 0
    ball_rows: np.ndarray  # (5, B) the blocks' sphere test as one product (see `_blocks_near`)
    slab_rows: np.ndarray  # (4, B) [centre; 1]: a block centre's signed distance to a plane as one product
    slab_reach: np.ndarray  # (B,) how far a block's faces reach from its centre across a plane
    scale: float  # 1 + the largest squared centre coordinate (absolute margins scale with it)


def face_blocks(order: np.ndarray, centres: np.ndarray, reach_sq: np.ndarray) -> FaceBlocks | None:
    """The blocks of the face centres in tree order `order` (`reach_sq`: each face's largest
    squared corner distance from its centre), or None when a centre or reach is not finite."""
    n = len(order)
    if n == 0 or not (np.isfinite(centres).all() and np.isfinite(reach_sq).all()):
        return None
    scale = 1.0 + float(np.max(centres * centres))
    n_blocks = -(-n // BLOCK)
    by_pos = np.full((n_blocks * BLOCK, 3), np.nan)
    by_pos[:n] = centres.take(order, axis=0)
    reach = np.zeros(n_blocks * BLOCK)
    reach[:n] = np.sqrt(reach_sq.take(order)) * (1.0 + SLACK) + GUARD * scale
    starts = np.arange(0, n, BLOCK)
    lo, hi = np.minimum.reduceat(by_pos[:n], starts, axis=0), np.maximum.reduceat(by_pos[:n], starts, axis=0)
    mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    # The block's bounding sphere, wide enough for every centre within sqrt(r * r + GUARD) of a point.
    rho = np.sqrt((half * half).sum(axis=1)) * (1.0 + SLACK) + np.sqrt(GUARD * scale)
    ball_rows = np.vstack([-2.0 * mid.T, (mid * mid).sum(axis=1) - rho * rho, -2.0 * rho])
    slab_rows = np.vstack([mid.T, np.ones(n_blocks)])
    slab_reach = rho + np.maximum.reduceat(reach[:n], starts)
    return FaceBlocks(order, by_pos, reach, ball_rows, slab_rows, slab_reach * (1.0 + SLACK) + GUARD * scale, scale)


def _blocks_near(fb: FaceBlocks, points: np.ndarray, radii: np.ndarray, units: np.ndarray, offsets: np.ndarray):
    """(request, block) of every block whose sphere reaches the request's ball and plane, request
    by request, blocks ascending: |p - c| <= r + rho as -2 p.c + |c|^2 - rho^2 - 2 r rho <=
    r^2 - |p|^2 (one product; the margin far above its rounding), and |n.c - offset| <= the
    block's slab reach."""
    k = len(points)
    lhs = np.empty((k, len(fb.ball_rows)))  # [p, 1, r]
    lhs[:, :3], lhs[:, 3], lhs[:, 4] = points, 1.0, radii
    rhs = radii * radii - (points * points).sum(axis=1) + SLACK * fb.scale
    near = lhs @ fb.ball_rows <= rhs[:, None]
    plane = np.empty((k, 4))
    plane[:, :3], plane[:, 3] = units, -offsets
    across = np.abs(plane @ fb.slab_rows)
    near &= across <= fb.slab_reach
    return np.nonzero(near)


def near_crossed(fb: FaceBlocks, points, radii, units, offsets) -> tuple[np.ndarray, np.ndarray] | None:
    """(face ids, count per request) of the faces within radii[i] of points[i] (centres, the
    tree's test and order) that the plane units[i] . x = offsets[i] may cross, request after
    request; None where the tree must decide (a distance within GUARD of a radius, a request
    not finite)."""
    points, radii = np.asarray(points, dtype=np.float64), np.asarray(radii, dtype=np.float64)
    units, offsets = np.asarray(units, dtype=np.float64), np.asarray(offsets, dtype=np.float64)
    if not (np.isfinite(points).all() and np.isfinite(radii).all() and np.isfinite(units).all() and np.isfinite(offsets).all()):
        return None
    req, blk = _blocks_near(fb, points, radii, units, offsets)
    # Each near block's BLOCK centres against its request's plane, block by block (a request's
    # normal broadcast over its block's rows: the same products, in the same order, per centre).
    c = fb.centres.reshape(-1, BLOCK, 3).take(blk, axis=0)
    n = units.take(req, axis=0)[:, None, :]
    across = c[..., 0] * n[..., 0] + c[..., 1] * n[..., 1] + c[..., 2] * n[..., 2]
    across -= offsets.take(req)[:, None]
    rows, cols = (np.abs(across) <= fb.reach.reshape(-1, BLOCK).take(blk, axis=0)).nonzero()  # (the NaN padding: never)
    pos, req = blk.take(rows) * BLOCK + cols, req.take(rows)
    q = fb.centres.take(pos, axis=0) - points.take(req, axis=0)
    q *= q
    d = q[:, 0] + q[:, 1] + q[:, 2]  # the tree's ((dx * dx + dy * dy) + dz * dz)
    r2 = radii * radii
    r2 = r2.take(req)
    if (np.abs(d - r2) <= GUARD * fb.scale).any():
        return None
    inside = d <= r2
    return fb.order.take(pos.compress(inside)), np.bincount(req.compress(inside), minlength=len(points))
