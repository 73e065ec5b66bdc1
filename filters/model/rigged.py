"""The rigged, animated mesh that every exporter (glTF, FBX, PLY layers) consumes.

Bind pose convention: every joint's bind world rotation is identity, so a joint's bind
world matrix is a pure translation to `joint_positions[j]` and its inverse bind matrix is
the opposite translation. Animation is given per joint as local rotations (unit quaternions,
x y z w, glTF order) and local translations; frame f plays at time f * frame_time.
All positions are in the input mesh's own coordinates and units (FBX keeps them and declares
them; glTF converts them to its own frame, see `gltf_frame_matrix`).

Several clips: `clips` holds one `Clip` per motion (the single-clip fields then mirror the
first); `clips=None` (the default) means the one clip of the single-clip fields, and `clips=()`
a bind-pose-only rig (skin and skeleton, no animation).

Surface attributes are the user's mesh as given: `uvs` per vertex with v up (OBJ/FBX
convention; glTF flips it), `colors` per vertex RGBA in 0..1, `face_materials` an index per face
into `materials`.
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
class Texture:
    """An image as found beside or inside the input (bytes kept as they are)."""

    name: str
    mime: str  # "image/png" | "image/jpeg"
    data: bytes
    source: str = ""  # file it came from, or "" when embedded


@dataclass(frozen=True, eq=False)
class Material:
    """The part of a material every exporter can carry: a base colour and its texture."""

    name: str
    base_color: tuple[float, float, float, float] = (0.8, 0.8, 0.8, 1.0)
    texture: Texture | None = None
    metallic: float = 0.0
    roughness: float = 1.0
    double_sided: bool = False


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
    front_axis: tuple[float, float, float] = (0.0, 0.0, 1.0)  # the body's facing, input coordinates
    uvs: np.ndarray | None = None  # (V, 2) float, v up
    colors: np.ndarray | None = None  # (V, 4) float in 0..1
    face_materials: np.ndarray | None = None  # (T,) int64 into `materials`
    materials: tuple[Material, ...] = ()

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

    def gltf_frame_matrix(self) -> np.ndarray:
        """(3, 3) map from input coordinates to glTF's frame (+Y up, +Z front, metres): the
        up and the facing snapped to the nearest signed axes, times metres per unit."""
        return gltf_frame_matrix(self.up_axis, self.front_axis, self.unit_scale_m)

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


def _snap_axis(v) -> np.ndarray:
    """The signed coordinate axis nearest to `v`."""
    v = np.asarray(v, dtype=np.float64)
    k = int(np.argmax(np.abs(v)))
    out = np.zeros(3)
    out[k] = 1.0 if v[k] >= 0 else -1.0
    return out


def gltf_frame_matrix(up, front, metres_per_unit: float) -> np.ndarray:
    """(3, 3) rotation (a signed axis permutation, so no resampling of the user's placement)
    times scale taking input coordinates to glTF's +Y up, +Z front, +X the body's left, metres.
    A front along up (or unknown) falls back to the axis after up's."""
    u = _snap_axis(up)
    f = np.asarray(front, dtype=np.float64)
    f = f - (f @ u) * u
    if np.linalg.norm(f) < 1e-9:
        f = np.roll(u, 1)
    f = _snap_axis(f)
    left = np.cross(u, f)  # glTF: +X = up x front (right-handed, -X is the right)
    return float(metres_per_unit) * np.stack([left, u, f])
