"""An arm modelled inside a sleeve (gdquest_sophia: her arm's shell runs inside her shirt's) has no
chain contours on its upper arm: each cutting plane there crosses two loops. The cuts across the arm
inside the sleeve continue the arm inward to where its own surface starts, and the shoulder is read
from there (`arm_landmarks.arm_start_inward`), not from the first chain contour at her elbow
(her shoulder was 0.054 of the height out; issue 11, her (b) skin weights)."""
from __future__ import annotations

import json
import sys
from types import SimpleNamespace

import numpy as np

from lazyrig.fit.arm_landmarks import arm_start_inward
from lazyrig.fit.match import fit_skeleton
from lazyrig.formats.motion_io import read_motion
from lazyrig.mesh.prepare import prepare_cached

from conftest import REPO, shared_path

sys.path.insert(0, str(REPO / "bench"))
from bench_accuracy import body_dir, score_fit  # noqa: E402

SOPHIA_SHOULDER_MAX = 0.01  # her shoulder error / height, CMU walk (from the first chain contour: 0.055; 0.0044 now)
PLANES = np.round(np.arange(0.145, 0.085, -0.005), 4)  # planes across the arm inward of its first chain contour


def _arm():
    """An arm chain along +x at y 0.8: no contours before x = 0.15, then contours of radius 0.03."""
    x = np.linspace(0.0, 0.35, 36)
    arm = np.stack([x, np.full_like(x, 0.8), np.zeros_like(x)], axis=1)
    return arm, np.where(x >= 0.15 - 1e-9, 0.03, 0.0)


def _contours(planes, arm_r=0.03, sleeve=True):
    """Family-1 closed loops: the arm's own (radius arm_r, or per plane) at each plane, each inside a
    sleeve loop of radius 0.05 a little below it when `sleeve`; plus a wide torso loop at x = 0.02."""
    cen, rad = [], []
    for k, x in enumerate(planes):
        cen.append([x, 0.8, 0.0])
        rad.append(arm_r[k] if np.ndim(arm_r) else arm_r)
        if sleeve:
            cen.append([x, 0.79, 0.0])
            rad.append(0.05)
    cen.append([0.02, 0.75, 0.0])
    rad.append(0.2)
    n = len(cen)
    return SimpleNamespace(centroids=np.array(cen, float), radius=np.array(rad, float), normals=np.tile([1.0, 0, 0], (n, 1)),
                           closed=np.ones(n, bool), family=np.ones(n, np.int64))


def test_arm_inside_a_sleeve_starts_where_the_sleeved_cuts_end():
    arm, rad = _arm()
    start = arm_start_inward(arm, rad, _contours(PLANES))
    assert start is not None and abs(start[0][0] - PLANES[-1]) < 1e-9 and abs(start[1] - 0.03) < 1e-9


def test_cuts_without_a_sleeve_around_them_are_no_arm_start():
    """A bare arm's cuts into the armpit (single loops) leave the shoulder where it was read."""
    arm, rad = _arm()
    assert arm_start_inward(arm, rad, _contours(PLANES, sleeve=False)) is None


def test_one_sleeved_plane_is_no_sleeve():
    arm, rad = _arm()
    assert arm_start_inward(arm, rad, _contours(PLANES[:2])) is None


def test_a_step_in_radius_ends_the_run():
    """A connector (radius x 0.5) or a pad (x 2) across the arm is another part: the run stops before it."""
    arm, rad = _arm()
    for jump in (0.5, 2.0):
        r = np.where(PLANES < 0.11, 0.03 * jump, 0.03)
        start = arm_start_inward(arm, rad, _contours(PLANES, arm_r=r))
        assert start is not None and abs(start[0][0] - 0.11) < 1e-9, (jump, start)


def cmu_walk_errors(body: str, keys: tuple[str, ...]) -> dict:
    """The fitted joints' errors (`bench_accuracy.score_fit`, of the height) of a shared body with
    the CMU walk, for the canonical joints `keys`."""
    canon = json.loads(shared_path("canon.json").read_text())
    prepared = prepare_cached(body_dir(body) / "mesh.obj")
    lm = read_motion(shared_path("motions", "cmu_cgspeed_01_01.bvh"))
    fit = fit_skeleton(prepared, lm.motion.skeleton, lm.motion, lm.path)
    errs, _ = score_fit(fit, prepared, body, "cmu_cgspeed_01_01", canon, keys)
    return errs


def test_sophias_shoulder_from_the_arm_inside_her_sleeve():
    errs = cmu_walk_errors("gdquest_sophia", ("l_shoulder", "r_shoulder"))
    assert max(errs.values()) < SOPHIA_SHOULDER_MAX, errs
