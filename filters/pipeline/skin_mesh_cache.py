"""The skin's mesh-only work on disk, beside the mesh cache (`pipeline.online_cache`'s rules).

A new motion on a cached mesh (the "lazy" case: a skeleton whose weights no entry holds) in a
fresh process made again what ATTACH derives from the mesh alone, which a warm process keeps in
`lazyrig.memo`; here it is one more entry:

  skinmesh-KEY.arrays  each input vertex's body-part label and Gaussian width (`skin.gaussian`'s
                       "gaussian_labels": the contours' labels, trunk_other's surface Dijkstra,
                       each vertex's nearest working one) and whether the input's faces join it
                       into one piece, else each vertex's shell (`skin.loose.input_shells`);
                       keyed by the prepared mesh (the mesh cache's key, faces used, vertex
                       counts). Labels and shells are stored in the narrowest integer type that
                       holds them and given back in their own. With them the input's vertex
                       normals, the smoothing operator (`skin.smoothing.smoothing_step`, its csr
                       arrays), each vertex's mean edge length and the arms' tube starts
                       (`skin.roots`): 13-18 ms of a new motion on makehuman_base, the entry
                       1.5 MB with the integers narrowed (mapped: a hit copies only those).

A hit also spares the process the import of scipy.sparse.csgraph (only that work loads it) and
the labels' k-d tree. Only the Gaussian method (the default) uses these pieces; bone heat does
not consult the entry.
"""
from __future__ import annotations

import numpy as np

from lazyrig.memo import kept, remembered
from lazyrig.pipeline.online_cache import find_entry, keep_entry, mesh_fields
from lazyrig.skin.attach import DEFAULT_SKIN_METHOD, SkinWeights, skin_prepared

KIND = "skinmesh"  # the entry's kind: skinmesh-KEY.arrays (`cache_limit.ENTRY_NAME` matches it)
USES_IT = ("gaussian",)  # skinning methods whose mesh-only pieces the entry holds
NARROW_INTS = (np.int8, np.int16, np.int32)  # tried in turn for a stored integer array
STEP_INTS = ("indptr", "indices", "by_size")  # SmoothingStep's integer arrays (stored narrowed)


def _fields(prepared, face_budget: int) -> dict:
    """What the pieces depend on: the prepared mesh (its source bytes, budget, what was kept)."""
    return {**mesh_fields(prepared, face_budget), "work_vertices": int(len(prepared.work_vertices))}


def _narrowed(a: np.ndarray) -> np.ndarray:
    """`a` in the first of NARROW_INTS that holds every value exactly (else as it is)."""
    for dt in NARROW_INTS:
        if np.dtype(dt).itemsize < a.dtype.itemsize and a.size and \
                np.iinfo(dt).min <= a.min() and a.max() <= np.iinfo(dt).max:
            return a.astype(dt)
    return a


def _pieces(arrays: dict, meta: dict, n: int) -> tuple[np.ndarray, np.ndarray, bool, np.ndarray | None]:
    """(labels, sigma, connected, shells) of an entry for n input vertices; ValueError or
    KeyError when it does not hold them."""
    labels = arrays["labels"].astype(np.dtype(meta["labels_dtype"]))
    sigma = arrays["sigma"]
    connected = bool(meta["connected"])
    shells = None if connected else arrays["shells"].astype(np.dtype(meta["shells_dtype"]))
    if labels.shape != (n,) or sigma.shape != (n,) or sigma.dtype != np.float64 or \
            (shells is not None and shells.shape != (n,)):
        raise ValueError("pieces of another mesh")
    return labels, sigma, connected, shells


def _step_parts(step) -> tuple[dict, dict]:
    """The smoothing operator as entry arrays (integers narrowed) and metadata (their dtypes)."""
    arrays = {f"step_{k}": _narrowed(np.asarray(getattr(step, k))) for k in STEP_INTS}
    arrays["step_data"] = step.data
    meta = {f"step_{k}_dtype": np.asarray(getattr(step, k)).dtype.str for k in STEP_INTS}
    return arrays, {**meta, "step_own_first": bool(step.own_first)}


def _step_from(arrays: dict, meta: dict, n: int):
    """The smoothing operator (`skin.smoothing.SmoothingStep`) of an entry for n input vertices
    (None: the entry holds none); ValueError or KeyError when it is not one of them."""
    if "step_data" not in arrays:
        return None
    from lazyrig.skin.smoothing import SmoothingStep  # here: a cached rig (no skinning) does not load it
    indptr, indices, by_size = (arrays[f"step_{k}"].astype(np.dtype(meta[f"step_{k}_dtype"])) for k in STEP_INTS)
    data = arrays["step_data"]
    if indptr.shape != (n + 1,) or by_size.shape != (n,) or data.dtype != np.float64 or \
            not len(indices) == len(data) == int(indptr[-1]):
        raise ValueError("an operator of another mesh")
    return SmoothingStep(indptr, indices, data, by_size, bool(meta["step_own_first"]))


