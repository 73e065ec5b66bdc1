"""The tuning of COMPUTE_TRANS (retargeting the motion onto the fitted skeleton), in one frozen object."""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class AnimateThresholds:
    """Tuning of COMPUTE_TRANS; lengths relative to the skeleton's longest bone unless said otherwise."""

    zero_length: float = 1e-9  # a bone shorter than this share of the longest has no direction to align
    spread_rank_tol: float = 1e-6  # a joint's bones span a plane when their cross products have rank > 0 at this tolerance
    floor_percentile: float = 5.0  # the clip's floor: this percentile of the per-frame lowest joint height (no outliers)
    slerp_linear_below: float = 1e-6  # sin(angle) under which slerp's weights are ill-conditioned: use lerp
    resample_eps: float = 1e-9  # frames: a new time this close to a source frame is that frame


ANIMATE_THRESHOLDS = AnimateThresholds()
