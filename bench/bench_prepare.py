"""Per-stage seconds and peak memory of prepare_mesh on the makehuman body (27k faces) and its
dense copy (428k faces); prints the time-per-face ratio. Usage: python bench/bench_prepare.py [REPEATS]"""
from __future__ import annotations

import os
import resource
import sys
import time
import tracemalloc
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("LAZYRIG_SHARED_DATA", REPO.parent / "shared" / "data")) / "meshes"


def run(name: str, repeats: int) -> tuple[float, int]:
    from lazyrig.mesh.prepare import prepare_mesh

    path = SHARED / name / "mesh.obj"
    if not path.exists():
        print(f"{name}: shared data not available ({path})")
        return float("nan"), 0
    best = None
    for _ in range(repeats):
        t = time.perf_counter()
        c = time.process_time()
        p = prepare_mesh(path)
        wall = time.perf_counter() - t
        cpu = time.process_time() - c
        if best is None or wall < best[0]:
            best = (wall, p, cpu)
    tracemalloc.start()
    prepare_mesh(path)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    wall, p, cpu = best
    stages = " ".join(f"{k}={v:.3f}" for k, v in p.timings_s.items() if k != "total")
    print(f"{name:16s} faces_in={p.faces_in:7d} faces_used={p.faces_used:6d} wall={wall:.3f}s cpu={cpu:.3f}s  {stages}  "
          f"python_peak={peak / 2**20:.0f} MiB")
    return wall, p.faces_in


def main() -> None:
    repeats = int(sys.argv[1]) if len(sys.argv) > 1 else 3
    from lazyrig.mesh.prepare import prepare_mesh  # noqa: F401  (import cost not timed)
    import pymeshlab

    pymeshlab.MeshSet()  # plugin loading happens once per process
    small = run("makehuman_base", repeats)
    dense = run("makehuman_dense", repeats)
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"process max RSS: {rss:.0f} MiB; load average now {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores "
          "(wall times include waiting for a shared CPU; cpu = this process's CPU seconds)")
    if small[1] and dense[1]:
        per_small = small[0] / small[1]
        per_dense = dense[0] / dense[1]
        print(f"time per face: {per_small * 1e6:.2f} us (27k) vs {per_dense * 1e6:.2f} us (428k); "
              f"ratio dense/small = {per_dense / per_small:.2f} (<= 1 means no worse than linear)")
        print(f"targets: 27k < 1 s: {'yes' if small[0] < 1 else 'NO'}; 400k < 5 s: {'yes' if dense[0] < 5 else 'NO'}")


if __name__ == "__main__":
    main()
