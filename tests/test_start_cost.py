"""What a cached `lazyrig rig` no longer pays: tempfile (make_temp stands in for mkstemp), the
cyclic collector's passes over its imports (imported paused, then frozen), reading the mesh cache
compressed, reading cache entries whole, and a report nobody asked for."""
from __future__ import annotations

import gc
import os
import stat

import pytest

from lazyrig.atomic import make_temp, write_bytes_atomic
from lazyrig.cli.main import import_frozen


def test_make_temp_is_a_new_private_file_beside_the_target(tmp_path):
    fd, path = make_temp(tmp_path, prefix=".out.glb.", suffix=".part")
    os.close(fd)
    assert os.path.isabs(path) and os.path.dirname(path) == str(tmp_path)
    name = os.path.basename(path)
    assert name.startswith(".out.glb.") and name.endswith(".part") and len(name) > len(".out.glb..part")
    assert stat.S_IMODE(os.stat(path).st_mode) == 0o600  # as mkstemp: private until renamed
    other = make_temp(tmp_path, prefix=".out.glb.", suffix=".part")
    os.close(other[0])
    assert other[1] != path


def test_make_temp_never_opens_an_existing_name(tmp_path, monkeypatch):
    fd, path = make_temp(tmp_path)
    os.close(fd)
    taken = bytes.fromhex(os.path.basename(path))
    fresh = iter([taken, taken, b"\x01" * len(taken)])
    monkeypatch.setattr(os, "urandom", lambda n: next(fresh))
    fd, second = make_temp(tmp_path)
    os.close(fd)
    assert second != path and os.path.basename(second) == ("01" * len(taken))


def test_make_temp_in_a_missing_folder_is_an_os_error(tmp_path):
    with pytest.raises(FileNotFoundError):
        make_temp(tmp_path / "missing")


def test_atomic_write_leaves_a_readable_file_and_no_part(tmp_path):
    target = tmp_path / "a.bin"
    write_bytes_atomic(target, b"abc")
    assert target.read_bytes() == b"abc"
    assert stat.S_IMODE(os.stat(target).st_mode) == 0o644
    assert [p.name for p in tmp_path.iterdir()] == ["a.bin"]


@pytest.mark.parametrize("was", [True, False])
def test_the_work_modules_are_imported_frozen_and_the_collector_restored(was):
    import sys

    assert gc.get_freeze_count() == 0
    (gc.enable if was else gc.disable)()
    try:
        assert import_frozen(()) is False and gc.get_freeze_count() == 0
        gc.callbacks.append(passes := lambda phase, info: phase == "start" and seen.append(info["generation"]))
        seen: list = []
        sys.modules.pop("json.tool", None)
        assert import_frozen(("json.tool",)) is True  # imported with no collector pass
        gc.callbacks.remove(passes)
        assert "json.tool" in sys.modules and not seen
        assert gc.get_freeze_count() > 0 and gc.isenabled() == was
        assert import_frozen(("json.tool",)) is False  # objects frozen already: left as they are
    finally:
        gc.unfreeze()
        gc.enable()


def test_a_rig_command_leaves_nothing_frozen(tmp_path):
    from lazyrig.cli.main import main
    from lazyrig.sample import write_sample

    paths = write_sample(tmp_path / "s", pose="A")
    assert main(["rig", str(paths["mesh"]), str(paths["motion"]), "-o", str(tmp_path / "o.glb"),
                 "--cache-dir", str(tmp_path / "cache")]) == 0
    assert gc.get_freeze_count() == 0 and gc.isenabled()


def test_the_command_line_leaves_its_objects_frozen_for_the_exit(tmp_path):
    """`python -m lazyrig.cli sample ...` (argv from the command line, a command that ends as usual):
    everything is frozen at the end and stays so; the interpreter's last collection at exit
    traverses nothing of the run."""
    import subprocess
    import sys

    code = ("import gc, sys\nfrom lazyrig.cli.main import main\n"
            "sys.argv = ['lazyrig', *sys.argv[1:]]\ncode = main()\n"
            "print(gc.get_freeze_count() > 1000, gc.get_count()[0] < 100)\n")
    out = subprocess.run([sys.executable, "-c", code, "sample", "-o", str(tmp_path / "s")],
                         capture_output=True, text=True, check=True)
    assert out.stdout.splitlines()[-1] == "True True"


