"""The offline result of steps GENERATE and FITTING for one mesh (what `lazyrig prepare` caches).

Working frame: Y up, +Z the character's front, +X the character's own left (the seed's
Left = up x OC), origin on the floor below the body, unit = body height. So every threshold
in the method is a fraction of body height. `BodyFrame` maps between the working frame and
the input's own coordinates and units.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from lazyrig.rotations import rows_times

CHAIN_ROLES = ("spine", "head", "left_arm", "right_arm", "left_leg", "right_leg", "other")
ROLE_INDEX = {r: i for i, r in enumerate(CHAIN_ROLES)}  # role name -> its index in CHAIN_ROLES (the one role table)


@dataclass(frozen=True, eq=False)
class BodyFrame:
    """Rigid map plus scale between input coordinates and the working frame.

    `rotation` rows are the working axes (left, up, front) expressed in input coordinates;
    `origin` is the working origin in input coordinates; `scale` is the body height in
    input units.
    """

    rotation: np.ndarray  # (3, 3)
    origin: np.ndarray  # (3,)
    scale: float

    def to_working(self, points: np.ndarray) -> np.ndarray:
        """Input coordinates -> working frame (body heights)."""
        return rows_times(np.asarray(points, dtype=np.float64) - self.origin, self.rotation.T) / self.scale

    def to_input(self, points: np.ndarray) -> np.ndarray:
        """Working frame -> the input's own coordinates and units."""
        return rows_times(np.asarray(points, dtype=np.float64) * self.scale, self.rotation) + self.origin

    def direction_to_input(self, vectors: np.ndarray) -> np.ndarray:
        """Working-frame directions in input coordinates (rotation only)."""
        return np.asarray(vectors, dtype=np.float64) @ self.rotation

    @property
    def up(self) -> np.ndarray:
        """The body's up axis in input coordinates."""
        return self.rotation[1].copy()

    @property
    def front(self) -> np.ndarray:
        """The body's facing in input coordinates."""
        return self.rotation[2].copy()


@dataclass(frozen=True, eq=False)
class Contours:
    """Closed (or, at holes, open) cross-section loops; one row per contour, working frame."""

    centroids: np.ndarray  # (C, 3)
    normals: np.ndarray  # (C, 3) cutting-plane normal
    radius: np.ndarray  # (C,) mean distance of the loop to its centroid
    perimeter: np.ndarray  # (C,)
    area: np.ndarray  # (C,)
    closed: np.ndarray  # (C,) bool
    family: np.ndarray  # (C,) int: 0 = planes across up, 1 = across the arms, 2+ = limb re-cuts
    face_ptr: np.ndarray  # (C+1,) CSR offsets into face_ids
    face_ids: np.ndarray  # faces (of the working mesh) crossed by each contour

    @property
    def n(self) -> int:
        return int(self.centroids.shape[0])

    def faces_of(self, c: int) -> np.ndarray:
        """Faces of the working mesh crossed by contour c."""
        return self.face_ids[self.face_ptr[c] : self.face_ptr[c + 1]]


@dataclass(frozen=True, eq=False)
class CandidateChain:
    """One chain of the candidate skeleton, ordered from where it attaches (root or neck)."""

    role: str  # one of CHAIN_ROLES
    side: int  # -1 right, 0 middle, +1 left (character's own)
    candidate_ids: np.ndarray  # (n,) indices into CandidateSkeleton arrays, attachment first


@dataclass(frozen=True, eq=False)
class CandidateSkeleton:
    """Candidate joints joined into a tree, with the shared quadruple semantics."""

    positions: np.ndarray  # (N, 3) working frame
    parents: np.ndarray  # (N,) int64, -1 for the root; topological order
    radius: np.ndarray  # (N,) contour radius at each candidate (0 where none)
    contour_ids: np.ndarray  # (N,) contour each candidate came from, -1 for synthetic points
    chains: tuple[CandidateChain, ...]
    semantics: object  # lazyrig.fit.semantics.JointSemantics of this tree
    lines: np.ndarray | None = None  # (k, 2, 3) fitted k-line segments, working frame

    def chain(self, role: str) -> CandidateChain | None:
        """The chain of `role`, or None when the skeleton has none."""
        for c in self.chains:
            if c.role == role:
                return c
        return None


@dataclass(frozen=True, eq=False)
class ExtraLimb:
    """A limb outside the humanoid (a tail, a wing, a further arm): left out of the fit and named
    in the report; its vertices follow the torso bone it attaches to (working frame)."""

    kind: str  # "tail" | "wings" | "arms" | "limb"
    side: int  # -1 right, 0 middle, +1 left (character's own)
    attach: np.ndarray  # (3,) where it leaves the humanoid body
    tip: np.ndarray  # (3,) its point farthest from there
    length: float  # attach to tip, body heights
    faces: int  # faces of the working mesh it holds
    vertex_ids: np.ndarray  # its working-mesh vertices


@dataclass(frozen=True, eq=False)
class PreparedMesh:
    """Everything the online steps (MATCH, ATTACH, COMPUTE_TRANS, export) need from a mesh."""

    source_path: str
    sha256: str
    faces_in: int
    faces_used: int
    input_vertices: np.ndarray  # (V, 3) cleaned input mesh, input coordinates (exported)
    input_faces: np.ndarray  # (T, 3)
    work_vertices: np.ndarray  # (v, 3) decimated mesh, working frame
    work_faces: np.ndarray  # (t, 3)
    frame: BodyFrame
    pose: str  # "T" | "A" | "V"
    height: float  # body height in input units (== frame.scale)
    contours: Contours
    skeleton: CandidateSkeleton
    params: dict = field(default_factory=dict)
    timings_s: dict = field(default_factory=dict)
    extra_limbs: tuple = ()  # ExtraLimb, ... found beside the humanoid (none on a plain human)
