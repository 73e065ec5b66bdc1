"""LMSA filter implementations on plain arrays: one implementation for pymeshlab and MeshLab.

`apply_on_arrays(filter_name, layers, current, params)` is what the pymeshlab adapter
(`lazyrig.meshlab.meshset`) and the native C++ plugin call. A layer is a dict::

    {"name": str, "vertices": (n,3) float64, "faces": (m,3) int32 or empty,
     "edges": (k,2) int32 or empty, "vertex_attributes": {name: (n,) float64},
     "vertex_quality": (n,) or None, "vertex_colors": (n,4) float64 in 0..1 or None,
     "source_path": str | None}

and the result is ``{"layers": [layer dicts, each with "replace": index or None], "log": str}``:
``replace`` = i updates layer i in place (same name), None appends a new layer. The current
layer is never changed. Every filter works on the *body layer*: the current layer when it
has faces and is not an LMSA result layer (name starting ``lmsa_``), else the nearest such
layer before it. A body layer whose geometry is that of its `source_path` file is prepared
from that file (so the report is the one `lazyrig rig` writes for it); a body edited in the
MeshSet is written to the cache folder as a PLY named by its content hash and prepared from
there. Preparation, motion reading and the fit are memoised per process.
"""
from __future__ import annotations

import collections
import hashlib
import inspect
import os
import re
from pathlib import Path

import numpy as np

from lazyrig.errors import InputError, LazyrigError, RefusedError
from lazyrig.meshlab.registry import FilterError, get_filter

LMSA_PREFIX = "lmsa_"
CANDIDATES_LAYER = "lmsa_candidates"
CANDIDATE_SKELETON_LAYER = "lmsa_candidate_skeleton"
KLINES_LAYER = "lmsa_klines"
MOTION_SEMANTICS_LAYER = "lmsa_motion_semantics"
FITTED_SKELETON_LAYER = "lmsa_skeleton"
SKINNED_LAYER = "lmsa_skinned"

# Fixed, distinguishable colours (RGBA 0..1), e.g. per chain role / per joint.
_PALETTE = np.array(
    [
        [0.90, 0.10, 0.10, 1], [0.10, 0.60, 0.95, 1], [0.15, 0.75, 0.25, 1], [0.95, 0.75, 0.10, 1],
        [0.65, 0.25, 0.85, 1], [0.95, 0.45, 0.10, 1], [0.10, 0.80, 0.75, 1], [0.85, 0.30, 0.60, 1],
        [0.55, 0.55, 0.15, 1], [0.35, 0.35, 0.90, 1], [0.60, 0.30, 0.15, 1], [0.50, 0.50, 0.50, 1],
    ],
    dtype=np.float64,
)


# ----------------------------------------------------------------------------- layers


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


def _n_faces(layer: dict) -> int:
    f = layer.get("faces")
    return 0 if f is None else int(np.asarray(f).reshape(-1, 3).shape[0])


def _n_edges(layer: dict) -> int:
    e = layer.get("edges")
    return 0 if e is None else int(np.asarray(e).reshape(-1, 2).shape[0])


def body_layer_index(layers: list[dict], current: int) -> int:
    """The layer LMSA filters work on: current if it is a mesh with faces and not an LMSA
    result, else the nearest such layer before (then after) it."""
    def is_body(i: int) -> bool:
        return _n_faces(layers[i]) > 0 and not str(layers[i].get("name", "")).startswith(LMSA_PREFIX)

    if not layers:
        raise FilterError("no mesh: load a body mesh first")
    current = min(max(int(current), 0), len(layers) - 1)
    order = [current] + list(range(current - 1, -1, -1)) + list(range(current + 1, len(layers)))
    for i in order:
        if is_body(i):
            return i
    raise FilterError("no body mesh among the layers (a mesh with faces that is not an lmsa_ result layer)")


def _layer_index(layers: list[dict], name: str) -> int | None:
    for i, layer in enumerate(layers):
        if layer.get("name") == name:
            return i
    return None


def _attr_name(text: str) -> str:
    """A joint name as a PLY/MeshLab-safe attribute suffix: lower case, because pymeshlab lists
    custom attribute names lower-cased and could not read a mixed-case one back."""
    return re.sub(r"[^a-z0-9_]", "_", str(text).lower()) or "_"


