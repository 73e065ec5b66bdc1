"""The tuning of COMPUTE_TRANS (retargeting the motion onto the fitted skeleton), in one frozen object."""
from __future__ import annotations

from lazyrig.records import frozen_record


@frozen_record  # not a frozen dataclass: its generated methods cost import time (lazyrig.records)
class AnimateThresholds:
    """Tuning of COMPUTE_TRANS; lengths relative to the skeleton's longest bone unless said otherwise."""

    zero_length: float = 1e-9  # a bone shorter than this share of the longest has no direction to align
    spread_rank_tol: float = 1e-6  # a joint's bones span a plane when their cross products have rank > 0 at this tolerance
    floor_percentile: float = 5.0  # the clip's floor: this percentile of the per-frame lowest joint height (no outliers)
    floor_frames: int = 64  # frames (evenly spread) posed to find the skinned surface's clip floor
    floor_vertices: int = 1024  # surface points posed for it: half the lowest at bind (the soles), half spread over the rest
    standing_share: float = 0.5  # a vertex with more of its weight on the lower legs stands the body on the floor
    slerp_linear_below: float = 1e-6  # sin(angle) under which slerp's weights are ill-conditioned: use lerp
    resample_eps: float = 1e-9  # frames: a new time this close to a source frame is that frame
    orthogonal_margin: float = 1e-13  # |R R^T - I| below this (a tenth of scipy's 1e-12 test): R is a rotation as it stands
    proper_det: float = 0.5  # an orthogonal R with det above this has det +1 (not a reflection)


ANIMATE_THRESHOLDS = AnimateThresholds()
