"""Bench: motion parsing (and joint semantics when available) on the large shared files.

Prints seconds (best of N runs) and MB/s. Targets from issue 2: a 1 MB BVH parses in < 0.2 s;
semantics in < 5 ms. Files absent from ../shared/data are skipped with a note.
Then (issue 12) the FBX and GLB inputs: the sample mannequin rigged with the whole CMU walk,
written by the project's own writers to a temporary folder, and read back as motions.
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
        from lazyrig.fit.semantics import skeleton_semantics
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
    scene_formats()
    return 0


def scene_formats() -> None:
    """Read-back time of FBX and GLB motions of the CMU walk (2752 frames x 38 joints)."""
    import tempfile

    from lazyrig.formats.motion_io import read_motion
    from lazyrig.pipeline.rig import rig_mesh
    from lazyrig.sample import write_sample

    walk = SHARED / "motions" / "cmu_cgspeed_01_01.bvh"
    if not walk.exists():
        print(f"FBX/GLB read-back: skipped ({walk} not found)")
        return
    with tempfile.TemporaryDirectory() as tmp:
        sample = write_sample(Path(tmp) / "sample")
        outs = [str(Path(tmp) / "walk.fbx"), str(Path(tmp) / "walk.glb")]
        rig_mesh(str(sample["mesh"]), str(walk), outputs=outs, cache_dir=str(Path(tmp) / "cache"))
        for out in outs:
            size = Path(out).stat().st_size
            seconds, loaded = best_of(lambda: read_motion(out), runs=3)
            m = loaded.motion
            print(f"{Path(out).name} (own writer, CMU walk): {size / 1e6:.2f} MB, {m.skeleton.n_joints} joints, "
                  f"{m.n_frames} frames: read {seconds:.4f} s, {size / 1e6 / seconds:.1f} MB/s")


if __name__ == "__main__":
    sys.exit(main())
