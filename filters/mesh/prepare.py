"""The offline mesh side (steps GENERATE and FITTING + candidate semantics): any human mesh to a
labelled candidate skeleton, and the cache that lets a later rig of the same mesh skip it.

`prepare_mesh(path)` -> PreparedMesh. Stages (timings in `timings_s`), each one module's step:
load (`io.read_working_mesh`: pymeshlab, clean), decimate (`decimate`, to `face_budget`),
frame (`frame.orient_body`: up among the six signed axes; family-0 cuts across up, legs,
crotch and torso tracked (`torso`, `legs`, `tubes`); facing from legs and feet), candidates
(`skeleton.build_skeleton`: legs -> arms -> shoulders -> assembly, with `march`, `arms`,
`lobe`, `plausibility`, `assembly`), klines (`klines`, per chain), semantics
(`lazyrig.fit.semantics`), symmetry (`symmetry`). Tuning: `thresholds.MESH_THRESHOLDS`.

Chains (CandidateSkeleton.chains), each ordered from where it attaches, attachment first:
  spine     root -> ... -> neck junction   (root: on the spine at the surface-centroid height,
                                            clamped to 2-6 % of height above the crotch, and
                                            below half-way from crotch to neck)
            (neck junction: on the spine at the mean height of the two shoulder points)
  head      neck junction -> ... -> top of the head
  left_arm  neck junction -> shoulder -> upper arm -> elbow -> forearm -> wrist -> hand tip
  right_arm (same)
  left_leg  root -> hip -> thigh -> knee -> shin -> ankle -> foot -> toe
  right_leg (same)
Left is the character's own left (+X of the working frame). Consecutive limb candidates are
about 1 % of body height apart; each carries `radius`, the mean distance of its cross-section
loop (cut perpendicular to the limb's local axis) to the loop's centre, in body heights, so the
narrowing at knees, elbows, wrists and ankles shows in the profile. Synthetic candidates
(root, neck junction, shoulder and hip continuations, head top, foot points, and points
filling any gap longer than 1.5 % of height so that every chain is sampled about every 1 %)
have radius 0 and contour_id -1. Exception: where an arm hangs against the body and is fused
with it, its candidates come from a circle fitted to the arm's lobe of the torso section; they
carry the arm's radius but contour_id -1 (the loop they lie on is the torso's).

Contours (PreparedMesh.contours): family 0 = planes across up (0.5 % of height apart),
1 = planes across the left-right axis (kept when the arms were found with them, T/A poses),
2 = limb re-cuts perpendicular to the local limb axis. Each contour lists the faces of the
working (decimated) mesh it crosses, for skinning; centroids are perimeter-weighted curve
centroids (see lazyrig.mesh.contours). All positions are in the working frame; use
`frame.to_input` for the input's own coordinates and units.
"""
from __future__ import annotations

import contextlib
import hashlib
import io
import json
import os
import time
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from lazyrig import __version__
from lazyrig.arrays_file import ENTRY_SUFFIX, read_arrays, write_arrays
from lazyrig.atomic import write_bytes_atomic
from lazyrig.errors import InputError, LazyrigError, RefusedError
from lazyrig.fit.semantics import JointSemantics, compute_semantics
from lazyrig.mesh import DEFAULT_FACE_BUDGET
from lazyrig.mesh.file_stamp import seed_sha256
from lazyrig.mesh.io import check_readable, file_sha256, read_working_mesh
from lazyrig.mesh.nearest import keep_work_tree
from lazyrig.mesh.refusal import Refusal
from lazyrig.mesh.symmetry import find_mirror_plane
from lazyrig.mesh.thresholds import MESH_THRESHOLDS as TOL
from lazyrig.model.prepared import BodyFrame, CandidateChain, CandidateSkeleton, Contours, ExtraLimb, PreparedMesh

if TYPE_CHECKING:  # the preparation's own modules are imported where it runs: a cached rig does not load them
    from lazyrig.mesh.assembly import Built

