"""The forearm piece of an arm's profile (`forearm_piece`): a rigid tube of steady radius
entered from a thin elbow connector, the mark of a jointed (robot, mannequin) arm; anatomical
arms taper or widen gradually instead (`lazyrig.fit.arm_landmarks` weighs it)."""
from __future__ import annotations

import numpy as np

from lazyrig.fit.thresholds import FIT_THRESHOLDS, FitThresholds
from lazyrig.mesh.vec import median


def _rigid_tube(rad: np.ndarray, arc: np.ndarray, bends: np.ndarray, j: int, th: FitThresholds,
                bounds: tuple[int, int, int] | None = None):
    """(contours of the tube, median radius) when a rigid tube of steady radius along a straight
    stretch at least `forearm_piece_length` long starts at contour j, else None. `bounds`: the
    window's first and end contour and the straight stretch's end (`_tube_bounds`, arc sorted),
    so the window is a slice; else it is found by masks."""
    length = th.forearm_piece_length
    if bounds is None:
        win = np.flatnonzero((arc >= arc[j]) & (arc <= arc[j] + length))
        r = rad[win]
    else:
        win = np.arange(bounds[0], bounds[1])
        r = rad[bounds[0] : bounds[1]]
    if len(win) < 4 or arc[win[-1]] - arc[j] < th.piece_min_cover * length or (r <= 0).any():
        return None
    med = float(median(r))
    if bounds is None:
        straight = bends[win[arc[win] <= arc[j] + th.piece_min_cover * length]]
    else:
        straight = bends[bounds[0] : bounds[2]]
    if (r.max() - r.min()) > th.forearm_piece_spread * med or straight.max() > np.radians(th.piece_max_bend_deg):
        return None
    return win, med


def _tube_bounds(arc: np.ndarray, js: np.ndarray, th: FitThresholds) -> np.ndarray | None:
    """(3, len(js)) per start contour j the window of `_rigid_tube` on a sorted arc: the first
    contour at or past arc[j], the end of those within forearm_piece_length of it and of those
    within piece_min_cover of that (the same contours as its masks); None when arc is not sorted."""
    if len(arc) > 1 and not bool((arc[1:] >= arc[:-1]).all()):
        return None
    length = th.forearm_piece_length
    at = arc[js]
    end = np.searchsorted(arc, at + length, "right")
    return np.stack([np.searchsorted(arc, at, "left"), end,
                     np.minimum(end, np.searchsorted(arc, at + th.piece_min_cover * length, "right"))])


def _surely_none(rad: np.ndarray, arc: np.ndarray, bends: np.ndarray, js: np.ndarray, bounds: np.ndarray,
                 th: FitThresholds) -> np.ndarray:
    """(len(js),) where `_rigid_tube` of start js[k] (its `_tube_bounds` column k) is surely None,
    all at once by segment reductions: a window too short or too little covered, a radius not
    positive, the radii's spread beyond forearm_piece_spread of even their largest (the median is
    at most it, and is what the tube is held to) or a bend too sharp; False where it must be asked."""
    b0, b1, b2 = bounds
    cut = np.column_stack([b0, b1]).ravel()  # [b0, b1) reduced at the even places (b1 may be len: one pad)
    low = np.minimum.reduceat(np.r_[rad, 0.0], cut)[::2]
    high = np.maximum.reduceat(np.r_[rad, 0.0], cut)[::2]
    bend = np.maximum.reduceat(np.r_[bends, 0.0], np.column_stack([b0, b2]).ravel())[::2]
    short = (b1 - b0 < 4) | (b2 <= b0)  # (then the reductions above are not the window's)
    end = np.take(arc, np.maximum(b1 - 1, 0))
    return short | (end - arc[js] < th.piece_min_cover * th.forearm_piece_length) | (low <= 0) \
        | (high - low > th.forearm_piece_spread * high) | (bend > np.radians(th.piece_max_bend_deg))


def _connector(rad: np.ndarray, arc: np.ndarray, j: int, med: float, s_from: float, th: FitThresholds):
    """(first, last) contour of the thin elbow connector just before contour j, or None."""
    thin = th.connector_ratio * med
    k = j - 1
    while k >= 0 and rad[k] > thin and arc[j] - arc[k] < th.connector_max_reach:
        k -= 1
    if k < 0 or not (0 < rad[k] <= thin) or arc[k] < s_from:
        return None
    end = k
    while k - 1 >= 0 and 0 < rad[k - 1] <= thin:
        k -= 1
    if arc[end] - arc[k] < th.connector_min_length:  # a single thin contour is noise, not a connector
        return None
    return k, end


def forearm_piece(rad: np.ndarray, arc: np.ndarray, bends: np.ndarray, s_from: float, s_to: float,
                  thresholds: FitThresholds = FIT_THRESHOLDS) -> tuple[float, float] | None:
    """Arc positions (elbow connector's middle, rigid piece's end) or None: the first rigid tube
    (contours of steady radius, `forearm_piece_spread`, along a straight stretch at least
    `forearm_piece_length` long) between `s_from` and `s_to` entered from a run of contours at
    most `connector_ratio` of its radius. Anatomical arms taper or widen gradually instead."""
    th = thresholds
    starts = np.flatnonzero((rad > 0) & (arc >= s_from) & (arc < s_to))
    bounds = _tube_bounds(arc, starts, th) if len(starts) else None
    skip = _surely_none(rad, arc, bends, starts, bounds, th) if bounds is not None else np.zeros(len(starts), dtype=bool)
    for k, j in enumerate(starts):
        if skip[k]:  # (most starts: no median taken)
            continue
        tube = _rigid_tube(rad, arc, bends, j, th, None if bounds is None else tuple(bounds[:, k].tolist()))
        if tube is None:
            continue
        win, med = tube
        conn = _connector(rad, arc, j, med, s_from, th)
        if conn is None:
            continue
        last = win[-1]
        while last + 1 < len(rad) and rad[last + 1] > 0 and abs(rad[last + 1] - med) <= th.forearm_piece_spread * med:
            last += 1
        return float(0.5 * (arc[conn[0]] + arc[conn[1]])), float(arc[last])
    return None
