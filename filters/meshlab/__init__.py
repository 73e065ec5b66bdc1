"""The MeshLab side of lazyrig: LMSA filters for pymeshlab MeshSets, array implementations for
the native MeshLab plugin, the .mlx runner and PLY layer export.

    import pymeshlab, lazyrig.meshlab as lm
    ms = pymeshlab.MeshSet(); lm.load_mesh(ms, "body.obj")
    lm.apply_filter(ms, "generate_candidate_joints")     # or "LMSA: Generate Candidate Joints"
    lm.save_layer(ms, "candidates.ply")
"""
from __future__ import annotations

from lazyrig.meshlab.registry import (
    FilterError,
    FilterSpec,
    ParamSpec,
    apply_filter,
    bind_meshset_methods,
    describe_filters,
    filter_list_text,
    filter_parameter_list_text,
    find_filter,
    get_filter,
    list_filters,
    print_filter_list,
    print_filter_parameter_list,
)

__all__ = [
    "FilterError", "FilterSpec", "ParamSpec", "apply_filter", "apply_on_arrays", "bind_meshset_methods", "describe_filters",
    "filter_list_text", "filter_parameter_list_text", "find_filter", "get_filter", "list_filters",
    "load_mesh", "print_filter_list", "print_filter_parameter_list", "run_mlx", "save_layer",
]


def __getattr__(name: str):
    # Lazy: the array side and the MeshSet adapter import numpy/pymeshlab only when used.
    if name == "apply_on_arrays":
        from lazyrig.meshlab.native import apply_on_arrays

        return apply_on_arrays
    if name in ("load_mesh", "save_layer", "remember_source", "layer_from_mesh", "add_layer"):
        from lazyrig.meshlab import meshset

        return getattr(meshset, name)
    if name == "run_mlx":
        from lazyrig.meshlab.mlx import run_mlx

        return run_mlx
    raise AttributeError(name)
