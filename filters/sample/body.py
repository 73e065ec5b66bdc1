"""The mannequin's shape: an anthropometric joint layout and the implicit body on it.

The body is a smooth union of tapered capsules and ellipsoids placed on a joint layout of
Drillis & Contini segment ratios of height (a height-1 body, before the final normalisation).
"""
from __future__ import annotations

import numpy as np

POSES = ("T", "A", "V")
ARM_ANGLE_FROM_DOWN = {"T": 90.0, "A": 45.0, "V": 18.0}  # upper arm to the vertical, degrees

# Joint layout as fractions of height (Drillis & Contini): heights above the floor, lateral
# offsets (left positive), segment lengths.
SHOULDER_Y, SHOULDER_X = 0.815, 0.13
HIP_Y, HIP_X = 0.505, 0.085
UPPER_ARM, FOREARM, HAND = 0.186, 0.146, 0.10
KNEE_Y, ANKLE_Y = 0.285, 0.045

GT_NAMES = (
    "pelvis", "spine", "chest", "neck", "head",
    "l_shoulder", "l_elbow", "l_wrist", "r_shoulder", "r_elbow", "r_wrist",
    "l_hip", "l_knee", "l_ankle", "l_toe", "r_hip", "r_knee", "r_ankle", "r_toe",
)
GT_PARENTS = (None, "pelvis", "spine", "chest", "neck",
              "chest", "l_shoulder", "l_elbow", "chest", "r_shoulder", "r_elbow",
              "pelvis", "l_hip", "l_knee", "l_ankle", "pelvis", "r_hip", "r_knee", "r_ankle")


def arm_direction(pose: str, side: int) -> np.ndarray:
    """Unit direction of the upper arm on `side` (+1 left, -1 right) in `pose`."""
    a = np.radians(ARM_ANGLE_FROM_DOWN[pose])
    return np.array([side * np.sin(a), -np.cos(a), 0.0])


def mannequin_joints(pose: str) -> np.ndarray:
    """Ground-truth joint positions for a body of height 1 (before the final normalisation)."""
    j = {
        "pelvis": (0.0, 0.53, 0.0),
        "spine": (0.0, 0.615, -0.008),
        "chest": (0.0, 0.71, 0.0),
        "neck": (0.0, 0.835, -0.004),
        "head": (0.0, 0.885, 0.008),
    }
    for side, tag in ((1, "l"), (-1, "r")):
        d = arm_direction(pose, side)
        shoulder = np.array([side * SHOULDER_X, SHOULDER_Y, 0.0])
        j[f"{tag}_shoulder"] = shoulder
        j[f"{tag}_elbow"] = shoulder + UPPER_ARM * d
        j[f"{tag}_wrist"] = shoulder + (UPPER_ARM + FOREARM) * d
        j[f"{tag}_hip"] = (side * HIP_X, HIP_Y, 0.0)
        j[f"{tag}_knee"] = (side * HIP_X, KNEE_Y, 0.008)
        j[f"{tag}_ankle"] = (side * HIP_X, ANKLE_Y, -0.008)
        j[f"{tag}_toe"] = (side * (HIP_X + 0.006), 0.014, 0.085)
    return np.array([j[n] for n in GT_NAMES], dtype=np.float64)


