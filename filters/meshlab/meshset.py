"""pymeshlab.MeshSet <-> layer dicts, so the array implementations serve the MeshSet too.

`load_mesh(ms, path)` loads a mesh and remembers its source file and geometry fingerprint, so
an LMSA filter on an unedited layer prepares the original file (same report as `lazyrig rig`).
A replaced layer is re-added under the same name and becomes the current one if it was;
pymeshlab cannot rewrite a mesh in place, so its id changes and it moves to the end.
"""
from __future__ import annotations

import os
import weakref

import numpy as np

from lazyrig.meshlab.layers import geometry_fingerprint, make_layer
from lazyrig.meshlab.layers_ply import write_layer_ply
from lazyrig.meshlab.native import apply_on_arrays
from lazyrig.meshlab.registry import FilterError

# MeshSet -> {mesh id: (absolute source path, geometry fingerprint)}
_SOURCES: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


def load_mesh(ms, path: str | os.PathLike, name: str | None = None) -> int:
    """Load `path` into `ms` as a new current layer, remembering where it came from; its id."""
    ms.load_new_mesh(str(path))
    mesh = ms.current_mesh()
    if name:
        ms.set_mesh_name(newname=name)
    record = _SOURCES.setdefault(ms, {})
    record[ms.current_mesh_id()] = (str(path), geometry_fingerprint(mesh.vertex_matrix(), mesh.face_matrix()))
    return ms.current_mesh_id()


def remember_source(ms, mesh_id: int, path: str | os.PathLike) -> None:
    """Declare that layer `mesh_id` was loaded from `path` (when loaded without `load_mesh`)."""
    mesh = ms.mesh(mesh_id)
    _SOURCES.setdefault(ms, {})[mesh_id] = (str(path), geometry_fingerprint(mesh.vertex_matrix(), mesh.face_matrix()))


def mesh_ids(ms) -> list[int]:
    """Ids of the layers of `ms`, in order."""
    ids, probe = [], 0
    while len(ids) < ms.mesh_number() and probe < 100000:
        if ms.mesh_id_exists(probe):
            ids.append(probe)
        probe += 1
    return ids


def custom_attribute_names(ms, mesh_id: int) -> list[str]:
    """Per-vertex custom scalar attribute names of a layer (pymeshlab lists them as PLY save
    options `__ca_vs__<name>` of the current mesh)."""
    keep = ms.current_mesh_id()
    ms.set_current_mesh(mesh_id)
    try:
        keys = ms.filter_parameter_values("ply")
    finally:
        ms.set_current_mesh(keep)
    return [k[len("__ca_vs__"):] for k in keys if k.startswith("__ca_vs__")]


def layer_from_mesh(ms, mesh_id: int) -> dict:
    """The layer dict of MeshSet layer `mesh_id`."""
    mesh = ms.mesh(mesh_id)
    attrs = {}
    for name in custom_attribute_names(ms, mesh_id):
        try:
            attrs[name] = np.array(mesh.vertex_custom_scalar_attribute_array(name), dtype=np.float64)
        except Exception:  # pymeshlab lists names lower-cased: a mixed-case one cannot be read
            continue
    quality = np.array(mesh.vertex_scalar_array(), dtype=np.float64) if mesh.has_vertex_scalar() else None
    colors = np.array(mesh.vertex_color_matrix(), dtype=np.float64) if mesh.has_vertex_color() else None
    source = _SOURCES.get(ms, {}).get(mesh_id)
    layer = make_layer(mesh.label(), mesh.vertex_matrix(), mesh.face_matrix(), mesh.edge_matrix(), attrs,
                       quality if quality is not None and len(quality) == mesh.vertex_number() else None,
                       colors if colors is not None and len(colors) == mesh.vertex_number() else None,
                       source[0] if source else None)
    if source:
        layer["source_fingerprint"] = source[1]
    return layer


