"""The online disk caches (lazyrig.pipeline.online_cache): a hit gives the bytes a miss makes,
a changed motion or skeleton misses, a corrupt entry is rebuilt, --no-cache bypasses them."""
from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest

from lazyrig.cli.main import main
from lazyrig.formats.motion_io import read_motion
from lazyrig.memo import forget
from lazyrig.mesh import DEFAULT_FACE_BUDGET
from lazyrig.pipeline import online_cache
from lazyrig.pipeline.online_cache import cached_motion, cached_skin
from lazyrig.pipeline.rig import rig_mesh
from lazyrig.sample import write_sample
from lazyrig.skin.attach import skin_prepared


@pytest.fixture(scope="module")
def sample(tmp_path_factory):
    d = tmp_path_factory.mktemp("online_disk")
    return d, write_sample(d / "sample", pose="A")


def _rig(out: Path, mesh, motion, cache: Path, *extra) -> dict:
    """One `lazyrig rig` run: its timings and the bytes it wrote (report without timings)."""
    glb, fbx, rep = out.with_suffix(".glb"), out.with_suffix(".fbx"), out.with_suffix(".json")
    assert main(["rig", str(mesh), str(motion), "-o", str(glb), "-o", str(fbx), "--report", str(rep),
                 "--cache-dir", str(cache), *extra]) == 0
    report = json.loads(rep.read_text())
    timings = report.pop("timings_s")
    text = json.dumps(report, sort_keys=True).replace(str(out), "OUT")  # the outputs' own names differ
    return {"timings": timings, "bytes": (glb.read_bytes(), fbx.read_bytes(), text)}


ENTRY_KINDS = ("motion", "skin", "skinmesh", "surface", "inside", "retarget", "fit")  # every online entry's kind


def _entries(cache: Path, kind: str) -> list[Path]:
    return sorted(cache.glob(f"{kind}-*{online_cache.ENTRY_SUFFIX}"))


def test_a_hit_gives_the_bytes_of_a_miss(sample, tmp_path):
    d, paths = sample
    cache = tmp_path / "cache"
    first = _rig(tmp_path / "a", paths["mesh"], paths["motion"], cache)
    kinds = ("motion_cache", "skin_cache", "surface_cache", "retarget_cache", "fit_cache")
    assert tuple(first["timings"][k] for k in kinds) == ("miss",) * 5
    assert first["timings"]["skin_mesh_cache"] == first["timings"]["inside_cache"] == "miss"
    assert [len(_entries(cache, kind)) for kind in ENTRY_KINDS] == [1] * len(ENTRY_KINDS)
    forget()  # a fresh process: nothing kept in memory
    again = _rig(tmp_path / "b", paths["mesh"], paths["motion"], cache)
    assert tuple(again["timings"][k] for k in kinds) == ("hit",) * 5
    assert again["timings"]["inside_cache"] == "unused", "the fit was a hit: no inside test"
    off = _rig(tmp_path / "c", paths["mesh"], paths["motion"], tmp_path / "unused", "--no-cache")
    assert tuple(off["timings"][k] for k in kinds + ("skin_mesh_cache", "inside_cache")) == ("off",) * 7
    assert not (tmp_path / "unused").exists(), "--no-cache writes no cache"
    assert first["bytes"] == again["bytes"] == off["bytes"]


def test_a_textured_surface_is_never_cached(sample, tmp_path):
    """A source with materials may read MTL and texture files its own bytes do not cover: re-read every time."""
    paths = write_sample(tmp_path / "s", pose="A", textured=True)
    cache = tmp_path / "cache"
    first = _rig(tmp_path / "a", paths["textured_mesh"], paths["motion"], cache)
    forget()
    again = _rig(tmp_path / "b", paths["textured_mesh"], paths["motion"], cache)
    assert first["timings"]["surface_cache"] == again["timings"]["surface_cache"] == "miss"
    assert not _entries(cache, "surface")
    assert first["bytes"] == again["bytes"]


