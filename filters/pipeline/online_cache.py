"""Disk caches of a rig's online steps, beside the mesh cache (same directory, same rules).

A cached rig (the mesh already prepared) spent most of its time reading the motion file,
skinning and re-reading the user's mesh; each result depends only on bytes known before the work:

  motion-KEY.arrays   the motion file's reading (skeleton, frames, warnings, every joint's
                      world position at every frame: COMPUTE_TRANS's forward kinematics, and its
                      analysis: `pipeline.anatomy_cache`), keyed by the bytes of the file (and of
                      its .amc) and where they are (the warnings name the file)
  skin-KEY.arrays     the skin weights, keyed by the prepared mesh (its source's sha256 and face
                      budget: the mesh cache's key), the fitted skeleton's exact positions,
                      parents and roles, and the skinning method
  skinmesh-KEY.arrays what the skin makes from the prepared mesh alone (labels, widths, shells:
                      `pipeline.skin_mesh_cache`), for a skeleton no skin entry holds
  inside-KEY.arrays   the inside test's triangle bins of the prepared mesh's working surface
                      (`lazyrig.mesh.inside`), keyed by the prepared mesh and the grid's size
  surface-KEY.arrays  the user's mesh as re-read for export, its map onto the welded vertices and
                      the welded normals (what `pipeline.assemble.export_surface` keeps per
                      prepared mesh), keyed by the prepared mesh and the file's path; only for a
                      mesh file whose reading depends on its own bytes alone
                      (SELF_CONTAINED_MESHES, no materials: no MTL or texture file it could read)
  retarget-KEY.arrays the first motion's retargeted frames (`pipeline.retarget_cache`)
  fit-KEY.arrays      MATCH's fitted skeleton and landmarks (`pipeline.fit_cache`)

Every key also holds PIPELINE_VERSION, the package version and a fingerprint of the package's
code (size and modification time of every module), so a changed reader or skinning gives a new
entry instead of an old answer. Arrays are stored exactly (their dtype and bytes as they are, in a
file mapped or read with one call: `save_entry`; a hit gives the bits a miss makes); entries are
written atomically; an entry that cannot be read, is of another kind or does not hold what its
key says is ignored and rebuilt, and an unwritable cache never fails a rig. `--no-cache` bypasses
them with the mesh cache. A hit refreshes its entry's modification time: `pipeline.cache_limit`
bounds the folder's size by evicting the least recently used entries.
"""
from __future__ import annotations

import functools
import hashlib
import json
import os
from pathlib import Path

import numpy as np

from lazyrig import __version__
from lazyrig.animate.kinematics import fork_floor_key
from lazyrig.arrays_file import (ENTRY_ALIGN, ENTRY_MAGIC, ENTRY_SUFFIX, HEADER_LENGTH_BYTES,  # noqa: F401 (the format's names)
                                 read_arrays, write_arrays)
from lazyrig.errors import LazyrigError
from lazyrig.formats.mesh_read import Transfer
from lazyrig.formats.motion_io import LoadedMotion, motion_format, read_motion, refuse_warnings
from lazyrig.formats.registry import suffix as file_suffix
from lazyrig.formats.source_mesh import SourceMesh
from lazyrig.fit.motion_anatomy import analyse_motion
from lazyrig.formats.text import read_motion_bytes
from lazyrig.memo import kept, remembered
from lazyrig.mesh.inside import GRID, InsideTester
from lazyrig.pipeline.anatomy_cache import anatomy_from, anatomy_parts
from lazyrig.pipeline.cache_limit import touch
from lazyrig.mesh.prepare import CACHE_KEY_CHARS, PIPELINE_VERSION, cache_folder, cache_key
from lazyrig.model.skeleton import Motion, Skeleton
from lazyrig.skin.attach import SkinWeights, skeleton_key, skin_prepared

# Mesh files whose re-read source depends on their own bytes only, once it has no materials (no
# MTL, no texture files); a .gltf may keep its buffers in other files.
SELF_CONTAINED_MESHES = (".obj", ".glb", ".ply", ".stl", ".off", ".fbx")
SURFACE_OPTIONAL = ("normals", "uvs", "colors", "face_materials")  # SourceMesh arrays that may be None
ENTRY_FORMAT = "lazyrig-online-cache"  # the meta's format tag: anything else is not an entry
PACKAGE_DIR = Path(__file__).resolve().parents[1]  # the lazyrig package whose code the fingerprint covers