def primitives(pose: str, joints: np.ndarray):
    """Tapered capsules (a, b, ra, rb) and ellipsoids (centre, radii) of a height-1 body."""
    p = {n: joints[i] for i, n in enumerate(GT_NAMES)}
    caps: list[tuple] = []
    ells: list[tuple] = [
        ((0.0, 0.52, -0.005), (0.095, 0.07, 0.066)),  # pelvis
        ((0.0, 0.6, -0.006), (0.086, 0.075, 0.06)),  # belly
        ((0.0, 0.665, -0.004), (0.088, 0.07, 0.062)),  # waist to ribs
        ((0.0, 0.735, 0.004), (0.1, 0.085, 0.068)),  # chest
        ((0.0, 0.935, 0.012), (0.054, 0.065, 0.062)),  # head
    ]
    caps.append((p["chest"] + [0, 0.06, -0.01], p["neck"] + [0, 0.04, 0], 0.03, 0.026))  # neck
    for side, tag in ((1, "l"), (-1, "r")):
        d = arm_direction(pose, side)
        shoulder, elbow, wrist = p[f"{tag}_shoulder"], p[f"{tag}_elbow"], p[f"{tag}_wrist"]
        caps.append((np.array([side * 0.03, 0.79, -0.005]), shoulder, 0.045, 0.04))  # shoulder
        caps.append((shoulder, elbow, 0.036, 0.027))
        caps.append((elbow, wrist, 0.026, 0.019))
        caps.append((wrist, wrist + HAND * 0.85 * d, 0.021, 0.017))  # hand, fingers together
        hip, knee, ankle = p[f"{tag}_hip"], p[f"{tag}_knee"], p[f"{tag}_ankle"]
        caps.append((hip + [0, 0.015, 0], knee, 0.058, 0.036))
        caps.append((knee, ankle, 0.034, 0.023))
        heel = ankle + np.array([0.0, -0.016, -0.03])
        toe = np.array([ankle[0] + side * 0.008, 0.022, 0.118])
        caps.append((heel, toe, 0.028, 0.021))  # foot
    return caps, ells


def _capsule_distance(points: np.ndarray, a, b, ra: float, rb: float) -> np.ndarray:
    """Signed distance to a capsule from a to b whose radius tapers from ra to rb."""
    a = np.asarray(a, float)
    ab = np.asarray(b, float) - a
    t = np.clip(((points - a) @ ab) / float(ab @ ab), 0.0, 1.0)
    return np.linalg.norm(points - (a + t[:, None] * ab), axis=1) - (ra + t * (rb - ra))


def _ellipsoid_distance(points: np.ndarray, c, r) -> np.ndarray:
    """Approximate signed distance to an axis-aligned ellipsoid (centre c, radii r)."""
    r = np.asarray(r, float)
    q = (points - np.asarray(c, float)) / r
    return (np.linalg.norm(q, axis=1) - 1.0) * r.min()  # 1-Lipschitz approximation


def body_field_grid(axes: list[np.ndarray], caps, ells, k: float) -> np.ndarray:
    """Implicit body on a grid (negative inside): smooth union (polynomial smooth-min) of the
    primitives. Each primitive is evaluated only inside its bounding box grown by the blend
    width plus three cells; outside it its distance exceeds that margin, where the smooth-min
    equals the plain min, so the field is unchanged wherever it matters (near the surface)."""
    spacing = float(axes[0][1] - axes[0][0])
    margin = k + 3.0 * spacing
    field = np.full(tuple(len(x) for x in axes), 1.0)
    prims = [(lambda pts, c=c: _capsule_distance(pts, *c), np.minimum(c[0], c[1]) - max(c[2], c[3]),
              np.maximum(c[0], c[1]) + max(c[2], c[3])) for c in caps]
    prims += [(lambda pts, e=e: _ellipsoid_distance(pts, *e), np.asarray(e[0]) - np.asarray(e[1]),
               np.asarray(e[0]) + np.asarray(e[1])) for e in ells]
    for dist, lo, hi in prims:
        sl = tuple(slice(int(np.searchsorted(ax, l - margin)), int(np.searchsorted(ax, h + margin, side="right")))
                   for ax, l, h in zip(axes, np.asarray(lo, float), np.asarray(hi, float)))
        gx, gy, gz = np.meshgrid(axes[0][sl[0]], axes[1][sl[1]], axes[2][sl[2]], indexing="ij")
        d = dist(np.column_stack([gx.ravel(), gy.ravel(), gz.ravel()])).reshape(gx.shape)
        field[sl] = _smooth_min(field[sl], d, k)
    return field


def _smooth_min(a: np.ndarray, b: np.ndarray, k: float) -> np.ndarray:
    """Polynomial smooth minimum of width k: the union of two fields without a crease."""
    h = np.clip(0.5 + 0.5 * (b - a) / k, 0.0, 1.0)
    return b + (a - b) * h - k * h * (1.0 - h)

