"""What MATCH reads off the mesh: one `Landmark` (point, confidence, evidence) per anatomical
landmark, gathered with the chains they came from into `MeshLandmarks`."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from lazyrig.fit.polyline import PolylineSegments, nearest_on_polylines, nearest_on_segments, polyline_segments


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
    segments: PolylineSegments | None = None  # `chain_segments` of the chains when made already (once per mesh)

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
        contour radius there (the first chain on a tie; a point no chain is finitely near, a
        NaN one, is its own answer with radius 0). All points and chains at once."""
        points = np.asarray(points)
        out, rad = points.copy(), np.zeros(len(points))
        seg = self.segments if self.segments is not None else chain_segments(self.chains, self.radii)
        if seg is None or len(points) == 0:
            return out, rad
        found = nearest_on_segments(seg, points)
        q, d, r = found if found is not None else _nearest_per_chain(seg, points)
        hit = d < np.inf
        out[hit] = q[hit]
        rad[hit] = r[hit]
        return out, rad


def chain_segments(chains: dict, radii: dict) -> PolylineSegments | None:
    """The segments (`polyline_segments`) of each chain's contour centroids (`MeshLandmarks.inner`,
    radius > 0), None when no chain has one."""
    keep = {role: radii[role] > 0 for role in chains}
    roles = [role for role in chains if keep[role].any()]
    if not roles:
        return None
    return polyline_segments([chains[r][keep[r]] for r in roles], [radii[r][keep[r]] for r in roles])


def _nearest_per_chain(seg: PolylineSegments, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """`nearest_on_segments` where a distance is NaN: each chain's nearest, then the nearest chain
    (NaN never wins; a point with none has distance inf)."""
    found = nearest_on_polylines(list(seg.polys), list(seg.radii), points)
    dist = np.stack([np.where(np.isnan(d), np.inf, d) for _, d, _ in found])  # (roles, P)
    best = np.argmin(dist, axis=0)
    cols = np.arange(len(points))
    return (np.stack([q for q, _, _ in found])[best, cols], dist[best, cols],
            np.stack([r for _, _, r in found])[best, cols])
