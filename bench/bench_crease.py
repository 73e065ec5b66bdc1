"""The shoulder crease against the artist's (`lazyrig.skin.crease`), with Blender's bone heat as an anchor.

A crease is a narrow line that bench_skinning's mean vertex distance barely moves; the posed normals see
it. For every shared body with skin_gt.npz, in bench_skinning's two settings ((a) the artist's skeleton,
(b) lazyrig's fitted skeleton for cmu_cgspeed_01_01.bvh, each skin on its own skeleton), the fold: the
mean 1 - cos between our posed face normals and the artist's over the artist's blend at each shoulder
(0 = the same folds), for two pose groups:
  arm     the canonical shoulder bent 45 / 90 / 135 degrees both ways about the bench's two axes
          (the arm over the head: where makehuman_base showed a ridge at the shoulder blade);
  girdle  the clavicle (the arm's first joint above its shoulder; none on some rigs: '-') raised,
          lowered, pushed forward and back, and the arm over the head with it; no bench bend moves it.
Columns per group: all, and the trunk side's quadrants top / back (the shoulder blade) / under (the
armpit) / front (the chest); lr = lazyrig's default ATTACH (Gaussian), bh = bone heat on the same
skeleton (from bench_skinning's cache; run it first, or without Blender the bh rows are left out).

usage: python bench/bench_crease.py [--bodies a,b] [--no-blender] [--cache-dir DIR]
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench_skinning as bs  # noqa: E402  (the bench's loaders, skeleton subsets and bone-heat jobs)


def row_text(name: str, tag: str, crease: dict) -> str:
    """One body's line: each group's all / top / back / under / front."""
    from lazyrig.skin.crease import PARTS

    cells = []
    for group in ("arm", "girdle"):
        vals = [crease[group][p] for p in ("all",) + PARTS]
        cells.append(" ".join("     -" if np.isnan(v) else f"{v:6.4f}" for v in vals))
    return f"{name:20s} {tag:4s} | " + " | ".join(cells)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bodies")
    ap.add_argument("--no-blender", action="store_true")
    ap.add_argument("--cache-dir")
    args = ap.parse_args(argv)
    if not (bs.SHARED / "canon.json").exists():
        print(f"shared data not found at {bs.SHARED}")
        return 0
    from lazyrig.fit.match import fit_skeleton
    from lazyrig.formats.motion_io import read_motion
    from lazyrig.skin.attach import skin_prepared
    from lazyrig.skin.crease import shoulder_crease
    from lazyrig.skin.metrics import Skeleton, joint_roles

    canon = json.loads((bs.SHARED / "canon.json").read_text())
    motion = read_motion(bs.SHARED / "motions" / f"{bs.MOTION}.bvh")
    cache = Path(args.cache_dir or os.environ.get("LAZYRIG_CACHE_DIR") or Path.home() / ".cache" / "lazyrig") / "bench_bone_heat"
    cache.mkdir(parents=True, exist_ok=True)
    use_blender = not args.no_blender and subprocess.run(["which", "blender"], capture_output=True).returncode == 0
    bodies = bs.bodies_with_skin()
    if args.bodies:
        bodies = [b for b in bodies if b.name in args.bodies.split(",")]
    print("shoulder fold (mean 1 - cos of posed face normals against the artist's; 0 = the same)")
    head = " ".join(f"{c:>6s}" for c in ("all", "top", "back", "under", "front"))
    print(f"{'':25s} | {'arm (the shoulder bent)':34s} | girdle (the clavicle moved)")
    print(f"{'body':20s} {'set':4s} | {head} | {head}")
    for body in bodies:
        loaded = bs.artist_body(body, canon, args.cache_dir)
        if loaded is None:
            continue
        prepared, gt_skel, gt_skin, _, verts, faces = loaded
        if len(verts) != len(gt_skin[0]) or not {"l_shoulder", "r_shoulder", "neck", "hips"} <= set(gt_skel.keys):
            print(f"{body.name}: skipped (rows or canonical joints missing)")
            continue
        rows_of = cKDTree(prepared.input_vertices).query(verts)[1]
        tree, tree_parents, gt_work, tree_roles = bs.artist_skeleton(prepared, gt_skel, gt_skin)
        gt_roles = joint_roles(gt_skel.parents, gt_skel.keys)
        skin_a = skin_prepared(prepared, gt_work, tree_parents, tree_roles, method="gaussian")
        fit = fit_skeleton(prepared, motion.motion.skeleton, motion.motion, motion.path)
        fit_skel = Skeleton.from_names(list(fit.names), fit.parents, prepared.frame.to_input(fit.positions), canon["motions"][bs.MOTION])
        skin_b = skin_prepared(prepared, fit.positions, fit.parents, fit.roles, method="gaussian")
        settings = [("a", gt_skel, gt_roles, (tree[skin_a.joints[rows_of]], skin_a.weights[rows_of])),
                    ("b", fit_skel, fit.roles, (skin_b.joints[rows_of], skin_b.weights[rows_of]))]
        if use_blender:
            ja, jb = bs.blender_job(prepared, gt_work, tree_parents), bs.blender_job(prepared, fit.positions, fit.parents)
            heat = bs.blender_jobs([ja, jb], cache)
            settings += [("a bh", gt_skel, gt_roles, bs._rows(heat[ja["key"]], rows_of, tree)),
                         ("b bh", fit_skel, fit.roles, bs._rows(heat[jb["key"]], rows_of))]
        for tag, skel, roles, skin in settings:
            crease = shoulder_crease(verts, faces, gt_skel, gt_skin, gt_roles, skel, skin, roles)
            print(row_text(body.name, tag, crease), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
