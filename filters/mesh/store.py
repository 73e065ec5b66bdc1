"""Every contour the mesh stage cuts (families 0, 1 and limb re-cuts), gathered for PreparedMesh.contours."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from lazyrig.mesh.contours import Loops
from lazyrig.model.prepared import Contours


@dataclass
class ContourStore:
    """Accumulates every contour used (families 0, 1, limb re-cuts) for PreparedMesh.contours:
    one block of rows per add_loops call, joined once by to_contours."""

    centroids: list = field(default_factory=list)  # (k, 3) blocks
    normals: list = field(default_factory=list)  # (3,) normal of each block
    radius: list = field(default_factory=list)
    perimeter: list = field(default_factory=list)
    area: list = field(default_factory=list)
    closed: list = field(default_factory=list)
    family: list = field(default_factory=list)  # (family, rows) of each block
    face_counts: list = field(default_factory=list)  # crossed faces per loop, per block
    faces: list = field(default_factory=list)  # the loops' crossed faces, one array per block
    offset: list = field(default_factory=list)
    count: int = 0

    def add_loops(self, loops: Loops, family: int, ids: np.ndarray | None = None) -> np.ndarray:
        """Store loops `ids` (all by default) of one family; returns their ids in the store."""
        ids = np.arange(loops.n) if ids is None else np.asarray(ids, dtype=np.int64)
        base = self.count
        # One loop (a re-cut): slices instead of gathers.
        rows = slice(int(ids[0]), int(ids[0]) + 1) if len(ids) == 1 else ids
        self.centroids.append(loops.centroid[rows])
        self.normals.append(loops.normal)
        self.radius.append(loops.radius[rows])
        self.perimeter.append(loops.perimeter[rows])
        self.area.append(loops.area[rows])
        self.closed.append(loops.closed[rows])
        self.family.append((family, len(ids)))
        if len(ids) == 1:
            a, b = int(loops.face_ptr[rows.start]), int(loops.face_ptr[rows.stop])
            self.face_counts.append([b - a])
            self.faces.append(loops.face_ids[a:b])
        else:  # the loops' CSR rows of crossed faces, gathered in one index (row i: start[i] .. stop[i])
            start, stop = loops.face_ptr[ids], loops.face_ptr[ids + 1]
            counts = stop - start
            self.face_counts.append(counts)
            at = np.arange(int(counts.sum())) + np.repeat(start - (counts.cumsum() - counts), counts)
            self.faces.append(loops.face_ids[at])
        self.offset.append(loops.offset[rows])
        self.count += len(ids)
        return np.arange(base, self.count)

    def extend(self, other: "ContourStore") -> int:
        """Append every block of `other` (as if its add_loops calls had been made here); its
        ids are then shifted by the returned base."""
        base = self.count
        for name in ("centroids", "normals", "radius", "perimeter", "area", "closed", "family", "face_counts", "faces", "offset"):
            getattr(self, name).extend(getattr(other, name))
        self.count += other.count
        return base

    def to_contours(self) -> Contours:
        """The stored loops as the prepared mesh's arrays (CSR list of crossed faces)."""
        n = self.count
        lens = np.concatenate(self.face_counts).astype(np.int64) if n else np.zeros(0, np.int64)
        ptr = np.zeros(n + 1, dtype=np.int64)
        lens.cumsum(out=ptr[1:])
        rows = [k for _, k in self.family]
        return Contours(
            centroids=np.concatenate(self.centroids).astype(np.float64).reshape(-1, 3) if n else np.zeros((0, 3)),
            normals=np.repeat(np.array(self.normals, dtype=np.float64).reshape(-1, 3), rows, axis=0),
            radius=np.concatenate(self.radius).astype(np.float64) if n else np.zeros(0),
            perimeter=np.concatenate(self.perimeter).astype(np.float64) if n else np.zeros(0),
            area=np.concatenate(self.area).astype(np.float64) if n else np.zeros(0),
            closed=np.concatenate(self.closed).astype(bool) if n else np.zeros(0, bool),
            family=np.repeat(np.array([fam for fam, _ in self.family], dtype=np.int64), rows),
            face_ptr=ptr,
            face_ids=np.concatenate(self.faces).astype(np.int64) if n else np.zeros(0, np.int64),
        )
