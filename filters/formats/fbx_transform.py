"""FBX node transforms as the FBX SDK composes them, for the motion reader and the mesh reader::

    T(t + Roff + Rp) @ Rpre @ R @ Rpost^-1 @ T(-Rp + Soff + Sp) @ S @ T(-Sp)

with ``R`` from ``Lcl Rotation`` in the model's ``RotationOrder`` (degrees) and ``Rpre``/``Rpost``
in XYZ order; ``RotationOrder`` and pre/post rotations count only when ``RotationActive`` is set
(as Blender's importer reads them; pivots and offsets always count)."""
from __future__ import annotations

import numpy as np

from lazyrig.errors import InputError
from lazyrig.rotations import euler_to_matrix

# RotationOrder enum -> axis order in which the rotations apply (eEulerXYZ: X first, so R = Rz Ry Rx)
ROTATION_ORDERS = ("XYZ", "XZY", "YZX", "YXZ", "ZXY", "ZYX")
CHANNELS = ("Lcl Translation", "Lcl Rotation", "Lcl Scaling")
DEFAULTS = {"Lcl Translation": (0.0, 0.0, 0.0), "Lcl Rotation": (0.0, 0.0, 0.0), "Lcl Scaling": (1.0, 1.0, 1.0)}


def fbx_rotation(angles_deg: np.ndarray, order: str) -> np.ndarray:
    """Rotation matrices for FBX Euler angles (x, y, z) applied in `order` (first axis first)."""
    angles = np.asarray(angles_deg, dtype=np.float64)
    idx = ["XYZ".index(a) for a in reversed(order)]
    return euler_to_matrix(angles[..., idx], order[::-1])


def vec3(props: dict, name: str, default, path: str) -> np.ndarray:
    """Three finite numbers of a Properties70 entry (`default` when absent); else InputError."""
    values = props.get(name)
    if values is None:
        return np.array(default, dtype=np.float64)
    try:
        vec = np.array([float(v) for v in values[:3]], dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(path, f"FBX property {name!r} is not three numbers") from None
    if vec.shape != (3,) or not np.all(np.isfinite(vec)):
        raise InputError(path, f"FBX property {name!r} is not three finite numbers")
    return vec


def int_prop(props: dict, name: str, default: int) -> int:
    """The first value of an entry as an int (`default` when absent or not a finite number)."""
    values = props.get(name)
    return int(values[0]) if values and isinstance(values[0], (int, float)) and np.isfinite(values[0]) else default


def local_matrices(props: dict, channels: dict[str, np.ndarray], path: str) -> np.ndarray:
    """(F, 4, 4) local matrices of one model (F = 1 for the rest pose)."""
    t, r, s = (channels[c] for c in CHANNELS)
    active = int_prop(props, "RotationActive", 0) != 0
    order_index = int_prop(props, "RotationOrder", 0)
    order = ROTATION_ORDERS[order_index] if active and 0 <= order_index < len(ROTATION_ORDERS) else "XYZ"
    zero = (0.0, 0.0, 0.0)
    pre = fbx_rotation(vec3(props, "PreRotation", zero, path), "XYZ") if active else np.eye(3)
    post = fbx_rotation(vec3(props, "PostRotation", zero, path), "XYZ") if active else np.eye(3)
    r_off = vec3(props, "RotationOffset", zero, path)
    r_piv = vec3(props, "RotationPivot", zero, path)
    s_off = vec3(props, "ScalingOffset", zero, path)
    s_piv = vec3(props, "ScalingPivot", zero, path)
    rot = pre @ fbx_rotation(r, order) @ post.T  # (F, 3, 3)
    linear = rot * s[:, None, :]
    m = np.zeros((len(t), 4, 4))
    m[:, :3, :3] = linear
    m[:, :3, 3] = t + r_off + r_piv + np.einsum("fab,b->fa", rot, -r_piv + s_off + s_piv) \
        - np.einsum("fab,fb->fa", linear, np.broadcast_to(s_piv, t.shape))
    m[:, 3, 3] = 1.0
    return m


def static_channels(props: dict, path: str) -> dict[str, np.ndarray]:
    """The model's own Lcl Translation / Rotation / Scaling values, as one-frame channels."""
    return {c: vec3(props, c, DEFAULTS[c], path)[None] for c in CHANNELS}
