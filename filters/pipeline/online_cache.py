"""Disk caches of a rig's online steps, beside the mesh cache (same directory, same rules).

A cached rig (the mesh already prepared) spends most of its time reading the motion file and
skinning; both results depend only on bytes that are known before the work:

  motion-KEY.npz  the motion file's reading (skeleton, frames, warnings), keyed by the bytes of
                  the file (and of its .amc) and where they are (the warnings name the file)
  skin-KEY.npz    the skin weights, keyed by the prepared mesh (its source's sha256 and face
                  budget: the mesh cache's key), the fitted skeleton's exact positions, parents
                  and roles, and the skinning method

Every key also holds PIPELINE_VERSION, the package version and a fingerprint of the package's
code (size and modification time of every module), so a changed reader or skinning gives a new
entry instead of an old answer. Arrays are stored exactly (float64 as float64, uncompressed
.npz: a hit gives the bits a miss makes); entries are written atomically; an entry that cannot be
read, is of another kind or does not hold what its key says is ignored and rebuilt, and an
unwritable cache never fails a rig. `--no-cache` bypasses them with the mesh cache.
"""
from __future__ import annotations

import functools
import hashlib
import io
import json
from pathlib import Path

import numpy as np

from lazyrig import __version__
from lazyrig.atomic import write_bytes_atomic
from lazyrig.errors import LazyrigError
from lazyrig.formats.motion_io import LoadedMotion, motion_format, read_motion, refuse_warnings
from lazyrig.formats.text import read_motion_bytes
from lazyrig.mesh.prepare import CACHE_KEY_CHARS, PIPELINE_VERSION, cache_key, default_cache_dir
from lazyrig.model.skeleton import Motion, Skeleton
from lazyrig.skin.attach import SkinWeights, skeleton_key, skin_prepared

ENTRY_FORMAT = "lazyrig-online-cache"  # the meta's format tag: anything else is not an entry
PACKAGE_DIR = Path(__file__).resolve().parents[1]  # the lazyrig package whose code the fingerprint covers


@functools.lru_cache(maxsize=1)
def code_fingerprint() -> str:
    """A digest of every module's path, size and modification time (about a millisecond):
    any edit or reinstall of the package changes it."""
    h = hashlib.sha256()
    for path in sorted(PACKAGE_DIR.rglob("*.py")):
        st = path.stat()
        h.update(f"{path.relative_to(PACKAGE_DIR)}:{st.st_size}:{st.st_mtime_ns};".encode())
    return h.hexdigest()


def entry_path(cache_dir, kind: str, fields: dict) -> Path:
    """Where the entry of `kind` for `fields` lives: KIND-KEY.npz in the cache directory."""
    text = json.dumps({**fields, "kind": kind, "pipeline": PIPELINE_VERSION, "version": __version__,
                       "code": code_fingerprint()}, sort_keys=True)
    directory = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    return directory / f"{kind}-{hashlib.sha256(text.encode()).hexdigest()[:CACHE_KEY_CHARS]}.npz"


def load_entry(path: Path, kind: str, check: str) -> tuple[dict, dict] | None:
    """(arrays, meta) of the entry at `path`, or None when it is missing, unreadable, of another
    kind or not the one `check` (the key's own digest) names."""
    if not path.is_file():
        return None
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
        meta = json.loads(bytes(arrays.pop("meta_json")).decode("utf-8"))
    except Exception:  # a truncated or foreign file: rebuilt, never trusted
        return None
    if not isinstance(meta, dict) or meta.get("format") != ENTRY_FORMAT or meta.get("kind") != kind \
            or meta.get("check") != check:
        return None
    return arrays, meta


def save_entry(path: Path, kind: str, check: str, arrays: dict, meta: dict) -> None:
    """Write one entry atomically (uncompressed: loading is the hot path); errors are ignored."""
    payload = {**arrays, "meta_json": np.frombuffer(json.dumps(
        {**meta, "format": ENTRY_FORMAT, "kind": kind, "check": check}).encode("utf-8"), dtype=np.uint8)}
    buf = io.BytesIO()
    np.savez(buf, **payload)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        write_bytes_atomic(path, buf.getvalue())
    except (OSError, LazyrigError):
        pass  # an unwritable cache never fails the rig


