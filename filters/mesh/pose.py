"""Classify the rest pose by the upper arms' angle below the horizontal: T (arms horizontal),
A (about 30-60 degrees down) and V (arms down, the seed's case)."""
from __future__ import annotations

from lazyrig.mesh.thresholds import MESH_THRESHOLDS as TOL


def classify_arm_angle(angle_below_horizontal_deg: float) -> str:
    """'T', 'A' or 'V' from the mean upper-arm angle below the horizontal (degrees)."""
    a = float(angle_below_horizontal_deg)
    if a < TOL.t_pose_max_deg:
        return "T"
    if a <= TOL.a_pose_max_deg:
        return "A"
    return "V"
