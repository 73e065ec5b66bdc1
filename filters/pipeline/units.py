"""The input mesh's units and up axis: metres per unit from a name, a number or a guess from
the file and the body's height; an up axis from a signed axis name."""
from __future__ import annotations

import contextlib

import numpy as np

from lazyrig.errors import LazyrigError
from lazyrig.formats.registry import suffix as file_suffix

METRIC_UNITS_M = (1.0, 0.1, 0.01, 0.001)  # m, dm, cm, mm
TYPICAL_BODY_HEIGHT_M = 1.7  # a guessed unit makes the body about this tall
UNITS_M = {"m": 1.0, "dm": 0.1, "cm": 0.01, "mm": 0.001, "in": 0.0254, "ft": 0.3048}
AXES = {"x": (1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0), "z": (0.0, 0.0, 1.0)}


def guess_metres_per_unit(source_path: str, height: float) -> float:
    """Metres per input unit: glTF is metres by its spec, FBX says it (UnitScaleFactor); for
    formats that do not say (OBJ, PLY, STL, OFF, an FBX without it) the metric unit that makes
    the body closest to a typical human height."""
    suffix = file_suffix(source_path)
    if suffix in (".glb", ".gltf"):
        return 1.0
    if suffix == ".fbx":
        from lazyrig.formats.fbx_mesh_read import fbx_declared_frame  # only an FBX: other rigs do not load the FBX reader

        with contextlib.suppress(LazyrigError, OSError):
            declared = fbx_declared_frame(source_path)[1]
            if declared:
                return declared
    if not (np.isfinite(height) and height > 0):
        return 1.0
    units = np.asarray(METRIC_UNITS_M)
    return float(units[np.argmin(np.abs(np.log(height * units / TYPICAL_BODY_HEIGHT_M)))])


def parse_unit(text: str | float | None) -> float | None:
    """Metres per input unit from a unit name (m, dm, cm, mm, in, ft) or a positive number."""
    if text is None:
        return None
    key = str(text).strip().lower()
    if key in UNITS_M:
        return UNITS_M[key]
    try:
        value = float(key)
    except ValueError:
        raise ValueError(f"unknown unit {text!r}: use one of {', '.join(UNITS_M)} or metres per unit") from None
    if not (np.isfinite(value) and value > 0):
        raise ValueError(f"unit {text!r} must be a positive number of metres per unit")
    return value


def parse_up(text: str | None) -> tuple[float, float, float] | None:
    """An up axis from x, y, z with an optional sign (+z, -y)."""
    if text is None:
        return None
    key = str(text).strip().lower()
    sign = -1.0 if key.startswith("-") else 1.0
    axis = AXES.get(key.lstrip("+-"))
    if axis is None:
        raise ValueError(f"unknown up axis {text!r}: use x, y or z with an optional sign (+z, -y)")
    return tuple(sign * c for c in axis)
