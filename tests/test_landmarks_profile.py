"""Landmarks read off a limb's contour profile: the ankle above the cuts into the heel, the wrist
where the arm opens steeply into the hand (synthetic chains, then the shared bodies' own joints)."""
from __future__ import annotations

import json
import sys

import numpy as np
import pytest

from lazyrig.fit.arm_landmarks import wrist_on_profile
from lazyrig.fit.leg_landmarks import foot_turn, read_leg
from lazyrig.fit.polyline import arc_lengths
from lazyrig.fit.thresholds import FIT_THRESHOLDS as TH

from conftest import REPO, shared_path

sys.path.insert(0, str(REPO / "bench"))
from bench_accuracy import body_dir, score_fit  # noqa: E402

STEP = 0.01  # the limb re-cut spacing (mesh thresholds' limb_step)


def _leg(heel_growth: float) -> tuple[np.ndarray, np.ndarray]:
    """A straight vertical leg chain (hip at 0.5, contours every STEP down to 0.04) whose lowest two
    contours each widen `heel_growth` x over the one above, then a foot running forward at 0.015."""
    ys = np.arange(0.5, 0.035, -STEP)
    shin = np.column_stack([np.full(len(ys), 0.1), ys, np.zeros(len(ys))])
    rad = np.full(len(ys), 0.02)
    rad[-2] = 0.02 * heel_growth
    rad[-1] = rad[-2] * heel_growth
    foot = np.column_stack([np.full(8, 0.1), np.full(8, 0.015), 0.01 + STEP * np.arange(8)])
    drop = np.array([[0.1, 0.025, 0.004]])
    return np.vstack([shin, drop, foot]), np.r_[rad, np.zeros(9)]


def test_ankle_sits_above_contours_that_cut_into_the_heel():
    leg, rad = _leg(1.32)
    assert foot_turn(leg, arc_lengths(leg)) > arc_lengths(leg)[len(rad) - 10]  # the two wide cuts are still the shin's run
    ankle = read_leg(leg, rad, 0.0).ankle
    assert ankle.point[1] == pytest.approx(0.06, abs=1e-9)  # the last contour of the steady shin, not 0.04
    assert "heel" in ankle.evidence


def test_ankle_stays_on_the_lowest_contour_of_a_shin_that_widens_gently():
    leg, rad = _leg(1.15)  # an ankle's own flare, as on makehuman_base and sintel
    assert read_leg(leg, rad, 0.0).ankle.point[1] == pytest.approx(0.04, abs=1e-9)


def test_ankle_lies_on_the_shin_axis_not_on_the_instep():
    """The lowest contour's centre, pulled 0.01 forward by the instep it cuts, is no ankle's front-back
    place: the shin's line through the contours above it is."""
    leg, rad = _leg(1.15)
    leg[len(rad) - 10, 2] = 0.01
    ankle = read_leg(leg, rad, 0.0).ankle
    assert ankle.point[1] == pytest.approx(0.04, abs=1e-9)
    assert ankle.point[2] == pytest.approx(0.0, abs=1e-9)


def test_shin_axis_never_moves_an_ankle_forward():
    """A shin whose centres run in front of the lowest contour (a connector behind a robot's shin,
    or cuts grazing a foot block) leaves the ankle on its own contour: only the instep pulls forward."""
    leg, rad = _leg(1.15)
    n = len(rad) - 9
    leg[:n - 1, 2] = 0.01
    assert read_leg(leg, rad, 0.0).ankle.point[2] == pytest.approx(0.0, abs=1e-9)


def _arm(seam: float) -> tuple[np.ndarray, np.ndarray]:
    """Contour radii along a T-pose arm (contours every STEP): a tapering upper arm and forearm,
    a narrow wrist at 0.36 and a hand `seam` x wider at the next contour."""
    arc = np.arange(0.0, 0.46, STEP)
    rad = np.interp(arc, [0.0, 0.25, 0.36, 0.45], [0.03, 0.021, 0.013, 0.013])
    hand = arc > 0.365
    rad[hand] = np.interp(arc[hand], [0.37, 0.45], [0.013 * seam, 0.013 * seam * 1.1])
    return arc, rad


def test_wrist_is_where_the_arm_opens_steeply_into_the_hand():
    arc, rad = _arm(1.6)  # a mannequin's wrist seam
    s_w, _, _, evidence, _ = wrist_on_profile(rad, arc, TH)
    assert s_w == pytest.approx(0.365, abs=1e-6)
    assert "steeply" in evidence


def test_wrist_of_a_gradual_hand_keeps_the_narrowest_contour_rule():
    arc, rad = _arm(1.15)
    s_w, _, _, evidence, _ = wrist_on_profile(rad, arc, TH)
    assert evidence == "narrowest contour before the hand"


@pytest.mark.parametrize("body", ["gdquest_mannequiny", "mannequiny_vpose", "quaternius_female"])
def test_shared_ankles_and_wrists_on_the_artist_joints(body):
    """The mannequins' ankles sat 0.022 of height low (on a cut into the heel) and their wrists
    0.010-0.021 toward the elbow (the smoothed narrowest before the seam); quaternius_female's
    ankles 0.011 low. Now each within 0.006."""
    from lazyrig.fit.match import fit_skeleton
    from lazyrig.formats.motion_io import read_motion
    from lazyrig.mesh.prepare import prepare_cached

    canon = json.loads(shared_path("canon.json").read_text())
    lm = read_motion(shared_path("motions", "cmu_cgspeed_01_01.bvh"))
    prepared = prepare_cached(body_dir(body) / "mesh.obj")
    errs, _ = score_fit(fit_skeleton(prepared, lm.motion.skeleton, lm.motion, lm.path), prepared, body,
                        "cmu_cgspeed_01_01", canon)
    keys = ("l_ankle", "r_ankle") + (("l_wrist", "r_wrist") if "mannequiny" in body else ())
    assert max(errs[k] for k in keys) <= 0.006, {k: round(errs[k], 4) for k in keys}
