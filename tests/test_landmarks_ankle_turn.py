"""An ankle whose lowest leg contour lies on the foot's turn itself (the contours run down to where
the chain turns along the foot: gdquest_gdbot's robot ankle) is the contour above it: that last
plane cuts the foot's top, and the ankle there tied the heel pieces between shin and foot in the
skin weights (issue 11, gdbot's (b) 0.063 / 94.0 %)."""
from __future__ import annotations

import numpy as np
import pytest

from lazyrig.fit.leg_landmarks import foot_turn, read_leg
from lazyrig.fit.polyline import arc_lengths, point_at_arc

from test_landmarks_sleeve import cmu_walk_errors

STEP = 0.01  # the limb re-cut spacing (mesh thresholds' limb_step)
GDBOT_ANKLE_MAX = 0.004  # gdbot's ankle error / height (on the contour on the turn: 0.0078)


def _leg(foot_y: float) -> tuple[np.ndarray, np.ndarray]:
    """A vertical leg chain with contours every STEP down to 0.04, then a foot running forward at `foot_y`."""
    ys = np.arange(0.5, 0.035, -STEP)
    shin = np.column_stack([np.full(len(ys), 0.1), ys, np.zeros(len(ys))])
    foot = np.column_stack([np.full(8, 0.1), np.full(8, foot_y), 0.01 + STEP * np.arange(8)])
    return np.vstack([shin, foot]), np.r_[np.full(len(ys), 0.02), np.zeros(8)]


def test_ankle_on_the_foot_turn_moves_to_the_contour_above():
    leg, rad = _leg(0.04)
    arc = arc_lengths(leg)
    assert point_at_arc(leg, arc, foot_turn(leg, arc))[1] == pytest.approx(0.04, abs=1e-3)
    ankle = read_leg(leg, rad, 0.0).ankle
    assert ankle.point[1] == pytest.approx(0.05, abs=1e-9)
    assert "turn" in ankle.evidence


def test_ankle_above_the_turn_stays_on_the_lowest_contour():
    leg, rad = _leg(0.03)  # the shin runs on 0.01 below its last contour: that contour is the shin's
    assert read_leg(leg, rad, 0.0).ankle.point[1] == pytest.approx(0.04, abs=1e-9)


def test_gdbots_ankle_is_its_artists():
    errs = cmu_walk_errors("gdquest_gdbot", ("l_ankle", "r_ankle"))
    assert max(errs.values()) < GDBOT_ANKLE_MAX, errs
