"""Arms hanging against the body: above its free part such an arm is fused with the torso, and
each plane across the arm cuts one (torso + arm) loop. The arm is followed as the outer lobe of
that loop, by a circle of the arm's radius fitted to the outline (`lobe_march`)."""
from __future__ import annotations

import numpy as np

from lazyrig.mesh.contours import plane_basis
from lazyrig.mesh.march import LimbCut, pca_dir
from lazyrig.mesh.recut import Mesh, cut_at
from lazyrig.mesh.thresholds import MESH_THRESHOLDS as TOL


def fit_circle_fixed_radius(q: np.ndarray, r: float, c0: np.ndarray, iters: int = TOL.circle_iters) -> tuple[np.ndarray, float]:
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


def _hanging_axis(cuts: list) -> np.ndarray | None:
    """The upward axis of an arm's proximal sections when it hangs near-vertically, else None."""
    head = np.array([c.centroid for c in cuts[: max(3, min(TOL.lobe_axis_points, len(cuts)))]])
    if len(head) < 3:
        return None
    d = pca_dir(head)
    if d[1] < 0:
        d = -d
    if d[1] < TOL.lobe_min_vertical:  # only near-vertical arms hang against the body
        return None
    return d


def _lobe_centre(mesh: Mesh, pred: np.ndarray, d: np.ndarray, r: float, side: int) -> np.ndarray | None:
    """Centre of the arm's lobe in the plane through `pred` across d, or None where no lobe fits."""
    loops = cut_at(mesh, pred, d, max(TOL.lobe_ball_factor * r, TOL.lobe_ball_min))
    if loops.n == 0:
        return None
    mids = 0.5 * (loops.seg_p0 + loops.seg_p1)
    rel = mids - pred
    u, w = plane_basis(d)
    lateral = np.array([1.0, 0.0, 0.0]) * side
    sel = (np.linalg.norm(rel, axis=1) < TOL.lobe_band * r) & (rel @ lateral > -TOL.lobe_inner_margin * r)
    if sel.sum() < TOL.lobe_min_points:
        return None
    q2 = np.stack([rel[sel] @ u, rel[sel] @ w], axis=1)
    c2, resid = fit_circle_fixed_radius(q2, r, np.zeros(2))
    if resid > TOL.lobe_max_residual * r or np.linalg.norm(c2) > TOL.lobe_max_shift * r:
        return None
    return pred + c2[0] * u + c2[1] * w


def lobe_march(mesh: Mesh, cuts: list, side: int, max_steps: int = TOL.lobe_max_steps, distal: bool = False) -> list:
    """Follow an arm that hangs against the torso and is fused with it. Returns new proximal
    candidates (nearest the free part first); radius = the arm radius, no contour of their own.
    `distal`: follow it downwards from its last section instead (a forearm and hand lying
    against the hips and thigh)."""
    d = _hanging_axis(cuts)
    if d is None:
        return []
    window = cuts[-TOL.arm_radius_window:] if distal else cuts[:TOL.arm_radius_window]
    r = float(np.median([c.radius for c in window]))
    p = (cuts[-1] if distal else cuts[0]).centroid.copy()
    d = -d if distal else d
    out = []
    for _ in range(max_steps):
        c = _lobe_centre(mesh, p + TOL.limb_step * d, d, r, side)
        if c is None:
            break
        out.append(LimbCut(c, r, -1))
        p = c
    return out