@functools.lru_cache(maxsize=1)
def code_fingerprint() -> str:
    """A digest of every module's path, size and modification time (about a millisecond: one
    directory scan, no Path objects): any edit or reinstall of the package changes it."""
    found: list[tuple[tuple[str, ...], int, int]] = []
    _scan_modules(str(PACKAGE_DIR), (), found)
    h = hashlib.sha256()
    for parts, size, mtime_ns in sorted(found):  # the order of the paths' parts, as sorted Paths
        h.update(f"{'/'.join(parts)}:{size}:{mtime_ns};".encode())
    return h.hexdigest()


def _scan_modules(folder: str, parts: tuple[str, ...], found: list) -> None:
    """(path parts below the package, size, mtime_ns) of every .py file under `folder`."""
    with os.scandir(folder) as entries:
        for entry in entries:
            if entry.is_dir(follow_symlinks=False):
                if entry.name != "__pycache__":
                    _scan_modules(entry.path, parts + (entry.name,), found)
            elif entry.name.endswith(".py"):
                st = entry.stat()
                found.append((parts + (entry.name,), st.st_size, st.st_mtime_ns))


def entry_path(cache_dir, kind: str, fields: dict) -> Path:
    """Where the entry of `kind` for `fields` lives: KIND-KEY.arrays in the cache directory."""
    text = json.dumps({**fields, "kind": kind, "pipeline": PIPELINE_VERSION, "version": __version__,
                       "code": code_fingerprint()}, sort_keys=True)
    return cache_folder(cache_dir) / f"{kind}-{hashlib.sha256(text.encode()).hexdigest()[:CACHE_KEY_CHARS]}{ENTRY_SUFFIX}"


def load_entry(path: Path, kind: str, check: str) -> tuple[dict, dict] | None:
    """(arrays, meta) of the entry at `path` (`lazyrig.arrays_file.read_arrays`: views of the
    mapped file), or None when it is missing, unreadable, of another kind or not the one `check`
    (the key's own digest) names."""
    found = read_arrays(path)
    if found is None:
        return None
    meta = found[1]
    if meta.get("format") != ENTRY_FORMAT or meta.get("kind") != kind or meta.get("check") != check:
        return None
    touch(path)  # used now: the cache's size bound evicts the least recently used first
    return found


def save_entry(path: Path, kind: str, check: str, arrays: dict, meta: dict) -> None:
    """Write one entry atomically (`lazyrig.arrays_file.write_arrays`: the arrays' bytes as they
    are). Errors are ignored (an unwritable cache never fails the rig)."""
    try:
        write_arrays(path, arrays, {**meta, "format": ENTRY_FORMAT, "kind": kind, "check": check})
    except (OSError, LazyrigError):
        pass  # an unwritable cache never fails the rig


def entry_digest(fields: dict) -> str:
    """The check an entry of `fields` holds (its key's own digest: `load_entry`'s `check`)."""
    return _digest([json.dumps(fields, sort_keys=True).encode()])


def find_entry(cache_dir, kind: str, fields: dict) -> tuple[dict, dict] | None:
    """`load_entry` of the entry of `kind` for `fields` (where it lives, the check it holds)."""
    return load_entry(entry_path(cache_dir, kind, fields), kind, entry_digest(fields))


def keep_entry(cache_dir, kind: str, fields: dict, arrays: dict, meta: dict) -> None:
    """`save_entry` of the entry of `kind` for `fields`."""
    save_entry(entry_path(cache_dir, kind, fields), kind, entry_digest(fields), arrays, meta)


def mesh_fields(prepared, face_budget: int) -> dict:
    """The key fields of a prepared mesh's entries: the mesh cache's key (its source bytes and
    budget), the faces kept and the input's vertex count."""
    return {"mesh": cache_key(prepared.sha256, face_budget), "faces_used": int(prepared.faces_used),
            "vertices": int(len(prepared.input_vertices))}


def motion_fields(loaded: LoadedMotion) -> dict:
    """The key fields of a motion's part in an entry: its bytes' sha256 and its paths (the
    analysis names the file)."""
    return {"motion": str(loaded.sha256), "motion_path": str(loaded.path),
            "amc": None if loaded.amc_path is None else str(loaded.amc_path)}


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
    anatomy = kept(m, "anatomy")  # the run's analysis of it (`motion_anatomy`), kept with the reading
    parts = anatomy_parts(anatomy) if anatomy is not None else None
    if parts is not None:
        arrays.update(parts[0])
        meta["anatomy"] = parts[1]
    if anatomy is not None and "hips" in anatomy.keys:
        arrays.update(_fork_floor_arrays(m, anatomy.keys["hips"], anatomy.semantics.up))
    return arrays, meta


