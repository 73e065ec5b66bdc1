"""A mechanical body (a robot, a jointed doll): chunky parts hinged on thin rods and balls, a big
head. Its joints are pivots: the shoulder where the arm's rod leaves the torso, elbow and knee
at the balls ending the rods. The anatomical rules (a shoulder about 0.1 of the height off the
mid-plane, a knee halfway between hip and ankle, a thigh topped by its first wide contour) put
them 0.02-0.06 of the height off, and thin legs entering a wide pelvis were refused ("a leg ends
before the legs join into a body")."""
from __future__ import annotations

import numpy as np
import pytest

from lazyrig.sample.body import GT_NAMES
from lazyrig.sample.polygonise import GRID_CELLS_PER_HEIGHT, polygonise

from test_match import _varied_errors

ROD_RADIUS = 0.009  # robot_expressive's rods: 0.009 of its height, a fifth of the parts they carry
BALL_RADIUS = 0.027
PIVOT_TOL = 0.012  # elbows and knees at the balls, each (halfway/proportion rules: 0.02-0.07 off)
MECHANICAL_TOL = 0.03  # every canonical joint (the project's accuracy target)


def _mechanical_body(arm_from_down: float):
    """Vertices, faces and joints (GT_NAMES order, height-1 units) of a robot-like body whose
    arms hang `arm_from_down` degrees out from straight down."""
    j = {"pelvis": (0.0, 0.36, 0.0), "spine": (0.0, 0.42, 0.0), "chest": (0.0, 0.5, 0.0),
         "neck": (0.0, 0.585, 0.0), "head": (0.0, 0.66, 0.0)}
    caps = [((0.0, 0.56, 0.0), (0.0, 0.62, 0.0), 0.035, 0.035),  # neck
            ((-0.09, 0.52, 0.0), (0.09, 0.52, 0.0), 0.045, 0.045)]  # shoulder yoke
    ells = [((0.0, 0.35, 0.0), (0.125, 0.045, 0.085)),  # pelvis disc
            ((0.0, 0.45, 0.0), (0.1, 0.1, 0.075)),  # torso
            ((0.0, 0.8, 0.0), (0.21, 0.19, 0.19))]  # head, a chibi's
    a = np.radians(arm_from_down)
    for side, tag in ((1, "l"), (-1, "r")):
        d = np.array([side * np.sin(a), -np.cos(a), 0.0])
        shoulder = np.array([side * 0.135, 0.52, 0.0])  # where the rod leaves the yoke
        elbow, wrist = shoulder + 0.1 * d, shoulder + 0.26 * d
        j.update({f"{tag}_shoulder": shoulder, f"{tag}_elbow": elbow, f"{tag}_wrist": wrist})
        caps += [(shoulder - 0.03 * d, elbow, ROD_RADIUS, ROD_RADIUS),
                 (elbow + 0.065 * d, wrist - 0.07 * d, 0.05, 0.05),  # forearm shell, the ball showing before it
                 (wrist - 0.07 * d, wrist, 0.02, 0.02),  # wrist link, its pivot at the hand's base
                 (wrist + 0.03 * d, wrist + 0.09 * d, 0.04, 0.032)]  # fist
        ells.append((tuple(elbow), (BALL_RADIUS,) * 3))
        hip, knee, ankle = np.array([side * 0.09, 0.345, 0.0]), np.array([side * 0.09, 0.21, 0.0]), np.array([side * 0.09, 0.05, 0.0])
        j.update({f"{tag}_hip": hip, f"{tag}_knee": knee, f"{tag}_ankle": ankle, f"{tag}_toe": (side * 0.09, 0.02, 0.12)})
        caps += [(hip, knee, ROD_RADIUS, ROD_RADIUS),
                 (knee - np.array([0.0, 0.035, 0.0]), ankle, 0.028, 0.05),  # shin cone
                 ((side * 0.09, 0.025, -0.03), (side * 0.09, 0.025, 0.11), 0.028, 0.028)]  # foot
        ells.append((tuple(knee), (BALL_RADIUS,) * 3))
    joints = np.array([j[n] for n in GT_NAMES], dtype=np.float64)
    ends = np.array([c[0] for c in caps] + [c[1] for c in caps], dtype=np.float64)
    lo = np.minimum(ends.min(axis=0), -0.25) - 0.08
    hi = np.maximum(ends.max(axis=0), 0.25) + 0.08
    lo[1], hi[1] = -0.03, 1.03
    v, f = polygonise(caps, ells, lo, hi, 1.0 / GRID_CELLS_PER_HEIGHT)
    return v, f, joints


@pytest.mark.parametrize("arm_from_down", [25.0, 45.0, 70.0])
def test_rod_and_ball_limbs_pivot_at_the_rods(tmp_path, arm_from_down):
    """Rigged (thin legs entering a wide pelvis were refused); elbows and knees at the balls
    ending the rods; every joint within target (the shoulders at the rods' tops: their blend
    into the yoke hides the top by 0.01-0.02)."""
    v, f, joints = _mechanical_body(arm_from_down)
    errs = _varied_errors(tmp_path, v, f, joints)
    print({k: round(e, 3) for k, e in errs.items()})
    for key in ("l_elbow", "r_elbow", "l_knee", "r_knee"):
        assert errs[key] <= PIVOT_TOL, (key, errs)
    assert max(errs.values()) <= MECHANICAL_TOL, errs
