"""The body's mirror plane, found from the mesh alone (working frame, unit = body height).

A standing body's mirror plane is vertical and close to the working frame's x = const plane
(left-right is the line between the legs). Starting there, each step reflects a sample of the
surface's vertices, pairs each reflected vertex with the nearest surface vertex and refits
the plane that bisects the pairs (normal: the dominant direction of the pair differences, kept
horizontal; offset: the pairs' mean midpoint). The median pairing distance after the last step
says whether the body is mirror-symmetric (a modelled character) or not (a scan, a raised arm,
a prop in one hand). MATCH fits left and right joints as mirror pairs only on symmetric bodies.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

SYMMETRY_SAMPLES = 4000  # vertices reflected per step (evenly strided): plenty for a plane
SYMMETRY_STEPS = 6  # refits of the plane; it settles in 2-3 on modelled bodies
SYMMETRIC_RESIDUAL = 0.004  # body heights: median reflected-vertex-to-surface distance under
# which the mesh is mirror-symmetric (modelled bodies ~0; a pose change of one limb or a scan's
# asymmetry is several times this)
PAIR_OUTLIER = 3.0  # pairs farther apart than this x the median do not steer the plane


@dataclass(frozen=True)
class MirrorPlane:
    """Plane n . p = offset (n horizontal, pointing to the body's left) and how well it mirrors."""

    normal: np.ndarray  # (3,)
    offset: float
    residual: float  # median distance, body heights, of reflected vertices to the surface
    symmetric: bool

    def reflect(self, points: np.ndarray) -> np.ndarray:
        """Mirror images of `points` (..., 3) across the plane."""
        p = np.asarray(points, dtype=np.float64)
        return p - 2.0 * ((p @ self.normal) - self.offset)[..., None] * self.normal

    def project(self, points: np.ndarray) -> np.ndarray:
        """Nearest points on the plane."""
        p = np.asarray(points, dtype=np.float64)
        return p - ((p @ self.normal) - self.offset)[..., None] * self.normal

    def to_params(self) -> dict:
        return {"normal": [round(float(x), 6) for x in self.normal], "offset": round(float(self.offset), 6),
                "residual": round(float(self.residual), 6), "symmetric": bool(self.symmetric)}

    @classmethod
    def from_params(cls, d: dict) -> "MirrorPlane":
        return cls(np.asarray(d["normal"], dtype=np.float64), float(d["offset"]), float(d["residual"]), bool(d["symmetric"]))


def find_mirror_plane(vertices: np.ndarray) -> MirrorPlane:
    """The mirror plane of a body's vertices (working frame), see the module docstring."""
    v = np.asarray(vertices, dtype=np.float64)
    tree = cKDTree(v)
    step = max(1, len(v) // SYMMETRY_SAMPLES)
    sample = v[::step]
    normal = np.array([1.0, 0.0, 0.0])
    offset = float(np.median(v[:, 0]))
    plane = MirrorPlane(normal, offset, np.inf, False)
    dist = np.zeros(len(sample))
    for _ in range(SYMMETRY_STEPS):
        dist, idx = tree.query(plane.reflect(sample))
        partner = v[idx]
        keep = dist <= PAIR_OUTLIER * max(float(np.median(dist)), 1e-9)
        diff = (sample - partner)[keep]
        diff[:, 1] = 0.0  # the plane of a standing body is vertical
        _, _, vt = np.linalg.svd(diff, full_matrices=False)
        n = vt[0] if vt[0] @ normal >= 0 else -vt[0]
        n[1] = 0.0
        if np.linalg.norm(n) < 1e-9:
            break
        n = n / np.linalg.norm(n)
        mid = 0.5 * (sample + partner)[keep]
        plane = MirrorPlane(n, float(np.mean(mid @ n)), np.inf, False)
    dist, _ = tree.query(plane.reflect(sample))
    residual = float(np.median(dist))
    return MirrorPlane(plane.normal, plane.offset, residual, residual <= SYMMETRIC_RESIDUAL)
