"""Classify the rest pose by the upper arms' angle below the horizontal: T (arms horizontal),
A (about 30-60 degrees down) and V (arms down, the seed's case)."""
from __future__ import annotations

T_MAX_DEG = 20.0  # below this the arms count as horizontal
A_MAX_DEG = 62.5  # above this the arms count as hanging down


def classify_arm_angle(angle_below_horizontal_deg: float) -> str:
    """'T', 'A' or 'V' from the mean upper-arm angle below the horizontal (degrees)."""
    a = float(angle_below_horizontal_deg)
    if a < T_MAX_DEG:
        return "T"
    if a <= A_MAX_DEG:
        return "A"
    return "V"
