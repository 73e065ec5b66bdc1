"""Glue embedded in libfilter_lmsa.so: raw bytes from C++ <-> numpy layer dicts, filter table.

The C++ side passes every array as little-endian bytes (float64 coordinates, int32 indices);
this module rebuilds the layer dicts lazyrig.meshlab.native.apply_on_arrays expects, checks
the result, and flattens it back to bytes. gen_filter_table.py imports this file too, so the
filter table baked into the plugin and the one checked at run time come from the same code.
"""
import hashlib
import importlib
import json
import os

TABLE_SCHEMA = 1


def _np():
    import numpy

    return numpy


def decode_layer(raw):
    """Layer dict with numpy arrays from the C++ layer (arrays as bytes)."""
    np = _np()
    vertices = np.frombuffer(raw["vertices"], dtype="<f8").reshape(-1, 3).copy()
    n = len(vertices)
    layer = {
        "name": raw["name"],
        "vertices": vertices,
        "faces": np.frombuffer(raw["faces"], dtype="<i4").reshape(-1, 3).copy(),
        "edges": np.frombuffer(raw["edges"], dtype="<i4").reshape(-1, 2).copy(),
        "vertex_attributes": {
            name: np.frombuffer(buf, dtype="<f8").copy() for name, buf in raw["vertex_attributes"]
        },
        "vertex_quality": None,
        "vertex_colors": None,
        "source_path": raw["source_path"],
    }
    if raw["vertex_quality"] is not None:
        layer["vertex_quality"] = np.frombuffer(raw["vertex_quality"], dtype="<f8").copy()
    if raw["vertex_colors"] is not None:
        layer["vertex_colors"] = np.frombuffer(raw["vertex_colors"], dtype="<f8").reshape(n, 4).copy()
    return layer


def _array(value, dtype, columns, what):
    np = _np()
    if value is None:
        return np.zeros((0, columns) if columns else (0,), dtype=dtype)
    arr = np.ascontiguousarray(np.asarray(value), dtype=dtype)
    if columns and arr.size == 0:
        arr = arr.reshape(0, columns)
    expected = 2 if columns else 1
    if arr.ndim != expected or (columns and arr.shape[1] != columns):
        shape = f"(n, {columns})" if columns else "(n,)"
        raise ValueError(f"{what} must have shape {shape}, got {arr.shape}")
    return arr


def encode_layer(layer, n_input_layers, where):
    """C++-ready dict of one result layer; raises ValueError naming what is malformed."""
    np = _np()
    name = str(layer.get("name") or "")
    vertices = _array(layer.get("vertices"), "<f8", 3, f"{where} vertices")
    n = len(vertices)
    if not np.all(np.isfinite(vertices)):
        raise ValueError(f"{where} vertices contain NaN or infinity")
    faces = _array(layer.get("faces"), "<i4", 3, f"{where} faces")
    edges = _array(layer.get("edges"), "<i4", 2, f"{where} edges")
    for what, idx in (("faces", faces), ("edges", edges)):
        if idx.size and (idx.min() < 0 or idx.max() >= n):
            raise ValueError(f"{where} {what} index a vertex outside 0..{n - 1}")
    attributes = []
    for attr_name, values in (layer.get("vertex_attributes") or {}).items():
        arr = _array(values, "<f8", 0, f"{where} vertex attribute {attr_name!r}")
        if len(arr) != n:
            raise ValueError(f"{where} vertex attribute {attr_name!r} has {len(arr)} values for {n} vertices")
        attributes.append((str(attr_name), arr.tobytes()))
    quality = layer.get("vertex_quality")
    if quality is not None:
        quality = _array(quality, "<f8", 0, f"{where} vertex_quality")
        if len(quality) != n:
            raise ValueError(f"{where} vertex_quality has {len(quality)} values for {n} vertices")
        quality = quality.tobytes()
    colors = layer.get("vertex_colors")
    if colors is not None:
        colors = _array(colors, "<f8", 4, f"{where} vertex_colors")
        if len(colors) != n:
            raise ValueError(f"{where} vertex_colors has {len(colors)} rows for {n} vertices")
        colors = np.clip(colors, 0.0, 1.0).tobytes()
    replace = layer.get("replace")
    if replace is not None:
        replace = int(replace)
        if not 0 <= replace < n_input_layers:
            raise ValueError(f"{where} replaces layer {replace}, but there are {n_input_layers} layers")
    source = layer.get("source_path")
    return {
        "name": name,
        "vertices": vertices.tobytes(),
        "faces": faces.tobytes(),
        "edges": edges.tobytes(),
        "vertex_attributes": attributes,
        "vertex_quality": quality,
        "vertex_colors": colors,
        "source_path": None if source is None else os.fspath(source),
        "replace": replace,
    }


def apply(module_name, filter_name, raw_layers, current, params):
    """Run module.apply_on_arrays on decoded layers; return the result flattened for C++."""
    module = importlib.import_module(module_name)
    layers = [decode_layer(raw) for raw in raw_layers]
    result = module.apply_on_arrays(filter_name, layers, current, dict(params))
    out_layers = [
        encode_layer(layer, len(layers), f"{filter_name}: result layer {i} ({layer.get('name')!r})")
        for i, layer in enumerate(result.get("layers") or [])
    ]
    cur = result.get("current")
    return {
        "log": str(result.get("log") or ""),
        "layers": out_layers,
        "current": None if cur is None else int(cur),
    }


# ---- filter table ---------------------------------------------------------------------------

# registry ParamSpec.type -> the plugin's parameter kind (MeshLab Rich* class, see filter_lmsa.cpp)
_KINDS = {"bool": "bool", "int": "int", "float": "float", "string": "str", "enum": "enum",
          "file_open": "file_open", "file_save": "file_save"}


def _param_entry(p):
    """One parameter of registry.describe_filters() as a table entry."""
    kind = _KINDS.get(p["type"])
    if kind is None:
        raise ValueError(f"parameter {p['name']!r}: type {p['type']!r} has no MeshLab counterpart")
    entry = {"name": p["name"], "kind": kind, "label": p.get("label") or p["name"],
             "description": p.get("description") or "", "default": p["default"]}
    if kind == "enum":
        entry["choices"] = list(p["choices"])
    if kind in ("file_open", "file_save"):
        entry["extensions"] = [e.lstrip(".").lower() for e in str(p.get("ext") or "").replace(",", " ").split()]
    return entry


def filter_table(registry_module=None):
    """The registry's filters as a plain, JSON-ready dict (the plugin's filter table)."""
    registry_module = registry_module or os.environ.get(
        "LAZYRIG_REGISTRY_MODULE", "lazyrig.meshlab.registry"
    )
    registry = importlib.import_module(registry_module)
    filters = [
        {"name": f["name"], "display_name": f["display_name"], "description": f.get("description") or "",
         "params": [_param_entry(p) for p in f["params"]]}
        for f in registry.describe_filters()
    ]
    body = json.dumps(filters, sort_keys=True)
    return {
        "schema": TABLE_SCHEMA,
        "registry_module": registry_module,
        "digest": hashlib.sha256(body.encode()).hexdigest(),
        "filters": filters,
    }


def registry_table_json(registry_module=None):
    """filter_table() as JSON text (what the plugin compares its baked table with)."""
    return json.dumps(filter_table(registry_module), sort_keys=True)