def _palette(ids: np.ndarray) -> np.ndarray:
    ids = np.asarray(ids, dtype=np.int64)
    return np.where((ids >= 0)[:, None], _PALETTE[np.mod(ids, len(_PALETTE))], np.array([0.6, 0.6, 0.6, 1.0]))


def _ramp(values: np.ndarray) -> np.ndarray:
    """Blue (0) to red (1) colours for weights in 0..1."""
    t = np.clip(np.asarray(values, dtype=np.float64), 0.0, 1.0)
    return np.stack([t, 0.15 * np.ones_like(t), 1.0 - t, np.ones_like(t)], axis=1)


# ----------------------------------------------------------------------------- memo

_MEMO: "collections.OrderedDict[tuple, object]" = collections.OrderedDict()
_MEMO_SIZE = 6  # a few meshes: a long batch worker must not hoard every preparation


def _memo(key: tuple, make):
    if key in _MEMO:
        _MEMO.move_to_end(key)
        return _MEMO[key]
    value = make()
    _MEMO[key] = value
    while len(_MEMO) > _MEMO_SIZE:
        _MEMO.popitem(last=False)
    return value


def clear_memo() -> None:
    """Forget memoised preparations, motions and fits (tests, long-lived plugins)."""
    _MEMO.clear()


def _file_key(path: str) -> tuple:
    st = os.stat(path)
    return (os.path.abspath(path), st.st_mtime_ns, st.st_size)


# ----------------------------------------------------------------------------- inputs


def default_cache_dir() -> Path:
    """Where derived body meshes go: the preparation cache folder (LAZYRIG_CACHE_DIR or
    ~/.cache/lazyrig)."""
    from lazyrig.mesh.prepare import default_cache_dir as pipeline_cache_dir

    return Path(pipeline_cache_dir())


def _source_fingerprints(src: str) -> tuple[str | None, str | None]:
    """Fingerprints of a mesh file as pymeshlab loads it, and as lazyrig cleans it (memoised)."""

    def make():
        import pymeshlab

        from lazyrig.mesh.io import read_working_mesh

        raw = None
        ms = pymeshlab.MeshSet()
        try:
            ms.load_new_mesh(str(src))
            if ms.mesh_number() == 1:
                m = ms.current_mesh()
                raw = geometry_fingerprint(m.vertex_matrix(), m.face_matrix())
        except Exception:
            pass
        try:
            loaded = read_working_mesh(src)
            cleaned = geometry_fingerprint(loaded.vertices, loaded.faces)
        except LazyrigError:
            cleaned = None
        return raw, cleaned

    return _memo(("source-fp",) + _file_key(src), make)


def _source_geometry_matches(layer: dict) -> bool:
    """True when the layer holds the geometry of its source file, as loaded or as lazyrig's
    own cleaning leaves it (so cleaning in the MeshSet first does not change the result:
    preparation cleans the same way)."""
    src = layer.get("source_path")
    if not src or not os.path.isfile(src):
        return False
    mine = geometry_fingerprint(layer["vertices"], layer["faces"])
    if layer.get("source_fingerprint") == mine:
        return True
    return mine in _source_fingerprints(src)


def body_mesh_path(layer: dict, cache_dir: str = "") -> str:
    """The file the body layer is prepared from: its source, or a content-named cached PLY."""
    if _source_geometry_matches(layer):
        return str(layer["source_path"])
    from lazyrig.meshlab.layers_ply import write_layer_ply

    folder = Path(cache_dir) if cache_dir else default_cache_dir()
    folder = folder / "layers"
    folder.mkdir(parents=True, exist_ok=True)
    target = folder / f"{geometry_fingerprint(layer['vertices'], layer['faces'])[:32]}.ply"
    if not target.exists():
        plain = make_layer(layer.get("name", "body"), layer["vertices"], layer["faces"])
        write_layer_ply(plain, target)
    return str(target)


def _prepare(path: str, face_budget: int, cache_dir: str):
    """PreparedMesh of `path` (memoised), through the disk cache when the budget is default."""
    from lazyrig.mesh import prepare as mesh_pipeline

    def make():
        sig = inspect.signature(mesh_pipeline.prepare_cached)
        kwargs = {}
        if "cache_dir" in sig.parameters:
            kwargs["cache_dir"] = cache_dir or None
        if "face_budget" in sig.parameters:
            kwargs["face_budget"] = face_budget
            return mesh_pipeline.prepare_cached(path, **kwargs)
        if face_budget == 50000:
            return mesh_pipeline.prepare_cached(path, **kwargs)
        return mesh_pipeline.prepare_mesh(path, face_budget=face_budget)

    return _memo(("prepared",) + _file_key(path) + (int(face_budget), cache_dir), make)


