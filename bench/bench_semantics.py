"""Time the LMSA semantics on the shared skeletons (prints milliseconds per call)."""
from __future__ import annotations

import sys
import timeit
from pathlib import Path

import numpy as np

from lazyrig.formats.motion_io import read_motion
from lazyrig.fit.semantics import compute_semantics, semantics_pose, skeleton_up

SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "motions"


def main() -> int:
    if not SHARED.is_dir():
        print(f"no shared motions at {SHARED}")
        return 0
    for path in sorted(p for p in SHARED.iterdir() if p.suffix.lower() in (".bvh", ".asf")):
        amc = path.with_suffix(".amc")
        motion = read_motion(path, amc=amc if path.suffix == ".asf" and amc.exists() else None).motion
        skel = motion.skeleton
        pos, up, kind = semantics_pose(motion)
        calls = 50
        t_sem = min(timeit.repeat(lambda: compute_semantics(pos, skel.parents, up), number=calls, repeat=5)) / calls
        t_up = min(timeit.repeat(lambda: skeleton_up(pos, skel.parents), number=10, repeat=3)) / 10
        t_pose = min(timeit.repeat(lambda: semantics_pose(motion), number=3, repeat=3)) / 3
        print(f"{path.name:36s} joints={skel.n_joints:4d} ({int(np.count_nonzero(~skel.end_effector))} non-end) "
              f"semantics={t_sem * 1e3:6.2f} ms  skeleton_up={t_up * 1e3:6.2f} ms  semantics_pose[{kind}]={t_pose * 1e3:7.2f} ms")
    return 0


if __name__ == "__main__":
    sys.exit(main())
