"""The LMSA filters in pymeshlab's idiom: names, display names, typed parameters and defaults.

Each step of the method is a `FilterSpec` with a pymeshlab-style Python name
(`generate_candidate_joints`), a MeshLab-style display name ("LMSA: Generate Candidate
Joints", what `.mlx` files use) and typed parameters with defaults and one-line descriptions.
A leaf of specs (no application code): the implementations run on plain arrays
(`lazyrig.meshlab.native.apply_on_arrays`), so the native MeshLab plugin and the
`pymeshlab.MeshSet` adapter (`lazyrig.meshlab.apply`) share one implementation.
"""
from __future__ import annotations

import sys
from dataclasses import dataclass, field
from typing import Any

from lazyrig.errors import LazyrigError
from lazyrig.mesh import DEFAULT_FACE_BUDGET

PARAM_TYPES = ("bool", "int", "float", "string", "enum", "file_open", "file_save")

# MeshLab's XML parameter types (.mlx `<Param type=...>`) for each of ours.
MLX_TYPES = {
    "bool": "RichBool",
    "int": "RichInt",
    "float": "RichFloat",
    "string": "RichString",
    "enum": "RichEnum",
    "file_open": "RichOpenFile",
    "file_save": "RichSaveFile",
}


class FilterError(LazyrigError, ValueError):
    """Unknown filter, unknown parameter or a parameter value of the wrong type (exit 2)."""

    exit_code = 2


@dataclass(frozen=True)
class ParamSpec:
    """One typed filter parameter (pymeshlab keyword = `name`, MeshLab label = `label`)."""

    name: str
    type: str
    default: Any
    description: str
    label: str = ""
    choices: tuple[str, ...] = ()  # enum values, in index order
    ext: str = ""  # file parameters: the expected extension(s), e.g. ".glb .gltf .fbx"

    def __post_init__(self) -> None:
        if self.type not in PARAM_TYPES:
            raise ValueError(f"unknown parameter type {self.type!r}")
        if self.type == "enum" and self.default not in self.choices:
            raise ValueError(f"enum default {self.default!r} not in {self.choices}")

    @property
    def mlx_type(self) -> str:
        return MLX_TYPES[self.type]

    def python_type(self) -> str:
        """The type as `print_filter_parameter_list` shows it."""
        return {"bool": "bool", "int": "int", "float": "float", "enum": "str"}.get(self.type, "str")

    def coerce(self, value: Any, filter_name: str) -> Any:
        """Check and convert a user value (Python value or .mlx string) to this type."""

        def bad(why: str) -> FilterError:
            return FilterError(f"filter {filter_name}: parameter {self.name!r}: {why} (got {value!r})")

        t = self.type
        if t == "bool":
            if isinstance(value, bool):
                return value
            if isinstance(value, (int,)) and value in (0, 1):
                return bool(value)
            if isinstance(value, str) and value.strip().lower() in ("true", "false", "1", "0"):
                return value.strip().lower() in ("true", "1")
            raise bad("expected a boolean")
        if t == "int":
            if isinstance(value, bool):
                raise bad("expected an integer")
            if isinstance(value, int):
                return int(value)
            if isinstance(value, float) and value.is_integer():
                return int(value)
            if isinstance(value, str):
                try:
                    return int(value.strip())
                except ValueError:
                    pass
            raise bad("expected an integer")
        if t == "float":
            if isinstance(value, bool):
                raise bad("expected a number")
            if isinstance(value, (int, float)):
                return float(value)
            if isinstance(value, str):
                try:
                    return float(value.strip())
                except ValueError:
                    pass
            raise bad("expected a number")
        if t == "enum":
            if isinstance(value, str) and value in self.choices:
                return value
            index = None
            if isinstance(value, int) and not isinstance(value, bool):
                index = value
            elif isinstance(value, str) and value.strip().lstrip("-").isdigit():
                index = int(value)
            if index is not None and 0 <= index < len(self.choices):
                return self.choices[index]
            raise bad(f"expected one of {', '.join(self.choices)}")
        if value is None:
            return ""
        if not isinstance(value, (str,)) and not hasattr(value, "__fspath__"):
            raise bad("expected a string")
        return str(value)

    def as_dict(self) -> dict:
        return {
            "name": self.name,
            "label": self.label or self.name,
            "type": self.type,
            "mlx_type": self.mlx_type,
            "default": self.default,
            "description": self.description,
            "choices": list(self.choices),
            "ext": self.ext,
        }


