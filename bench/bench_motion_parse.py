"""Bench: motion parsing (and joint semantics when available) on the large shared files.

Prints seconds (best of N runs) and MB/s. Targets from issue 2: a 1 MB BVH parses in < 0.2 s;
semantics in < 5 ms. Files absent from ../shared/data are skipped with a note.
"""
from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import timing

REPO = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("LAZYRIG_SHARED_DATA", REPO.parent / "shared" / "data"))
FILES = ("cmu_cgspeed_01_01.bvh", "makehuman_default_tpose.bvh", "cmu_pirouette.asf")
RUNS = 5


def best_of(fn, runs: int = RUNS) -> tuple[float, object]:
    return timing.best_of(fn, runs)


def main() -> int:
    from lazyrig.formats.motion_io import read_motion

    try:
        from lazyrig.semantics import skeleton_semantics
    except ImportError:  # semantics not in this build
        skeleton_semantics = None
    for name in FILES:
        path = SHARED / "motions" / name
        if not path.exists():
            print(f"{name}: skipped (not found at {path})")
            continue
        amc = path.with_suffix(".amc") if path.suffix.lower() == ".asf" else None
        if amc is not None and not amc.exists():
            amc = None
        size = path.stat().st_size + (amc.stat().st_size if amc else 0)
        seconds, loaded = best_of(lambda: read_motion(path, amc))
        sk = loaded.motion.skeleton
        print(f"{name}{' + .amc' if amc else ''}: {size / 1e6:.2f} MB, {sk.n_joints} joints "
              f"({int(sk.end_effector.sum())} end effectors), {loaded.motion.n_frames} frames: "
              f"parse {seconds:.4f} s, {size / 1e6 / seconds:.1f} MB/s")
        if skeleton_semantics is not None:
            sem_seconds, _ = best_of(lambda: skeleton_semantics(sk), runs=20)
            print(f"    skeleton_semantics: {sem_seconds * 1e3:.2f} ms")
    return 0


if __name__ == "__main__":
    sys.exit(main())
