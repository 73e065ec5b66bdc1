"""Online rig speed: prepare once (cache), then MATCH + ATTACH + COMPUTE_TRANS + GLB export.

Body: makehuman_base (27k faces); motion: CMU 01_01 (2752 frames, 38 joints). Target < 1 s.
usage: python bench/bench_rig.py [--repeat N]
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("LAZYRIG_SHARED_DATA", REPO.parent / "shared" / "data"))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--body", default="makehuman_base")
    ap.add_argument("--motion", default="cmu_cgspeed_01_01.bvh")
    args = ap.parse_args(argv)
    mesh = SHARED / "meshes" / args.body / "mesh.obj"
    motion = SHARED / "motions" / args.motion
    if not mesh.exists() or not motion.exists():
        print(f"shared data not found at {SHARED}")
        return 0
    from lazyrig.formats.gltf_write import gltf_bytes
    from lazyrig.formats.motion_io import read_motion
    from lazyrig.mesh.prepare import prepare_cached
    from lazyrig.pipeline.assemble import build_rigged_mesh, fit_motion_skeleton
    from lazyrig.skin.attach import skin_prepared

    t0 = time.perf_counter()
    prepared = prepare_cached(mesh)
    t1 = time.perf_counter()
    lm = read_motion(motion)
    t2 = time.perf_counter()
    print(f"{args.body}: {prepared.faces_in} faces in, {prepared.faces_used} used; {args.motion}: "
          f"{lm.motion.skeleton.n_joints} joints x {lm.motion.n_frames} frames")
    print(f"prepare (cache {'hit' if prepared.timings_s.get('cache_hit') else 'miss'}) {t1 - t0:.3f} s, read motion {t2 - t1:.3f} s")
    best = None
    for _ in range(args.repeat):
        a = time.perf_counter()
        fit = fit_motion_skeleton(prepared, lm)
        b = time.perf_counter()
        skin = skin_prepared(prepared, fit.positions, fit.parents, fit.roles)
        c = time.perf_counter()
        rig = build_rigged_mesh(prepared, lm, fit, skin)
        d = time.perf_counter()
        data = gltf_bytes(rig)
        e = time.perf_counter()
        row = (b - a, c - b, d - c, e - d, e - a)
        best = row if best is None or row[-1] < best[-1] else best
    m, s, r, x, total = best
    print(f"match {m:.3f} s | skin {s:.3f} s | retarget {r:.3f} s | export {x:.3f} s ({len(data) / 1e6:.1f} MB) "
          f"| online total {total:.3f} s (target < 1 s, best of {args.repeat})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
