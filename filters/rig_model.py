"""The rigged, animated mesh that every exporter (glTF, FBX, PLY layers) consumes.

Bind pose convention: every joint's bind world rotation is identity, so a joint's bind
world matrix is a pure translation to `joint_positions[j]` and its inverse bind matrix is
the opposite translation. Animation is given per joint as local rotations (unit quaternions,
x y z w, glTF order) and local translations; frame f plays at time f * frame_time.
All positions are in the input mesh's own coordinates and units.

Several clips: `clips` holds one `Clip` per motion (the single-clip fields then mirror the
first); `clips=None` (the default) means the one clip of the single-clip fields, and `clips=()`
a bind-pose-only rig (skin and skeleton, no animation).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True, eq=False)
class Clip:
    """One animation: per-frame local rotations and translations of every joint."""

    name: str
    frame_time: float
    rotations: np.ndarray  # (F, J, 4) float64 local quaternions, x y z w
    translations: np.ndarray  # (F, J, 3) float64 local translations (root = world position)

    @property
    def n_frames(self) -> int:
        return int(self.rotations.shape[0])


@dataclass(frozen=True, eq=False)
class RiggedMesh:
    """Mesh + skin + skeleton + one animation clip, ready for export."""

    vertices: np.ndarray  # (V, 3) float64, input coordinates
    faces: np.ndarray  # (T, 3) int64
    normals: np.ndarray  # (V, 3) float64, unit length
    joint_names: tuple[str, ...]
    joint_parents: np.ndarray  # (J,) int64, -1 for the root, topological order
    joint_positions: np.ndarray  # (J, 3) float64, bind world positions
    skin_joints: np.ndarray  # (V, 4) uint16; unused slots are 0 with weight 0
    skin_weights: np.ndarray  # (V, 4) float32; each row sums to 1
    frame_time: float
    anim_rotations: np.ndarray  # (F, J, 4) float64 local quaternions, x y z w
    anim_translations: np.ndarray  # (F, J, 3) float64 local translations (root = world position)
    up_axis: tuple[float, float, float] = (0.0, 1.0, 0.0)  # the input's up, in its coordinates
    unit_scale_m: float = 1.0  # metres per input unit, as far as known
    name: str = "lazyrig"
    metadata: dict = field(default_factory=dict)
    clips: tuple[Clip, ...] | None = None  # None: the single clip above; (): bind pose only

    @property
    def n_frames(self) -> int:
        return int(self.anim_rotations.shape[0])

    def animation_clips(self, default_name: str = "motion") -> tuple[Clip, ...]:
        """Every clip to export, in order (empty for a bind-pose-only rig)."""
        if self.clips is not None:
            return tuple(self.clips)
        name = str(self.metadata.get("clip") or self.metadata.get("clip_name") or default_name)
        return (Clip(name, float(self.frame_time), self.anim_rotations, self.anim_translations),)

    @property
    def n_joints(self) -> int:
        return len(self.joint_names)

    def bind_local_translations(self) -> np.ndarray:
        """(J, 3) local translations of the bind pose (root: its world position)."""
        local = self.joint_positions.copy()
        p = self.joint_parents
        local[1:] -= self.joint_positions[p[1:]]
        return local

    def inverse_bind_matrices(self) -> np.ndarray:
        """(J, 4, 4) inverse bind matrices (column vectors, translation in the last column)."""
        m = np.tile(np.eye(4), (self.n_joints, 1, 1))
        m[:, :3, 3] = -self.joint_positions
        return m