def _fork_floor_arrays(motion: Motion, fork: int, up) -> dict:
    """What COMPUTE_TRANS needs of the motion's forward kinematics for the analysis' fork and up
    (`animate.retarget.motion_fork_floor`), made once: the fork's track, each frame's lowest height."""
    from lazyrig.animate.retarget import motion_fork_floor  # here: only a motion-cache miss makes them

    track, lowest = motion_fork_floor(motion, fork, up)
    return {"fork_track": track, "fork_lowest": lowest, "fork_up": np.asarray(up, dtype=np.float64),
            "fork": np.array([fork], dtype=np.int64)}


def _seed_fork_floor(motion: Motion, arrays: dict) -> None:
    """The cached fork track and lowest heights remembered for the motion read back (their key:
    the fork and up they were made for; an entry of another shape is ignored: made again)."""
    if "fork_track" not in arrays:
        return
    track, lowest, fork = arrays["fork_track"], arrays["fork_lowest"], arrays["fork"]
    if track.shape == (motion.n_frames, 3) and lowest.shape == (motion.n_frames,) and fork.shape == (1,):
        remembered(motion, fork_floor_key(int(fork[0]), arrays["fork_up"]), lambda: (track, lowest))


def motion_anatomy(loaded: LoadedMotion):
    """The motion's analysis (`fit.motion_anatomy.analyse_motion`), made once per motion: a
    cached reading brings the one its first run made."""
    motion = loaded.motion
    return remembered(motion, "anatomy", lambda: analyse_motion(motion.skeleton, motion, loaded.path))


def _seed_anatomy(motion: Motion, arrays: dict, meta: dict) -> None:
    """A cached analysis remembered for the motion read back (one that does not decode, or not
    for this skeleton, is ignored: the analysis is made again)."""
    if "anatomy" not in meta:
        return
    try:
        anatomy = anatomy_from(arrays, meta["anatomy"])
    except (KeyError, TypeError, ValueError):
        return
    n = motion.skeleton.n_joints
    if anatomy.pose.shape == (n, 3) and anatomy.roles.shape == (n,) and np.array_equal(anatomy.parents, motion.skeleton.parents):
        remembered(motion, "anatomy", lambda: anatomy)


def _motion_from(arrays: dict, meta: dict) -> LoadedMotion:
    """The reading back from _motion_arrays."""
    skeleton = Skeleton(tuple(meta["names"]), arrays["parents"], arrays["offsets"], arrays["end_effector"])
    motion = Motion(skeleton, float.fromhex(meta["frame_time"]), arrays["root_translation"], arrays["rotations"],
                    arrays.get("translations"))
    _seed_fork_floor(motion, arrays)
    _seed_anatomy(motion, arrays, meta)
    return LoadedMotion(motion, meta["motion_format"], meta["path"], meta["sha256"], meta["amc_path"],
                        tuple(meta["warnings"]))


def cached_motion(path, amc=None, strict: bool = False, cache_dir=None) -> tuple[LoadedMotion, str, object]:
    """read_motion through the cache: (the reading, "hit" or "miss", the entry's write: a
    callable to run once the run has accepted the motion (a refused one leaves no file), or
    None on a hit). The file's bytes are read and hashed either way (an unknown extension or a
    missing file fails as read_motion does)."""
    p = Path(path)
    motion_format(p)
    parts = [read_motion_bytes(p)] + ([read_motion_bytes(Path(amc))] if amc is not None else [])
    fields = {"path": str(p), "amc": None if amc is None else str(amc), "bytes": _digest(parts)}
    entry = entry_path(cache_dir, "motion", fields)
    check = entry_digest(fields)
    found = load_entry(entry, "motion", check)
    if found is not None:
        try:
            loaded = _motion_from(*found)
        except (KeyError, TypeError, ValueError):  # an entry that does not hold a reading: rebuilt
            loaded = None
        if loaded is not None:
            return (refuse_warnings(loaded) if strict else loaded), "hit", None
    loaded = read_motion(p, amc)
    loaded = refuse_warnings(loaded) if strict else loaded
    return loaded, "miss", lambda: save_entry(entry, "motion", check, *_motion_arrays(loaded))


# ---- the skin weights ------------------------------------------------------------------------


def skeleton_digest(fit, method: str) -> str:
    """The digest of what one prepared mesh's weights depend on (`lazyrig.skin.attach.skeleton_key`)."""
    key = skeleton_key(fit.positions, fit.parents, fit.roles, method)
    return _digest([repr(part[0]).encode() + part[1] if isinstance(part, tuple) else str(part).encode() for part in key])


