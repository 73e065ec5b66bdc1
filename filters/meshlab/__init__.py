"""The MeshLab side of lazyrig: LMSA filters for pymeshlab MeshSets, array implementations for
the native MeshLab plugin, the .mlx runner and PLY layer export.

    import pymeshlab
    from lazyrig.meshlab.apply import apply_filter
    from lazyrig.meshlab.meshset import load_mesh, save_layer
    ms = pymeshlab.MeshSet(); load_mesh(ms, "body.obj")
    apply_filter(ms, "generate_candidate_joints")     # or "LMSA: Generate Candidate Joints"
    save_layer(ms, "candidates.ply")

The package itself holds only the filter specs (`lazyrig.meshlab.registry`, re-exported here),
so listing the filters, or the plugin reading its table, loads none of the method. The rest is
one module each: `apply` (MeshSet filters, methods), `meshset` (layers in and out of a
MeshSet), `native` (the array implementations the plugin calls), `mlx` (.mlx scripts).
"""
from __future__ import annotations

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
    "FilterError", "FilterSpec", "ParamSpec", "describe_filters", "filter_list_text", "filter_parameter_list_text",
    "find_filter", "get_filter", "list_filters", "print_filter_list", "print_filter_parameter_list",
]