def _body(layers: list[dict], current: int, params: dict):
    """(body index, mesh path, PreparedMesh) for the filters that need the body."""
    b = body_layer_index(layers, current)
    path = body_mesh_path(layers[b], params.get("cache_dir", ""))
    try:
        return b, path, _prepare(path, int(params.get("face_budget", 50000)), params.get("cache_dir", ""))
    except RefusedError as exc:
        if path == layers[b].get("source_path"):
            raise
        raise RefusedError(f"layer {layers[b].get('name')!r}", exc.reason) from None


def _motion(params: dict):
    path = params.get("motion_path") or ""
    if not path:
        raise FilterError("parameter 'motion_path' is required: the motion file (BVH or ASF) to fit")
    amc = params.get("amc_path") or None
    from lazyrig.formats.motion_io import read_motion

    key = ("motion",) + _file_key(path) + ((_file_key(amc) if amc else None),)
    return _memo(key, lambda: read_motion(path, amc=amc))


def _fit(mesh_path: str, prepared, loaded, params: dict):
    from lazyrig import rig

    key = ("fit", prepared.sha256, loaded.sha256, loaded.path, int(params.get("face_budget", 50000)), mesh_path)
    return _memo(key, lambda: rig.fit_motion_skeleton(prepared, loaded))


def _rigged(mesh_path: str, prepared, loaded, fit, params: dict):
    from lazyrig import rig

    key = ("rigged", prepared.sha256, loaded.sha256, loaded.path, int(params.get("face_budget", 50000)), mesh_path)
    return _memo(key, lambda: rig.build_rigged_mesh(prepared, loaded, fit))


# ----------------------------------------------------------------------------- semantics helpers


def semantic_attributes(semantics) -> dict[str, np.ndarray]:
    """lmsa_orientation / degree / distance / magic_number (+ lmsa_chain) as float64 arrays."""
    out = {}
    for key in ("orientation", "degree", "distance", "magic_number"):
        out[f"lmsa_{key}"] = np.asarray(getattr(semantics, key), dtype=np.float64).reshape(-1)
    if getattr(semantics, "chain", None) is not None:
        out["lmsa_chain"] = np.asarray(semantics.chain, dtype=np.float64).reshape(-1)
    return out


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
    lines = [f"{'joint':<24} orient degree distance magic"]
    for j, name in enumerate(names):
        o, d, dist, m = semantics.quadruple(j)
        lines.append(f"{str(name):<24} {o:>6} {d:>6} {dist:>8.4f} {m:>5}")
    return "\n".join(lines)


# ----------------------------------------------------------------------------- filters


def _candidate_arrays(prepared):
    sk = prepared.skeleton
    n = sk.positions.shape[0]
    role_id = np.full(n, -1, dtype=np.int64)
    side = np.zeros(n, dtype=np.int64)
    from lazyrig.model.prepared import CHAIN_ROLES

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
    sk = prepared.skeleton
    parts = [f"{c.role}({len(c.candidate_ids)})" for c in sk.chains]
    return (f"{sk.positions.shape[0]} candidate joints, pose {prepared.pose}, height {prepared.height:.6g}; "
            f"chains: {', '.join(parts)}")


def generate_candidate_joints(layers, current, params) -> dict:
    """Candidate joints (contour centroids on the candidate tree) as a point-cloud layer."""
    _, path, prepared = _body(layers, current, params)
    positions, attrs, role_id = _candidate_arrays(prepared)
    out = make_layer(CANDIDATES_LAYER, positions, attributes=attrs, quality=role_id.astype(np.float64),
                     colors=_palette(role_id), replace=_layer_index(layers, CANDIDATES_LAYER))
    from lazyrig.model.prepared import CHAIN_ROLES

    roles = "chain roles: " + ", ".join(f"{i}={r}" for i, r in enumerate(CHAIN_ROLES))
    return {"layers": [out], "log": f"{path}: {_roles_log(prepared)}\n{roles}"}


