"""The skin's mesh-only pieces on disk (lazyrig.pipeline.skin_mesh_cache): a new skeleton on a
cached mesh in a fresh process reads them (the weights' bits those of a miss), a corrupt entry
is rebuilt, --no-cache bypasses it, bone heat does not use it, the size bound knows its name."""
from __future__ import annotations

import json
import os
import time
from pathlib import Path

import numpy as np
import pytest

from lazyrig.cli.main import main
from lazyrig.memo import forget, kept, remembered
from lazyrig.mesh import DEFAULT_FACE_BUDGET
from lazyrig.pipeline import cache_limit as cl
from lazyrig.pipeline import online_cache
from lazyrig.pipeline import skin_mesh_cache as smc
from lazyrig.pipeline.rig import rig_mesh
from lazyrig.sample import write_sample
from lazyrig.skin.attach import skin_prepared

HEX = "0123456789abcdef" * 2  # 32 hex characters: an entry's key


@pytest.fixture(scope="module")
def rigged(tmp_path_factory):
    d = tmp_path_factory.mktemp("skin_mesh")
    paths = write_sample(d / "sample", pose="A")
    run = rig_mesh(str(paths["mesh"]), str(paths["motion"]), cache_dir=str(d / "rigcache"))
    return paths, run.prepared, run.fit


def _moved(fit, dy: float):
    """A fitted skeleton with one joint moved by dy: a skeleton no skin entry holds."""
    class Moved:
        positions = fit.positions.copy()
        parents, roles = fit.parents, fit.roles

    Moved.positions[5, 1] += dy
    return Moved


def _same(a, b) -> bool:
    return a.dtype == b.dtype and a.shape == b.shape and np.array_equal(a.view(np.uint8), b.view(np.uint8))


def _entries(cache: Path) -> list[Path]:
    return sorted(cache.glob(f"{smc.KIND}-*{online_cache.ENTRY_SUFFIX}"))


def test_a_hit_gives_the_pieces_and_weights_of_a_miss(rigged, tmp_path):
    _, prepared, fit = rigged
    forget(prepared)  # a fresh process: nothing kept in memory
    skin, how = smc.skin_through_mesh_cache(prepared, _moved(fit, 1e-3), "gaussian", DEFAULT_FACE_BUDGET, tmp_path)
    made = kept(prepared, "gaussian_labels")
    made_step, made_normals = kept(prepared, "smoothing_step"), kept(prepared, "input_normals")
    made_edges, made_starts = kept(prepared, "edge_lengths"), kept(prepared, "limb_starts")
    assert how == "miss" and len(_entries(tmp_path)) == 1 and made_step is not None and made_normals is not None
    assert smc.seed_skin_mesh(prepared, DEFAULT_FACE_BUDGET, tmp_path) == "unused", "kept in memory: no read"
    forget(prepared)
    other = _moved(fit, 2e-3)
    again, how = smc.skin_through_mesh_cache(prepared, other, "gaussian", DEFAULT_FACE_BUDGET, tmp_path)
    assert how == "hit"
    seeded = kept(prepared, "gaussian_labels")
    assert all(_same(x, y) for x, y in zip(made, seeded)), "labels, widths and points: their dtype and bits"
    step = kept(prepared, "smoothing_step")
    assert step is not made_step and step.own_first == made_step.own_first, "the operator read back, not remade"
    assert all(_same(getattr(step, k), getattr(made_step, k)) for k in ("indptr", "indices", "data", "by_size"))
    assert _same(kept(prepared, "input_normals"), made_normals)
    assert _same(kept(prepared, "edge_lengths"), made_edges)
    got_starts = kept(prepared, "limb_starts")
    assert [r for r, _ in got_starts] == [r for r, _ in made_starts] and len(made_starts) == 2
    for (_, (p, a, r)), (_, (q, b, s)) in zip(got_starts, made_starts):
        assert _same(p, q) and _same(a, b) and r == s and type(r) is type(s)
    assert kept(prepared, "input_connected") is True
    forget(prepared)
    fresh = skin_prepared(prepared, other.positions, other.parents, other.roles)
    assert _same(again.joints, fresh.joints) and _same(again.weights, fresh.weights) and _same(again.labels, fresh.labels)
    forget(prepared)
    assert smc.skin_through_mesh_cache(prepared, other, "heat", DEFAULT_FACE_BUDGET, tmp_path)[1] == "unused"
    assert smc.seed_skin_mesh(prepared, 1000, tmp_path) == "miss", "another face budget: another entry"


