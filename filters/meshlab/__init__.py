"""The MeshLab side of lazyrig: LMSA filters for pymeshlab MeshSets, array implementations for
the native MeshLab plugin, the .mlx runner and PLY layer export.

    import pymeshlab, lazyrig.meshlab as lm
    ms = pymeshlab.MeshSet(); lm.load_mesh(ms, "body.obj")
    lm.apply_filter(ms, "generate_candidate_joints")     # or "LMSA: Generate Candidate Joints"
    lm.save_layer(ms, "candidates.ply")

pymeshlab itself is imported only where a MeshSet is made or read.
"""
from __future__ import annotations

from lazyrig.meshlab.apply import apply_filter, bind_meshset_methods
from lazyrig.meshlab.meshset import add_layer, layer_from_mesh, load_mesh, remember_source, save_layer
from lazyrig.meshlab.mlx import run_mlx
from lazyrig.meshlab.native import apply_on_arrays
from lazyrig.meshlab.registry import (
    FilterError,
    FilterSpec,
    ParamSpec,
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
    "FilterError", "FilterSpec", "ParamSpec", "add_layer", "apply_filter", "apply_on_arrays", "bind_meshset_methods",
    "describe_filters", "filter_list_text", "filter_parameter_list_text", "find_filter", "get_filter", "layer_from_mesh",
    "list_filters", "load_mesh", "print_filter_list", "print_filter_parameter_list", "remember_source", "run_mlx",
    "save_layer",
]
