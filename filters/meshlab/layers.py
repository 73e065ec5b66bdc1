"""The layer dicts the LMSA filters read and write (one format for pymeshlab and MeshLab).

A layer is ``{"name", "vertices" (n,3) float64, "faces" (m,3) int32, "edges" (k,2) int32,
"vertex_attributes" {name: (n,) float64}, "vertex_quality" (n,) | None, "vertex_colors"
(n,4) 0..1 | None, "source_path" str | None, "replace" index | None}``; LMSA result layers are
named ``lmsa_...``.
"""
from __future__ import annotations

import hashlib
import re

import numpy as np

from lazyrig.meshlab.registry import FilterError

LMSA_PREFIX = "lmsa_"
CANDIDATES_LAYER = "lmsa_candidates"
CANDIDATE_SKELETON_LAYER = "lmsa_candidate_skeleton"
KLINES_LAYER = "lmsa_klines"
MOTION_SEMANTICS_LAYER = "lmsa_motion_semantics"
FITTED_SKELETON_LAYER = "lmsa_skeleton"
SKINNED_LAYER = "lmsa_skinned"


def make_layer(name: str, vertices, faces=None, edges=None, attributes=None, quality=None, colors=None,
               source_path=None, replace=None) -> dict:
    """A layer dict with the documented keys and dtypes."""
    v = np.ascontiguousarray(np.asarray(vertices, dtype=np.float64).reshape(-1, 3))
    f = np.ascontiguousarray(np.asarray(faces if faces is not None else np.zeros((0, 3)), dtype=np.int32).reshape(-1, 3))
    e = np.ascontiguousarray(np.asarray(edges if edges is not None else np.zeros((0, 2)), dtype=np.int32).reshape(-1, 2))
    attrs = {str(k): np.ascontiguousarray(np.asarray(a, dtype=np.float64).reshape(-1)) for k, a in (attributes or {}).items()}
    for k, a in attrs.items():
        if a.shape[0] != v.shape[0]:
            raise ValueError(f"attribute {k} has {a.shape[0]} values for {v.shape[0]} vertices")
    q = None if quality is None else np.ascontiguousarray(np.asarray(quality, dtype=np.float64).reshape(-1))
    c = None if colors is None else np.ascontiguousarray(np.clip(np.asarray(colors, dtype=np.float64).reshape(-1, 4), 0, 1))
    return {
        "name": name, "vertices": v, "faces": f, "edges": e, "vertex_attributes": attrs,
        "vertex_quality": q, "vertex_colors": c, "source_path": source_path, "replace": replace,
    }


def geometry_fingerprint(vertices, faces) -> str:
    """sha256 of a layer's vertex and face arrays (float64 / int32 bytes)."""
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(np.asarray(vertices, dtype=np.float64)).tobytes())
    h.update(b"|")
    h.update(np.ascontiguousarray(np.asarray(faces, dtype=np.int32)).tobytes())
    return h.hexdigest()


def n_faces(layer: dict) -> int:
    """Faces of a layer (0 for a point cloud or edge layer)."""
    f = layer.get("faces")
    return 0 if f is None else int(np.asarray(f).reshape(-1, 3).shape[0])


def n_edges(layer: dict) -> int:
    """Edges of a layer."""
    e = layer.get("edges")
    return 0 if e is None else int(np.asarray(e).reshape(-1, 2).shape[0])


def body_layer_index(layers: list[dict], current: int) -> int:
    """The layer LMSA filters work on: current if it is a mesh with faces and not an LMSA
    result, else the nearest such layer before (then after) it."""
    def is_body(i: int) -> bool:
        return n_faces(layers[i]) > 0 and not str(layers[i].get("name", "")).startswith(LMSA_PREFIX)

    if not layers:
        raise FilterError("no mesh: load a body mesh first")
    current = min(max(int(current), 0), len(layers) - 1)
    order = [current] + list(range(current - 1, -1, -1)) + list(range(current + 1, len(layers)))
    for i in order:
        if is_body(i):
            return i
    raise FilterError("no body mesh among the layers (a mesh with faces that is not an lmsa_ result layer)")


def layer_index(layers: list[dict], name: str) -> int | None:
    """Index of the layer called `name`, or None."""
    for i, layer in enumerate(layers):
        if layer.get("name") == name:
            return i
    return None


def attr_name(text: str) -> str:
    """A joint name as a PLY/MeshLab-safe attribute suffix: lower case, because pymeshlab lists
    custom attribute names lower-cased and could not read a mixed-case one back."""
    return re.sub(r"[^a-z0-9_]", "_", str(text).lower()) or "_"


def check_layers(layers: list[dict]) -> list[dict]:
    """The given layers rebuilt with the documented keys and dtypes; FilterError on a non-layer."""
    out = []
    for i, layer in enumerate(layers):
        if not isinstance(layer, dict) or "vertices" not in layer:
            raise FilterError(f"layer {i}: expected a dict with at least 'vertices'")
        fixed = make_layer(layer.get("name") or f"layer{i}", layer["vertices"], layer.get("faces"), layer.get("edges"),
                           layer.get("vertex_attributes"), layer.get("vertex_quality"), layer.get("vertex_colors"),
                           layer.get("source_path"))
        if layer.get("source_fingerprint"):
            fixed["source_fingerprint"] = layer["source_fingerprint"]
        out.append(fixed)
    return out

def semantic_attributes(semantics) -> dict[str, np.ndarray]:
    """lmsa_orientation / degree / distance / magic_number (+ lmsa_chain) as float64 arrays."""
    out = {}
    for key in ("orientation", "degree", "distance", "magic_number"):
        out[f"lmsa_{key}"] = np.asarray(getattr(semantics, key), dtype=np.float64).reshape(-1)
    if getattr(semantics, "chain", None) is not None:
        out["lmsa_chain"] = np.asarray(semantics.chain, dtype=np.float64).reshape(-1)
    return out

