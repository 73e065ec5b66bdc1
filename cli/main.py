"""The `lazyrig` command line (argument parsing only; the method lives in the library)."""
from __future__ import annotations

import argparse
import gc
import importlib
import os
import sys

from lazyrig import __version__
from lazyrig.errors import LazyrigError

# One command is one short run of small matrix products: BLAS worker threads (OpenBLAS starts one
# per core when numpy loads, and they spin between calls) add CPU time and save none. Set before
# numpy is imported; a value the user sets is kept.
BLAS_THREADS = "1"
for _name in ("OPENBLAS_NUM_THREADS",):
    os.environ.setdefault(_name, BLAS_THREADS)

DESCRIPTION = """\
Rig a human mesh that has no skeleton with a motion-capture file that brings its own skeleton
(BVH, ASF/AMC): lazyrig fits exactly that skeleton inside the mesh, skins the mesh and writes an
animated, skinned glTF/GLB and FBX, plus a JSON report of what was matched."""

EPILOG = """\
rig your own character:
  lazyrig rig body.obj walk.bvh -o body.glb -o body.fbx --report report.json
try it on the procedural sample:
  lazyrig sample -o sample && lazyrig rig sample/mannequin.obj sample/walk.bvh -o sample/rigged.glb

'lazyrig COMMAND --help' shows each command's options, defaults and examples.

exit codes:
  0  success
  1  a batch or a report diff found failures or changes
  2  bad input or an output that cannot be written (one message naming the file; nothing written)
  3  input refused by the method (a mesh that is not a standing humanoid, a non-humanoid skeleton)
  130 interrupted"""

# Each module defines `register(subparsers)`, adding its sub-commands with `func` set.
COMMAND_MODULES = (
    "lazyrig.cli.cmd_sample",
    "lazyrig.cli.cmd_motion",
    "lazyrig.cli.cmd_mesh",
    "lazyrig.cli.cmd_rig",
    "lazyrig.cli.cmd_meshlab",
)


# The commands a run names first whose parser is built alone (the others' modules are not
# imported): `lazyrig rig` is the one a batch of cached rigs runs over and over.
ALONE = {"rig": "lazyrig.cli.cmd_rig"}
# Per command, the modules its work imports: `lazyrig rig` imports them with the cyclic collector
# paused, then freezes what is alive (the collector never traverses those objects again) and lets
# it run: its passes over the ~100k objects the imports make cost a cached rig ~10 ms of CPU (a new
# motion ~18 ms) and freed nothing. Paused for the whole command, a cold rig peaked 2-3 MB higher.
WORK_MODULES = {"rig": ("lazyrig.pipeline.rig", "lazyrig.pipeline.clips")}
# The commands whose own process pauses the cyclic collector from its start (parsing the command
# line, the code cache, numpy's deferral) until import_frozen has frozen the work modules: it made
# ~10 passes there, a gen-1 one among them, over objects that all stay alive (a cached
# makehuman_base rig: 12 gen-0 + 1 gen-1 passes, 3.7-4.3 ms CPU under load, -> 1 gen-0 pass).
PAUSED_START = ("rig",)
# Per command, the modules a run with --no-cache imports as well (it prepares the mesh and
# retargets: scipy.sparse with the k-d tree's compiled module, numpy.ma with the first
# np.unique, the retarget): imported and frozen with the work modules, not in the middle of the
# work, whose young containers every collector pass the ~60k objects of these imports trigger
# traverses again (makehuman_base: 31 gen-0 and 2 gen-1 passes, 9-10 ms -> 14 gen-0, 2.5-3 ms;
# peak RSS the same). A cache miss without --no-cache cannot know it before the cache lookup.
# Then the method's modules a --no-cache run imports inside its steps (every shared body imports
# all of them; a refused scan the mesh ones): 10 gen-0 passes, 1.4-1.5 ms -> 5, 0.7-0.9 ms.
UNCACHED_MODULES = {"rig": ("scipy.sparse", "numpy.ma", "lazyrig.animate.retarget")}
UNCACHED_MODULES["rig"] += ("lazyrig.mesh.skeleton", "lazyrig.mesh.frame", "lazyrig.mesh.klines", "lazyrig.mesh.decimate",
                            "lazyrig.fit.landmarks", "lazyrig.skin.bound", "lazyrig.sparse_graph")
# The commands whose own process keeps freed memory for reuse (glibc's allocator otherwise gives
# every block over ~128 KB back to the system when it is freed, so the next array of that size is
# fresh pages, one fault each: a cached rig touched ~10,500 pages, ~2,200 of them again).
KEEP_FREED = ("rig",)
# The commands whose own process registers numpy's unused optional submodules unexecuted when
# it first imports scipy, and makes the unused modules numpy and scipy import lazy at their
# first import (`lazyrig.cli.deferred`: their imports would run them).
DEFER_UNUSED = ("rig",)
# The commands whose own process compiles the methods dataclasses generate once, for the next
# process too (`lazyrig.cli.code_cache`, kept beside the package's bytecode).
CODE_CACHED = ("rig",)
# The commands whose own process ends without the interpreter's teardown (`end_process`).
QUICK_EXIT = ("rig",)
# glibc's mallopt parameters (malloc.h) and the values set, unless the user set them (MALLOC_*_):
# blocks up to 64 MB come from the heap, which is trimmed only when 256 MB lie free at its top.
MALLOPT = (("MALLOC_MMAP_THRESHOLD_", -3, 64 << 20), ("MALLOC_TRIM_THRESHOLD_", -1, 256 << 20))


