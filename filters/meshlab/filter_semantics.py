"""LMSA filter of the joint semantics (Orientation, Degree, Distance, MagicNumber) of a motion's
skeleton or of an edge tree in the MeshSet."""
from __future__ import annotations

import numpy as np

from lazyrig.fit.semantics import compute_semantics, skeleton_semantics
from lazyrig.mesh import DEFAULT_FACE_BUDGET
from lazyrig.meshlab.filter_candidates import compute_candidate_skeleton
from lazyrig.meshlab.inputs import body_mesh_path, memo_prepare, motion_input
from lazyrig.meshlab.layers import (MOTION_SEMANTICS_LAYER, body_layer_index, layer_index, make_layer, n_edges, n_faces,
                                    semantic_attributes)
from lazyrig.meshlab.registry import FilterError
from lazyrig.palette import index_colours


def _tree_from_edges(n: int, edges: np.ndarray, root: int) -> tuple[np.ndarray, np.ndarray]:
    """BFS order (order[k] = vertex) and parents in that order, of an edge tree from `root`."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import breadth_first_order

    e = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    graph = coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(n, n)).tocsr()
    order, pred = breadth_first_order(graph, root, directed=False, return_predecessors=True)
    if len(order) != n:
        raise FilterError(f"the edge layer is not one connected tree ({len(order)} of {n} vertices reachable from vertex {root})")
    if len(e) != n - 1:
        raise FilterError(f"the edge layer is not a tree ({len(e)} edges for {n} vertices)")
    rank = np.empty(n, dtype=np.int64)
    rank[order] = np.arange(n)
    parents = np.full(n, -1, dtype=np.int64)
    parents[1:] = rank[pred[order[1:]]]
    return order, parents


def _semantics_table(names, semantics) -> str:
    """The quadruple of each joint as a log table."""
    lines = [f"{'joint':<24} orient degree distance magic"]
    for j, name in enumerate(names):
        o, d, dist, m = semantics.quadruple(j)
        lines.append(f"{str(name):<24} {o:>6} {d:>6} {dist:>8.4f} {m:>5}")
    return "\n".join(lines)


def compute_joint_semantics(layers, current, params) -> dict:
    """Semantics of a motion file's skeleton (as a new layer) or of the current edge tree."""
    if params.get("motion_path"):
        loaded = motion_input(params)
        sk = loaded.motion.skeleton
        sem = skeleton_semantics(sk)
        child = np.arange(1, sk.n_joints)
        edges = np.stack([sk.parents[child], child], axis=1)
        attrs = semantic_attributes(sem)
        attrs["lmsa_parent"] = sk.parents.astype(np.float64)
        orient = np.asarray(sem.orientation, dtype=np.int64)
        out = make_layer(MOTION_SEMANTICS_LAYER, sk.rest_positions, edges=edges, attributes=attrs,
                         quality=np.asarray(sem.distance, dtype=np.float64), colors=index_colours(orient + 1),
                         replace=layer_index(layers, MOTION_SEMANTICS_LAYER))
        return {"layers": [out], "log": f"{loaded.path}: {sk.n_joints} joints\n" + _semantics_table(sk.names, sem)}
    if not layers:
        raise FilterError("no layer: load a mesh or give motion_path")
    cur = min(max(int(current), 0), len(layers) - 1)
    layer = layers[cur]
    if n_edges(layer) == 0:
        if n_faces(layer) == 0:
            raise FilterError(f"layer {layer.get('name')!r} has no edges: make an edge-tree layer current, or give motion_path")
        result = compute_candidate_skeleton(layers, cur, {**params, "add_klines": False, "face_budget": params.get("face_budget", DEFAULT_FACE_BUDGET)})
        prepared = memo_prepare(body_mesh_path(layers[body_layer_index(layers, cur)], params.get("cache_dir", "")),
                            int(params.get("face_budget", DEFAULT_FACE_BUDGET)), params.get("cache_dir", ""))
        sem = prepared.skeleton.semantics
        names = [f"c{j}" for j in range(prepared.skeleton.positions.shape[0])]
        result["log"] += "\n" + _semantics_table(names, sem)
        return result
    v = np.asarray(layer["vertices"], dtype=np.float64)
    n = v.shape[0]
    root = int(params.get("root_vertex", -1))
    parent_attr = (layer.get("vertex_attributes") or {}).get("lmsa_parent")
    if root < 0:
        root = int(np.flatnonzero(np.asarray(parent_attr) < 0)[0]) if parent_attr is not None and np.any(np.asarray(parent_attr) < 0) else 0
    if not 0 <= root < n:
        raise FilterError(f"root_vertex {root} out of range (layer has {n} vertices)")
    order, parents = _tree_from_edges(n, layer["edges"], root)
    sem = compute_semantics(v[order], parents)
    attrs = dict(layer.get("vertex_attributes") or {})
    for key, values in semantic_attributes(sem).items():
        back = np.empty(n, dtype=np.float64)
        back[order] = values
        attrs[key] = back
    out = make_layer(layer.get("name", "tree"), v, faces=layer.get("faces"), edges=layer["edges"], attributes=attrs,
                     quality=attrs["lmsa_distance"], colors=index_colours(attrs["lmsa_orientation"].astype(np.int64) + 1),
                     source_path=layer.get("source_path"), replace=cur)
    return {"layers": [out], "log": f"layer {layer.get('name')!r}: {n} joints, root {root}\n"
            + _semantics_table([f"v{i}" for i in order], sem)}