def _surface_parts(prepared) -> tuple[dict, dict]:
    """What else ATTACH kept of the mesh alone (normals, smoothing operator, mean edge lengths,
    the arms' tube starts) as entry arrays and metadata; nothing for what it did not make."""
    arrays, meta = {}, {}
    step, normals, edges = (kept(prepared, key) for key in ("smoothing_step", "input_normals", "edge_lengths"))
    starts = kept(prepared, "limb_starts")
    if step is not None:
        arrays, meta = _step_parts(step)
    if normals is not None:
        arrays["input_normals"] = normals
    if edges is not None:
        arrays["edge_lengths"] = edges
    if starts is not None:
        meta["limb_starts"] = [[role, float(radius)] for role, (_, _, radius) in starts]
        arrays.update({f"limb_start_{i}": np.stack([point, ahead]) for i, (_, (point, ahead, _)) in enumerate(starts)})
    return arrays, meta


def _surface_pieces(arrays: dict, meta: dict, n: int) -> dict:
    """{memo key: value} of the pieces `_surface_parts` stored for n input vertices; ValueError
    or KeyError when they are another mesh's."""
    found = {"smoothing_step": _step_from(arrays, meta, n)}
    for key, shape in (("input_normals", (n, 3)), ("edge_lengths", (n,))):
        a = found[key] = arrays.get(key)
        if a is not None and (a.shape != shape or a.dtype != np.float64):
            raise ValueError(f"{key} of another mesh")
    if "limb_starts" in meta:
        starts = [(str(role), arrays[f"limb_start_{i}"], float(radius)) for i, (role, radius) in enumerate(meta["limb_starts"])]
        if any(a.shape != (2, 3) or a.dtype != np.float64 for _, a, _ in starts):
            raise ValueError("tube starts of another kind")
        found["limb_starts"] = [(role, (a[0], a[1], radius)) for role, a, radius in starts]
    return {key: value for key, value in found.items() if value is not None}


def _remember(prepared, pieces: dict) -> None:
    """Each piece remembered for the prepared mesh under its memo key (as ATTACH would make it)."""
    for key, value in pieces.items():
        remembered(prepared, key, lambda value=value: value)


def seed_skin_mesh(prepared, face_budget: int, cache_dir=None) -> str:
    """On a hit, the prepared mesh's kept mesh-only skin pieces set from the cache, so ATTACH
    makes none of them: "hit"; "miss" when they must be made (`save_skin_mesh` after);
    "unused" when this process keeps them already."""
    if kept(prepared, "gaussian_labels") is not None and kept(prepared, "input_connected") is not None:
        return "unused"
    fields = _fields(prepared, face_budget)
    found = find_entry(cache_dir, KIND, fields)
    if found is None:
        return "miss"
    try:
        labels, sigma, connected, shells = _pieces(*found, fields["vertices"])
        _remember(prepared, _surface_pieces(*found, fields["vertices"]))
    except (KeyError, TypeError, ValueError):  # a damaged entry or another mesh's: made again
        return "miss"
    pts = prepared.frame.to_working(prepared.input_vertices)  # as `_mesh_labels` makes them
    remembered(prepared, "gaussian_labels", lambda: (pts, labels, sigma))
    remembered(prepared, "input_connected", lambda: connected)
    if shells is not None:
        remembered(prepared, "input_shells", lambda: shells)
    return "hit"


def save_skin_mesh(prepared, face_budget: int, cache_dir=None) -> None:
    """After a miss, the pieces ATTACH made written to the cache (nothing when it made none)."""
    made, connected = kept(prepared, "gaussian_labels"), kept(prepared, "input_connected")
    shells = kept(prepared, "input_shells")
    if made is None or connected is None or (not connected and shells is None):
        return
    labels, sigma = np.asarray(made[1]), np.asarray(made[2])
    arrays = {"labels": _narrowed(labels), "sigma": sigma}
    meta = {"labels_dtype": labels.dtype.str, "connected": bool(connected)}
    if not connected:
        arrays["shells"] = _narrowed(np.asarray(shells))
        meta["shells_dtype"] = np.asarray(shells).dtype.str
    more, more_meta = _surface_parts(prepared)
    arrays.update(more)
    meta.update(more_meta)
    fields = _fields(prepared, face_budget)
    keep_entry(cache_dir, KIND, fields, arrays, meta)


def skin_through_mesh_cache(prepared, fit, method: str = DEFAULT_SKIN_METHOD, face_budget: int = 0,
                            cache_dir=None) -> tuple[SkinWeights, str]:
    """skin_prepared with its mesh-only pieces through the cache: (weights, "hit", "miss" or
    "unused": a method that does not use them, or pieces this process keeps)."""
    state = seed_skin_mesh(prepared, face_budget, cache_dir) if method in USES_IT else "unused"
    skin = skin_prepared(prepared, fit.positions, fit.parents, fit.roles, method=method)
    if state == "miss":
        save_skin_mesh(prepared, face_budget, cache_dir)
    return skin, state
