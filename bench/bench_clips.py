"""Clip options speed: --fps resampling (slerp + lerp) and --in-place on a long capture, and the
cost of a second motion in one `lazyrig rig` run (sample mannequin, preparation cached).

usage: python bench/bench_clips.py [--frames 2752] [--joints 38]
"""
from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from timing import best_of  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=2752, help="frames of the synthetic clip (default: CMU 01_01's 2752)")
    ap.add_argument("--joints", type=int, default=38, help="joints (default: 38)")
    args = ap.parse_args(argv)
    from scipy.spatial.transform import Rotation

    from lazyrig.animate.clip import remove_ground_motion, resample_clip
    from lazyrig.animate.retarget import continuous_quaternions

    f, j = args.frames, args.joints
    rot = continuous_quaternions(Rotation.random(f * j, random_state=1).as_quat().reshape(f, j, 4))
    trans = np.random.default_rng(2).normal(size=(f, j, 3))
    for fps in (30.0, 60.0, 240.0):
        t, (r2, _, _) = best_of(lambda: resample_clip(rot, trans, 1 / 120, fps))
        print(f"resample {f} frames x {j} joints, 120 -> {fps:g} fps ({r2.shape[0]} frames): {t * 1000:.1f} ms")
    t, _ = best_of(lambda: remove_ground_motion(trans[:, 0], np.array([0.0, 1.0, 0.0])))
    print(f"in place, {f} frames: {t * 1000:.2f} ms")

    from lazyrig.pipeline.rig import rig_mesh
    from lazyrig.sample import write_sample

    with tempfile.TemporaryDirectory() as tmp:
        paths = write_sample(Path(tmp) / "s")
        cache = str(Path(tmp) / "cache")
        rig_mesh(str(paths["mesh"]), str(paths["motion"]), cache_dir=cache)  # fill the cache
        outs = [str(Path(tmp) / "m.glb"), str(Path(tmp) / "m.fbx")]
        one, _ = best_of(lambda: rig_mesh(str(paths["mesh"]), str(paths["motion"]), outputs=outs, cache_dir=cache))
        two, _ = best_of(lambda: rig_mesh(str(paths["mesh"]), str(paths["motion"]), outputs=outs, cache_dir=cache,
                                          extra_motions=[(str(paths["motion"]), None)]))
        print(f"rig sample (cached) to GLB + FBX: one motion {one:.3f} s, two motions {two:.3f} s "
              f"(+{two - one:.3f} s for the second clip)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
