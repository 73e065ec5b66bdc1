"""Seconds and peak memory of prepare_mesh (no cache: every run prepares afresh) on the
makehuman body (27k faces) and its dense copy (428k faces); prints per-stage seconds, the
time-per-face ratio and the issue-15 targets (27k <= 0.15 s, 428k <= 2 s), and with --profile
the top cProfile entries of one more run per body.

usage: python bench/bench_prepare.py [REPEATS] [--profile [N]] [--bodies a,b,...]
       python bench/bench_prepare.py --dump DIR      (every shared body's PreparedMesh, pickled)
       python bench/bench_prepare.py --compare REF NEW   (two dumps, array for array, exactly)
       python bench/bench_prepare.py REPEATS --against PKG [--bodies a,b]   (alternated A/B)
Bodies are shared-data mesh names (meshes/ or meshes_to_fit/); the first two listed are the
small and the dense body of the ratio. Wall times include waiting for a shared CPU; cpu is
this process's CPU seconds (time.process_time), the figure to compare on a loaded machine.
--dump with another tree's package first on PYTHONPATH (a directory holding `lazyrig` ->
that tree's filters/) dumps that tree; --compare then shows a speed change kept every bit.
--against PKG times this tree against another (PKG: a directory holding `lazyrig` -> that
tree's filters/): two worker processes prepare each body in turn, REPEATS rounds after a
warm-up, the order swapped every round, so both see the same load; it prints each side's best,
first quartile and median CPU seconds and the median of the paired ratios."""
from __future__ import annotations

import argparse
import cProfile
import dataclasses
import io
import os
import pickle
import pstats
import resource
import statistics
import subprocess
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("LAZYRIG_SHARED_DATA", REPO.parent / "shared" / "data"))
BODY_DIRS = ("meshes", "meshes_to_fit")
DEFAULT_BODIES = "makehuman_base,makehuman_dense"
TARGET_SMALL_S = 0.15  # issue 15: prepare of the 27k-face body
TARGET_DENSE_S = 2.0  # issue 15: prepare of the 428k-face body


def mesh_path(name: str) -> Path | None:
    """The shared mesh file of body `name`, or None when the shared data is absent."""
    for d in BODY_DIRS:
        p = SHARED / d / name / "mesh.obj"
        if p.exists():
            return p
    return None


def run(name: str, repeats: int) -> tuple[float, float, int]:
    """Best-of-`repeats` (wall, cpu) seconds of prepare_mesh on one body, and its input faces."""
    from lazyrig.mesh.prepare import prepare_mesh

    path = mesh_path(name)
    if path is None:
        print(f"{name}: shared data not available under {SHARED}")
        return float("nan"), float("nan"), 0
    prepare_mesh(path)  # warm-up: first-call costs (imports, pymeshlab plugins) are not prepare's
    best = None
    for _ in range(repeats):
        t = time.perf_counter()
        c = time.process_time()
        p = prepare_mesh(path)
        wall, cpu = time.perf_counter() - t, time.process_time() - c
        if best is None or cpu < best[1]:
            best = (wall, cpu, p)
    tracemalloc.start()
    prepare_mesh(path)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    wall, cpu, p = best
    stages = " ".join(f"{k}={v:.3f}" for k, v in p.timings_s.items() if k != "total")
    print(f"{name:16s} faces_in={p.faces_in:7d} faces_used={p.faces_used:6d} wall={wall:.3f}s cpu={cpu:.3f}s  {stages}  "
          f"python_peak={peak / 2**20:.0f} MiB")
    return wall, cpu, p.faces_in


def profile(name: str, top: int) -> None:
    """The top `top` cProfile entries (internal time) of one prepare_mesh run."""
    from lazyrig.mesh.prepare import prepare_mesh

    path = mesh_path(name)
    if path is None:
        return
    prof = cProfile.Profile()
    prof.enable()
    prepare_mesh(path)
    prof.disable()
    out = io.StringIO()
    pstats.Stats(prof, stream=out).sort_stats("tottime").print_stats(top)
    lines = [ln for ln in out.getvalue().splitlines() if ln.strip()]
    start = next((i for i, ln in enumerate(lines) if ln.lstrip().startswith("ncalls")), 0)
    print(f"--- profile {name} (top {top} by own time; cProfile adds overhead)")
    print("\n".join(lines[start : start + top + 1]).replace(str(REPO) + "/", ""))


def flatten(obj, prefix: str = "", out: dict | None = None) -> dict:
    """A PreparedMesh as {field path: array or value}, timings left out (they always change)."""
    out = {} if out is None else out
    if isinstance(obj, np.ndarray):
        out[prefix] = obj
    elif dataclasses.is_dataclass(obj):
        for f in dataclasses.fields(obj):
            if f.name != "timings_s":
                flatten(getattr(obj, f.name), f"{prefix}.{f.name}", out)
    elif isinstance(obj, dict):
        for k, v in obj.items():
            flatten(v, f"{prefix}[{k!r}]", out)
    elif isinstance(obj, (list, tuple)):
        out[prefix + ".len"] = len(obj)
        for i, v in enumerate(obj):
            flatten(v, f"{prefix}[{i}]", out)
    else:
        out[prefix] = obj
    return out


def dump(directory: Path) -> None:
    """Prepare every shared body afresh and pickle its flattened PreparedMesh (or its refusal)."""
    import lazyrig
    from lazyrig.errors import LazyrigError
    from lazyrig.mesh.prepare import prepare_mesh

    directory.mkdir(parents=True, exist_ok=True)
    print(f"lazyrig from {Path(lazyrig.__file__).parent}")
    for d in BODY_DIRS:
        for body in sorted((SHARED / d).iterdir()) if (SHARED / d).is_dir() else []:
            if (body / "mesh.obj").exists():
                try:
                    got = flatten(prepare_mesh(body / "mesh.obj"))
                except LazyrigError as exc:
                    got = {"error": f"{type(exc).__name__}: {exc}"}
                (directory / f"{body.name}.pkl").write_bytes(pickle.dumps(got))