@dataclass(frozen=True)
class FilterSpec:
    """One LMSA filter: names, category, description, parameters."""

    name: str
    display_name: str
    category: str
    description: str
    params: tuple[ParamSpec, ...] = field(default_factory=tuple)

    def param(self, name: str) -> ParamSpec | None:
        """The parameter called `name` (Python keyword or MeshLab label, case-insensitive)."""
        key = name.lower()
        for p in self.params:
            if p.name.lower() == key or (p.label and p.label.lower() == key):
                return p
        return None

    def resolve(self, given: dict) -> dict:
        """Defaults filled in, values checked; an unknown parameter is a FilterError naming it."""
        out = {p.name: p.default for p in self.params}
        for key, value in given.items():
            spec = self.param(str(key))
            if spec is None:
                known = ", ".join(p.name for p in self.params) or "none"
                raise FilterError(f"filter {self.name}: unknown parameter {key!r} (known: {known})")
            out[spec.name] = spec.coerce(value, self.name)
        return out

    def as_dict(self) -> dict:
        return {
            "name": self.name,
            "display_name": self.display_name,
            "category": self.category,
            "description": self.description,
            "params": [p.as_dict() for p in self.params],
        }


def _p(name, type_, default, description, label="", choices=(), ext="") -> ParamSpec:
    return ParamSpec(name, type_, default, description, label or name, tuple(choices), ext)


_FACE_BUDGET = _p("face_budget", "int", DEFAULT_FACE_BUDGET, "Faces of the working mesh the method decimates to (0 = no limit).", "Face budget")
_CACHE_DIR = _p("cache_dir", "string", "", "Folder of the preparation cache (empty = the default cache).", "Cache folder")
_MOTION = _p("motion_path", "file_open", "", "Motion file (BVH or ASF) whose skeleton is fitted.", "Motion file", ext=".bvh .asf")
_AMC = _p("amc_path", "file_open", "", "AMC frames for an ASF motion (empty for BVH).", "AMC file", ext=".amc")

FILTERS: tuple[FilterSpec, ...] = (
    FilterSpec(
        "generate_candidate_joints",
        "LMSA: Generate Candidate Joints",
        "Rigging",
        "Cut the body with parallel planes and add the contour centroids as a point-cloud layer with their LMSA semantics as per-vertex attributes.",
        (_FACE_BUDGET, _CACHE_DIR),
    ),
    FilterSpec(
        "compute_candidate_skeleton",
        "LMSA: Compute Candidate Skeleton",
        "Rigging",
        "Fit k-lines to the candidates and add the candidate skeleton (a tree of chains) as an edge layer.",
        (
            _FACE_BUDGET,
            _CACHE_DIR,
            _p("add_klines", "bool", False, "Also add the fitted k-line segments as a second edge layer.", "Add k-lines"),
        ),
    ),
    FilterSpec(
        "compute_joint_semantics",
        "LMSA: Compute Joint Semantics",
        "Rigging",
        "Compute the quadruple semantics (Orientation, Degree, Distance, MagicNumber) of the current edge-tree layer, or of a motion file's skeleton.",
        (
            _p("motion_path", "file_open", "", "Motion file whose rest skeleton is added as a layer with its semantics (empty = use the current layer).", "Motion file", ext=".bvh .asf"),
            _AMC,
            _p("root_vertex", "int", -1, "Root of the current edge tree (-1 = vertex 0, or the vertex whose lmsa_parent is -1).", "Root vertex"),
        ),
    ),
    FilterSpec(
        "compute_skeleton_match",
        "LMSA: Compute Skeleton Match",
        "Rigging",
        "Fit the motion file's own skeleton inside the body and add it as an edge layer; per-vertex lmsa_matched and lmsa_confidence, joint names in the log.",
        (_MOTION, _AMC, _FACE_BUDGET, _CACHE_DIR),
    ),
    FilterSpec(
        "compute_skin_weights",
        "LMSA: Compute Skin Weights",
        "Rigging",
        "Skin the body to the fitted skeleton: one per-vertex attribute lmsa_w_<joint> per joint; vertex quality and colour show one joint's weights.",
        (
            _MOTION,
            _AMC,
            _p("show_joint", "string", "", "Joint whose weight goes to vertex quality and colour (empty = colour by dominant joint).", "Show joint"),
            _FACE_BUDGET,
            _CACHE_DIR,
        ),
    ),
    FilterSpec(
        "save_rigged_mesh",
        "LMSA: Save Rigged Mesh",
        "Rigging",
        "Rig the body with the motion and save the animated, skinned mesh (glTF/GLB or FBX) and a JSON report.",
        (
            _MOTION,
            _AMC,
            _p("output_path", "file_save", "rigged.glb", "Output file; the format follows the extension unless `format` says otherwise.", "Output file", ext=".glb .gltf .fbx"),
            _p("format", "enum", "auto", "Output format (auto = by the output file's extension).", "Format", choices=("auto", "glb", "gltf", "fbx")),
            _p("report_path", "file_save", "", "JSON report to write (empty = none).", "Report file", ext=".json"),
            _FACE_BUDGET,
            _CACHE_DIR,
        ),
    ),
)

