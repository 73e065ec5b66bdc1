"""The LMSA filters on a `pymeshlab.MeshSet`: `apply_filter(ms, name, **params)` and the
filters bound as MeshSet methods, as pymeshlab does for its own."""
from __future__ import annotations

from lazyrig.meshlab.meshset import apply_on_meshset
from lazyrig.meshlab.registry import FILTERS, filter_parameter_list_text, get_filter


def apply_filter(ms, name: str, **params) -> dict:
    """Apply the LMSA filter `name` to the MeshSet `ms`; returns {"log", "layers"}."""
    spec = get_filter(name)
    resolved = spec.resolve(params)
    return apply_on_meshset(ms, spec, resolved)


def bind_meshset_methods(overwrite: bool = False) -> list[str]:
    """Add each LMSA filter as a `pymeshlab.MeshSet` method (`ms.generate_candidate_joints(...)`),
    as pymeshlab does for its own filters. Names the native plugin already bound are kept
    unless `overwrite`. Returns the names bound."""
    import pymeshlab

    bound = []
    for spec in FILTERS:
        if hasattr(pymeshlab.MeshSet, spec.name) and not overwrite:
            continue

        def method(self, _name=spec.name, **kwargs):
            return apply_filter(self, _name, **kwargs)

        method.__name__ = spec.name
        method.__doc__ = f"{spec.display_name}: {spec.description}\n\n{filter_parameter_list_text(spec.name)}"
        setattr(pymeshlab.MeshSet, spec.name, method)
        bound.append(spec.name)
    return bound