@pytest.mark.parametrize("damage", ["truncate", "garbage", "foreign", "short"])
def test_a_corrupt_entry_is_rebuilt(rigged, tmp_path, damage):
    _, prepared, fit = rigged
    forget(prepared)
    good = smc.skin_through_mesh_cache(prepared, _moved(fit, 1e-3), "gaussian", DEFAULT_FACE_BUDGET, tmp_path)[0]
    (entry,) = _entries(tmp_path)
    if damage == "truncate":
        entry.write_bytes(entry.read_bytes()[: entry.stat().st_size // 2])
    elif damage == "garbage":
        entry.write_bytes(os.urandom(1000))
    elif damage == "foreign":  # a readable entry of another kind under this name
        online_cache.save_entry(entry, "skin", "x", {"labels": np.zeros(3)}, {})
    else:  # this kind and check, but the pieces of a smaller mesh
        fields = smc._fields(prepared, DEFAULT_FACE_BUDGET)
        online_cache.save_entry(entry, smc.KIND, online_cache.entry_digest(fields),
                                {"labels": np.zeros(3, np.int8), "sigma": np.ones(3)},
                                {"labels_dtype": "<i8", "connected": True})
    forget(prepared)
    assert smc.seed_skin_mesh(prepared, DEFAULT_FACE_BUDGET, tmp_path) == "miss"
    assert kept(prepared, "gaussian_labels") is None, "nothing seeded from a damaged entry"
    again, how = smc.skin_through_mesh_cache(prepared, _moved(fit, 1e-3), "gaussian", DEFAULT_FACE_BUDGET, tmp_path)
    assert how == "miss" and _same(again.weights, good.weights) and _same(again.joints, good.joints)
    forget(prepared)
    assert smc.seed_skin_mesh(prepared, DEFAULT_FACE_BUDGET, tmp_path) == "hit", "rewritten"


class _Piecewise:
    """A stand-in prepared mesh of several shells (weakly referable, as the memo needs)."""

    sha256, faces_used = "ab" * 32, 7

    def __init__(self, n: int):
        self.input_vertices = np.arange(3.0 * n).reshape(n, 3)
        self.work_vertices = self.input_vertices[: n // 2]
        self.frame = self

    def to_working(self, points):
        return points * 0.5


def test_shells_are_stored_narrow_and_given_back_in_their_own_type(tmp_path):
    n = 600
    mesh = _Piecewise(n)
    labels = np.arange(n, dtype=np.int64) % 9
    sigma = np.linspace(0.01, 0.2, n)
    shells = np.arange(n, dtype=np.int64) // 2  # 300 shells: int16 on disk
    remembered(mesh, "gaussian_labels", lambda: (mesh.to_working(mesh.input_vertices), labels, sigma))
    remembered(mesh, "input_connected", lambda: False)
    remembered(mesh, "input_shells", lambda: shells)
    smc.save_skin_mesh(mesh, DEFAULT_FACE_BUDGET, tmp_path)
    (entry,) = _entries(tmp_path)
    arrays, meta = online_cache.load_entry(entry, smc.KIND, online_cache.entry_digest(smc._fields(mesh, DEFAULT_FACE_BUDGET)))
    assert (arrays["labels"].dtype, arrays["shells"].dtype) == (np.int8, np.int16)
    forget(mesh)
    assert smc.seed_skin_mesh(mesh, DEFAULT_FACE_BUDGET, tmp_path) == "hit"
    pts, got_labels, got_sigma = kept(mesh, "gaussian_labels")
    assert _same(got_labels, labels) and _same(got_sigma, sigma) and _same(kept(mesh, "input_shells"), shells)
    assert _same(pts, mesh.to_working(mesh.input_vertices)) and kept(mesh, "input_connected") is False
    fields = smc._fields(mesh, DEFAULT_FACE_BUDGET)
    online_cache.save_entry(entry, smc.KIND, online_cache.entry_digest(fields),
                            {**arrays, "shells": arrays["shells"][:-1]}, meta)
    forget(mesh)
    assert smc.seed_skin_mesh(mesh, DEFAULT_FACE_BUDGET, tmp_path) == "miss", "shells of another mesh"


def test_a_new_skeleton_in_a_fresh_run_reads_the_pieces_and_no_cache_bypasses(rigged, tmp_path):
    paths, _, _ = rigged
    cache = tmp_path / "cache"

    def rig(name: str, *extra) -> tuple[dict, tuple]:
        out = tmp_path / name
        glb, rep = out.with_suffix(".glb"), out.with_suffix(".json")
        assert main(["rig", str(paths["mesh"]), str(paths["motion"]), "-o", str(glb), "--report", str(rep),
                     "--cache-dir", str(cache), *extra]) == 0
        report = json.loads(rep.read_text())
        timings = report.pop("timings_s")
        return timings, (glb.read_bytes(), json.dumps(report, sort_keys=True).replace(str(out), "OUT"))

    forget()
    first, made = rig("a")
    assert (first["skin_cache"], first["skin_mesh_cache"]) == ("miss", "miss") and len(_entries(cache)) == 1
    for entry in cache.glob("skin-*"):  # the weights' entry gone: this skeleton is new to the cache
        entry.unlink()
    forget()
    again, same = rig("b")
    assert (again["skin_cache"], again["skin_mesh_cache"]) == ("miss", "hit")
    forget()
    hit, _ = rig("c")
    assert (hit["skin_cache"], hit["skin_mesh_cache"]) == ("hit", "unused")
    off, bypassed = rig("d", "--no-cache")
    assert (off["skin_cache"], off["skin_mesh_cache"]) == ("off", "off")
    assert made == same == bypassed


def test_the_size_bound_counts_and_evicts_the_entry(tmp_path):
    assert cl.ENTRY_NAME.fullmatch(f"{smc.KIND}-{HEX}{online_cache.ENTRY_SUFFIX}")
    old = tmp_path / f"{smc.KIND}-{HEX}{online_cache.ENTRY_SUFFIX}"
    old.write_bytes(b"\0" * 400)
    stamp = time.time() - 300
    os.utime(old, (stamp, stamp))
    recent = tmp_path / f"skin-{HEX}{online_cache.ENTRY_SUFFIX}"
    recent.write_bytes(b"\0" * 200)
    assert cl.bound_cache(tmp_path, 300) == [old] and recent.exists()


def test_a_fresh_process_with_the_pieces_cached_loads_no_csgraph(rigged, tmp_path):
    """The lazy case as a user runs it: a new process, the mesh and the pieces cached, the weights
    not: scipy.sparse.csgraph (the labels' surface Dijkstra, the shells) is never imported, nor any
    of its modules (`lazyrig.sparse_graph` loads those alone, without the package)."""
    import subprocess
    import sys

    paths, _, _ = rigged
    cache = tmp_path / "cache"
    script = ("import sys\nfrom lazyrig.cli.main import main\n"
              f"assert main(['rig', {str(paths['mesh'])!r}, {str(paths['motion'])!r}, '-o', sys.argv[1], "
              f"'--cache-dir', {str(cache)!r}]) == 0\n"
              "print('csgraph' if any(m.startswith('scipy.sparse.csgraph') for m in sys.modules) else 'none')\n")
    run = lambda name: subprocess.run([sys.executable, "-c", script, str(tmp_path / name)], capture_output=True,
                                      text=True, check=True).stdout.split()[-1]
    assert run("a.glb") == "csgraph", "a miss labels the mesh"
    for entry in cache.glob("skin-*"):
        entry.unlink()
    assert run("b.glb") == "none"
    assert (tmp_path / "a.glb").read_bytes() == (tmp_path / "b.glb").read_bytes()
