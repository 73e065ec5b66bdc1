"""What a cold `lazyrig rig` (its own process, no cache) no longer pays: numpy's optional
submodules that scipy's copy of the numpy namespace would execute (`lazyrig.cli.deferred`), each
checked in a fresh interpreter running the command as the `lazyrig` script does."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from lazyrig.cli.deferred import DEFERRED
from lazyrig.sample import write_sample

# A module each deferred submodule's own code imports (absent: the code never ran).
EXECUTED_BY = {"numpy.f2py": "numpy.f2py.crackfortran", "numpy.testing": "numpy.testing._private.utils",
               "numpy.polynomial": "numpy.polynomial.polynomial", "numpy.ctypeslib": "numpy.ctypeslib._ctypeslib"}


@pytest.fixture(scope="module")
def sample(tmp_path_factory):
    return write_sample(tmp_path_factory.mktemp("cold") / "sample", pose="A")


def own_process(argv: list[str], after: str, before_run: str | None = None) -> list[str]:
    """The lines a fresh interpreter prints running `lazyrig *argv` as its own command (main()
    reading sys.argv; its end runs the exit callbacks), `after` evaluated in an exit callback and,
    given, `before_run` when the rig command's work starts (cmd_rig imported first to wrap its run)."""
    wrap = ("" if before_run is None else
            "import lazyrig.cli.cmd_rig as cmd_rig\nreal = cmd_rig.run\n"
            f"cmd_rig.run = lambda args: print({before_run}) or real(args)\n")
    probe = ("import atexit, sys, gc\n"
             f"atexit.register(lambda: print({after}))\n"
             f"{wrap}sys.argv = ['lazyrig', *{argv!r}]\n"
             "from lazyrig.cli.main import main\nsys.exit(main())\n")
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    return done.stdout.strip().splitlines()


def test_a_cold_rig_executes_none_of_numpys_unused_submodules(sample, tmp_path):
    out = tmp_path / "cold.glb"
    argv = ["rig", str(sample["mesh"]), str(sample["motion"]), "-o", str(out), "--no-cache"]
    watched = (*EXECUTED_BY.values(), "unittest")
    line = own_process(argv, f"('scipy.sparse' in sys.modules, sorted(m for m in {watched!r} if m in sys.modules))")[-1]
    assert line == "(True, [])"  # scipy was imported (its copy of numpy made), the submodules not run
    assert out.stat().st_size > 0



def test_a_rig_without_scipy_defers_nothing_and_a_cold_one_drops_its_hook(sample, tmp_path):
    """The deferral waits for scipy's first import: a cached rig (no scipy) registers none of the
    submodules; a cold one has them registered and its finder gone from sys.meta_path."""
    cache = tmp_path / "cache"
    base = ["rig", str(sample["mesh"]), str(sample["motion"]), "--cache-dir", str(cache)]
    probe = (f"(sorted(m for m in {DEFERRED!r} if m in sys.modules), "
             "[type(f).__name__ for f in sys.meta_path if type(f).__name__ == '_BeforeFirst'])")
    first = own_process([*base, "-o", str(tmp_path / "a.glb")], probe)[-1]
    again = own_process([*base, "-o", str(tmp_path / "b.glb")], probe)[-1]
    assert first == f"({sorted(DEFERRED)!r}, [])"  # a miss imports scipy
    assert again == "([], ['_BeforeFirst'])"
    assert (tmp_path / "a.glb").read_bytes() == (tmp_path / "b.glb").read_bytes()

def test_a_deferred_submodule_runs_on_first_use():
    """Deferred, then scipy imported, each submodule still works when a caller uses it."""
    probe = ("import sys\nfrom lazyrig.cli.deferred import defer_modules\n"
             "names = defer_modules()\nimport numpy as np, scipy.sparse\n"
             f"ran = [m for m in {tuple(EXECUTED_BY.values())!r} if m in sys.modules]\n"
             "ok = (float(np.polynomial.Polynomial([1, 2])(2)) == 5.0, np.testing.assert_equal(1, 1) is None,\n"
             "      callable(np.ctypeslib.as_array), np.f2py.__name__ == 'numpy.f2py')\n"
             "print(sorted(names), ran, ok)")
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True).stdout
    assert out.strip() == f"{sorted(DEFERRED)} [] (True, True, True, True)"


def test_defer_modules_skips_what_is_imported_or_missing():
    probe = ("import numpy.polynomial\nfrom lazyrig.cli.deferred import defer_modules\n"
             "print(defer_modules(('numpy.polynomial', 'numpy.no_such_module', 'numpy.ctypeslib')))")
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "('numpy.ctypeslib',)"