def compute_candidate_skeleton(layers, current, params) -> dict:
    """The fitted candidate skeleton as an edge layer (and optionally the k-line segments)."""
    _, path, prepared = _body(layers, current, params)
    positions, attrs, role_id = _candidate_arrays(prepared)
    parents = np.asarray(prepared.skeleton.parents, dtype=np.int64)
    child = np.flatnonzero(parents >= 0)
    edges = np.stack([parents[child], child], axis=1)
    out = [make_layer(CANDIDATE_SKELETON_LAYER, positions, edges=edges, attributes=attrs,
                      quality=role_id.astype(np.float64), colors=_palette(role_id),
                      replace=_layer_index(layers, CANDIDATE_SKELETON_LAYER))]
    log = f"{path}: {_roles_log(prepared)}; {len(edges)} edges"
    lines = prepared.skeleton.lines
    if params.get("add_klines") and lines is not None and len(lines):
        seg = prepared.frame.to_input(np.asarray(lines, dtype=np.float64).reshape(-1, 3))
        k = len(seg) // 2
        out.append(make_layer(KLINES_LAYER, seg, edges=np.arange(2 * k).reshape(k, 2),
                              quality=np.repeat(np.arange(k, dtype=np.float64), 2),
                              colors=_palette(np.repeat(np.arange(k), 2)),
                              replace=_layer_index(layers, KLINES_LAYER)))
        log += f"; {k} k-lines"
    return {"layers": out, "log": log}


def compute_joint_semantics(layers, current, params) -> dict:
    """Semantics of a motion file's skeleton (as a new layer) or of the current edge tree."""
    from lazyrig.fit.semantics import compute_semantics, skeleton_semantics

    if params.get("motion_path"):
        loaded = _motion(params)
        sk = loaded.motion.skeleton
        sem = skeleton_semantics(sk)
        child = np.arange(1, sk.n_joints)
        edges = np.stack([sk.parents[child], child], axis=1)
        attrs = semantic_attributes(sem)
        attrs["lmsa_parent"] = sk.parents.astype(np.float64)
        orient = np.asarray(sem.orientation, dtype=np.int64)
        out = make_layer(MOTION_SEMANTICS_LAYER, sk.rest_positions, edges=edges, attributes=attrs,
                         quality=np.asarray(sem.distance, dtype=np.float64), colors=_palette(orient + 1),
                         replace=_layer_index(layers, MOTION_SEMANTICS_LAYER))
        return {"layers": [out], "log": f"{loaded.path}: {sk.n_joints} joints\n" + _semantics_table(sk.names, sem)}
    if not layers:
        raise FilterError("no layer: load a mesh or give motion_path")
    cur = min(max(int(current), 0), len(layers) - 1)
    layer = layers[cur]
    if _n_edges(layer) == 0:
        if _n_faces(layer) == 0:
            raise FilterError(f"layer {layer.get('name')!r} has no edges: make an edge-tree layer current, or give motion_path")
        result = compute_candidate_skeleton(layers, cur, {**params, "add_klines": False, "face_budget": params.get("face_budget", 50000)})
        prepared = _prepare(body_mesh_path(layers[body_layer_index(layers, cur)], params.get("cache_dir", "")),
                            int(params.get("face_budget", 50000)), params.get("cache_dir", ""))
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
                     quality=attrs["lmsa_distance"], colors=_palette(attrs["lmsa_orientation"].astype(np.int64) + 1),
                     source_path=layer.get("source_path"), replace=cur)
    return {"layers": [out], "log": f"layer {layer.get('name')!r}: {n} joints, root {root}\n"
            + _semantics_table([f"v{i}" for i in order], sem)}


def _joint_table(prepared, loaded, fit) -> list[dict]:
    """[{name, parent, matched, candidate, position, confidence, reason}] of a fit."""
    names = list(fit.names)
    positions = prepared.frame.to_input(fit.positions)
    out = []
    for j, name in enumerate(names):
        p = int(fit.parents[j])
        out.append({"name": name, "parent": names[p] if p >= 0 else None, "matched": bool(fit.matched[j]),
                    "candidate": int(fit.candidate[j]) if fit.candidate[j] >= 0 else None,
                    "position": positions[j].tolist(), "confidence": float(fit.confidence[j]), "reason": fit.reasons[j]})
    return out


