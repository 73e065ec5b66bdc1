"""LMSA filter implementations on plain arrays: one implementation for pymeshlab and MeshLab.

`apply_on_arrays(filter_name, layers, current, params)` is what the pymeshlab adapter
(`lazyrig.meshlab.meshset`) and the native C++ plugin call. A layer is a dict::

    {"name": str, "vertices": (n,3) float64, "faces": (m,3) int32 or empty,
     "edges": (k,2) int32 or empty, "vertex_attributes": {name: (n,) float64},
     "vertex_quality": (n,) or None, "vertex_colors": (n,4) float64 in 0..1 or None,
     "source_path": str | None}

and the result is ``{"layers": [layer dicts, each with "replace": index or None], "log": str}``:
``replace`` = i updates layer i in place (same name), None appends a new layer. The current
layer is never changed. Every filter works on the *body layer*: the current layer when it
has faces and is not an LMSA result layer (name starting ``lmsa_``), else the nearest such
layer before it. A body layer whose geometry is that of its `source_path` file is prepared
from that file (so the report is the one `lazyrig rig` writes for it); a body edited in the
MeshSet is written to the cache folder as a PLY named by its content hash and prepared from
there. Preparation, motion reading and the fit are memoised per process.

The filters live one group a module (`filter_candidates`, `filter_semantics`, `filter_rig`),
their inputs in `inputs` and the layer format in `layers`.
"""
from __future__ import annotations

from lazyrig.errors import InputError, LazyrigError
from lazyrig.meshlab.filter_candidates import compute_candidate_skeleton, generate_candidate_joints
from lazyrig.meshlab.filter_rig import compute_skeleton_match, compute_skin_weights, save_rigged_mesh
from lazyrig.meshlab.filter_semantics import compute_joint_semantics
from lazyrig.meshlab.layers import check_layers
from lazyrig.meshlab.registry import FilterError, get_filter

_IMPLEMENTATIONS = {
    "generate_candidate_joints": generate_candidate_joints,
    "compute_candidate_skeleton": compute_candidate_skeleton,
    "compute_joint_semantics": compute_joint_semantics,
    "compute_skeleton_match": compute_skeleton_match,
    "compute_skin_weights": compute_skin_weights,
    "save_rigged_mesh": save_rigged_mesh,
}


def apply_on_arrays(filter_name: str, layers: list[dict], current: int, params: dict) -> dict:
    """Run the LMSA filter `filter_name` (Python or display name) on plain layer dicts.

    `params` are checked against the filter's ParamSpecs (unknown => FilterError naming it,
    missing => default). Returns {"layers": [...], "log": str}."""
    spec = get_filter(filter_name)
    resolved = spec.resolve(dict(params or {}))
    impl = _IMPLEMENTATIONS[spec.name]
    checked = check_layers(list(layers))
    try:
        return impl(checked, int(current), resolved)
    except (LazyrigError, FilterError):
        raise
    except FileNotFoundError as exc:
        raise InputError(exc.filename, "no such file") from None