def test_a_rig_command_line_ends_its_process_after_the_exit_callbacks(tmp_path):
    """`lazyrig rig ...` in its own process ends once its exit callbacks have run and its output
    is flushed (cli.main.end_process): nothing after main() runs, the exit code is main's."""
    import subprocess
    import sys

    from lazyrig.sample import write_sample

    paths = write_sample(tmp_path / "s", pose="A")
    code = ("import atexit, sys\nfrom lazyrig.cli.main import main\n"
            "atexit.register(lambda: print('callbacks ran'))\n"
            "sys.argv = ['lazyrig', *sys.argv[1:]]\nmain()\nprint('after main')\n")
    out = subprocess.run([sys.executable, "-c", code, "rig", str(paths["mesh"]), str(paths["motion"]), "-o",
                          str(tmp_path / "o.glb"), "--cache-dir", str(tmp_path / "cache")],
                         capture_output=True, text=True)
    lines = out.stdout.splitlines()
    assert out.returncode == 0 and lines[0].startswith("rigged ") and lines[-1] == "callbacks ran"
    assert "after main" not in lines and (tmp_path / "o.glb").stat().st_size > 0
    bad = subprocess.run([sys.executable, "-c", code, "rig", str(paths["mesh"]), str(tmp_path / "none.bvh"), "-o",
                          str(tmp_path / "p.glb")], capture_output=True, text=True)
    assert bad.returncode == 2 and "no such file" in bad.stderr and bad.stdout.splitlines() == ["callbacks ran"]


def test_the_mesh_cache_stores_its_arrays_and_still_reads_a_compressed_entry(tmp_path, monkeypatch):
    """A cache entry is a mapped arrays file with the candidates' semantics (a hit neither
    inflates nor recomputes them), the bits a miss makes; an entry an earlier version wrote
    (KEY.npz, compressed) is still a hit with the same arrays, stored again in the new layout."""
    import numpy as np

    from lazyrig.arrays_file import ENTRY_MAGIC
    from lazyrig.mesh import DEFAULT_FACE_BUDGET
    from lazyrig.mesh.prepare import SEMANTIC_ARRAYS, cache_entry, cache_key, prepare_cached, save_prepared
    from lazyrig.sample import write_sample

    paths = write_sample(tmp_path / "s", pose="A")
    first = prepare_cached(paths["mesh"], tmp_path / "cache")
    key = cache_key(first.sha256, DEFAULT_FACE_BUDGET)
    entry = cache_entry(tmp_path / "cache", key)
    assert entry.name == f"mesh-{key}.arrays" and entry.read_bytes().startswith(ENTRY_MAGIC)
    assert sorted(p.name for p in (tmp_path / "cache").iterdir()) == [entry.name]
    import lazyrig.mesh.prepare as prepare_module

    with monkeypatch.context() as m:  # a hit computes no semantics
        m.setattr(prepare_module, "candidate_semantics", lambda *a: pytest.fail("semantics recomputed on a hit"))
        stored = prepare_cached(paths["mesh"], tmp_path / "cache")
    for name in SEMANTIC_ARRAYS:
        a, b = getattr(first.skeleton.semantics, name), getattr(stored.skeleton.semantics, name)
        assert a.dtype == b.dtype and a.tobytes() == b.tobytes()
    for name in ("chains", "collisions", "fork", "facing_source", "size"):
        assert getattr(first.skeleton.semantics, name) == getattr(stored.skeleton.semantics, name)
    entry.unlink()
    save_prepared(first, tmp_path / "cache" / f"{key}.npz")  # the former, compressed layout
    packed = prepare_cached(paths["mesh"], tmp_path / "cache")
    assert stored.timings_s.get("cache_hit") and packed.timings_s.get("cache_hit") and entry.is_file()
    for name in ("input_vertices", "input_faces", "work_vertices", "work_faces"):
        a, b = getattr(stored, name), getattr(packed, name)
        assert a.dtype == b.dtype and np.array_equal(a, b)
    assert np.array_equal(stored.skeleton.positions, packed.skeleton.positions)
    (tmp_path / "cache" / f"{key}.npz").unlink()
    entry.write_bytes(entry.read_bytes()[:100])  # damaged: recomputed and written again
    again = prepare_cached(paths["mesh"], tmp_path / "cache")
    assert not again.timings_s.get("cache_hit") and np.array_equal(again.skeleton.positions, first.skeleton.positions)
    assert prepare_cached(paths["mesh"], tmp_path / "cache").timings_s.get("cache_hit")


