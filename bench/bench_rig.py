"""Rig speed, the figures of issue 15's "Done when", each printed beside its target.

Inside one process, best of N (CPU time, `time.process_time`, so a loaded machine's waiting is
not counted; wall time beside it):
  full rig, cold cache   prepare afresh + read + analyse + MATCH + ATTACH + COMPUTE_TRANS + GLB
  re-match               a second motion (already read: its reading is printed apart) on the
                         already prepared mesh: analyse + MATCH + ATTACH + COMPUTE_TRANS of all
                         frames (export excluded); its skin weights are forgotten before each
                         run (a new skeleton), and the same with them kept (the motion lands the
                         skeleton where an earlier one did)
  GLB export             gltf_bytes of the rig
With --cli, the whole `lazyrig rig` command under /usr/bin/time, median of 10: --no-cache, cached
(the same command again) and a new motion on the cached mesh (the pirouette, each run on a fresh
copy of the cache the walk filled: the method's lazy case), CPU and wall seconds and peak RSS,
with bytecode allowed (the package compiled once, PYTHONDONTWRITEBYTECODE removed from the
command's environment), as in a user's install.
Body: makehuman_base (27k faces); motions: CMU 01_01 walk (2752 frames), CMU pirouette.
usage: python bench/bench_rig.py [--repeat N] [--cli] [--runs N]
"""
from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from timing import BYTECODE_NOTE, bytecode_env

REPO = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("LAZYRIG_SHARED_DATA", REPO.parent / "shared" / "data"))
TIME = "/usr/bin/time"
TARGETS = {"full rig, cold cache": 0.19, "re-match, new skeleton": 0.03, "re-match, skin kept": 0.03,
           "GLB export": 0.02, "cli cold": 0.45, "cli cached": 0.30, "cli new motion": 0.30,
           "cli peak MB": 120}  # issue 15 ("cached": the mesh cached; a new motion is the lazy case itself)


def best_of(fn, repeat: int) -> tuple[float, float, object]:
    """(best CPU s, wall s of that run, last result) of `repeat` calls."""
    best, wall, out = float("inf"), 0.0, None
    for _ in range(repeat):
        c0, w0 = time.process_time(), time.perf_counter()
        out = fn()
        c, w = time.process_time() - c0, time.perf_counter() - w0
        if c < best:
            best, wall = c, w
    return best, wall, out


def row(name: str, cpu: float, wall: float, extra: str = "") -> None:
    """One figure beside its target."""
    target = TARGETS.get(name)
    mark = "" if target is None else f"target <= {target:.2f} s {'MET' if cpu <= target else 'not met'}"
    print(f"{name:<24} {cpu:7.3f} s cpu {wall:7.3f} s wall  {mark}  {extra}")


def read(path: Path):
    """The motion file read (an ASF with the .amc beside it)."""
    from lazyrig.formats.motion_io import read_motion

    return read_motion(path, path.with_suffix(".amc") if path.suffix == ".asf" else None)


def online(prepared, lm, phases: dict | None = None):
    """analyse + MATCH + ATTACH + COMPUTE_TRANS of one read motion on a prepared mesh: the rig."""
    from lazyrig.fit.motion_anatomy import analyse_motion
    from lazyrig.pipeline.assemble import build_rigged_mesh, fit_motion_skeleton
    from lazyrig.skin.attach import skin_prepared

    laps = [time.process_time()]
    anatomy = analyse_motion(lm.motion.skeleton, lm.motion, lm.path)
    laps.append(time.process_time())
    fit = fit_motion_skeleton(prepared, lm, anatomy=anatomy)
    laps.append(time.process_time())
    skin = skin_prepared(prepared, fit.positions, fit.parents, fit.roles)
    laps.append(time.process_time())
    rig = build_rigged_mesh(prepared, lm, fit, skin)
    laps.append(time.process_time())
    if phases is not None:
        for name, a, b in zip(("analyse", "match", "skin", "retarget"), laps, laps[1:]):
            phases[name] = min(phases.get(name, float("inf")), b - a)
    return rig


def in_process(mesh: Path, walk: Path, second: Path, repeat: int) -> None:
    """The in-process figures."""
    from lazyrig.formats.gltf_write import gltf_bytes
    from lazyrig.mesh.prepare import prepare_mesh

    try:
        from lazyrig.memo import forget
    except ImportError:  # a checkout before lazyrig.memo (a before/after comparison): nothing is kept
        def forget(*_args):
            return None

    online(prepare_mesh(mesh), read(walk))  # warm-up: imports, first calls
    forget()
    cold_phases: dict = {}

    def cold():
        forget()
        t = time.process_time()
        prepared = prepare_mesh(mesh)
        t1 = time.process_time()
        lm = read(walk)
        t2 = time.process_time()
        rig = online(prepared, lm, cold_phases)
        t3 = time.process_time()
        gltf_bytes(rig)
        for name, took in (("prepare", t1 - t), ("read", t2 - t1), ("export", time.process_time() - t3)):
            cold_phases[name] = min(cold_phases.get(name, float("inf")), took)
        return prepared, rig

    cpu, wall, (prepared, rig) = best_of(cold, repeat)
    print(f"{mesh.parent.name}: {prepared.faces_in} faces in, {prepared.faces_used} used; {walk.name}: "
          f"{rig.anim_rotations.shape[1]} joints x {rig.anim_rotations.shape[0]} frames; best of {repeat}, CPU s")
    row("full rig, cold cache", cpu, wall, _phases(cold_phases))
    cpu, wall, lm2 = best_of(lambda: read(second), repeat)
    row("read the new motion", cpu, wall, f"{second.name}: {lm2.motion.n_frames} frames (not in the re-match)")
    new_phases: dict = {}

    def rematch():
        forget(prepared, "skin")
        forget(lm2.motion)  # the motion's forward kinematics (kept per motion) paid by every run
        return online(prepared, lm2, new_phases)

    cpu, wall, _ = best_of(rematch, repeat)
    row("re-match, new skeleton", cpu, wall, _phases(new_phases))
    kept: dict = {}

    def rematch_kept():
        forget(lm2.motion)
        return online(prepared, lm2, kept)

    cpu, wall, _ = best_of(rematch_kept, repeat)
    row("re-match, skin kept", cpu, wall, _phases(kept))
    cpu, wall, data = best_of(lambda: gltf_bytes(rig), repeat)
    row("GLB export", cpu, wall, f"{len(data) / 1e6:.1f} MB")


