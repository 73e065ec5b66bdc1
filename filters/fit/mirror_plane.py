"""The mirror planes `fit.semantics.skeleton_up` reads a skeleton's up from: for each coordinate
axis, the plane through the origin containing it that maps the joints best onto themselves."""
from __future__ import annotations

import numpy as np

from lazyrig.fit.thresholds import FitThresholds
from lazyrig.mesh.nearest import brute_nearest_distance

NEAREST_ENTRIES = 65536  # (query, joint) pairs per block of the brute-force nearest-joint search: its temporaries stay in cache (256 queries of a 222-joint skeleton; the distances are the same for any block)


def nearest_distance(points: np.ndarray, joints: np.ndarray) -> np.ndarray:
    """Distance from each point to its nearest joint, brute force in blocks: a skeleton has a few
    hundred joints at most, so this beats building a k-d tree (and importing scipy.spatial)."""
    return brute_nearest_distance(points, joints, max(1, NEAREST_ENTRIES // max(len(joints), 1)))


def best_mirrors(rel: np.ndarray, th: FitThresholds) -> list[tuple[float, np.ndarray]]:
    """Best mirror plane containing each coordinate axis (through the origin): (misfit, normal) per axis.

    The misfit is the mean distance from each reflected joint to the nearest joint; the plane's
    normal is searched in the plane across the axis, coarse steps then fine steps around the best.
    The three axes' planes are measured together (one nearest-joint search per step size)."""
    bases = [np.eye(3)[[a for a in range(3) if a != axis]] for axis in range(3)]
    coarse_step, fine_step = th.mirror_coarse_step_deg, th.mirror_fine_step_deg
    coarse = np.radians(np.arange(0.0, 180.0, coarse_step))
    m = _mirror_misfits(rel, bases, [coarse] * 3)
    fine = [coarse[int(np.argmin(mc))] + np.radians(np.arange(-coarse_step, coarse_step + 0.5 * fine_step, fine_step))
            for mc in m]
    out = []
    for (e1, e2), theta, mf in zip(bases, fine, _mirror_misfits(rel, bases, fine)):
        k = int(np.argmin(mf))
        out.append((float(mf[k]), np.cos(theta[k]) * e1 + np.sin(theta[k]) * e2))
    return out


def _mirror_misfits(rel: np.ndarray, bases: list, thetas: list) -> list[np.ndarray]:
    """Per axis, the misfit of each plane normal cos(theta) e1 + sin(theta) e2 of its `bases`
    (e1, e2): the mean distance from each joint reflected about it to the nearest joint."""
    out = []
    for axis, ((e1, e2), theta) in enumerate(zip(bases, thetas)):
        normals = np.cos(theta)[:, None] * e1 + np.sin(theta)[:, None] * e2  # (k, 3)
        twice = 2.0 * (rel @ normals.T).T  # (k, J): twice each joint's distance from each plane
        # the reflected joints rel - twice * normal, coordinate by coordinate: (3, k, J)
        mirrored = np.stack([rel[:, c] - twice * normals[:, c, None] for c in range(3)])
        out.append(_plane_nearest(mirrored, rel, axis).mean(axis=1))
    return out


def _plane_nearest(mirrored: np.ndarray, rel: np.ndarray, axis: int) -> np.ndarray:
    """(k, J) each reflected joint's (`mirrored`: (3, k, J) coordinates) distance to the nearest
    joint: `nearest_distance`'s bits (the squared differences summed x, y, z in that order, the
    least one's sqrt). A plane containing `axis` leaves that coordinate of every joint as it is
    (its normal's entry there is a zero), so its squared differences are the same (J, J) for
    every plane: made once. The sums are laid out joints x reflected points (a block of whole
    planes at a time, two buffers reused), each operation over a block's points in one
    contiguous row per joint."""
    k, n = mirrored.shape[1:]
    planes = min(k, max(1, NEAREST_ENTRIES // max(n * n, 1)))  # whole planes per block
    along = np.subtract.outer(rel[:, axis], rel[:, axis]).T[:, None, :]  # [joint, 1, reflected joint]
    along *= along
    points = mirrored.reshape(3, -1)
    total, term = np.empty((n, planes * n)), np.empty((n, planes * n))
    least = np.empty(k * n)
    for s in range(0, k * n, planes * n):
        w = min(planes * n, k * n - s)
        t, d = total[:, :w], term[:, :w]
        for c in range(3):
            if c == axis:
                planewise = t.reshape(n, -1, n)
                np.add(planewise, along, out=planewise) if c else np.copyto(planewise, along)
                continue
            np.subtract(points[c, None, s : s + w], rel[:, c, None], out=d if c else t)
            if c:
                d *= d
                t += d
            else:
                t *= t
        np.min(t, axis=0, out=least[s : s + w])
    return np.sqrt(least, out=least).reshape(k, n)