_BY_NAME = {f.name: f for f in FILTERS}
_BY_DISPLAY = {f.display_name.lower(): f for f in FILTERS}


def list_filters() -> tuple[FilterSpec, ...]:
    """Every LMSA filter, in pipeline order."""
    return FILTERS


def find_filter(name_or_display_name: str) -> FilterSpec | None:
    """The filter with this Python name or display name (case-insensitive), else None."""
    key = str(name_or_display_name).strip()
    return _BY_NAME.get(key) or _BY_NAME.get(key.lower()) or _BY_DISPLAY.get(key.lower())


def get_filter(name_or_display_name: str) -> FilterSpec:
    """The filter with this name; a FilterError naming it when there is none."""
    spec = find_filter(name_or_display_name)
    if spec is None:
        known = ", ".join(f.name for f in FILTERS)
        raise FilterError(f"unknown LMSA filter {name_or_display_name!r} (known: {known})")
    return spec


def filter_parameter_list_text(name: str) -> str:
    """Parameter listing in the layout of `pymeshlab.print_filter_parameter_list`."""
    spec = get_filter(name)
    lines = [f'{spec.name} filter ("{spec.display_name}") - list of parameter names:']
    if not spec.params:
        lines.append("\tNone.")
    for p in spec.params:
        default = repr(p.default) if p.type in ("string", "enum", "file_open", "file_save") else p.default
        extra = f" (one of: {', '.join(p.choices)})" if p.choices else ""
        lines.append(f"\t{p.name} : {p.python_type()} = {default}{extra}")
        lines.append(f"\t\t{p.description}")
    return "\n".join(lines) + "\n"


def filter_list_text() -> str:
    """One line per filter: Python name, display name, description."""
    width = max(len(f.name) for f in FILTERS)
    lines = ["LMSA filters (lazyrig.meshlab.apply.apply_filter(ms, name, **params); display names for .mlx):"]
    for f in FILTERS:
        lines.append(f"  {f.name:<{width}}  \"{f.display_name}\"")
        lines.append(f"  {'':<{width}}  {f.description}")
    return "\n".join(lines) + "\n"


def print_filter_parameter_list(name: str) -> None:
    """Print a filter's parameters with their defaults (like pymeshlab's function)."""
    sys.stdout.write(filter_parameter_list_text(name))


def print_filter_list() -> None:
    """Print every LMSA filter."""
    sys.stdout.write(filter_list_text())


def describe_filters() -> list[dict]:
    """JSON-able description of every filter (what the native plugin builds its parameters from)."""
    return [f.as_dict() for f in FILTERS]