def compute_skeleton_match(layers, current, params) -> dict:
    """Fit the motion's own skeleton in the body; an edge layer named lmsa_skeleton."""
    _, path, prepared = _body(layers, current, params)
    loaded = _motion(params)
    fit = _fit(path, prepared, loaded, params)
    joints = _joint_table(prepared, loaded, fit)
    positions = np.array([j["position"] for j in joints], dtype=np.float64).reshape(-1, 3)
    parents = np.array([-1 if j["parent"] is None else [k["name"] for k in joints].index(j["parent"]) for j in joints], dtype=np.int64)
    child = np.flatnonzero(parents >= 0)
    matched = np.array([bool(j["matched"]) for j in joints])
    conf = np.array([float(j.get("confidence") or 0.0) for j in joints])
    cand = np.array([-1 if j.get("candidate") is None else int(j["candidate"]) for j in joints], dtype=np.float64)
    attrs = {"lmsa_matched": matched.astype(np.float64), "lmsa_confidence": conf, "lmsa_candidate": cand,
             "lmsa_joint_index": np.arange(len(joints), dtype=np.float64), "lmsa_parent": parents.astype(np.float64)}
    colors = np.where(matched[:, None], np.array([0.15, 0.8, 0.25, 1.0]), np.array([0.9, 0.15, 0.1, 1.0]))
    out = make_layer(FITTED_SKELETON_LAYER, positions, edges=np.stack([parents[child], child], axis=1),
                     attributes=attrs, quality=conf, colors=colors, replace=_layer_index(layers, FITTED_SKELETON_LAYER))
    lines = [f"{path} + {loaded.path}: {len(joints)} joints, {int(matched.sum())} matched"]
    for i, j in enumerate(joints):
        p = j["position"]
        state = "matched" if j["matched"] else f"unmatched ({j.get('reason')})"
        lines.append(f"  v{i} {j['name']}: {state}, confidence {float(j.get('confidence') or 0):.2f}, "
                     f"at ({p[0]:.4g}, {p[1]:.4g}, {p[2]:.4g})")
    return {"layers": [out], "log": "\n".join(lines)}


def dense_weights(skin_joints: np.ndarray, skin_weights: np.ndarray, n_joints: int) -> np.ndarray:
    """(V, J) weight matrix from the 4-slot (joint index, weight) skin."""
    sj = np.asarray(skin_joints, dtype=np.int64)
    sw = np.asarray(skin_weights, dtype=np.float64)
    w = np.zeros((sj.shape[0], n_joints), dtype=np.float64)
    rows = np.broadcast_to(np.arange(sj.shape[0])[:, None], sj.shape)
    np.add.at(w, (rows.ravel(), sj.ravel()), sw.ravel())
    return w


def compute_skin_weights(layers, current, params) -> dict:
    """Per-vertex lmsa_w_<joint> on the body (or a new lmsa_skinned layer when cleaning changed
    the vertex count); quality and colour show `show_joint` or the dominant joint."""
    b, path, prepared = _body(layers, current, params)
    loaded = _motion(params)
    fit = _fit(path, prepared, loaded, params)
    rigged = _rigged(path, prepared, loaded, fit, params)
    names = list(rigged.joint_names)
    w = dense_weights(rigged.skin_joints, rigged.skin_weights, len(names))
    # The rig carries the user's own vertices (seams split, nothing welded); the layer may be
    # that mesh or MeshLab's cleaned copy. Each layer vertex at a rig vertex's position (within
    # a millionth of the height; co-located rig vertices carry identical weights) takes its weights.
    from lazyrig.formats.mesh_read import transfer_map

    onto = transfer_map(np.asarray(layers[b]["vertices"], dtype=np.float64), rigged.vertices)
    same = bool(len(onto.distance)) and float(onto.distance.max()) <= 1e-6 * prepared.height
    if same:
        w = w[onto.nearest]
    attrs: dict[str, np.ndarray] = {}
    used: set[str] = set()
    for j, name in enumerate(names):
        key = f"lmsa_w_{_attr_name(name)}"
        while key in used:
            key += "_"
        used.add(key)
        attrs[key] = w[:, j]
    show = params.get("show_joint") or ""
    dominant = np.argmax(w, axis=1)
    if show:
        if show not in names:
            raise FilterError(f"show_joint: no joint named {show!r} in {loaded.path} (joints: {', '.join(names)})")
        quality = w[:, names.index(show)]
        colors = _ramp(quality)
        shown = f"joint {show!r}"
    else:
        quality = w[np.arange(len(w)), dominant]
        colors = _palette(dominant)
        shown = "dominant joint"
    attrs["lmsa_dominant_joint"] = dominant.astype(np.float64)
    body = layers[b]
    if same:
        merged = dict(body.get("vertex_attributes") or {})
        merged.update(attrs)
        out = make_layer(body.get("name", "body"), body["vertices"], faces=body["faces"], edges=body.get("edges"),
                         attributes=merged, quality=quality, colors=colors, source_path=body.get("source_path"), replace=b)
        where = f"layer {body.get('name')!r}"
    else:
        out = make_layer(SKINNED_LAYER, rigged.vertices, faces=rigged.faces, attributes=attrs, quality=quality,
                         colors=colors, replace=_layer_index(layers, SKINNED_LAYER))
        where = f"new layer {SKINNED_LAYER!r} (the cleaned body has {len(rigged.vertices)} vertices, the layer {len(body['vertices'])})"
    log = (f"{path} + {loaded.path}: {len(names)} joint weight attributes lmsa_w_<joint> on {where}; "
           f"quality/colour show the {shown}")
    return {"layers": [out], "log": log}


