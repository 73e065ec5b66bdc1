"""The caches' size bound: an exceeded limit evicts the least recently used entries first, a hit
refreshes its entry, a run's own entries and other files are kept, and the limit's settings."""
from __future__ import annotations

import os
import time

import numpy as np
import pytest

from lazyrig.cli.main import main
from lazyrig.errors import InputError
from lazyrig.pipeline import cache_limit as cl
from lazyrig.pipeline.online_cache import load_entry, save_entry
from lazyrig.sample import write_sample

HEX = "0123456789abcdef" * 2  # 32 hex characters: an entry's key


def _entry(folder, name: str, size: int, age_s: float):
    """A file of `size` bytes named `name`, last modified `age_s` seconds ago."""
    path = folder / name
    path.write_bytes(b"\0" * size)
    stamp = time.time() - age_s
    os.utime(path, (stamp, stamp))
    return path


def test_an_exceeded_limit_evicts_the_oldest_entries_first(tmp_path):
    old = _entry(tmp_path, f"{HEX}.npz", 400, 300)
    older = _entry(tmp_path, f"motion-{HEX}.arrays", 300, 400)
    recent = _entry(tmp_path, f"skin-{HEX}.arrays", 200, 100)
    foreign = _entry(tmp_path, "notes.txt", 5000, 1000)  # not an entry: never counted nor deleted
    partial = _entry(tmp_path, f"{HEX}.npz.tmp123", 5000, 1000)  # a write in progress
    assert cl.bound_cache(tmp_path, 1000) == []  # 900 bytes of entries: under the limit
    assert cl.bound_cache(tmp_path, 500) == [older, old]  # oldest first, until 200 <= 500
    assert recent.exists() and foreign.exists() and partial.exists()
    assert cl.bound_cache(tmp_path, None) == [] and recent.exists()  # no limit


def test_the_runs_own_entries_are_kept_whatever_the_limit(tmp_path):
    old = _entry(tmp_path, f"{HEX}.npz", 400, 300)
    own = _entry(tmp_path, f"skin-{HEX}.arrays", 600, 0)
    assert cl.bound_cache(tmp_path, 100, keep_since=time.time() - 10) == [old]
    assert own.exists()


def test_a_hit_refreshes_its_entry_so_others_go_first(tmp_path):
    first, second = tmp_path / f"motion-{HEX}.arrays", tmp_path / f"skin-{HEX}.arrays"
    for path in (first, second):
        save_entry(path, path.name.split("-")[0], "check", {"a": np.arange(1000.0)}, {})
    stamp = time.time() - 500
    os.utime(first, (stamp, stamp))
    os.utime(second, (stamp + 100, stamp + 100))  # first is the older
    assert load_entry(first, "motion", "check") is not None  # a hit: first is now the newest
    limit = first.stat().st_size + 10
    assert cl.bound_cache(tmp_path, limit) == [second]
    assert first.exists()


def test_the_limit_from_the_default_the_environment_or_the_option(monkeypatch):
    monkeypatch.delenv(cl.CACHE_LIMIT_ENV, raising=False)
    assert cl.cache_limit_bytes() == int(cl.DEFAULT_CACHE_LIMIT_MB * cl.MB)
    monkeypatch.setenv(cl.CACHE_LIMIT_ENV, "1.5")
    assert cl.cache_limit_bytes() == int(1.5 * cl.MB)
    assert cl.cache_limit_bytes(3) == 3 * cl.MB  # the option wins
    monkeypatch.setenv(cl.CACHE_LIMIT_ENV, "0")
    assert cl.cache_limit_bytes() is None  # 0: no limit
    for bad in ("lots", "-1", "nan"):
        monkeypatch.setenv(cl.CACHE_LIMIT_ENV, bad)
        with pytest.raises(InputError, match=cl.CACHE_LIMIT_ENV):
            cl.cache_limit_bytes()
    with pytest.raises(InputError, match="--cache-limit"):
        cl.cache_limit_bytes(-2)


def test_a_rig_over_the_limit_evicts_what_it_did_not_use(tmp_path, monkeypatch):
    """A second rig of the same mesh with a motion file of another name (a motion-cache miss) and
    a limit of 1 kB: the other scan's entries, the first motion's reading, fit and frames and the
    skin's mesh-only pieces (unused: the weights were a hit) go; the mesh, skin and surface and
    inside-test entries the run used (hits, refreshed) and the new motion's reading, fit and frames stay."""
    monkeypatch.delenv(cl.CACHE_LIMIT_ENV, raising=False)
    paths = write_sample(tmp_path / "sample", pose="A")
    cache = tmp_path / "cache"
    rig = ["rig", str(paths["mesh"]), "--cache-dir", str(cache)]
    assert main(rig + ["--motion", str(paths["motion"]), "-o", str(tmp_path / "a.glb"), "--cache-limit", "0"]) == 0
    first = {p.name for p in cache.iterdir()}
    kinds = sorted(name.split("-")[0] if name.endswith(".arrays") else "mesh" for name in first)
    assert kinds == ["fit", "inside", "mesh", "motion", "retarget", "skin", "skinmesh", "surface"]
    for p in cache.iterdir():  # all of it used long ago
        os.utime(p, (time.time() - 500, time.time() - 500))
    stale = [_entry(cache, f"{HEX[:-1]}{k}.npz", 20_000, 1000 + k) for k in range(3)]  # another scan's
    again = tmp_path / "again.bvh"
    again.write_bytes(paths["motion"].read_bytes())
    monkeypatch.setenv(cl.CACHE_LIMIT_ENV, "0.001")
    assert main(rig + ["--motion", str(again), "-o", str(tmp_path / "b.glb")]) == 0
    assert not any(p.exists() for p in stale)
    left = {p.name for p in cache.iterdir()}
    unused = {n for n in first if n.startswith(("motion-", "skinmesh-", "retarget-", "fit-"))}
    assert not unused & left and first - unused <= left  # used (hits) by the second run: kept
    assert sorted(n.split("-")[0] for n in left - first) == ["fit", "motion", "retarget"]  # the new motion's
    assert (tmp_path / "b.glb").stat().st_size == (tmp_path / "a.glb").stat().st_size  # the same rig (clip named "again")