def _same(x, y) -> bool:
    """Exactly equal: arrays in dtype, shape and every value (NaN equal to NaN), other values by ==."""
    if isinstance(x, np.ndarray) or isinstance(y, np.ndarray):
        return (isinstance(x, np.ndarray) and isinstance(y, np.ndarray) and x.dtype == y.dtype and x.shape == y.shape
                and np.array_equal(x, y, equal_nan=x.dtype.kind == "f"))
    return type(x) is type(y) and (x == y or (isinstance(x, float) and x != x and y != y))


def compare(ref: Path, new: Path) -> int:
    """Bodies whose dumps differ in any field (printed); 0 when every shared body is equal."""
    bad = 0
    names = sorted(p.name for p in ref.glob("*.pkl") if (new / p.name).exists())
    for name in names:
        a, b = (pickle.loads((d / name).read_bytes()) for d in (ref, new))
        diffs = [k for k in sorted(set(a) | set(b)) if k not in a or k not in b or not _same(a[k], b[k])]
        if diffs:
            bad += 1
            print(f"{name[:-4]}: {len(diffs)} fields differ: {', '.join(diffs[:6])}")
    print(f"{len(names)} bodies compared, {bad} differ")
    return bad


def worker() -> None:
    """--worker: prepare each mesh path read from stdin; print its CPU and wall seconds."""
    from lazyrig.mesh.prepare import prepare_mesh
    import pymeshlab

    pymeshlab.MeshSet()
    for line in sys.stdin:
        cpu, wall = time.process_time(), time.perf_counter()
        prepare_mesh(line.strip())
        print(f"{time.process_time() - cpu:.6f} {time.perf_counter() - wall:.6f}", flush=True)


def against(other: Path, names: list[str], repeats: int) -> None:
    """Alternated A/B of prepare_mesh: this tree's lazyrig and `other`'s, one worker process each."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    sides = {"this": env, "other": {**env, "PYTHONPATH": str(other)}}
    procs = {k: subprocess.Popen([sys.executable, __file__, "--worker"], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                 text=True, env=e, cwd=tempfile.gettempdir()) for k, e in sides.items()}
    for name in names:
        path, cpu = mesh_path(name), {k: [] for k in procs}
        if path is None:
            print(f"{name}: shared data not available under {SHARED}")
            continue
        for rnd in range(repeats + 1):  # round 0 warms both up (imports, first calls)
            for k in (list(procs) if rnd % 2 else list(procs)[::-1]):
                procs[k].stdin.write(f"{path}\n")
                procs[k].stdin.flush()
                seconds = float(procs[k].stdout.readline().split()[0])
                if rnd:
                    cpu[k].append(seconds)
        ratio = statistics.median(a / b for a, b in zip(cpu["this"], cpu["other"]))
        print(f"{name}: " + " | ".join(f"{k} best {min(v):.4f} q1 {sorted(v)[len(v) // 4]:.4f} median {statistics.median(v):.4f}"
                                       for k, v in cpu.items()) + f" | paired median this/other {ratio:.3f} (cpu s, {repeats} rounds)")
    for p in procs.values():
        p.stdin.close()
        p.wait()


def main() -> None:
    """Time the bodies, print the ratio and targets, optionally the profiles."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("repeats", nargs="?", type=int, default=3)
    ap.add_argument("--profile", nargs="?", type=int, const=15, default=0, metavar="N")
    ap.add_argument("--bodies", default=DEFAULT_BODIES)
    ap.add_argument("--dump", type=Path, metavar="DIR")
    ap.add_argument("--compare", type=Path, nargs=2, metavar=("REF", "NEW"))
    ap.add_argument("--against", type=Path, metavar="PKG")
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.worker:
        return worker()
    if args.against:
        return against(args.against, [b for b in args.bodies.split(",") if b], args.repeats)
    if args.dump or args.compare:
        if args.dump:
            dump(args.dump)
        raise SystemExit(1 if args.compare and compare(*args.compare) else 0)
    from lazyrig.mesh.prepare import prepare_mesh  # noqa: F401  (import cost not timed)
    import pymeshlab

    pymeshlab.MeshSet()  # plugin loading happens once per process
    names = [b for b in args.bodies.split(",") if b]
    results = {name: run(name, args.repeats) for name in names}
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"process max RSS: {rss:.0f} MiB; load average now {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores "
          f"(best of {args.repeats} by cpu; wall includes waiting for a shared CPU)")
    if len(names) >= 2 and results[names[0]][2] and results[names[1]][2]:
        (small, dense) = (results[names[0]], results[names[1]])
        per_small, per_dense = small[1] / small[2], dense[1] / dense[2]
        print(f"cpu time per input face: {per_small * 1e6:.2f} us ({names[0]}, {small[2]} faces) vs "
              f"{per_dense * 1e6:.2f} us ({names[1]}, {dense[2]} faces); ratio dense/small = {per_dense / per_small:.2f} "
              "(1 = flat, < 1 = sublinear)")
        print(f"targets (cpu): {names[0]} <= {TARGET_SMALL_S} s: {'yes' if small[1] <= TARGET_SMALL_S else 'NO'} "
              f"({small[1]:.3f}); {names[1]} <= {TARGET_DENSE_S} s: {'yes' if dense[1] <= TARGET_DENSE_S else 'NO'} "
              f"({dense[1]:.3f})")
    if args.profile:
        for name in names:
            profile(name, args.profile)


if __name__ == "__main__":
    main()