_FORMAT_SUFFIX = {"glb": ".glb", "gltf": ".gltf", "fbx": ".fbx"}


def output_path_for(output_path: str, fmt: str) -> str:
    """The output file honouring `format` (auto = by extension); conflicts are an error."""
    p = Path(output_path)
    suffix = p.suffix.lower()
    if fmt == "auto":
        if suffix not in _FORMAT_SUFFIX.values():
            raise FilterError(f"output_path {output_path!r}: extension must be .glb, .gltf or .fbx (or set format)")
        return str(p)
    want = _FORMAT_SUFFIX[fmt]
    if suffix == want:
        return str(p)
    if suffix in _FORMAT_SUFFIX.values():
        raise FilterError(f"output_path {output_path!r} has extension {suffix} but format is {fmt}")
    return str(p) + want


def save_rigged_mesh(layers, current, params) -> dict:
    """Rig the body with the motion (exactly as `lazyrig rig`) and write the file and report."""
    if not params.get("motion_path"):
        raise FilterError("parameter 'motion_path' is required: the motion file (BVH or ASF) to fit")
    out = output_path_for(params.get("output_path") or "rigged.glb", params.get("format", "auto"))
    from lazyrig import rig

    b = body_layer_index(layers, current)
    path = body_mesh_path(layers[b], params.get("cache_dir", ""))
    report_path = params.get("report_path") or None
    run = rig.rig_mesh(path, params["motion_path"], amc=params.get("amc_path") or None, outputs=(out,),
                       report_path=report_path, face_budget=int(params.get("face_budget", 50000)),
                       cache_dir=params.get("cache_dir") or None)
    rep = run.report or {}
    unmatched = rep.get("unmatched") or []
    log = f"{path} + {params['motion_path']}: wrote {out}" + (f" and report {report_path}" if report_path else "")
    log += f"; {len(rep.get('joints') or [])} joints, {len(unmatched)} unmatched"
    return {"layers": [], "log": log}


_IMPLEMENTATIONS = {
    "generate_candidate_joints": generate_candidate_joints,
    "compute_candidate_skeleton": compute_candidate_skeleton,
    "compute_joint_semantics": compute_joint_semantics,
    "compute_skeleton_match": compute_skeleton_match,
    "compute_skin_weights": compute_skin_weights,
    "save_rigged_mesh": save_rigged_mesh,
}


def _check_layers(layers: list[dict]) -> list[dict]:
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


def apply_on_arrays(filter_name: str, layers: list[dict], current: int, params: dict) -> dict:
    """Run the LMSA filter `filter_name` (Python or display name) on plain layer dicts.

    `params` are checked against the filter's ParamSpecs (unknown => FilterError naming it,
    missing => default). Returns {"layers": [...], "log": str}."""
    spec = get_filter(filter_name)
    resolved = spec.resolve(dict(params or {}))
    impl = _IMPLEMENTATIONS[spec.name]
    checked = _check_layers(list(layers))
    try:
        return impl(checked, int(current), resolved)
    except (LazyrigError, FilterError):
        raise
    except FileNotFoundError as exc:
        raise InputError(exc.filename, "no such file") from None