class HelpFormatter(argparse.RawDescriptionHelpFormatter):
    """argparse's RawDescriptionHelpFormatter whose width (the terminal's, which argparse asks
    shutil for) is looked up when help or usage is formatted, not when the formatter is made:
    argparse makes one per added argument to check its metavar, and shutil's import (with bz2
    and lzma) for those cost every `lazyrig rig` ~1-3 ms of CPU. The same text as argparse's."""

    def __init__(self, prog, indent_increment=2, max_help_position=24, width=None):
        self._asked = (max_help_position, width)
        super().__init__(prog, indent_increment, max_help_position, width=0 if width is None else width)

    def format_help(self) -> str:
        """The help text, at the width argparse's own formatter would have taken when made."""
        max_help_position, width = self._asked
        if width is None:
            import shutil

            width = shutil.get_terminal_size().columns - 2
        self._width = width
        self._max_help_position = min(max_help_position, max(width - 20, self._indent_increment * 2))
        return super().format_help()


def import_frozen(modules: tuple[str, ...]) -> bool:
    """Import `modules` with the cyclic collector paused, then freeze every live object and restore
    the collector's state; whether it froze (not when there is nothing to import or a caller has
    frozen objects of its own: `main` unfreezes them after the command)."""
    if not modules or gc.get_freeze_count():
        return False
    was = gc.isenabled()
    gc.disable()
    try:
        for name in modules:
            importlib.import_module(name)
    finally:
        gc.freeze()
        if was:
            gc.enable()
    return True


def end_process(code: int) -> None:
    """End the command's own process with `code` now: the exit callbacks run and stdout and stderr
    are flushed as at a normal exit, but the interpreter's teardown of every module and object it
    would then do (~7-10 ms of CPU after a cached rig, nothing left to write) is skipped. Returns
    instead (the interpreter then ends as usual) while another thread runs, or when a stream
    cannot be flushed or this Python has no atexit._run_exitfuncs."""
    import atexit

    threading = sys.modules.get("threading")
    run_exit_callbacks = getattr(atexit, "_run_exitfuncs", None)
    if run_exit_callbacks is None or (threading is not None and threading.active_count() > 1):
        return
    run_exit_callbacks()  # run once: the interpreter's own exit would find none left
    try:
        sys.stdout.flush()
        sys.stderr.flush()
    except (OSError, ValueError):  # a closed pipe or stream: the usual exit reports it
        return
    os._exit(code)


def keep_freed_memory() -> bool:
    """glibc's allocator told to keep freed blocks for reuse (MALLOPT); whether it took them all
    (False where there is no glibc mallopt). For a process that runs one command and ends: the
    library never changes the allocator of a process it is imported into."""
    try:
        import ctypes  # numpy imports it too: no cost to the rig

        mallopt = ctypes.CDLL(None).mallopt
    except (ImportError, OSError, AttributeError):
        return False
    return all(bool(mallopt(param, value)) for name, param, value in MALLOPT if name not in os.environ)


def build_parser(modules: tuple[str, ...] = COMMAND_MODULES) -> argparse.ArgumentParser:
    """The command line's parser with the sub-commands of `modules` (default: every one)."""
    parser = argparse.ArgumentParser(prog="lazyrig", description=DESCRIPTION, epilog=EPILOG,
                                     formatter_class=HelpFormatter)
    parser.add_argument("--version", action="version", version=f"lazyrig {__version__}")
    # prog given: argparse would format the parser's usage for it ("lazyrig", no positionals yet)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", prog=parser.prog)
    for name in modules:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name == name:
                continue  # command module not present in this build
            raise
        module.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run one command; its exit code. With `argv` None (the process's own command line: the
    `lazyrig` script, `python -m lazyrig.cli`) the process ends after it, so every live object is
    frozen at the end and left so: the interpreter's last, full collection at exit then traverses
    none of them (13-22 ms of CPU after a cached rig, ~30 ms after a cold one). A caller passing
    `argv` gets the collector as it was (the work modules unfrozen)."""
    own = argv is None
    args_in = sys.argv[1:] if own else list(argv)
    froze: list[bool] = []
    paused = own and bool(args_in) and args_in[0] in PAUSED_START and gc.isenabled()
    if paused:  # until import_frozen has frozen what the start-up made
        gc.disable()
    try:
        code = _run(args_in, froze, own, resume=paused)
        if own and args_in and args_in[0] in QUICK_EXIT:
            end_process(code)
        return code
    finally:
        if own:
            gc.freeze()
        elif any(froze):  # an in-process caller gets its objects back in the collector's care
            gc.unfreeze()


def _run(args_in: list[str], froze: list[bool], own: bool = False, resume: bool = False) -> int:
    """Parse `args_in` and run its command (the exit code); `froze` told whether import_frozen froze;
    `own`: the process is the command's own (its allocator may be set: keep_freed_memory);
    `resume`: the collector was paused for the start-up, to be enabled once the work modules are in."""
    alone = ALONE.get(args_in[0]) if args_in else None
    parser = build_parser((alone,) if alone else COMMAND_MODULES)
    args = parser.parse_args(args_in)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    if own and args.command in KEEP_FREED:
        keep_freed_memory()
    if own and args.command in CODE_CACHED:
        from lazyrig.cli.code_cache import install

        install()
    if own and args.command in DEFER_UNUSED:
        from lazyrig.cli.deferred import defer_before, lazy_when_imported

        lazy_when_imported()
        defer_before("scipy")
    uncached = UNCACHED_MODULES.get(args.command, ()) if getattr(args, "no_cache", False) else ()
    froze.append(import_frozen(WORK_MODULES.get(args.command, ()) + uncached))
    if resume:
        gc.enable()
    try:
        return int(args.func(args) or 0)
    except LazyrigError as exc:
        print(f"lazyrig: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print("lazyrig: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