def test_the_report_is_built_only_when_asked_for_and_is_the_written_one(tmp_path, monkeypatch):
    """Without --report the run builds no report until `RigRun.report` is read; that report is
    the one a run with --report writes (timings aside), and the command's summary line does not
    read it."""
    import json

    import lazyrig.pipeline.rig as rig
    from lazyrig.cli.main import main
    from lazyrig.sample import write_sample

    paths = write_sample(tmp_path / "s", pose="A")
    cache = tmp_path / "cache"
    out = tmp_path / "out.glb"
    written = tmp_path / "report.json"
    rig.rig_mesh(paths["mesh"], paths["motion"], outputs=[out], report_path=written, cache_dir=cache)
    built = []
    real = rig.build_report
    monkeypatch.setattr(rig, "build_report", lambda *a, **k: built.append(1) or real(*a, **k))
    assert main(["rig", str(paths["mesh"]), str(paths["motion"]), "-o", str(out), "--cache-dir", str(cache)]) == 0
    assert not built
    run = rig.rig_mesh(paths["mesh"], paths["motion"], outputs=[out], cache_dir=cache)
    assert not built
    first, again = run.report, run.report
    assert built == [1] and first is again
    strip = lambda r: {k: v for k, v in r.items() if k != "timings_s"}  # noqa: E731
    assert strip(json.loads(json.dumps(first))) == strip(json.loads(written.read_text()))
    assert run.unmatched == len(first["unmatched"])


@pytest.mark.parametrize("mapped", [True, False])
def test_a_cache_entry_mapped_or_read_gives_the_same_writable_arrays(tmp_path, monkeypatch, mapped):
    """A hit maps the entry (POSIX: only the pages used are read) or reads it whole; the arrays
    are the ones saved, writable, and writing them leaves the file as it was."""
    import numpy as np

    from lazyrig import arrays_file
    from lazyrig.pipeline import online_cache as oc

    monkeypatch.setattr(arrays_file, "MAP_ENTRIES", mapped and os.name == "posix")
    saved = {"a": np.arange(12, dtype=np.float64).reshape(3, 4), "b": np.array([True, False]), "c": np.zeros(0, np.int32)}
    path = tmp_path / "x-key.arrays"
    oc.save_entry(path, "x", "check", saved, {"n": 1})
    before = path.read_bytes()
    arrays, meta = oc.load_entry(path, "x", "check")
    assert meta["n"] == 1 and set(arrays) == set(saved)
    for name, a in saved.items():
        assert arrays[name].dtype == a.dtype and np.array_equal(arrays[name], a)
    arrays["a"][0, 0] = -1.0
    assert path.read_bytes() == before
    assert oc.load_entry(path, "x", "check")[0]["a"][0, 0] == 0.0
    path.write_bytes(before[: len(before) // 2])  # cut short: not an entry
    assert oc.load_entry(path, "x", "check") is None
    path.write_bytes(b"")
    assert oc.load_entry(path, "x", "check") is None
