"""What a `lazyrig rig` of its own process does not run (session 15): the modules numpy and scipy
import and a rig never uses, made lazy at their first import (`lazyrig.cli.deferred.LAZY_AT_IMPORT`),
and, with --no-cache, the imports its work makes anyway done with the work modules, before
the work (`lazyrig.cli.main.UNCACHED_MODULES`). Each checked in a fresh interpreter."""
from __future__ import annotations

import subprocess
import sys

import pytest

from lazyrig.cli.deferred import LAZY_AT_IMPORT
from lazyrig.cli.main import UNCACHED_MODULES
from lazyrig.sample import write_sample
from test_start_cost_cold import own_process

SCIPY_ONLY = ("pydoc", "subprocess")  # imported by scipy alone: absent from a rig without scipy


@pytest.fixture(scope="module")
def sample(tmp_path_factory):
    return write_sample(tmp_path_factory.mktemp("lazy") / "sample", pose="A")


STATES = ("[(n, 'absent' if n not in sys.modules else type(sys.modules[n]).__name__) "
          f"for n in {LAZY_AT_IMPORT!r}]")


def _expected(names_absent: tuple[str, ...]) -> str:
    return repr([(n, "absent" if n in names_absent else "_LazyModule") for n in LAZY_AT_IMPORT])


def test_a_cold_rig_imports_the_unused_modules_without_running_them(sample, tmp_path):
    argv = ["rig", str(sample["mesh"]), str(sample["motion"]), "-o", str(tmp_path / "r.glb"), "--no-cache"]
    lines = own_process(argv, STATES, "None")
    assert lines[-1] == _expected(())  # each imported (bound by its importer), none executed
    assert (tmp_path / "r.glb").stat().st_size > 0


def test_a_cached_rig_leaves_numpys_docstring_modules_unrun(sample, tmp_path):
    base = ["rig", str(sample["mesh"]), str(sample["motion"]), "--cache-dir", str(tmp_path / "cache")]
    own_process([*base, "-o", str(tmp_path / "a.glb")], "None", "None")
    lines = own_process([*base, "-o", str(tmp_path / "b.glb")], STATES, "None")
    assert lines[-1] == _expected(SCIPY_ONLY)  # no scipy: pydoc and subprocess never imported
    assert (tmp_path / "a.glb").read_bytes() == (tmp_path / "b.glb").read_bytes()


def test_a_lazy_module_runs_on_first_use():
    """Made lazy, then numpy and scipy imported: each module still works when a caller uses it,
    numpy's docstrings appear once its docstring module runs."""
    probe = ("import sys\nfrom lazyrig.cli.deferred import lazy_when_imported\n"
             "names = lazy_when_imported()\nimport numpy as np, scipy.sparse\n"
             "before = np.zeros.__doc__ is None, np.float64.__doc__ is None or 'Double-precision' not in np.float64.__doc__\n"
             "import pydoc, platform, subprocess\n"
             "use = (callable(pydoc.getdoc), bool(platform.system()), subprocess.run([sys.executable, '-c', 'pass']).returncode,\n"
             "       sys.modules['numpy._core._add_newdocs'].add_newdoc is not None,\n"
             "       sys.modules['numpy._core._add_newdocs_scalars'].add_newdoc is not None)\n"
             "after = 'zeros' in (np.zeros.__doc__ or ''), 'Double-precision' in (np.float64.__doc__ or '')\n"
             "finder = [type(f).__name__ for f in sys.meta_path if type(f).__name__ == '_LazyWhenImported']\n"
             "print(sorted(names), before, use, after, finder)")
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True).stdout
    assert out.strip() == f"{sorted(LAZY_AT_IMPORT)} (True, True) (True, True, 0, True, True) (True, True) []"


def test_lazy_when_imported_skips_what_is_imported():
    probe = ("import platform\nfrom lazyrig.cli.deferred import lazy_when_imported\n"
             "print(lazy_when_imported(('platform', 'pydoc')), lazy_when_imported(('platform',)))")
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "('pydoc',) ()"


