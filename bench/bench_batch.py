"""Batch throughput: 50 procedural mannequins (3 arm poses, heights 1.50-1.95 m, widths 0.9-1.15x)
rigged with the sample walk through `lazyrig.batch.run.run_batch` on a local dask cluster of 1 and
of 2 workers, each run with a fresh preparation cache. Prints scans per minute, the mean
per-scan wall time and the speed-up. Usage: python bench/bench_batch.py [N_SCANS] [FACE_BUDGET]
"""
from __future__ import annotations

import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

N_SCANS = 50
FACE_BUDGET = 50000  # the batch default
WORKERS = (1, 2)
POSES = ("T", "A", "V")
HEIGHTS = np.linspace(1.50, 1.95, 10)  # metres
WIDTHS = np.linspace(0.90, 1.15, 5)  # x/z stretch: thin to stocky


def write_scans(folder: Path, n: int) -> Path:
    """n OBJ scans of the procedural sample at varied pose, height and width; returns the walk."""
    from lazyrig.sample import build_sample, obj_text, write_sample

    folder.mkdir(parents=True, exist_ok=True)
    for k in range(n):
        pose, height, width = POSES[k % 3], float(HEIGHTS[k % len(HEIGHTS)]), float(WIDTHS[(k // 3) % len(WIDTHS)])
        s = build_sample(pose, height)
        verts = np.asarray(s.vertices) * np.array([width, 1.0, width])
        (folder / f"scan_{k:03d}_{pose}_{height:.2f}_{width:.2f}.obj").write_text(
            obj_text(verts, s.faces, f"bench scan {k}: pose {pose}, height {height:.2f} m, width {width:.2f}"))
    return write_sample(folder.parent / "motion", "A", 1.75)["motion"]


def main() -> None:
    from lazyrig.batch.run import run_batch

    n = int(sys.argv[1]) if len(sys.argv) > 1 else N_SCANS
    budget = int(sys.argv[2]) if len(sys.argv) > 2 else FACE_BUDGET
    with tempfile.TemporaryDirectory(prefix="lazyrig_bench_batch_") as tmp:
        root = Path(tmp)
        motion = write_scans(root / "scans", n)
        rates = {}
        for workers in WORKERS:
            t0 = time.perf_counter()
            summary = run_batch(root / "scans", root / f"out{workers}", str(motion), jobs=workers, face_budget=budget,
                                cache_dir=str(root / f"cache{workers}"), quiet=True)
            wall = time.perf_counter() - t0
            c = summary["counts"]
            per_scan = float(np.mean([s["seconds"] for s in summary["scans"]]))
            rates[workers] = 60.0 * n / wall
            print(f"{workers} worker(s): {n} scans ({c['ok']} ok, {c['refused']} refused, {c['failed']} failed) in "
                  f"{wall:.1f} s = {rates[workers]:.1f} scans/min; mean per-scan wall time {per_scan:.2f} s")
            json.loads((root / f"out{workers}" / "summary.json").read_text())
        print(f"speed-up 2 workers vs 1: {rates[2] / rates[1]:.2f}x (face budget {budget})")


if __name__ == "__main__":
    main()
