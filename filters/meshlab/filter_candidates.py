"""LMSA filters of GENERATE and FITTING: the candidate joints as a point cloud, the candidate
skeleton (and its k-lines) as edge layers, in the input's own coordinates."""
from __future__ import annotations

import numpy as np

from lazyrig.meshlab.inputs import body_inputs
from lazyrig.meshlab.layers import (CANDIDATE_SKELETON_LAYER, CANDIDATES_LAYER, KLINES_LAYER, layer_index, make_layer,
                                    semantic_attributes)
from lazyrig.model.prepared import CHAIN_ROLES
from lazyrig.palette import index_colours


def _candidate_arrays(prepared):
    """Candidate positions (input coordinates), their per-vertex attributes and chain-role ids."""
    sk = prepared.skeleton
    n = sk.positions.shape[0]
    role_id = np.full(n, -1, dtype=np.int64)
    side = np.zeros(n, dtype=np.int64)
    for chain in sk.chains:
        ids = np.asarray(chain.candidate_ids, dtype=np.int64)
        # A candidate shared by chains (the attachment point) keeps the first chain's role.
        fresh = ids[role_id[ids] < 0]
        role_id[fresh] = CHAIN_ROLES.index(chain.role) if chain.role in CHAIN_ROLES else len(CHAIN_ROLES) - 1
        side[fresh] = chain.side
    attrs = semantic_attributes(sk.semantics) if sk.semantics is not None else {}
    attrs.update({
        "lmsa_chain_role": role_id.astype(np.float64),
        "lmsa_side": side.astype(np.float64),
        "lmsa_parent": np.asarray(sk.parents, dtype=np.float64),
        "lmsa_radius": np.asarray(sk.radius, dtype=np.float64) * float(prepared.height),
        "lmsa_contour": np.asarray(sk.contour_ids, dtype=np.float64),
    })
    positions = prepared.frame.to_input(sk.positions)
    return positions, attrs, role_id


def _roles_log(prepared) -> str:
    """One log line: candidates, pose, height and the chains found."""
    sk = prepared.skeleton
    parts = [f"{c.role}({len(c.candidate_ids)})" for c in sk.chains]
    return (f"{sk.positions.shape[0]} candidate joints, pose {prepared.pose}, height {prepared.height:.6g}; "
            f"chains: {', '.join(parts)}")


def generate_candidate_joints(layers, current, params) -> dict:
    """Candidate joints (contour centroids on the candidate tree) as a point-cloud layer."""
    _, path, prepared = body_inputs(layers, current, params)
    positions, attrs, role_id = _candidate_arrays(prepared)
    out = make_layer(CANDIDATES_LAYER, positions, attributes=attrs, quality=role_id.astype(np.float64),
                     colors=index_colours(role_id), replace=layer_index(layers, CANDIDATES_LAYER))
    roles = "chain roles: " + ", ".join(f"{i}={r}" for i, r in enumerate(CHAIN_ROLES))
    return {"layers": [out], "log": f"{path}: {_roles_log(prepared)}\n{roles}"}


def compute_candidate_skeleton(layers, current, params) -> dict:
    """The fitted candidate skeleton as an edge layer (and optionally the k-line segments)."""
    _, path, prepared = body_inputs(layers, current, params)
    positions, attrs, role_id = _candidate_arrays(prepared)
    parents = np.asarray(prepared.skeleton.parents, dtype=np.int64)
    child = np.flatnonzero(parents >= 0)
    edges = np.stack([parents[child], child], axis=1)
    out = [make_layer(CANDIDATE_SKELETON_LAYER, positions, edges=edges, attributes=attrs,
                      quality=role_id.astype(np.float64), colors=index_colours(role_id),
                      replace=layer_index(layers, CANDIDATE_SKELETON_LAYER))]
    log = f"{path}: {_roles_log(prepared)}; {len(edges)} edges"
    lines = prepared.skeleton.lines
    if params.get("add_klines") and lines is not None and len(lines):
        seg = prepared.frame.to_input(np.asarray(lines, dtype=np.float64).reshape(-1, 3))
        k = len(seg) // 2
        out.append(make_layer(KLINES_LAYER, seg, edges=np.arange(2 * k).reshape(k, 2),
                              quality=np.repeat(np.arange(k, dtype=np.float64), 2),
                              colors=index_colours(np.repeat(np.arange(k), 2)),
                              replace=layer_index(layers, KLINES_LAYER)))
        log += f"; {k} k-lines"
    return {"layers": out, "log": log}