def test_a_hit_holds_the_reading_exactly(sample, tmp_path):
    d, paths = sample
    fresh = read_motion(paths["motion"])
    miss, how, save = cached_motion(paths["motion"], cache_dir=tmp_path)
    assert cached_motion(paths["motion"], cache_dir=tmp_path)[1] == "miss", "nothing written before the save"
    save()
    hit, how2, none = cached_motion(paths["motion"], cache_dir=tmp_path)
    assert (how, how2, none) == ("miss", "hit", None)
    for a in (miss, hit):
        assert (a.format, a.path, a.sha256, a.amc_path, a.warnings) == (fresh.format, fresh.path, fresh.sha256,
                                                                         fresh.amc_path, fresh.warnings)
        assert a.motion.skeleton.names == fresh.motion.skeleton.names
        assert a.motion.frame_time == fresh.motion.frame_time
        for name in ("rotations", "root_translation"):
            x, y = getattr(a.motion, name), getattr(fresh.motion, name)
            assert x.dtype == y.dtype and np.array_equal(x.view(np.uint8), y.view(np.uint8))
        assert np.array_equal(a.motion.skeleton.offsets, fresh.motion.skeleton.offsets)


def test_a_changed_motion_misses(sample, tmp_path):
    d, paths = sample
    motion = tmp_path / "walk.bvh"
    text = Path(paths["motion"]).read_text()
    motion.write_text(text)
    _, how, save = cached_motion(motion, cache_dir=tmp_path / "cache")
    save()
    assert how == "miss" and cached_motion(motion, cache_dir=tmp_path / "cache")[1] == "hit"
    motion.write_text(text + "\n")
    _, how, save = cached_motion(motion, cache_dir=tmp_path / "cache")
    save()
    assert how == "miss", "other bytes: another entry"
    assert len(_entries(tmp_path / "cache", "motion")) == 2


def test_a_changed_skeleton_misses(sample, tmp_path):
    d, paths = sample
    run = rig_mesh(str(paths["mesh"]), str(paths["motion"]), cache_dir=str(tmp_path / "cache"))
    prepared, fit = run.prepared, run.fit
    assert cached_skin(prepared, fit, "gaussian", DEFAULT_FACE_BUDGET, tmp_path / "skin")[1] == "miss"
    assert cached_skin(prepared, fit, "gaussian", DEFAULT_FACE_BUDGET, tmp_path / "skin")[1] == "hit"

    class Moved:
        positions = fit.positions.copy()
        parents, roles = fit.parents, fit.roles

    Moved.positions[5, 1] += 1e-12  # the least change of one joint
    skin, how = cached_skin(prepared, Moved, "gaussian", DEFAULT_FACE_BUDGET, tmp_path / "skin")
    assert how == "miss"
    fresh = skin_prepared(prepared, Moved.positions, Moved.parents, Moved.roles)
    assert np.array_equal(skin.weights, fresh.weights) and np.array_equal(skin.joints, fresh.joints)
    assert cached_skin(prepared, fit, "heat", DEFAULT_FACE_BUDGET, tmp_path / "skin")[1] == "miss", "another method"
    assert cached_skin(prepared, fit, "gaussian", 1000, tmp_path / "skin")[1] == "miss", "another face budget"


