"""Rig-time cost of exporting the user's own mesh: re-reading the source file
(lazyrig.formats.mesh_read) and carrying the welded mesh's skin to its vertices (cKDTree), per
shared body; printed next to pymeshlab's own load + clean of the same file for scale.
usage: python bench/bench_source_mesh.py [--repeat N] [BODY ...]
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("LAZYRIG_SHARED_DATA", REPO.parent / "shared" / "data"))


def _best(fn, repeat: int) -> tuple[float, object]:
    best, out = None, None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        dt = time.perf_counter() - t
        best = dt if best is None or dt < best else best
    return best, out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("bodies", nargs="*", default=["cesium_man", "gdquest_mannequiny", "makehuman_base", "makehuman_dense"])
    args = ap.parse_args(argv)
    from lazyrig.mesh.io import read_working_mesh
    from lazyrig.formats.mesh_read import read_source_mesh, transfer_map

    for body in args.bodies:
        mesh = SHARED / "meshes" / body / "mesh.obj"
        if not mesh.exists():
            print(f"{body}: not found under {SHARED}")
            continue
        t_read, src = _best(lambda: read_source_mesh(str(mesh)), args.repeat)
        t_load, welded = _best(lambda: read_working_mesh(mesh), args.repeat)
        t_map, moved = _best(lambda: transfer_map(src.vertices, welded.vertices), args.repeat)
        print(f"{body}: {len(src.vertices)} source vertices ({len(welded.vertices)} welded) | source read {t_read:.3f} s"
              f" | skin transfer {t_map:.3f} s (max distance {moved.distance.max():.2e}) | pymeshlab load+clean {t_load:.3f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