def _phases(phases: dict) -> str:
    """The best time of each phase, in order."""
    return "(" + ", ".join(f"{k} {v:.3f}" for k, v in phases.items()) + ")"


def timed(argv: list[str], env: dict) -> tuple[float, float, float]:
    """(user + sys s, wall s, peak RSS MB) of one run of `argv`, as /usr/bin/time reports them."""
    with tempfile.NamedTemporaryFile("r", suffix=".time") as out:
        subprocess.run([TIME, "-f", "%U %S %e %M", "-o", out.name, *argv], env=env, check=True,
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        user, system, wall, peak_kb = (float(x) for x in out.read().split()[-4:])
    return user + system, wall, peak_kb / 1024.0


def cli(mesh: Path, walk: Path, second: Path, runs: int) -> None:
    """The whole `lazyrig rig` command, median of `runs`: --no-cache, cached (the same command
    again), and a new motion on the cached mesh (the method's lazy case)."""
    exe = Path(sys.executable).with_name("lazyrig")
    cmd = [str(exe)] if exe.is_file() else [sys.executable, "-m", "lazyrig.cli"]
    with tempfile.TemporaryDirectory(prefix="lazyrig_bench_rig_") as tmp:
        env = bytecode_env({**os.environ, "LAZYRIG_CACHE_DIR": str(Path(tmp) / "cache")})
        print(f"whole command: {BYTECODE_NOTE}")
        rig = [*cmd, "rig", str(mesh), str(walk), "-o", str(Path(tmp) / "out.glb")]
        subprocess.run(rig, env=env, check=True, stdout=subprocess.DEVNULL)  # fills the cache
        for name, argv in (("cli cold", [*rig, "--no-cache"]), ("cli cached", rig)):
            _cli_row(name, [timed(argv, env) for _ in range(runs)], runs)
        amc = ["--amc", str(second.with_suffix(".amc"))] if second.suffix == ".asf" else []
        new = [*cmd, "rig", str(mesh), str(second), *amc, "-o", str(Path(tmp) / "new.glb")]
        _cli_row("cli new motion", [_timed_on_copy(new, env, Path(tmp)) for _ in range(runs)], runs,
                 f"{second.name} on the cache {walk.name} filled")


def _timed_on_copy(argv: list[str], env: dict, tmp: Path) -> tuple[float, float, float]:
    """`timed` with a fresh copy of the filled cache: the mesh's entries there, the motion's not."""
    fresh = tmp / "cache_copy"
    shutil.rmtree(fresh, ignore_errors=True)
    shutil.copytree(env["LAZYRIG_CACHE_DIR"], fresh)
    return timed(argv, {**env, "LAZYRIG_CACHE_DIR": str(fresh)})


def _cli_row(name: str, samples: list[tuple[float, float, float]], runs: int, extra: str = "") -> None:
    """Medians of CPU and wall, the peak RSS against its target."""
    cpu, wall = statistics.median(s[0] for s in samples), statistics.median(s[1] for s in samples)
    peak = max(s[2] for s in samples)
    ok = "MET" if peak <= TARGETS["cli peak MB"] else "not met"
    row(name, cpu, wall, f"median of {runs}; peak RSS {peak:.0f} MB (target <= {TARGETS['cli peak MB']} MB {ok})"
        + (f"; {extra}" if extra else ""))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--body", default="makehuman_base")
    ap.add_argument("--motion", default="cmu_cgspeed_01_01.bvh")
    ap.add_argument("--second", default="cmu_pirouette.asf", help="the re-match's new motion (an ASF: with the .amc beside it)")
    ap.add_argument("--cli", action="store_true", help="also the whole command under /usr/bin/time")
    ap.add_argument("--runs", type=int, default=10, help="runs of each command with --cli")
    ap.add_argument("--cli-only", action="store_true", help="only the whole command (implies --cli)")
    args = ap.parse_args(argv)
    mesh = SHARED / "meshes" / args.body / "mesh.obj"
    walk, second = SHARED / "motions" / args.motion, SHARED / "motions" / args.second
    if not (mesh.exists() and walk.exists() and second.exists()):
        print(f"shared data not found at {SHARED}")
        return 0
    if not args.cli_only:
        in_process(mesh, walk, second, args.repeat)
    if args.cli or args.cli_only:
        if not os.path.exists(TIME):
            print(f"bench_rig: {TIME} is missing", file=sys.stderr)
            return 2
        cli(mesh, walk, second, args.runs)
    return 0


if __name__ == "__main__":
    sys.exit(main())
