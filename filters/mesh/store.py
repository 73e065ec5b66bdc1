"""Every contour the mesh stage cuts (families 0, 1 and limb re-cuts), gathered for PreparedMesh.contours."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from lazyrig.mesh.contours import Loops
from lazyrig.model.prepared import Contours


@dataclass
class ContourStore:
    """Accumulates every contour used (families 0, 1, limb re-cuts) for PreparedMesh.contours."""

    centroids: list = field(default_factory=list)
    normals: list = field(default_factory=list)
    radius: list = field(default_factory=list)
    perimeter: list = field(default_factory=list)
    area: list = field(default_factory=list)
    closed: list = field(default_factory=list)
    family: list = field(default_factory=list)
    faces: list = field(default_factory=list)
    offset: list = field(default_factory=list)
    count: int = 0

    def add_loops(self, loops: Loops, family: int, ids: np.ndarray | None = None) -> np.ndarray:
        """Store loops `ids` (all by default) of one family; returns their ids in the store."""
        ids = np.arange(loops.n) if ids is None else np.asarray(ids, dtype=np.int64)
        base = self.count
        for c in ids:
            self.centroids.append(loops.centroid[c])
            self.normals.append(loops.normal)
            self.radius.append(loops.radius[c])
            self.perimeter.append(loops.perimeter[c])
            self.area.append(loops.area[c])
            self.closed.append(bool(loops.closed[c]))
            self.family.append(family)
            self.faces.append(loops.face_ids[loops.face_ptr[c] : loops.face_ptr[c + 1]])
            self.offset.append(loops.offset[c])
        self.count += len(ids)
        return np.arange(base, self.count)

    def to_contours(self) -> Contours:
        """The stored loops as the prepared mesh's arrays (CSR list of crossed faces)."""
        n = self.count
        lens = np.array([len(x) for x in self.faces], dtype=np.int64)
        ptr = np.zeros(n + 1, dtype=np.int64)
        np.cumsum(lens, out=ptr[1:])
        return Contours(
            centroids=np.array(self.centroids, dtype=np.float64).reshape(-1, 3),
            normals=np.array(self.normals, dtype=np.float64).reshape(-1, 3),
            radius=np.array(self.radius, dtype=np.float64),
            perimeter=np.array(self.perimeter, dtype=np.float64),
            area=np.array(self.area, dtype=np.float64),
            closed=np.array(self.closed, dtype=bool),
            family=np.array(self.family, dtype=np.int64),
            face_ptr=ptr,
            face_ids=np.concatenate(self.faces).astype(np.int64) if n else np.zeros(0, np.int64),
        )
