"""Arm poses a scan or a character brings besides T/A/V: arms hanging against the body (the seed
paper's own pose, hands at the thighs) and forearms held forward (a tray, a robot's reach).
Each is a procedural body with known joints (`lazyrig.sample`), rigged with the sample walk."""
from __future__ import annotations

import numpy as np
import pytest

import lazyrig.sample as sample_pkg
import lazyrig.sample.body as body
from lazyrig.sample.polygonise import GRID_CELLS_PER_HEIGHT, polygonise

from test_match import ACCURACY_TARGET, _varied_errors

# Upper arm angles from straight down, degrees, both sides: arms hanging at the sides, fused with
# the chest above the elbow (8), with the hands against the hips too (3, 5, 7)
HANGING_ARMS = (3.0, 5.0, 7.0, 8.0)
HANGING_ARMS_TOL = 0.035  # mean: such a shoulder is read 0.03-0.045 high (the fused upper arm hides the armpit)
HANGING_ARMS_MAX = 0.06  # any joint: the hips land up to 0.053 low where the hands touch the thighs (the leg's
# re-cuts stop where a hand merges with the thigh; the crotch is then read straight between the legs: it was
# 0.074 at 5 degrees), the elbows 0.05 off, the shoulders 0.045 high


def hang_arms(monkeypatch, angle: float) -> None:
    """The procedural sample's arms `angle` degrees from straight down, for one test."""

    def arm_direction(pose: str, side: int) -> np.ndarray:
        a = np.radians(angle)
        return np.array([side * np.sin(a), -np.cos(a), 0.0])

    monkeypatch.setattr(body, "arm_direction", arm_direction)
    monkeypatch.setattr(sample_pkg, "arm_direction", arm_direction)


@pytest.mark.parametrize("angle", HANGING_ARMS)
def test_arms_hanging_against_the_body_are_rigged(tmp_path, monkeypatch, angle):
    """Arms hanging at the sides: the hand's march once walked through the pelvis into a leg
    ("an arm reaches the floor"), and the wrist was read on the lobe's assumed radius (0.24 of
    the height off). Rigged: the wrist where the arm leaves the body or by the motion's hand
    share back from the tip, the elbow by its proportion."""

    hang_arms(monkeypatch, angle)
    v, f, joints = sample_pkg.varied_mesh("A", sample_pkg.Proportions())
    errs = _varied_errors(tmp_path, v, f, joints)
    print(angle, {k: round(e, 3) for k, e in errs.items()})
    assert np.mean(list(errs.values())) <= HANGING_ARMS_TOL, errs
    assert max(errs.values()) <= HANGING_ARMS_MAX, errs
    assert max(errs[k] for k in ("l_wrist", "r_wrist")) <= ACCURACY_TARGET, errs


def _bent_arms_body(upper: tuple, fore: tuple, monkeypatch):
    """The sample body with each upper arm along `upper` and forearm and hand along `fore`
    (left side's directions; the right mirrored), height-1 units, and its joints."""
    joints = body.mannequin_joints("A").copy()
    idx = {n: i for i, n in enumerate(body.GT_NAMES)}
    fores = {}
    for side, tag in ((1, "l"), (-1, "r")):
        du, df = (np.array(d, dtype=np.float64) * [side, 1, 1] for d in (upper, fore))
        du, df = du / np.linalg.norm(du), df / np.linalg.norm(df)
        sh = joints[idx[f"{tag}_shoulder"]]
        joints[idx[f"{tag}_elbow"]] = sh + body.UPPER_ARM * du
        joints[idx[f"{tag}_wrist"]] = joints[idx[f"{tag}_elbow"]] + body.FOREARM * df
        fores[side] = df
    monkeypatch.setattr(body, "arm_direction", lambda pose, side: fores[side])  # the hand follows the forearm
    caps, ells = body.primitives("A", joints)
    ends = np.array([c[0] for c in caps] + [c[1] for c in caps])
    lo, hi = ends.min(axis=0) - 0.08, ends.max(axis=0) + 0.08
    lo[1], hi[1] = -0.06, max(hi[1], 1.04)
    v, f = polygonise(caps, ells, lo, hi, 1.0 / GRID_CELLS_PER_HEIGHT)
    return v, f, joints


