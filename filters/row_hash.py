"""One 64-bit hash per row of three coordinates' bits, for finding equal rows by a sort or a
search instead of a k-d tree (the OBJ reader's duplicate vertices, the export's vertex map):
callers check the rows a hash pairs, so a collision only costs them their fallback."""
from __future__ import annotations

import numpy as np

_MIX = np.array([-7046029254386353131, -4658895280553007687, 7640891576956012809], dtype=np.int64)  # not tuning: odd mixing constants


def row_hash(rows: np.ndarray) -> np.ndarray:
    """(N,) int64 hash of each row of `rows` (N, 3) float64, C-contiguous, whose zeros are of one
    sign (add 0.0 first: -0.0 + 0.0 is +0.0, so equal values have equal bits); column by column
    (a reduction over three columns is slow), wrapping around."""
    bits = rows.view(np.int64)
    return (bits[:, 0] * _MIX[0]) ^ (bits[:, 1] * _MIX[1]) ^ (bits[:, 2] * _MIX[2])
