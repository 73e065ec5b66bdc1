"""Start-up cost of the `lazyrig` command: whole-process time (user + sys and wall) of

    help            lazyrig --help
    inspect-motion  lazyrig inspect-motion SMALL.bvh   (the sample's walk.bvh)
    rig cached      lazyrig rig MESH SMALL.bvh -o OUT.glb   (mesh already in the cache)
    rig cold        the same with --no-cache (the mesh prepared afresh)

each run RUNS times under /usr/bin/time, median printed; with bytecode allowed (the package compiled
once, PYTHONDONTWRITEBYTECODE removed from the commands' environment), as in a user's install.
usage: python bench/bench_startup.py [--runs N] [--module]   (--module: `python -m lazyrig.cli`, so
PYTHONPATH may point at another checkout's package for a before/after comparison)
"""
from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

from timing import BYTECODE_NOTE, bytecode_env

TIME = "/usr/bin/time"
RUNS = 10  # the measure: median of ten runs


def lazyrig_command(module: bool = False) -> list[str]:
    """The installed `lazyrig` beside this interpreter, else (or with `module`) `python -m lazyrig.cli`."""
    exe = Path(sys.executable).with_name("lazyrig")
    return [str(exe)] if exe.is_file() and not module else [sys.executable, "-m", "lazyrig.cli"]


def timed(argv: list[str], env: dict) -> tuple[float, float]:
    """(user + sys, wall) seconds of one run of `argv`, as /usr/bin/time reports them."""
    with tempfile.NamedTemporaryFile("r", suffix=".time") as out:
        subprocess.run([TIME, "-f", "%U %S %e", "-o", out.name, *argv], env=env, check=True,
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        user, system, wall = (float(x) for x in out.read().split()[-3:])
    return user + system, wall


def median_of(argv: list[str], env: dict, runs: int) -> tuple[float, float]:
    """Median (cpu, wall) of `runs` runs."""
    samples = [timed(argv, env) for _ in range(runs)]
    return statistics.median(s[0] for s in samples), statistics.median(s[1] for s in samples)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=RUNS)
    parser.add_argument("--module", action="store_true", help="run `python -m lazyrig.cli` instead of the script")
    args = parser.parse_args()
    if not os.path.exists(TIME):
        print(f"bench_startup: {TIME} is missing", file=sys.stderr)
        return 2
    cmd = lazyrig_command(args.module)
    with tempfile.TemporaryDirectory(prefix="lazyrig_startup_") as tmp:
        env = bytecode_env({**os.environ, "LAZYRIG_CACHE_DIR": str(Path(tmp) / "cache")})
        subprocess.run([*cmd, "sample", "-o", str(Path(tmp) / "sample")], env=env, check=True,
                       stdout=subprocess.DEVNULL)
        mesh, bvh = str(Path(tmp) / "sample" / "mannequin.obj"), str(Path(tmp) / "sample" / "walk.bvh")
        out = str(Path(tmp) / "out.glb")
        rig = [*cmd, "rig", mesh, bvh, "-o", out]
        subprocess.run(rig, env=env, check=True, stdout=subprocess.DEVNULL)  # fills the cache
        cases = (("help", [*cmd, "--help"], args.runs), ("inspect-motion", [*cmd, "inspect-motion", bvh], args.runs),
                 ("rig cached", rig, args.runs), ("rig cold", [*rig, "--no-cache"], args.runs))
        print(f"{'command':<16} {'cpu s':>7} {'wall s':>7}  (median of runs, /usr/bin/time; {BYTECODE_NOTE})")
        for name, argv, runs in cases:
            cpu, wall = median_of(argv, env, runs)
            print(f"{name:<16} {cpu:>7.3f} {wall:>7.3f}  ({runs} runs)")
        shutil.rmtree(Path(tmp) / "cache", ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
