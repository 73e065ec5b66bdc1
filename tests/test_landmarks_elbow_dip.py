"""The elbow's narrowing sits on the deepest contour of a lopsided dip (`polyline.deepest_near`):
the smoothed radius finds the narrowing, but a dip whose one side rises more steeply than the other
moves the smoothed minimum a contour off its deepest section (sintel's elbows sat 0.011 of height
toward the hand)."""
from __future__ import annotations

import json
import sys

import numpy as np
import pytest

from lazyrig.fit.arm_landmarks import elbow_on_profile
from lazyrig.fit.polyline import deepest_near, narrowest
from lazyrig.fit.thresholds import FIT_THRESHOLDS as TH

from conftest import REPO, shared_path

sys.path.insert(0, str(REPO / "bench"))
from bench_accuracy import body_dir, score_fit  # noqa: E402

STEP = 0.01  # the limb re-cut spacing (mesh thresholds' limb_step)


def _arm(elbow: list[float]) -> tuple[np.ndarray, np.ndarray]:
    """Arc and radii of a straight arm: shoulder at 0, an upper arm of 0.022, the elbow's contours
    `elbow` starting at 0.17, a forearm of 0.018 up to the wrist at 0.33."""
    arc = np.arange(0.0, 0.34, STEP)
    rad = np.where(arc < 0.2, 0.022, 0.018)
    rad[17:17 + len(elbow)] = elbow
    return arc, rad


def test_a_lopsided_dip_snaps_to_its_deepest_contour():
    # sintel's right elbow: 20 19 17 [16] 17 18 18 (x 0.001): the smoothed minimum lies one contour past the deepest
    arc, rad = _arm([0.020, 0.019, 0.017, 0.016, 0.017, 0.018, 0.018])
    s_smooth, _ = narrowest(rad, arc, 0.1, 0.25, TH)
    assert s_smooth == pytest.approx(0.21)
    assert deepest_near(rad, arc, s_smooth, TH.narrow_snap, TH.narrow_snap_steady) == pytest.approx(0.20)
    s_e, _, evidence = elbow_on_profile(rad, arc, np.zeros_like(arc), 0.0, 0.33, 0.2, TH)
    assert s_e == pytest.approx(0.20) and "narrowing" in evidence


def test_a_taper_or_a_gap_keeps_the_smoothed_pick():
    arc = np.arange(0.0, 0.1, STEP)
    taper = np.linspace(0.03, 0.02, len(arc))  # no dip: the deepest contour is the window's end, on a slope
    assert deepest_near(taper, arc, 0.05, 2, TH.narrow_snap_steady) == pytest.approx(0.05)
    gap = np.r_[np.zeros(4), 0.031, 0.030, 0.029, 0.028, 0.027, 0.026]  # gdquest_sophia: contours start past a gap
    assert deepest_near(gap, arc, 0.04, 2, TH.narrow_snap_steady) == pytest.approx(0.04)
    dip = np.r_[0.03, 0.03, 0.029, 0.03, 0.02, 0.025, 0.03, 0.03, 0.03, 0.03]  # a dip beyond the reach is not taken
    assert deepest_near(dip, arc, 0.01, 2, TH.narrow_snap_steady) == pytest.approx(0.02)
    # a rod entering a joint ball (tests/test_mechanical_limbs.py, arms 25 degrees from down): the raw
    # minimum beside the jump is the rod's, and the smoothed pick already sits where the ball begins
    rod = np.r_[0.0085, 0.0085, 0.0082, 0.0077, 0.0092, 0.0148, 0.0209, 0.0261, 0.03, 0.03]
    assert deepest_near(rod, arc, 0.04, 2, TH.narrow_snap_steady) == pytest.approx(0.04)
    assert deepest_near(rod, arc, 0.04, 2, 10.0) == pytest.approx(0.03)  # without the steadiness test it snaps


def test_sintel_elbows_on_the_artist_joints():
    """sintel's elbows sat 0.011-0.012 of height toward the hand (the smoothed minimum of a lopsided
    dip); now each within 0.005."""
    from lazyrig.fit.match import fit_skeleton
    from lazyrig.formats.motion_io import read_motion
    from lazyrig.mesh.prepare import prepare_cached

    canon = json.loads(shared_path("canon.json").read_text())
    lm = read_motion(shared_path("motions", "cmu_cgspeed_01_01.bvh"))
    prepared = prepare_cached(body_dir("sintel") / "mesh.obj")
    errs, _ = score_fit(fit_skeleton(prepared, lm.motion.skeleton, lm.motion, lm.path), prepared, "sintel",
                        "cmu_cgspeed_01_01", canon)
    assert max(errs["l_elbow"], errs["r_elbow"]) <= 0.005, {k: round(errs[k], 4) for k in ("l_elbow", "r_elbow")}
