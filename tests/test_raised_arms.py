"""Arms raised above the horizontal (a wave, a cheer, a hand on the head): rigged per side
within the procedural set's tolerance, or refused with the true reason."""
from __future__ import annotations

import numpy as np
import pytest

import lazyrig.sample.body as body
from lazyrig.errors import RefusedError
from lazyrig.mesh.prepare import prepare_cached
from lazyrig.sample.polygonise import GRID_CELLS_PER_HEIGHT, polygonise

from test_match import ACCURACY_TARGET, RAISED_SHOULDER_TOL, _varied_errors


def _direction(angle: float, side: int, forward: float = 0.0) -> np.ndarray:
    """Unit arm direction `angle` degrees from straight down, out to `side`, tilted `forward` degrees to the front."""
    a, f = np.radians(angle), np.radians(forward)
    return np.array([side * np.sin(a) * np.cos(f), -np.cos(a) * np.cos(f), np.sin(f)])


def _arms_body(monkeypatch, arms: dict):
    """The A-pose sample body with each side's (upper arm, forearm angle from down, forward
    tilt): vertices, faces and ground-truth joints."""
    joints = body.mannequin_joints("A").copy()
    idx = {n: i for i, n in enumerate(body.GT_NAMES)}
    fore = {}
    for side, tag in ((1, "l"), (-1, "r")):
        upper, forearm, tilt = arms[side]
        sh = joints[idx[f"{tag}_shoulder"]]
        fore[side] = _direction(forearm, side, tilt)
        joints[idx[f"{tag}_elbow"]] = sh + body.UPPER_ARM * _direction(upper, side, tilt)
        joints[idx[f"{tag}_wrist"]] = joints[idx[f"{tag}_elbow"]] + body.FOREARM * fore[side]
    monkeypatch.setattr(body, "arm_direction", lambda pose, side: fore[side])  # the hand goes on along the forearm
    caps, ells = body.primitives("A", joints)
    pts = np.array([c[0] for c in caps] + [c[1] for c in caps])
    lo, hi = pts.min(0) - 0.08, pts.max(0) + 0.08
    lo[1], hi[1] = -0.06, max(hi[1], 1.04)
    v, f = polygonise(caps, ells, lo, hi, 1.0 / GRID_CELLS_PER_HEIGHT)
    return v, f, joints


# (left, right) upper arms straight, degrees from down, and forward tilt: one arm hanging and
# the other raised to a wave, both raised in a cheer, a raised arm reaching forwards
RAISED_STRAIGHT = [((45.0, 0.0), (150.0, 0.0)), ((20.0, 0.0), (160.0, 0.0)), ((160.0, 0.0), (160.0, 0.0)),
                   ((45.0, 0.0), (150.0, 25.0))]


@pytest.mark.parametrize("left,right", RAISED_STRAIGHT)
def test_raised_arms_are_rigged_per_side(tmp_path, monkeypatch, left, right):
    """Arms raised to 150-160 degrees from down: the coarse tube's raised hand was taken for
    its proximal end (the higher end nearer the midline), so the arm was marched from the hand
    down through the torso into a leg and refused as "an arm reaches the floor"; past 135
    degrees the arm's sections curving round the shoulder were read as the elbow's bend."""
    v, f, joints = _arms_body(monkeypatch, {1: (left[0], left[0], left[1]), -1: (right[0], right[0], right[1])})
    errs = _varied_errors(tmp_path, v, f, joints)
    print(left, right, {k: round(e, 3) for k, e in errs.items()})
    assert np.mean(list(errs.values())) <= ACCURACY_TARGET, errs
    assert max(errs.values()) <= RAISED_SHOULDER_TOL, errs


def test_raised_arms_bent_at_the_elbow_are_rigged(tmp_path, monkeypatch):
    """A cheer with bent elbows (upper arms 130 degrees from down, forearms 170)."""
    v, f, joints = _arms_body(monkeypatch, {1: (130.0, 170.0, 0.0), -1: (130.0, 170.0, 0.0)})
    errs = _varied_errors(tmp_path, v, f, joints)
    assert np.mean(list(errs.values())) <= ACCURACY_TARGET, errs
    assert max(errs.values()) <= RAISED_SHOULDER_TOL, errs


def test_hands_on_the_head_are_refused_for_that_reason(tmp_path, monkeypatch):
    """Both hands resting on the head (upper arms raised to 150, forearms level towards the
    head): the forearm and hand merge with the head, the arm's sections run into it and back
    out. Refused as folding back on itself, not as "an arm reaches the floor"."""
    v, f, _ = _arms_body(monkeypatch, {1: (150.0, 270.0, 0.0), -1: (150.0, 270.0, 0.0)})
    mesh = tmp_path / "hands_on_head.obj"
    mesh.write_text("\n".join([f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in v] + [f"f {a+1} {b+1} {c+1}" for a, b, c in f]) + "\n")
    with pytest.raises(RefusedError, match="folds back on itself"):
        prepare_cached(mesh, tmp_path / "cache")
