"""Extra limbs for the procedural test set: a tail, a pair of wings, a second pair of arms.

Each is a set of primitives added to the mannequin's implicit body (height-1 units, Y up, +Z
front, +X left) with its known attachment and tip, so a test can check that GENERATE and
FITTING name exactly these limbs (kind, side) and fit the humanoid skeleton around them.

- tail: tapered capsules from the back of the pelvis, backwards and down; `tail_floor` curls
  down until its tip nearly touches the floor (a third "leg" a naive leg test would take);
- wings: flat lobes (stacks of thin discs, thin along Z) from the upper back, spreading
  sideways and up behind the shoulders;
- arms: a second, slightly smaller pair of arms from the lower chest, below the first pair,
  in the same pose.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lazyrig.sample.body import FOREARM, HAND, UPPER_ARM, arm_direction

EXTRA_KINDS = ("tail", "tail_floor", "wings", "arms")

# Tail: control points (height-1 body) from the back of the pelvis; radii taper to the tip.
TAIL_POINTS = ((0.0, 0.50, -0.06), (0.0, 0.40, -0.20), (0.0, 0.26, -0.31), (0.0, 0.14, -0.40))
TAIL_FLOOR_POINTS = ((0.0, 0.50, -0.06), (0.0, 0.38, -0.20), (0.0, 0.20, -0.28), (0.0, 0.03, -0.34))
TAIL_RADII = (0.040, 0.030, 0.022, 0.014)
# Wings: root on the upper back, tip out and up; discs (rx, ry) along the line, thickness WING_RZ.
WING_ROOT, WING_TIP = (0.05, 0.74, -0.09), (0.36, 0.93, -0.11)
WING_DISCS = 9
WING_RX, WING_RY, WING_RZ = 0.05, 0.07, 0.011
# Second arms: shoulder on the lower chest, arm segments this share of the first pair's.
LOWER_SHOULDER_X, LOWER_SHOULDER_Y = 0.10, 0.69
LOWER_ARM_SCALE = 0.85


@dataclass(frozen=True)
class ExtraLimb:
    """One known extra limb: kind ("tail", "wings", "arms"), side (+1 left, -1 right, 0 middle),
    where it attaches to the body and where it ends (height-1 units)."""

    kind: str
    side: int
    attach: tuple
    tip: tuple


def _tail(points: tuple) -> tuple[list, list, list]:
    """A tail along the control points: capsules tapering to the tip."""
    caps = [(np.array(a), np.array(b), ra, rb) for a, b, ra, rb in zip(points[:-1], points[1:], TAIL_RADII[:-1], TAIL_RADII[1:])]
    return caps, [], [ExtraLimb("tail", 0, points[0], points[-1])]


def _wings() -> tuple[list, list, list]:
    """Two flat lobes from the upper back: thin discs along the root-to-tip line, largest mid-way."""
    ells, truth = [], []
    root, tip = np.array(WING_ROOT), np.array(WING_TIP)
    for side in (1, -1):
        flip = np.array([side, 1.0, 1.0])
        for t in np.linspace(0.0, 1.0, WING_DISCS):
            grow = 0.6 + 0.8 * t * (1.0 - t) * 2.0  # narrow at the root and the tip
            c = (root + t * (tip - root)) * flip
            ells.append((tuple(c), (WING_RX * grow, WING_RY * grow, WING_RZ)))
        truth.append(ExtraLimb("wings", side, tuple(root * flip), tuple(tip * flip)))
    return [], ells, truth


def _lower_arms(pose: str) -> tuple[list, list, list]:
    """A second pair of arms below the first, from the lower chest, in the same pose."""
    caps, truth = [], []
    for side in (1, -1):
        d = arm_direction(pose, side)
        sh = np.array([side * LOWER_SHOULDER_X, LOWER_SHOULDER_Y, 0.0])
        el = sh + LOWER_ARM_SCALE * UPPER_ARM * d
        wr = sh + LOWER_ARM_SCALE * (UPPER_ARM + FOREARM) * d
        tip = wr + LOWER_ARM_SCALE * HAND * 0.85 * d
        caps += [(np.array([side * 0.03, LOWER_SHOULDER_Y, 0.0]), sh, 0.04, 0.035), (sh, el, 0.032, 0.024),
                 (el, wr, 0.023, 0.017), (wr, tip, 0.019, 0.015)]
        truth.append(ExtraLimb("arms", side, tuple(sh), tuple(tip)))
    return caps, [], truth


def extra_primitives(kind: str, pose: str) -> tuple[list, list, list]:
    """Capsules, ellipsoids and the known limbs of one extra-limb kind (EXTRA_KINDS)."""
    if kind == "tail":
        return _tail(TAIL_POINTS)
    if kind == "tail_floor":
        return _tail(TAIL_FLOOR_POINTS)
    if kind == "wings":
        return _wings()
    if kind == "arms":
        return _lower_arms(pose)
    raise ValueError(f"unknown extra limb {kind!r}: choose one of {', '.join(EXTRA_KINDS)}")