def test_a_one_shot_rig_lets_go_of_what_each_step_remembered_with_the_same_outputs(sample, tmp_path):
    """keep_memo=False (the command's): nothing is left remembered on the prepared mesh (MATCH's
    inside test, ATTACH's labels, the re-read source), the outputs the same bytes as a run that
    keeps them for a re-match (the default, which still holds them)."""
    from lazyrig.memo import kept
    from lazyrig.pipeline.rig import rig_mesh

    runs = {}
    for keep in (True, False):
        out = tmp_path / f"keep_{keep}"
        out.mkdir()
        run = rig_mesh(str(sample["mesh"]), str(sample["motion"]), outputs=[str(out / "r.glb"), str(out / "r.fbx")],
                       report_path=str(out / "r.json"), use_cache=False, keep_memo=keep)
        runs[keep] = (run, out)
    held = ("inside_tester", "smoothing_step", "export_source")
    assert all(kept(runs[True][0].prepared, k) is not None for k in held)
    assert all(kept(runs[False][0].prepared, k) is None for k in held)
    for name in ("r.glb", "r.fbx"):
        assert (runs[True][1] / name).read_bytes() == (runs[False][1] / name).read_bytes()
    reports = [json.loads((runs[k][1] / "r.json").read_text()) for k in (True, False)]
    for report in reports:
        report.pop("timings_s")
        report["outputs"] = sorted(Path(p).name for p in report["outputs"])
    assert reports[0] == reports[1]


def test_the_rig_command_keeps_no_memo(sample, tmp_path, monkeypatch):
    import lazyrig.pipeline.rig as rig
    from lazyrig.cli.main import main

    seen = []
    real = rig.rig_mesh
    monkeypatch.setattr(rig, "rig_mesh", lambda *a, **k: seen.append(k.get("keep_memo", True)) or real(*a, **k))
    assert main(["rig", str(sample["mesh"]), str(sample["motion"]), "-o", str(tmp_path / "r.glb"), "--no-cache"]) == 0
    assert seen == [False]


def test_the_graph_routines_come_without_scipy_linalg_and_are_scipys():
    """lazyrig.sparse_graph: scipy's own dijkstra / connected_components / breadth_first_order,
    their modules loaded alone (no scipy.sparse.csgraph package, so no scipy.sparse.linalg nor
    scipy.linalg); a later package import finds the same functions, with the same answers."""
    probe = ("import sys\nimport numpy as np\nimport scipy.sparse as sp\n"
             "from lazyrig.sparse_graph import dijkstra, connected_components, breadth_first_order\n"
             "g = sp.coo_matrix(([1.0, 2.0, 0.5], ([0, 1, 3], [1, 2, 4])), shape=(6, 6)).tocsr()\n"
             "d, (n, lab), (order, pred) = dijkstra(g, indices=[0, 3]), connected_components(g, directed=False), "
             "breadth_first_order(g, 0, directed=False)\n"
             "loaded = sorted(m for m in ('scipy.sparse.csgraph', 'scipy.sparse.linalg', 'scipy.linalg') if m in sys.modules)\n"
             "import scipy.sparse.csgraph as cg\n"
             "same = (cg.dijkstra is dijkstra, cg.connected_components is connected_components, "
             "cg.breadth_first_order is breadth_first_order)\n"
             "again = (np.array_equal(cg.dijkstra(g, indices=[0, 3]), d), np.array_equal(cg.connected_components(g, directed=False)[1], lab))\n"
             "print(loaded, same, again, n, d[0].tolist())")
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[] (True, True, True) (True, True) 3 [0.0, 1.0, 3.0, inf, inf, inf]"


def test_the_graph_routines_fall_back_to_the_package():
    """Where a module cannot be loaded alone (another scipy layout), the package's routine, and
    none of the modules registered on the way is left in sys.modules."""
    probe = ("import sys\nimport lazyrig.sparse_graph as g\n"
             "real = g._module_file\n"
             "g._module_file = lambda folder, name: real(folder, name) if name != '_shortest_path' else '/nonexistent.so'\n"
             "d = g.routine('dijkstra')\n"
             "import scipy.sparse.csgraph as cg\n"
             "print(g.modules_alone(), d is cg.dijkstra, 'scipy.sparse.csgraph._tools' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "False True True"  # (_tools: loaded again by the package import itself)



def test_a_cold_rig_imports_no_scipy_linalg(sample, tmp_path):
    argv = ["rig", str(sample["mesh"]), str(sample["motion"]), "-o", str(tmp_path / "r.glb"), "--no-cache"]
    watched = ("scipy.sparse.csgraph", "scipy.sparse.linalg", "scipy.linalg")
    line = own_process(argv, f"('scipy.sparse' in sys.modules, sorted(m for m in {watched!r} if m in sys.modules))")[-1]
    assert line == "(True, [])"