PIPELINE_VERSION = "mesh-12"  # bump when results change: invalidates cached results
STEP_HOOKS: list = []  # callables(stage name) told as each stage of prepare_mesh ends (progress display)
LANDMARK_DIGITS = 5  # not tuning: decimals of the landmark heights in params
CACHE_KEY_CHARS = 32  # not tuning: hex characters of a cache entry's name
CACHE_KIND = "mesh"  # the mesh cache's entries: mesh-KEY.arrays (an older version's KEY.npz is read once and saved again as one)
CACHE_FORMAT = "lazyrig-prepared-cache"  # a mesh entry's meta format tag: anything else is not one
SEMANTIC_ARRAYS = ("orientation", "degree", "distance", "magic_number", "chain", "tie_rank", "up", "facing", "left")


def candidate_semantics(positions: np.ndarray, parents: np.ndarray):
    """The shared joint semantics of a candidate tree (working frame: +Y up, +Z front)."""
    return compute_semantics(positions, parents, up=np.array([0.0, 1.0, 0.0]), facing=np.array([0.0, 0.0, 1.0]))


class _Laps:
    """Seconds per stage (rounded), each stage's end told to STEP_HOOKS."""

    def __init__(self) -> None:
        """Start timing now."""
        self.timings: dict[str, float] = {}
        self.t = time.perf_counter()

    def __call__(self, name: str) -> None:
        """Stage `name` ends now: record its seconds and tell the hooks."""
        now = time.perf_counter()
        self.timings[name] = round(now - self.t, 4)
        self.t = now
        for hook in STEP_HOOKS:
            hook(name)