@pytest.mark.parametrize("damage", ["truncate", "garbage", "foreign"])
def test_a_corrupt_entry_is_rebuilt(sample, tmp_path, damage):
    d, paths = sample
    cache = tmp_path / "cache"
    good = _rig(tmp_path / "a", paths["mesh"], paths["motion"], cache)
    for entry in [e for kind in ENTRY_KINDS for e in _entries(cache, kind)]:
        if damage == "truncate":
            entry.write_bytes(entry.read_bytes()[: entry.stat().st_size // 2])
        elif damage == "garbage":
            entry.write_bytes(os.urandom(1000))
        else:  # a readable entry that is not this one: another kind's, under this name
            online_cache.save_entry(entry, "other", "x", {"a": np.zeros(3)}, {})
    forget()
    again = _rig(tmp_path / "b", paths["mesh"], paths["motion"], cache)
    kinds = ("motion_cache", "skin_cache", "skin_mesh_cache", "surface_cache", "inside_cache", "retarget_cache", "fit_cache")
    assert tuple(again["timings"][k] for k in kinds) == ("miss",) * 7
    assert again["bytes"] == good["bytes"]
    forget()
    assert _rig(tmp_path / "c", paths["mesh"], paths["motion"], cache)["timings"]["skin_cache"] == "hit", "rewritten"
    for entry in _entries(cache, "skin"):
        entry.unlink()
    forget()
    assert _rig(tmp_path / "d", paths["mesh"], paths["motion"], cache)["timings"]["skin_mesh_cache"] == "hit", "rewritten"


def test_a_hit_brings_the_motions_analysis(sample, tmp_path):
    """The analysis stored with the reading is the one analyse_motion makes: every field, its
    type, dtype and bits; a reading cached without one is analysed afresh."""
    import dataclasses

    from lazyrig.fit.motion_anatomy import analyse_motion
    from lazyrig.memo import kept

    d, paths = sample
    loaded, how, save = cached_motion(paths["motion"], cache_dir=tmp_path)
    assert how == "miss" and kept(loaded.motion, "anatomy") is None
    online_cache.motion_anatomy(loaded)
    save()
    forget()
    again, how, _ = cached_motion(paths["motion"], cache_dir=tmp_path)
    stored, fresh = kept(again.motion, "anatomy"), analyse_motion(again.motion.skeleton, again.motion, again.path)
    assert how == "hit" and stored is not None and online_cache.motion_anatomy(again) is stored
    for a, b in ((stored, fresh), (stored.semantics, fresh.semantics)):
        for f in dataclasses.fields(a):
            x, y = getattr(a, f.name), getattr(b, f.name)
            if f.name == "semantics":
                continue
            assert type(x) is type(y), f.name
            if isinstance(x, np.ndarray):
                assert x.dtype == y.dtype and x.shape == y.shape and x.tobytes() == y.tobytes(), f.name
            else:
                assert x == y and (not isinstance(x, dict) or list(x) == list(y)), f.name
    bare = tmp_path / "bare"
    plain, _, save = cached_motion(paths["motion"], cache_dir=bare)
    save()  # written before any analysis: the reading alone
    forget()
    assert kept(cached_motion(paths["motion"], cache_dir=bare)[0].motion, "anatomy") is None


def test_cached_inside_bins_are_the_built_ones(sample, tmp_path):
    """The inside test from cached bins is the one MATCH builds (same bins, same answers); bins of
    another mesh are refused."""
    from lazyrig.mesh.inside import InsideTester, prepared_inside_tester

    d, paths = sample
    run = rig_mesh(str(paths["mesh"]), str(paths["motion"]), cache_dir=str(tmp_path / "cache"))
    prepared = run.prepared
    built = InsideTester(prepared.work_vertices, prepared.work_faces)
    assert online_cache.seed_inside_tester(prepared, DEFAULT_FACE_BUDGET, tmp_path / "cache") == "hit"
    seeded = prepared_inside_tester(prepared)
    assert all(np.array_equal(a, b) for a, b in zip(built.arrays().values(), seeded.arrays().values()))
    points = np.random.default_rng(6).uniform(prepared.work_vertices.min(0), prepared.work_vertices.max(0), (500, 3))
    assert np.array_equal(built(points), seeded(points))
    with pytest.raises(ValueError):
        InsideTester(prepared.work_vertices, prepared.work_faces[:10], bins=built.arrays())


def test_a_code_change_gives_another_entry(sample, tmp_path, monkeypatch):
    d, paths = sample
    first = online_cache.entry_path(tmp_path, "motion", {"a": 1})
    monkeypatch.setattr(online_cache, "code_fingerprint", lambda: "edited")
    assert online_cache.entry_path(tmp_path, "motion", {"a": 1}) != first


def test_an_entry_holds_its_arrays_exactly(tmp_path):
    rng = np.random.default_rng(2)
    arrays = {"f8": rng.normal(size=(5, 7, 3, 3)), "f4": rng.normal(size=(9, 4)).astype(np.float32),
              "u2": rng.integers(0, 60000, size=(11, 4)).astype(np.uint16), "b": rng.random(13) > 0.5,
              "empty": np.zeros((0, 3)), "strided": rng.normal(size=(6, 6))[::2, 1:], "scalar": np.array(3.5),
              "fortran": np.asfortranarray(rng.normal(size=(4, 5))), "big_endian": rng.normal(size=7).astype(">f8")}
    arrays["f8"][0, 0, 0, 0] = -0.0
    path = tmp_path / "e.arrays"
    online_cache.save_entry(path, "test", "c", arrays, {"note": "x"})
    text = path.read_bytes()[len(online_cache.ENTRY_MAGIC) + online_cache.HEADER_LENGTH_BYTES:]
    head = text[: json.JSONDecoder().raw_decode(text.decode("latin-1"))[1]]
    joined = bytearray(online_cache.ENTRY_MAGIC + len(head).to_bytes(online_cache.HEADER_LENGTH_BYTES, "little") + head)
    start = -(-len(joined) // online_cache.ENTRY_ALIGN) * online_cache.ENTRY_ALIGN
    for name, (_, _, offset) in json.loads(head)["arrays"].items():  # the layout as first written: one joined buffer
        joined += b"\0" * (start + offset - len(joined)) + arrays[name].tobytes()
    assert path.read_bytes() == bytes(joined), "written in pieces, the same bytes"
    got, meta = online_cache.load_entry(path, "test", "c")
    assert meta["note"] == "x" and set(got) == set(arrays)
    for name, a in arrays.items():
        b = got[name]
        assert b.dtype == a.dtype and b.shape == a.shape
        assert np.ascontiguousarray(a).tobytes() == b.tobytes()
        assert b.flags.writeable and b.flags.aligned
    assert online_cache.load_entry(path, "test", "other check") is None
    assert online_cache.load_entry(path, "other kind", "c") is None
    assert online_cache.load_entry(tmp_path / "missing.arrays", "test", "c") is None


def test_the_frames_miss_for_another_motion_or_skeleton(sample, tmp_path):
    """The retarget entry: the frames a miss made, bit for bit, for the same mesh, motion, fitted
    skeleton and skin method; another motion file, a moved joint or another method misses."""
    from lazyrig.pipeline.retarget_cache import cached_pose, save_pose

    d, paths = sample
    run = rig_mesh(str(paths["mesh"]), str(paths["motion"]), cache_dir=str(tmp_path / "cache"))
    prepared, fit, loaded = run.prepared, run.fit, run.loaded_motion
    pose = (run.rigged.anim_rotations, run.rigged.anim_translations, run.rigged.metadata["root_scale"])
    cache = tmp_path / "frames"
    assert cached_pose(prepared, loaded, fit, "gaussian", DEFAULT_FACE_BUDGET, cache) == (None, "miss")
    save_pose(prepared, loaded, fit, "gaussian", DEFAULT_FACE_BUDGET, pose, cache)
    hit, how = cached_pose(prepared, loaded, fit, "gaussian", DEFAULT_FACE_BUDGET, cache)
    assert how == "hit" and hit[2] == pose[2]
    for x, y in zip(hit[:2], pose[:2]):
        assert x.dtype == y.dtype and x.shape == y.shape and x.tobytes() == y.tobytes()
    assert cached_pose(prepared, loaded, fit, "heat", DEFAULT_FACE_BUDGET, cache)[1] == "miss", "another method"
    other = read_motion(paths["motion"])
    moved_file = tmp_path / "again.bvh"
    moved_file.write_bytes(Path(paths["motion"]).read_bytes())
    assert cached_pose(prepared, read_motion(moved_file), fit, "gaussian", DEFAULT_FACE_BUDGET, cache)[1] == "miss"
    assert cached_pose(prepared, other, fit, "gaussian", DEFAULT_FACE_BUDGET, cache)[1] == "hit", "the same file read again"

    class Moved:
        positions = fit.positions.copy()
        parents, roles, landmarks = fit.parents, fit.roles, fit.landmarks

    Moved.positions[5, 1] += 1e-12  # the least change of one joint
    assert cached_pose(prepared, loaded, Moved, "gaussian", DEFAULT_FACE_BUDGET, cache)[1] == "miss"


def test_a_fit_hit_is_the_fit_a_miss_makes(sample, tmp_path):
    """The fit entry: every SkeletonFit field and its landmarks', type, dtype and bits; another
    match mode or motion file misses, a damaged entry is not trusted."""
    import dataclasses

    from lazyrig.pipeline.fit_cache import cached_fit, save_fit

    d, paths = sample
    run = rig_mesh(str(paths["mesh"]), str(paths["motion"]), use_cache=False)
    prepared, fit, loaded = run.prepared, run.fit, run.loaded_motion
    cache = tmp_path / "fits"
    assert cached_fit(prepared, loaded, fit.anatomy, "default", DEFAULT_FACE_BUDGET, cache) is None
    save_fit(prepared, loaded, "default", DEFAULT_FACE_BUDGET, fit, cache)
    hit = cached_fit(prepared, loaded, fit.anatomy, "default", DEFAULT_FACE_BUDGET, cache)
    assert hit is not None and hit.anatomy is fit.anatomy

    def same(x, y, name):
        assert type(x) is type(y), name
        if isinstance(x, np.ndarray):
            assert x.dtype == y.dtype and x.shape == y.shape and x.tobytes() == y.tobytes(), name
        elif isinstance(x, dict):
            assert list(x) == list(y), name
            for k in x:
                same(x[k], y[k], f"{name}.{k}")
        elif isinstance(x, float):
            assert x.hex() == y.hex(), name
        else:
            assert x == y, name

    for f in dataclasses.fields(fit):
        if f.name not in ("anatomy", "landmarks"):
            same(getattr(hit, f.name), getattr(fit, f.name), f.name)
    for f in dataclasses.fields(fit.landmarks):
        if f.name not in ("symmetry", "segments"):  # symmetry: JSON gives lists for tuples; both compared below
            same(getattr(hit.landmarks, f.name), getattr(fit.landmarks, f.name), f.name)
    assert json.dumps(hit.landmarks.symmetry) == json.dumps(fit.landmarks.symmetry)
    # segments: the chain segments a miss kept from the mesh's evidence (a per-mesh memo); the
    # entry does not store them, and a hit makes them from its chains when asked: the same answers
    assert fit.landmarks.segments is not None and hit.landmarks.segments is None
    probe = np.asarray(fit.positions, dtype=np.float64)
    for a, b in zip(hit.landmarks.nearest_chain_point(probe), fit.landmarks.nearest_chain_point(probe)):
        same(a, b, "nearest_chain_point")
    assert cached_fit(prepared, loaded, fit.anatomy, "seed", DEFAULT_FACE_BUDGET, cache) is None, "another mode"
    moved = tmp_path / "again.bvh"
    moved.write_bytes(Path(paths["motion"]).read_bytes())
    assert cached_fit(prepared, read_motion(moved), fit.anatomy, "default", DEFAULT_FACE_BUDGET, cache) is None
    for entry in _entries(cache, "fit"):
        online_cache.save_entry(entry, "fit", "x", {"a": np.zeros(3)}, {})  # readable, not this fit's
    assert cached_fit(prepared, loaded, fit.anatomy, "default", DEFAULT_FACE_BUDGET, cache) is None
