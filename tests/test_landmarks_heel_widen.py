"""An ankle whose low leg contours widen into the heel a little each step (none `ankle_heel_step`
wider than the one above, but together far wider than the shin: sintel's right leg) is the last
contour still about as narrow as the shin above it; on sintel its lowest contour sat 0.02 of the
height below the artist's ankle and the right shoe was weighted to the shin (issue 11, sintel's
(b) 0.111 / 91.3 %)."""
from __future__ import annotations

import numpy as np
import pytest

from lazyrig.fit.leg_landmarks import read_leg

from test_landmarks_sleeve import cmu_walk_errors

STEP = 0.01  # the limb re-cut spacing (mesh thresholds' limb_step)
SHIN = 0.02  # the shin's radius
SINTEL_ANKLE_MAX = 0.02  # sintel's right ankle error / height (on its lowest contour: 0.0284; the left's 0.0128)


def _leg(widen: float, lowest: float) -> tuple[np.ndarray, np.ndarray]:
    """A vertical leg chain with contours every STEP down to `lowest`, each below 0.07 `widen` x the
    one above, then a foot running forward at 0.01 below its last contour."""
    ys = np.round(np.arange(0.5, lowest - 1e-9, -STEP), 6)
    rad = SHIN * widen ** np.clip(np.round((0.07 - ys) / STEP), 0, None)
    shin = np.column_stack([np.full(len(ys), 0.1), ys, np.zeros(len(ys))])
    foot = np.column_stack([np.full(8, 0.1), np.full(8, lowest - STEP), 0.01 + STEP * np.arange(8)])
    return np.vstack([shin, foot]), np.r_[rad, np.zeros(8)]


def test_contours_widening_step_by_step_into_the_heel_are_passed():
    leg, rad = _leg(1.2, 0.03)  # 1.2 x a step (under ankle_heel_step); 1.44, 1.73, 2.07 x the shin at 0.05-0.03
    ankle = read_leg(leg, rad, 0.0).ankle
    assert ankle.point[1] == pytest.approx(0.05, abs=1e-9)
    assert "heel" in ankle.evidence


def test_a_lowest_contour_about_as_wide_as_the_shin_stays():
    leg, rad = _leg(1.2, 0.05)  # the same leg cut off at 0.05, 1.44 x the shin (sintel's left ankle: 1.45)
    assert read_leg(leg, rad, 0.0).ankle.point[1] == pytest.approx(0.05, abs=1e-9)


def test_sintels_right_ankle_is_on_its_shin():
    errs = cmu_walk_errors("sintel", ("l_ankle", "r_ankle"))
    assert max(errs.values()) < SINTEL_ANKLE_MAX, errs
