"""Seconds per LMSA MeshLab filter, per .mlx pipeline and per batch scan.

On the procedural sample (always) and, when present, the makehuman body of ../shared/data:
each filter through `lazyrig.meshlab.apply.apply_filter` on a MeshSet (cold = empty preparation cache, then
warm), the shipped rig.mlx, and a 2-worker batch over the shared bodies plus bad files with a
resumed second run. Numbers only; nothing is asserted.

usage: python bench/bench_meshlab.py [--no-batch]
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("LAZYRIG_SHARED_DATA", REPO.parent / "shared" / "data"))


def time_filters(mesh: str, motion: str) -> list[tuple[str, float]]:
    import pymeshlab

    from lazyrig.meshlab import inputs
    from lazyrig.meshlab.apply import apply_filter
    from lazyrig.meshlab.meshset import load_mesh

    rows = []
    for label in ("cold", "warm"):
        inputs.clear_memo()
        ms = pymeshlab.MeshSet()
        load_mesh(ms, mesh)
        for name, params in (
            ("generate_candidate_joints", {}),
            ("compute_candidate_skeleton", {"add_klines": True}),
            ("compute_joint_semantics", {"motion_path": motion}),
            ("compute_skeleton_match", {"motion_path": motion}),
            ("compute_skin_weights", {"motion_path": motion}),
        ):
            t0 = time.perf_counter()
            apply_filter(ms, name, **params)
            rows.append((f"{label} {name}", time.perf_counter() - t0))
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            apply_filter(ms, "save_rigged_mesh", motion_path=motion, output_path=f"{tmp}/o.glb",
                                 report_path=f"{tmp}/r.json")
            rows.append((f"{label} save_rigged_mesh", time.perf_counter() - t0))
    return rows


def time_mlx(mesh: str, motion: str) -> float:
    from lazyrig.meshlab.mlx import run_mlx_on_file

    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        run_mlx_on_file(REPO / "mlx_scripts" / "rig.mlx", mesh, tmp, motion=motion)
        return time.perf_counter() - t0


def time_batch(motion: str) -> None:
    import pymeshlab

    from lazyrig.batch.run import run_batch

    with tempfile.TemporaryDirectory() as tmp:
        scans = Path(tmp) / "scans"
        scans.mkdir()
        for d in sorted((SHARED / "meshes").iterdir()):
            if d.name != "makehuman_dense":
                (scans / f"{d.name}.obj").symlink_to(d / "mesh.obj")
        (scans / "empty.stl").write_bytes(b"")
        (scans / "corrupt.ply").write_bytes(b"ply\nformat ascii 1.0\nelement vertex 9\nend_header\n1 2")
        ms = pymeshlab.MeshSet()
        ms.create_torus()
        ms.save_current_mesh(str(scans / "torus.ply"))
        n = len(list(scans.iterdir()))
        for label in ("first run", "resumed run"):
            t0 = time.perf_counter()
            summary = run_batch(scans, Path(tmp) / "out", motion, jobs=2, progress_stream=open(os.devnull, "w"))
            dt = time.perf_counter() - t0
            print(f"batch {label:<12} {n} files, 2 workers: {dt:7.2f} s ({dt / n:.2f} s/file)  {summary['counts']}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--no-batch", action="store_true")
    args = parser.parse_args()
    os.environ["LAZYRIG_CACHE_DIR"] = tempfile.mkdtemp(prefix="lazyrig_bench_cache_")
    from lazyrig.sample import write_sample

    sample = write_sample(tempfile.mkdtemp(prefix="lazyrig_bench_sample_"), "T", 1.75)
    bodies = [("sample", str(sample["mesh"]), str(sample["motion"]))]
    if (SHARED / "meshes" / "makehuman_base").is_dir():
        bodies.append(("makehuman_base", str(SHARED / "meshes" / "makehuman_base" / "mesh.obj"),
                       str(SHARED / "motions" / "cmu_cgspeed_01_01.bvh")))
    for label, mesh, motion in bodies:
        print(f"== {label}: {mesh} + {Path(motion).name}")
        for name, dt in time_filters(mesh, motion):
            print(f"  {name:<36} {dt:7.3f} s")
        print(f"  {'rig.mlx (warm cache)':<36} {time_mlx(mesh, motion):7.3f} s")
    if not args.no_batch and (SHARED / "meshes").is_dir():
        time_batch(str(SHARED / "motions" / "cmu_cgspeed_01_01.bvh"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