def cached_skin(prepared, fit, method: str, face_budget: int, cache_dir=None, make=None) -> tuple[SkinWeights, str]:
    """skin_prepared through the cache: (the weights, "hit" or "miss"), keyed by the prepared
    mesh and the fitted skeleton (`lazyrig.skin.attach.skeleton_key`) and the method. `make()`:
    the weights on a miss (default: skin_prepared; `pipeline.skin_mesh_cache` caches its pieces)."""
    fields = {**mesh_fields(prepared, face_budget), "skeleton": skeleton_digest(fit, method), "method": method}
    found = find_entry(cache_dir, "skin", fields)
    if found is not None:
        arrays, meta = found
        try:
            skin = SkinWeights(joints=arrays["joints"], weights=arrays["weights"], labels=arrays["labels"],
                               method=str(meta["method"]))
        except KeyError:
            skin = None
        if skin is not None and len(skin.joints) == fields["vertices"] == len(skin.weights) == len(skin.labels):
            return skin, "hit"
    skin = make() if make is not None else skin_prepared(prepared, fit.positions, fit.parents, fit.roles, method=method)
    keep_entry(cache_dir, "skin", fields, {"joints": skin.joints, "weights": skin.weights, "labels": skin.labels},
               {"method": skin.method})
    return skin, "miss"



# ---- the exported surface (the user's mesh re-read, mapped onto the welded one) -------------


def _surface_fields(prepared, face_budget: int) -> dict:
    """What the exported surface depends on: the prepared mesh (its source bytes) and the path."""
    return {"mesh": cache_key(prepared.sha256, face_budget), "path": str(prepared.source_path),
            "welded": int(len(prepared.input_vertices))}


def seed_export_surface(prepared, face_budget: int, cache_dir=None) -> str:
    """On a hit, the prepared mesh's kept export pieces (re-read source, transfer map, welded
    normals) set from the cache, so export_surface reads no file: "hit"; else "miss"."""
    if file_suffix(prepared.source_path) not in SELF_CONTAINED_MESHES:
        return "off"
    fields = _surface_fields(prepared, face_budget)
    found = find_entry(cache_dir, "surface", fields)
    if found is None:
        return "miss"
    a, _ = found
    try:
        source = SourceMesh(a["vertices"], a["faces"], *(a.get(name) for name in SURFACE_OPTIONAL))
        moved = Transfer(a["nearest"], a["distance"])
        normals = a["welded_normals"]
    except KeyError:
        return "miss"
    if not (len(moved.nearest) == len(source.vertices) and len(normals) == fields["welded"]):
        return "miss"
    remembered(prepared, "export_source", lambda: source)
    remembered(prepared, "export_map", lambda: moved)
    remembered(prepared, "welded_normals", lambda: normals)
    return "hit"


def save_export_surface(prepared, face_budget: int, cache_dir=None) -> None:
    """After an export that re-read the source (a miss), its pieces written to the cache when the
    source has no materials (so nothing but its own bytes made it)."""
    source, moved, normals = (kept(prepared, key) for key in ("export_source", "export_map", "welded_normals"))
    if source is None or moved is None or normals is None or source.materials:
        return
    fields = _surface_fields(prepared, face_budget)
    arrays = {"vertices": source.vertices, "faces": source.faces, "nearest": moved.nearest, "distance": moved.distance,
              "welded_normals": normals}
    arrays.update({name: getattr(source, name) for name in SURFACE_OPTIONAL if getattr(source, name) is not None})
    keep_entry(cache_dir, "surface", fields, arrays, {})


# ---- the inside test's bins ----------------------------------------------------------------


def _inside_fields(prepared, face_budget: int) -> dict:
    """What the bins depend on: the prepared mesh (its source bytes, budget) and the grid."""
    return {"mesh": cache_key(prepared.sha256, face_budget), "faces_used": int(prepared.faces_used),
            "work_faces": int(len(prepared.work_faces)), "grid": int(GRID)}


def seed_inside_tester(prepared, face_budget: int, cache_dir=None) -> str:
    """On a hit, the prepared mesh's inside test (`mesh.inside.prepared_inside_tester`) set from
    the cached bins, so MATCH builds none: "hit"; else "miss" (`save_inside_tester` after it)."""
    found = find_entry(cache_dir, "inside", _inside_fields(prepared, face_budget))
    if found is None:
        return "miss"
    try:
        tester = InsideTester(prepared.work_vertices, prepared.work_faces, bins=found[0])
    except (KeyError, ValueError):  # bins of another mesh or a damaged entry: rebuilt
        return "miss"
    remembered(prepared, "inside_tester", lambda: tester)
    return "hit"


def save_inside_tester(prepared, face_budget: int, cache_dir=None) -> None:
    """After a miss, the bins MATCH built written to the cache (nothing when none was built)."""
    tester = kept(prepared, "inside_tester")
    if tester is None:
        return
    keep_entry(cache_dir, "inside", _inside_fields(prepared, face_budget), tester.arrays(), {})
