"""The one set of colours lazyrig draws with: per chain role (pictures of a fit or of the
candidate chains) and by index (MeshLab layers colour joints, chains and k-lines by number)."""
from __future__ import annotations

import numpy as np

# RGB 0..255 per chain role (lazyrig.model.prepared.CHAIN_ROLES): left and right told apart.
ROLE_RGB = {
    "spine": (170, 0, 170),
    "head": (110, 0, 110),
    "left_arm": (0, 150, 0),
    "right_arm": (210, 0, 0),
    "left_leg": (0, 90, 255),
    "right_leg": (255, 140, 0),
    "other": (60, 60, 60),
}
JOINT_RGB = (20, 20, 20)  # the joints drawn over the bones of a fit ...
WEAK_JOINT_RGB = (255, 220, 0)  # ... and, larger, those of low confidence (a colour no chain has)

# Fixed, distinguishable colours (RGBA 0..1) for ids 0, 1, 2, ... (they repeat past the end).
INDEX_RGBA = np.array(
    [
        [0.90, 0.10, 0.10, 1], [0.10, 0.60, 0.95, 1], [0.15, 0.75, 0.25, 1], [0.95, 0.75, 0.10, 1],
        [0.65, 0.25, 0.85, 1], [0.95, 0.45, 0.10, 1], [0.10, 0.80, 0.75, 1], [0.85, 0.30, 0.60, 1],
        [0.55, 0.55, 0.15, 1], [0.35, 0.35, 0.90, 1], [0.60, 0.30, 0.15, 1], [0.50, 0.50, 0.50, 1],
    ],
    dtype=np.float64,
)
NO_ID_RGBA = np.array([0.6, 0.6, 0.6, 1.0])  # an id of -1 (no chain, no joint)
RAMP_GREEN = 0.15  # the green of the blue-to-red weight ramp


def index_colours(ids: np.ndarray) -> np.ndarray:
    """(n, 4) RGBA of integer ids by INDEX_RGBA; grey for negative ids."""
    ids = np.asarray(ids, dtype=np.int64)
    return np.where((ids >= 0)[:, None], INDEX_RGBA[np.mod(ids, len(INDEX_RGBA))], NO_ID_RGBA)


def ramp_colours(values: np.ndarray) -> np.ndarray:
    """Blue (0) to red (1) RGBA for weights in 0..1."""
    t = np.clip(np.asarray(values, dtype=np.float64), 0.0, 1.0)
    return np.stack([t, RAMP_GREEN * np.ones_like(t), 1.0 - t, np.ones_like(t)], axis=1)