def test_a_no_cache_rig_imports_its_works_modules_before_the_work(sample, tmp_path):
    """--no-cache: scipy.sparse, numpy.ma and the retarget are imported (and frozen) before the
    command's work starts, with numpy's unused submodules still deferred; a cached rig imports
    none of them."""
    watched = UNCACHED_MODULES["rig"]
    seen = f"(sorted(m for m in {watched!r} if m in sys.modules), gc.get_freeze_count() > 0)"
    deferred = "sorted(m for m in ('numpy.f2py.crackfortran', 'numpy.testing._private.utils', 'unittest') if m in sys.modules)"
    cold = ["rig", str(sample["mesh"]), str(sample["motion"]), "-o", str(tmp_path / "c.glb"), "--no-cache"]
    lines = own_process(cold, deferred, before_run=seen)
    assert lines[0] == f"({sorted(watched)!r}, True)" and lines[-1] == "[]"
    base = ["rig", str(sample["mesh"]), str(sample["motion"]), "--cache-dir", str(tmp_path / "cache")]
    own_process([*base, "-o", str(tmp_path / "a.glb")], "None", "None")
    lines = own_process([*base, "-o", str(tmp_path / "b.glb")], "None", before_run=seen)
    assert lines[0] == "([], True)"
    assert (tmp_path / "c.glb").read_bytes() == (tmp_path / "b.glb").read_bytes()


def test_the_rig_parser_is_built_without_shutil_and_helps_as_argparse_does():
    """lazyrig.cli.main.HelpFormatter: argparse's formatter made per added argument no longer
    imports shutil for the terminal's width; the help and usage texts are argparse's own."""
    probe = ("import sys, argparse, contextlib, io, os\nfrom lazyrig.cli import main as m\n"
             "p = m.build_parser((m.ALONE['rig'],))\nbuilt = 'shutil' in sys.modules\n"
             "p.parse_args(['rig', 'a.obj', 'b.bvh', '-o', 'c.glb'])\n"
             "texts = []\n"
             "for fmt in (m.HelpFormatter, argparse.RawDescriptionHelpFormatter):\n"
             "    m.HelpFormatter_real = m.HelpFormatter\n"
             "    import lazyrig.cli.cmd_rig as r\n"
             "    r.HelpFormatter = m.HelpFormatter = fmt\n"
             "    q = m.build_parser((m.ALONE['rig'],))\n"
             "    one = []\n"
             "    for cols in ('44', '80', '150'):\n"
             "        os.environ['COLUMNS'] = cols\n"
             "        rig = q._subparsers._group_actions[0].choices['rig']\n"
             "        one += [q.format_help(), rig.format_help(), rig.format_usage()]\n"
             "    texts.append(one)\n"
             "print(built, texts[0] == texts[1], len(set(texts[0])))\n")
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "False True 9"


def test_the_collector_makes_no_pass_before_the_rigs_work_and_runs_during_it(sample, tmp_path):
    """PAUSED_START: from the command line's parsing to the frozen work modules the collector is
    paused (every object made there stays alive), then enabled for the work; a library caller's
    collector is never touched."""
    from lazyrig.cli.main import PAUSED_START

    assert "rig" in PAUSED_START
    count = ("import gc\npasses = []\ngc.callbacks.append(lambda phase, info: phase == 'start' and passes.append(1))\n")
    argv = ["rig", str(sample["mesh"]), str(sample["motion"]), "-o", str(tmp_path / "r.glb"), "--no-cache"]
    probe = ("import atexit, sys\n" + count
             + "atexit.register(lambda: print(len(passes) > 0))\n"
             "import lazyrig.cli.cmd_rig as cmd_rig\nreal = cmd_rig.run\n"
             "cmd_rig.run = lambda args: print(len(passes), gc.isenabled()) or real(args)\n"
             f"sys.argv = ['lazyrig', *{argv!r}]\n"
             "from lazyrig.cli.main import main\npasses.clear()\nsys.exit(main())\n")
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    lines = done.stdout.strip().splitlines()
    assert lines[0] == "0 True"  # none before the work; enabled for it
    caller = ("import gc\nfrom lazyrig.cli.main import main\nstates = []\n"
              "import lazyrig.cli.cmd_rig as cmd_rig\nreal = cmd_rig.run\n"
              "cmd_rig.run = lambda args: states.append(gc.isenabled()) or real(args)\n"
              f"print(main({[*argv[:-3], '-o', str(tmp_path / 'c.glb'), '--no-cache']!r}), states, gc.isenabled())\n")
    done = subprocess.run([sys.executable, "-c", caller], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip().splitlines()[-1] == "0 [True] True"