# (upper arm, forearm) directions of the left arm (x left, y up, z front): forearms held forward
FOREARMS_FORWARD = {"tray": ((0.15, -1.0, 0.1), (0.1, -0.1, 1.0)), "reach": ((0.3, -1.0, 0.1), (0.2, -0.7, 0.7))}


@pytest.mark.parametrize("pose", sorted(FOREARMS_FORWARD))
def test_forearms_held_forward_are_rigged(tmp_path, monkeypatch, pose):
    """Upper arms hanging, forearms held forward (a tray, a robot reaching): the arm ends high
    above the crotch, which once read as a hand lost in the hips ("the hand could not be
    separated from the body"); its distal third runs forward, so the hand was found."""
    v, f, joints = _bent_arms_body(*FOREARMS_FORWARD[pose], monkeypatch)
    errs = _varied_errors(tmp_path, v, f, joints)
    print(pose, {k: round(e, 3) for k, e in errs.items()})
    assert np.mean(list(errs.values())) <= ACCURACY_TARGET, errs
    assert max(errs[k] for k in ("l_elbow", "r_elbow", "l_wrist", "r_wrist")) <= ACCURACY_TARGET, errs


HIP_BAND = (0.42, 0.58)  # height-1 sample: the pelvis and thigh tops, beside the hanging hands (0.40-0.52)
HIP_INNER_X = 0.11  # ... inwards of the hands (their inner surface is at 0.14-0.15 of the height)


def test_hips_beside_hanging_hands_do_not_follow_the_arms(tmp_path, monkeypatch):
    """Arms hanging 12 degrees from down, the hands just off the hips: the hips' vertices that
    no chain's contour labels once followed the nearest bone, the hand's, and tore into spikes
    when the arms rose (Blender render of the pirouette). No vertex of the hips inwards of the
    hands carries an arm joint's weight."""
    from lazyrig.fit.match import fit_skeleton
    from lazyrig.mesh.prepare import prepare_cached
    from lazyrig.model.prepared import CHAIN_ROLES
    from lazyrig.skin.attach import skin_prepared

    def arm_direction(pose: str, side: int) -> np.ndarray:
        a = np.radians(12.0)
        return np.array([side * np.sin(a), -np.cos(a), 0.0])

    monkeypatch.setattr(body, "arm_direction", arm_direction)
    monkeypatch.setattr(sample_pkg, "arm_direction", arm_direction)
    v, f, _ = sample_pkg.varied_mesh("A", sample_pkg.Proportions())
    mesh = tmp_path / "hanging.obj"
    mesh.write_text("\n".join([f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in v] + [f"f {a+1} {b+1} {c+1}" for a, b, c in f]) + "\n")
    prepared = prepare_cached(mesh, tmp_path / "cache")
    walk = sample_pkg.walk_motion(1.75)
    fit = fit_skeleton(prepared, walk.skeleton, walk, "walk.bvh")
    skin = skin_prepared(prepared, fit.positions, fit.parents, fit.roles)
    y = (v[:, 1] - v[:, 1].min()) / (v[:, 1].max() - v[:, 1].min())
    hips = (y > HIP_BAND[0]) & (y < HIP_BAND[1]) & (np.abs(v[:, 0]) < HIP_INNER_X)
    assert hips.sum() > 300
    roles = np.array([CHAIN_ROLES[r] for r in fit.roles])
    used = roles[skin.joints[hips]][skin.weights[hips] > 0]
    arm = np.isin(used, ("left_arm", "right_arm"))
    assert not arm.any(), f"{arm.sum()} arm influences on the hips"
