"""Bench: FBX export time and size for a synthetic body-sized rig (27k faces, 31 joints) over
the length of the long CMU motion (2752 frames at 120 fps), and Euler conversion alone.

Prints seconds (best of N runs) and file size. No targets asserted; numbers for the report.
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

import timing

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests"))
RUNS = 3


def best_of(fn, runs: int = RUNS) -> tuple[float, object]:
    return timing.best_of(fn, runs)


def main() -> int:
    from lazyrig.formats.fbx_convert import quats_to_euler_degrees
    from lazyrig.formats.fbx_write import fbx_bytes
    from test_fbx import tube_rig, axis_angle_quat

    rng = np.random.default_rng(0)
    n_joints, n_frames = 31, 2752
    parents = np.r_[-1, np.arange(n_joints - 1)]
    positions = np.c_[np.zeros(n_joints), np.linspace(0, 1.8, n_joints), np.zeros(n_joints)]
    angles = 0.5 * np.sin(np.linspace(0, 20, n_frames)[:, None] + rng.uniform(0, 6, n_joints))
    rotations = axis_angle_quat((0.3, 0.2, 0.9), angles)
    translations = np.broadcast_to(np.r_[positions[:1], np.diff(positions, axis=0)], (n_frames, n_joints, 3)).copy()
    rig = tube_rig(positions, parents, [f"j{i}" for i in range(n_joints)], rotations, translations,
                   radius=0.1, rings=16, sides=28, frame_time=1 / 120)
    t_euler, _ = best_of(lambda: quats_to_euler_degrees(rig.anim_rotations))
    t_all, data = best_of(lambda: fbx_bytes(rig))
    print(f"rig: {len(rig.vertices)} vertices, {len(rig.faces)} faces, {n_joints} joints, {n_frames} frames")
    print(f"euler conversion: {t_euler:.3f} s")
    print(f"fbx_bytes total:  {t_all:.3f} s, {len(data) / 1e6:.2f} MB")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
