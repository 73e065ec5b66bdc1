"""Stand-in for lazyrig.meshlab.native used to test libfilter_lmsa.so's C++ side on its own.

`apply_on_arrays` accepts every real LMSA filter name (parameters checked against the real
registry), and answers with values derived from what it received, so a test can tell that
layers, attributes, quality, colours, edges and every parameter crossed the C++ boundary:

- a new point layer ``echo_<filter>``: the current layer's centroid plus `n_layers` points
  along +Y, chained by edges, with per-vertex attribute ``rank``;
- the current layer replaced in place with quality = 2*y, colour = (x>0 ? red : blue) and a new
  attribute ``echo_height`` = y (its existing attributes kept);
- the log: ``params=<json>`` and the received layer summary as JSON.
"""
import json
import os

import numpy as np


def apply_on_arrays(filter_name, layers, current, params):
    from lazyrig.meshlab.registry import get_filter

    spec = get_filter(filter_name)
    unknown = sorted(set(params) - {p.name for p in spec.params})
    if unknown:
        raise KeyError(f"unknown parameters {unknown}")
    body = layers[current]
    centroid = body["vertices"].mean(axis=0)
    k = len(layers) + 1
    points = np.repeat(centroid[None, :], k, axis=0)
    points[:, 1] += np.arange(k) * 0.1
    edges = np.stack([np.arange(k - 1), np.arange(1, k)], axis=1).astype(np.int32)
    new_layer = {
        "name": f"echo_{spec.name}", "vertices": points, "faces": np.zeros((0, 3), np.int32),
        "edges": edges, "vertex_attributes": {"rank": np.arange(k, dtype=float)},
        "vertex_quality": None, "vertex_colors": None, "source_path": None, "replace": None,
    }
    x, y = body["vertices"][:, 0], body["vertices"][:, 1]
    colors = np.where((x > 0)[:, None], [[1.0, 0.0, 0.0, 1.0]], [[0.0, 0.0, 1.0, 1.0]])
    replaced = dict(body, replace=current, vertex_quality=2.0 * y, vertex_colors=colors,
                    vertex_attributes={**body["vertex_attributes"], "echo_height": y.copy()})
    received = [{
        "name": l["name"], "n_vertices": len(l["vertices"]), "n_faces": len(l["faces"]),
        "n_edges": len(l["edges"]), "attributes": sorted(l["vertex_attributes"]),
        "has_quality": l["vertex_quality"] is not None, "has_colors": l["vertex_colors"] is not None,
        "source_path": l["source_path"],
        "vertices_dtype": str(l["vertices"].dtype), "faces_dtype": str(l["faces"].dtype),
    } for l in layers]
    log = "params=" + json.dumps(params, sort_keys=True) + "\nreceived=" + json.dumps(
        {"current": current, "layers": received}, sort_keys=True)
    if params.get("show_joint") == "__raise__":
        raise ValueError("mock failure requested by show_joint")
    echo = os.environ.get("LMSA_MOCK_ECHO")
    if echo:
        with open(echo, "a") as fh:
            fh.write(json.dumps({"filter": spec.name, "params": params, "current": current,
                                 "layers": received}, sort_keys=True) + "\n")
    return {"layers": [new_layer, replaced], "log": log}
