"""What the LMSA filters work from: the body layer's mesh file, its preparation, the motion,
the fit and the rig, each memoised per process (a few meshes, so a long worker stays small)."""
from __future__ import annotations

import collections
import os
from pathlib import Path

from lazyrig.pipeline.assemble import build_rigged_mesh, fit_motion_skeleton
from lazyrig.errors import LazyrigError, RefusedError
from lazyrig.formats.motion_io import read_motion
from lazyrig.mesh import DEFAULT_FACE_BUDGET
from lazyrig.mesh.io import read_working_mesh
from lazyrig.mesh.prepare import default_cache_dir, prepare_cached
from lazyrig.meshlab.layers import body_layer_index, geometry_fingerprint, make_layer
from lazyrig.meshlab.layers_ply import write_layer_ply
from lazyrig.meshlab.registry import FilterError

_MEMO: "collections.OrderedDict[tuple, object]" = collections.OrderedDict()
_MEMO_SIZE = 6  # a few meshes: a long batch worker must not hoard every preparation


def _memo(key: tuple, make):
    """The value memoised under `key`, made by `make()` on a miss (least recently used dropped)."""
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
    """A file's identity for the memo: absolute path, mtime and size."""
    st = os.stat(path)
    return (os.path.abspath(path), st.st_mtime_ns, st.st_size)


def _source_fingerprints(src: str) -> tuple[str | None, str | None]:
    """Fingerprints of a mesh file as pymeshlab loads it, and as lazyrig cleans it (memoised)."""

    def make():
        import pymeshlab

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
    folder = Path(cache_dir) if cache_dir else default_cache_dir()
    folder = folder / "layers"
    folder.mkdir(parents=True, exist_ok=True)
    target = folder / f"{geometry_fingerprint(layer['vertices'], layer['faces'])[:32]}.ply"
    if not target.exists():
        plain = make_layer(layer.get("name", "body"), layer["vertices"], layer["faces"])
        write_layer_ply(plain, target)
    return str(target)


def memo_prepare(path: str, face_budget: int, cache_dir: str):
    """PreparedMesh of `path` (memoised), through the disk cache."""
    return _memo(("prepared",) + _file_key(path) + (int(face_budget), cache_dir),
                 lambda: prepare_cached(path, cache_dir or None, face_budget=face_budget))


def body_inputs(layers: list[dict], current: int, params: dict):
    """(body index, mesh path, PreparedMesh) for the filters that need the body."""
    b = body_layer_index(layers, current)
    path = body_mesh_path(layers[b], params.get("cache_dir", ""))
    try:
        return b, path, memo_prepare(path, int(params.get("face_budget", DEFAULT_FACE_BUDGET)), params.get("cache_dir", ""))
    except RefusedError as exc:
        if path == layers[b].get("source_path"):
            raise
        raise RefusedError(f"layer {layers[b].get('name')!r}", exc.reason) from None


def motion_input(params: dict):
    """The LoadedMotion of `motion_path` (+ `amc_path`), memoised; FilterError when none is given."""
    path = params.get("motion_path") or ""
    if not path:
        raise FilterError("parameter 'motion_path' is required: the motion file (BVH or ASF) to fit")
    amc = params.get("amc_path") or None
    key = ("motion",) + _file_key(path) + ((_file_key(amc) if amc else None),)
    return _memo(key, lambda: read_motion(path, amc=amc))


def memo_fit(mesh_path: str, prepared, loaded, params: dict):
    """MATCH of the motion in the body, memoised."""
    key = ("fit", prepared.sha256, loaded.sha256, loaded.path, int(params.get("face_budget", DEFAULT_FACE_BUDGET)), mesh_path)
    return _memo(key, lambda: fit_motion_skeleton(prepared, loaded))


def memo_rigged(mesh_path: str, prepared, loaded, fit, params: dict):
    """The rigged mesh of a fit, memoised."""
    key = ("rigged", prepared.sha256, loaded.sha256, loaded.path, int(params.get("face_budget", DEFAULT_FACE_BUDGET)), mesh_path)
    return _memo(key, lambda: build_rigged_mesh(prepared, loaded, fit))


