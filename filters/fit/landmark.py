"""What MATCH reads off the mesh: one `Landmark` (point, confidence, evidence) per anatomical
landmark, gathered with the chains they came from into `MeshLandmarks`."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from lazyrig.fit.polyline import nearest_on_polyline


@dataclass(frozen=True, eq=False)
class Landmark:
    """One landmark point on the mesh, the confidence of its evidence and what that evidence was."""

    point: np.ndarray  # (3,) working frame
    confidence: float  # in [0, 1]: lower for a fixed offset or a proportion than for evidence seen directly
    evidence: str  # what placed it (a contour, a bend, a proportion ...)


@dataclass(frozen=True, eq=False)
class MeshLandmarks:
    points: dict  # name -> (3,) working frame
    confidence: dict  # name -> float in [0, 1]
    chains: dict  # role -> (n, 3) polyline, attachment first
    radii: dict  # role -> (n,) contour radius along the polyline
    scale_to_mesh: float  # motion length * scale = mesh length (working units)
    notes: dict = field(default_factory=dict)
    symmetry: dict = field(default_factory=dict)  # mirror plane and whether pairs were mirrored
    evidence: dict = field(default_factory=dict)  # name -> what placed that landmark

    @property
    def inner_radii(self) -> dict:
        return {role: r[r > 0] for role, r in self.radii.items() if (r > 0).any()}

    @property
    def inner(self) -> dict:
        """Per role, only the polyline's contour centroids (inside the body)."""
        out = {}
        for role, poly in self.chains.items():
            keep = self.radii[role] > 0
            if keep.any():
                out[role] = poly[keep]
        return out

    def nearest_chain_point(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """For each point, the nearest contour-centroid polyline point of any chain and the
        contour radius there."""
        out = np.empty_like(points)
        rad = np.zeros(len(points))
        inner, inner_radii = self.inner, self.inner_radii  # built once, not per point and role
        for i, p in enumerate(points):
            best, bd, br = p, np.inf, 0.0
            for role in inner:
                q, d, r = nearest_on_polyline(inner[role], p, inner_radii[role])
                if d < bd:
                    best, bd, br = q, d, r
            out[i], rad[i] = best, br
        return out, rad