def _chain_lines(built: Built) -> np.ndarray:
    """k-line segments fitted per chain, all chains stacked: (k, 2, 3)."""
    from lazyrig.mesh.klines import fit_klines

    lines = []
    for role, side, ids in built.chains:
        pts = built.positions[ids]
        if len(pts) >= 2:
            kl = fit_klines(pts, k0=max(1, len(pts) // TOL.kline_points_per_segment), tol=TOL.kline_tol,
                            max_steps=TOL.kline_max_steps)
            lines.append(kl.segments)
    return np.concatenate(lines) if lines else np.zeros((0, 2, 3))


def _skeleton(built: Built, semantics, lines: np.ndarray) -> CandidateSkeleton:
    """The built candidates as the prepared mesh's skeleton."""
    return CandidateSkeleton(
        positions=built.positions,
        parents=built.parents,
        radius=built.radius,
        contour_ids=built.contour_ids,
        chains=tuple(CandidateChain(role, side, np.asarray(ids, dtype=np.int64)) for role, side, ids in built.chains),
        semantics=semantics,
        lines=lines,
    )


def _params(face_budget: int, method: str, orientation, built: Built, mirror) -> dict:
    """What the preparation chose and measured (stored with the result, echoed in the report)."""
    return {
        "face_budget": int(face_budget),
        "decimation": method,
        "pipeline_version": PIPELINE_VERSION,
        "lazyrig_version": __version__,
        "facing_source": orientation.facing_source,
        "up_axis": int(orientation.up.axis),
        "up_sign": int(orientation.up.sign),
        "arm_family": int(built.arm_family),
        "arm_angles_deg": [round(a, 2) for a in built.arm_angles_deg],
        "landmarks": {k: round(float(x), LANDMARK_DIGITS) for k, x in built.landmarks.items()},
        "symmetry": mirror.to_params(),
    }


def prepare_mesh(path: str | os.PathLike, *, face_budget: int = DEFAULT_FACE_BUDGET) -> PreparedMesh:
    """Run the whole offline mesh side; RefusedError(path, reason) for a non-humanoid."""
    from lazyrig.mesh.decimate import decimate
    from lazyrig.mesh.frame import orient_body
    from lazyrig.mesh.recut import Mesh
    from lazyrig.mesh.skeleton import build_skeleton

    lap = _Laps()
    mesh = read_working_mesh(path)
    lap("load")
    dv, df, method = decimate(mesh.vertices, mesh.faces, face_budget)
    lap("decimate")
    try:
        orientation = orient_body(dv, df)
        lap("frame")
        mesh_trees = Mesh.build(orientation.work_vertices, df)  # the re-cuts' trees; the vertex tree serves symmetry too
        built, store = build_skeleton(orientation.work_vertices, df, orientation.family0, mesh_trees)
        lap("candidates")
    except Refusal as exc:
        raise RefusedError(str(path), str(exc)) from None
    wv = orientation.work_vertices
    lines = _chain_lines(built)
    lap("klines")
    semantics = candidate_semantics(built.positions, built.parents)
    lap("semantics")
    mirror = find_mirror_plane(wv, df, {role: built.positions[ids] for role, _, ids in built.chains}, tree=mesh_trees.vtree,
                               nearest=built.nearest, corners=mesh_trees.corners, cross=mesh_trees.face_cross())
    lap("symmetry")
    timings = lap.timings
    timings["total"] = round(sum(timings.values()), 4)
    prepared = PreparedMesh(
        source_path=str(path),
        sha256=mesh.sha256,
        faces_in=int(mesh.faces_in),
        faces_used=int(len(df)),
        input_vertices=mesh.vertices,
        input_faces=mesh.faces,
        work_vertices=wv,
        work_faces=df,
        frame=orientation.frame,
        pose=built.pose,
        height=float(orientation.frame.scale),
        contours=store.to_contours(),
        skeleton=_skeleton(built, semantics, lines),
        params=_params(face_budget, method, orientation, built, mirror),
        timings_s=timings,
        extra_limbs=built.extra_limbs,
    )
    keep_work_tree(prepared, mesh_trees.vtree)  # in memory only (lazyrig.memo): the skin asks the same tree
    seed_sha256(prepared, prepared.source_path, mesh.stamp, mesh.sha256)  # the export's source check: no second hash
    return prepared


# --------------------------------------------------------------------------- cache
def _to_arrays(p: PreparedMesh) -> tuple[dict, dict]:
    """A prepared mesh as npz arrays plus JSON metadata."""
    s, c = p.skeleton, p.contours
    arrays = {
        "input_vertices": p.input_vertices, "input_faces": p.input_faces,
        "work_vertices": p.work_vertices, "work_faces": p.work_faces,
        "frame_rotation": p.frame.rotation, "frame_origin": p.frame.origin,
        "c_centroids": c.centroids, "c_normals": c.normals, "c_radius": c.radius, "c_perimeter": c.perimeter,
        "c_area": c.area, "c_closed": c.closed, "c_family": c.family, "c_face_ptr": c.face_ptr, "c_face_ids": c.face_ids,
        "s_positions": s.positions, "s_parents": s.parents, "s_radius": s.radius, "s_contour_ids": s.contour_ids,
        "s_lines": s.lines if s.lines is not None else np.zeros((0, 2, 3)),
    }
    for i, ch in enumerate(s.chains):
        arrays[f"chain_{i}"] = ch.candidate_ids
    for i, limb in enumerate(p.extra_limbs):
        arrays[f"extra_{i}_vertices"] = limb.vertex_ids
    meta = {
        "format": "lazyrig-prepared", "pipeline_version": PIPELINE_VERSION,
        "source_path": p.source_path, "sha256": p.sha256, "faces_in": p.faces_in, "faces_used": p.faces_used,
        "frame_scale": p.frame.scale, "pose": p.pose, "height": p.height,
        "chains": [[ch.role, ch.side] for ch in s.chains], "params": p.params, "timings_s": p.timings_s,
        "extra_limbs": [{"kind": e.kind, "side": e.side, "attach": [float(x) for x in e.attach], "tip": [float(x) for x in e.tip],
                         "length": e.length, "faces": e.faces} for e in p.extra_limbs],
    }
    return arrays, meta


def save_prepared(prepared: PreparedMesh, path: str | os.PathLike, compressed: bool = True) -> None:
    """Write one .npz (arrays + the JSON metadata as `meta_json`), atomically (`lazyrig prepare -o`);
    `compressed=False` stores the arrays as they are (3x the bytes, read in a third of the time);
    read_prepared reads either. The cache's entries are not .npz: `save_cache_entry`."""
    arrays, meta = _to_arrays(prepared)
    arrays["meta_json"] = np.frombuffer(json.dumps(meta).encode("utf-8"), dtype=np.uint8)
    buf = io.BytesIO()
    (np.savez_compressed if compressed else np.savez)(buf, **arrays)
    write_bytes_atomic(path, buf.getvalue())


def read_prepared(path: str | os.PathLike) -> PreparedMesh:
    """Read a file written by save_prepared; InputError if it is not one."""
    try:
        with np.load(path, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
        meta = json.loads(bytes(data["meta_json"]).decode("utf-8"))
    except FileNotFoundError:
        raise InputError(str(path), "no such file") from None
    except Exception as exc:
        raise InputError(str(path), f"not a lazyrig prepared-mesh file ({exc})") from None
    if meta.get("format") != "lazyrig-prepared":
        raise InputError(str(path), "not a lazyrig prepared-mesh file")
    return _from_arrays(data, meta, candidate_semantics(data["s_positions"], data["s_parents"]))


def _from_arrays(data: dict, meta: dict, semantics: JointSemantics) -> PreparedMesh:
    """The prepared mesh back from _to_arrays' arrays and metadata, with its candidates' semantics."""
    frame = BodyFrame(data["frame_rotation"], data["frame_origin"], float(meta["frame_scale"]))
    contours = Contours(
        centroids=data["c_centroids"], normals=data["c_normals"], radius=data["c_radius"],
        perimeter=data["c_perimeter"], area=data["c_area"], closed=data["c_closed"].astype(bool),
        family=data["c_family"], face_ptr=data["c_face_ptr"], face_ids=data["c_face_ids"],
    )
    chains = tuple(CandidateChain(role, int(side), data[f"chain_{i}"]) for i, (role, side) in enumerate(meta["chains"]))
    skeleton = CandidateSkeleton(
        positions=data["s_positions"], parents=data["s_parents"], radius=data["s_radius"],
        contour_ids=data["s_contour_ids"], chains=chains, semantics=semantics, lines=data["s_lines"],
    )
    return PreparedMesh(
        source_path=meta["source_path"], sha256=meta["sha256"], faces_in=int(meta["faces_in"]),
        faces_used=int(meta["faces_used"]), input_vertices=data["input_vertices"], input_faces=data["input_faces"],
        work_vertices=data["work_vertices"], work_faces=data["work_faces"], frame=frame, pose=meta["pose"],
        height=float(meta["height"]), contours=contours, skeleton=skeleton, params=meta["params"],
        timings_s=meta["timings_s"],
        extra_limbs=tuple(ExtraLimb(e["kind"], int(e["side"]), np.asarray(e["attach"]), np.asarray(e["tip"]), float(e["length"]),
                                    int(e["faces"]), data[f"extra_{i}_vertices"]) for i, e in enumerate(meta.get("extra_limbs", []))),
    )


def _semantics_parts(sem: JointSemantics) -> tuple[dict, dict]:
    """The candidates' semantics as exact arrays plus JSON metadata (a cache hit computes none)."""
    arrays = {f"sem_{name}": getattr(sem, name) for name in SEMANTIC_ARRAYS}
    meta = {"chains": [[int(i) for i in c] for c in sem.chains], "collisions": [[int(i) for i in c] for c in sem.collisions],
            "fork": int(sem.fork), "facing_source": str(sem.facing_source), "size": float(sem.size)}
    return arrays, meta


def _semantics_from(data: dict, meta: dict) -> JointSemantics:
    """The semantics back from _semantics_parts."""
    return JointSemantics(
        **{name: data[f"sem_{name}"] for name in SEMANTIC_ARRAYS},
        chains=tuple(tuple(int(i) for i in c) for c in meta["chains"]),
        collisions=tuple(tuple(int(i) for i in c) for c in meta["collisions"]),
        fork=int(meta["fork"]), facing_source=str(meta["facing_source"]), size=float(meta["size"]),
    )


def cache_entry(cache_dir: str | os.PathLike | None, key: str) -> Path:
    """The mesh cache's entry for `key` (`cache_key`): CACHE_KIND-KEY.arrays in the cache folder."""
    return cache_folder(cache_dir) / f"{CACHE_KIND}-{key}{ENTRY_SUFFIX}"


def save_cache_entry(prepared: PreparedMesh, entry: Path, key: str) -> None:
    """Write a mesh cache entry atomically (`lazyrig.arrays_file`: arrays stored as they are, the
    semantics with them); OSError / LazyrigError when it cannot be written."""
    arrays, meta = _to_arrays(prepared)
    sem_arrays, sem_meta = _semantics_parts(prepared.skeleton.semantics)
    write_arrays(entry, {**arrays, **sem_arrays}, {**meta, "format": CACHE_FORMAT, "check": key, "semantics": sem_meta})


def read_cache_entry(entry: Path, key: str) -> PreparedMesh | None:
    """The prepared mesh of a mesh cache entry (views of the mapped file: no inflating, no copy, no
    semantics recomputed), or None when it is missing, damaged or not the entry of `key`."""
    found = read_arrays(entry)
    if found is None:
        return None
    data, meta = found
    if meta.get("format") != CACHE_FORMAT or meta.get("check") != key:
        return None
    try:
        return _from_arrays(data, meta, _semantics_from(data, meta["semantics"]))
    except (KeyError, TypeError, ValueError):  # an entry that does not hold a prepared mesh: rebuilt
        return None


def default_cache_dir() -> Path:
    """$LAZYRIG_CACHE_DIR, else ~/.cache/lazyrig."""
    env = os.environ.get("LAZYRIG_CACHE_DIR")
    return Path(env) if env else Path.home() / ".cache" / "lazyrig"


def cache_folder(cache_dir: str | os.PathLike | None = None) -> Path:
    """The cache directory: `cache_dir`, else the default (`default_cache_dir`)."""
    return Path(cache_dir) if cache_dir is not None else default_cache_dir()


def cache_key(sha256: str, face_budget: int) -> str:
    """Content hash + parameters + tool version: any change gives a new entry."""
    text = json.dumps({"sha256": sha256, "face_budget": int(face_budget), "pipeline": PIPELINE_VERSION, "version": __version__}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:CACHE_KEY_CHARS]


def _older_entry(older: Path, entry: Path, key: str) -> PreparedMesh | None:
    """The KEY.npz an earlier version wrote for the same key (same pipeline, same results), read
    once and stored again as `entry`; None when there is none or it does not read."""
    if not older.is_file():
        return None
    try:
        hit = read_prepared(older)
    except InputError:
        return None
    with contextlib.suppress(OSError, LazyrigError):
        save_cache_entry(hit, entry, key)
    return hit


def prepare_cached(path: str | os.PathLike, cache_dir: str | os.PathLike | None = None, *,
                   face_budget: int = DEFAULT_FACE_BUDGET) -> PreparedMesh:
    """prepare_mesh with a cache keyed by the mesh's content sha256, params and version.

    A hit returns the stored result (timings_s then has "cache_hit": 1.0 and the lookup time)."""
    p = Path(path)
    check_readable(p)
    t0 = time.perf_counter()
    key = cache_key(file_sha256(p), face_budget)
    entry = cache_entry(cache_dir, key)
    hit = read_cache_entry(entry, key)  # None when missing; a damaged entry is recomputed and overwritten
    if hit is None:
        hit = _older_entry(cache_folder(cache_dir) / f"{key}.npz", entry, key)
    if hit is not None:
        timings = {"cache_hit": 1.0, "cache_load": round(time.perf_counter() - t0, 4)}
        return PreparedMesh(**{**hit.__dict__, "source_path": str(path), "timings_s": timings})
    prepared = prepare_mesh(p, face_budget=face_budget)
    try:
        save_cache_entry(prepared, entry, key)
    except (OSError, LazyrigError):
        pass  # an unwritable cache never fails the prepare
    return prepared