def _digest(parts: list[bytes]) -> str:
    """sha256 hex of byte strings, each length-prefixed (no two splits of the bytes collide)."""
    h = hashlib.sha256()
    for part in parts:
        h.update(len(part).to_bytes(8, "little"))
        h.update(part)
    return h.hexdigest()


# ---- the motion file's reading -------------------------------------------------------------


def _motion_arrays(loaded: LoadedMotion) -> tuple[dict, dict]:
    """A reading as exact arrays plus JSON metadata."""
    m, s = loaded.motion, loaded.motion.skeleton
    arrays = {"parents": s.parents, "offsets": s.offsets, "end_effector": s.end_effector,
              "root_translation": m.root_translation, "rotations": m.rotations}
    if m.translations is not None:
        arrays["translations"] = m.translations
    meta = {"names": list(s.names), "frame_time": float(m.frame_time).hex(), "motion_format": loaded.format,
            "path": loaded.path, "sha256": loaded.sha256, "amc_path": loaded.amc_path,
            "warnings": list(loaded.warnings)}
    return arrays, meta


def _motion_from(arrays: dict, meta: dict) -> LoadedMotion:
    """The reading back from _motion_arrays."""
    skeleton = Skeleton(tuple(meta["names"]), arrays["parents"], arrays["offsets"], arrays["end_effector"])
    motion = Motion(skeleton, float.fromhex(meta["frame_time"]), arrays["root_translation"], arrays["rotations"],
                    arrays.get("translations"))
    return LoadedMotion(motion, meta["motion_format"], meta["path"], meta["sha256"], meta["amc_path"],
                        tuple(meta["warnings"]))


def cached_motion(path, amc=None, strict: bool = False, cache_dir=None) -> tuple[LoadedMotion, str]:
    """read_motion through the cache: (the reading, "hit" or "miss"). The file's bytes are read
    and hashed either way (an unknown extension or a missing file fails as read_motion does)."""
    p = Path(path)
    motion_format(p)
    parts = [read_motion_bytes(p)] + ([read_motion_bytes(Path(amc))] if amc is not None else [])
    fields = {"path": str(p), "amc": None if amc is None else str(amc), "bytes": _digest(parts)}
    entry = entry_path(cache_dir, "motion", fields)
    check = _digest([json.dumps(fields, sort_keys=True).encode()])
    found = load_entry(entry, "motion", check)
    if found is not None:
        try:
            loaded = _motion_from(*found)
        except (KeyError, TypeError, ValueError):  # an entry that does not hold a reading: rebuilt
            loaded = None
        if loaded is not None:
            return (refuse_warnings(loaded) if strict else loaded), "hit"
    loaded = read_motion(p, amc)
    save_entry(entry, "motion", check, *_motion_arrays(loaded))
    return (refuse_warnings(loaded) if strict else loaded), "miss"


# ---- the skin weights ------------------------------------------------------------------------


def cached_skin(prepared, fit, method: str, face_budget: int, cache_dir=None) -> tuple[SkinWeights, str]:
    """skin_prepared through the cache: (the weights, "hit" or "miss"), keyed by the prepared
    mesh and the fitted skeleton (`lazyrig.skin.attach.skeleton_key`) and the method."""
    key = skeleton_key(fit.positions, fit.parents, fit.roles, method)
    skeleton = [repr(part[0]).encode() + part[1] if isinstance(part, tuple) else str(part).encode() for part in key]
    fields = {"mesh": cache_key(prepared.sha256, face_budget), "faces_used": int(prepared.faces_used),
              "vertices": int(len(prepared.input_vertices)), "skeleton": _digest(skeleton), "method": method}
    entry = entry_path(cache_dir, "skin", fields)
    check = _digest([json.dumps(fields, sort_keys=True).encode()])
    found = load_entry(entry, "skin", check)
    if found is not None:
        arrays, meta = found
        try:
            skin = SkinWeights(joints=arrays["joints"], weights=arrays["weights"], labels=arrays["labels"],
                               method=str(meta["method"]))
        except KeyError:
            skin = None
        if skin is not None and len(skin.joints) == fields["vertices"] == len(skin.weights) == len(skin.labels):
            return skin, "hit"
    skin = skin_prepared(prepared, fit.positions, fit.parents, fit.roles, method=method)
    save_entry(entry, "skin", check, {"joints": skin.joints, "weights": skin.weights, "labels": skin.labels},
               {"method": skin.method})
    return skin, "miss"

