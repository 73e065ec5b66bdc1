"""MATCH keeps a joint on the attachment stretch (trunk to the first chain contour) of an arm found
inside a sleeve where it was placed: there the ray parity is no inside test (the arm inside its
sleeve counts as outside), and pulling the shoulder toward a contour moved it out toward the elbow
on gdquest_sophia (issue 11: her (b) skin weights). Other arms keep the pull (arms hanging against
the body need it: test_arm_poses)."""
from __future__ import annotations

import json
import sys

import numpy as np
import pytest

from lazyrig.fit.landmark import MeshLandmarks
from lazyrig.fit.match import fit_skeleton, on_attachment
from lazyrig.formats.motion_io import read_motion
from lazyrig.mesh.prepare import prepare_cached

from conftest import REPO, shared_path

sys.path.insert(0, str(REPO / "bench"))
from bench_accuracy import body_dir, score_fit  # noqa: E402

SOPHIA_SHOULDER_MAX = 0.03  # sophia's shoulder error / height (pulled toward her arm's first contour: 0.0548)


def _marks(sleeved: bool = True) -> MeshLandmarks:
    """An arm chain along +x: no contours up to x = 0.1 (its attachment stretch), then contours of radius 0.03."""
    x = np.linspace(0.0, 0.3, 31)
    arm = np.stack([x, np.full_like(x, 0.8), np.zeros_like(x)], axis=1)
    rad = np.where(x >= 0.1 - 1e-9, 0.03, 0.0)
    spine = np.stack([np.zeros(11), np.linspace(0.5, 0.9, 11), np.zeros(11)], axis=1)
    return MeshLandmarks(points={}, confidence={}, chains={"left_arm": arm, "spine": spine},
                         radii={"left_arm": rad, "spine": np.full(11, 0.1)}, scale_to_mesh=1.0,
                         notes={"l_sleeved": True} if sleeved else {})


def test_on_attachment_is_the_limb_axis_before_its_first_contour():
    pts = np.array([[0.05, 0.8, 0.0],  # on the stretch
                    [0.05, 0.81, 0.005],  # near its axis (within 0.6 x the first contour's radius)
                    [0.05, 0.85, 0.0],  # off the axis
                    [0.2, 0.8, 0.0],  # on the contoured part: the contour test's business
                    [0.0, 0.7, 0.0]])  # on the spine (no attachment stretch of its own)
    assert on_attachment(_marks(), pts).tolist() == [True, True, False, False, False]
    assert not on_attachment(_marks(sleeved=False), pts).any()  # an arm not inside a sleeve: the pull decides


def test_sophias_shoulder_under_her_sleeve_stays_on_the_arm_axis():
    """Her upper arm lies inside a sleeve (two shells: no contours, ray parity even): the shoulder is
    not pulled toward the arm's first contour."""
    body = "gdquest_sophia"
    canon = json.loads(shared_path("canon.json").read_text())
    prepared = prepare_cached(body_dir(body) / "mesh.obj")
    lm = read_motion(shared_path("motions", "cmu_cgspeed_01_01.bvh"))
    fit = fit_skeleton(prepared, lm.motion.skeleton, lm.motion, lm.path)
    for side in "lr":
        j = fit.anatomy.keys[f"{side}_shoulder"]
        assert not fit.pulled_inside[j]
        assert np.allclose(fit.positions[j], fit.landmarks.points[f"{side}_shoulder"])
    errs, _ = score_fit(fit, prepared, body, "cmu_cgspeed_01_01", canon, ("l_shoulder", "r_shoulder"))
    assert max(errs.values()) < SOPHIA_SHOULDER_MAX, errs


@pytest.mark.parametrize("x", [0.05, 0.09])
def test_stretch_tolerance_is_the_first_contours_section(x):
    """Only within contour_inside x the first contour's radius of the stretch's axis."""
    marks = _marks()
    near = np.array([[x, 0.8 + 0.017, 0.0]])
    far = np.array([[x, 0.8 + 0.019, 0.0]])
    assert on_attachment(marks, near)[0] and not on_attachment(marks, far)[0]