def add_layer(ms, layer: dict, set_as_current: bool = False) -> int:
    """Add a layer dict to `ms` as a new mesh (custom attributes attached after adding: attaching
    them to a Mesh before `add_mesh` crashes pymeshlab's PLY export); returns its id."""
    import pymeshlab

    keep = ms.current_mesh_id() if ms.mesh_number() else None
    v = np.ascontiguousarray(layer["vertices"], dtype=np.float64)
    kwargs = {"vertex_matrix": v}
    if len(layer["faces"]):
        kwargs["face_matrix"] = np.ascontiguousarray(layer["faces"], dtype=np.int32)
    if len(layer["edges"]):
        kwargs["edge_matrix"] = np.ascontiguousarray(layer["edges"], dtype=np.int32)
    if layer.get("vertex_quality") is not None:
        kwargs["v_scalar_array"] = np.ascontiguousarray(layer["vertex_quality"], dtype=np.float64)
    if layer.get("vertex_colors") is not None:
        kwargs["v_color_matrix"] = np.ascontiguousarray(layer["vertex_colors"], dtype=np.float64)
    ms.add_mesh(pymeshlab.Mesh(**kwargs), layer["name"], set_as_current=True)
    new_id = ms.current_mesh_id()
    mesh = ms.current_mesh()
    for name, values in layer.get("vertex_attributes", {}).items():
        mesh.add_vertex_custom_scalar_attribute(np.ascontiguousarray(values, dtype=np.float64), name)
    if not set_as_current and keep is not None:
        ms.set_current_mesh(keep)
    return new_id


def apply_on_meshset(ms, spec, params: dict) -> dict:
    """Convert `ms` to layer dicts, run the array implementation, write the result back."""
    if ms.mesh_number() == 0:
        raise FilterError(f"filter {spec.name}: the MeshSet is empty; load a body mesh first")
    ids = mesh_ids(ms)
    current_id = ms.current_mesh_id()
    layers = [layer_from_mesh(ms, i) for i in ids]
    result = apply_on_arrays(spec.name, layers, ids.index(current_id), params)
    names = []
    sources = _SOURCES.setdefault(ms, {})
    for layer in result.get("layers", []):
        replace = layer.get("replace")
        if replace is None:
            add_layer(ms, layer)
        else:
            old_id = ids[int(replace)]
            new_id = add_layer(ms, layer, set_as_current=False)
            if old_id in sources and np.array_equal(layer["vertices"], layers[int(replace)]["vertices"]) \
                    and np.array_equal(layer["faces"], layers[int(replace)]["faces"]):
                sources[new_id] = sources[old_id]
            sources.pop(old_id, None)
            was_current = current_id == old_id
            ms.set_current_mesh(old_id)
            ms.delete_current_mesh()
            ms.set_current_mesh(new_id)
            ms.set_mesh_name(newname=layer["name"])  # pymeshlab suffixed it while both existed
            current_id = new_id if was_current else current_id
        names.append(layer["name"])
    ms.set_current_mesh(current_id)
    return {"log": result.get("log", ""), "layers": names}


def save_layer(ms, path: str | os.PathLike, mesh_id: int | None = None, binary: bool = True) -> None:
    """Save a layer as PLY with all its custom attributes (and its edges, which pymeshlab's own
    PLY export drops: edge layers go through lazyrig's writer)."""
    mid = ms.current_mesh_id() if mesh_id is None else mesh_id
    layer = layer_from_mesh(ms, mid)
    is_ply = str(path).lower().endswith(".ply")
    if is_ply and len(layer["edges"]):
        write_layer_ply(layer, path, binary=binary)
        return
    keep = ms.current_mesh_id()
    ms.set_current_mesh(mid)
    try:
        if is_ply:
            flags = {f"__ca_vs__{name}": True for name in layer["vertex_attributes"]}
            ms.save_current_mesh(str(path), binary=binary, save_vertex_quality=True, save_vertex_color=True, **flags)
        else:
            ms.save_current_mesh(str(path))
    finally:
        ms.set_current_mesh(keep)
