"""Loose parts against the body surface they sit on: how far each one drifts from it over the bend poses.

For every shared body with skin_gt.npz and more than one shell: each vertex of a shell that lies
within `--sit` (of height) of another shell's surface at rest, or inside the largest shell and
within bind_inside of another's (an eye in the head), is anchored to its nearest point on that
surface (barycentric, `skin.loose.surface_blend`). Over the bench's bend poses (`metrics.bend_poses`,
as bench_skinning), the drift of an anchor is how much its distance to the anchored point changes
(/ height): a piece sliding along the surface or lifting off it drifts, one riding with it does not.
Scored over the anchors the artist's own rig keeps within gap_limit (a hand resting on the thigh
parts), as bench_skinning's shell gap is, but over every vertex that sits on a surface, not only
the touching pairs. Columns: anchors (kept / all), then per setting ((a) the artist's skeleton,
(b) lazyrig's fitted skeleton on cmu_cgspeed_01_01) lazyrig's largest drift, 99th percentile and
the share of kept anchors drifting more than gap_limit; the artist's own (a) largest drift over all
anchors is shown for scale. `--shells` lists each body's worst shells.

usage: python bench/bench_loose.py [--bodies a,b] [--sit 0.01] [--shells N]
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench_skinning as bs  # noqa: E402


def anchors(verts: np.ndarray, faces: np.ndarray, height: float, sit: float):
    """Anchored vertices, their surface triangles' vertex ids (A, 3), barycentric weights (A, 3),
    rest distance / height, and every vertex's shell."""
    from lazyrig.mesh.inside import inside_mesh
    from lazyrig.skin.loose import shell_components, surface_blend
    from lazyrig.skin.thresholds import SKIN_THRESHOLDS as th

    v = np.asarray(verts, dtype=np.float64) / height
    f = np.asarray(faces, dtype=np.int64)
    comp = shell_components(v, f, th.metric_weld)
    shell = np.argsort(np.argsort(-np.bincount(comp), kind="stable"), kind="stable")[comp]
    face_shell = shell[f[:, 0]]
    inside = np.zeros(len(v), dtype=bool)
    rest = np.flatnonzero(shell > 0)
    if len(rest):
        inside[rest] = inside_mesh(v, f[face_shell == 0], v[rest])
    ids, tris, barys, dists = [], [], [], []
    for s in range(1, int(shell.max()) + 1) if shell.max() > 0 else []:
        own = np.flatnonzero(shell == s)
        other = np.flatnonzero(shell != s)
        t_faces = f[face_shell != s]
        tri, bary, d = surface_blend(v[own], v, t_faces, other)
        keep = (d <= sit) | (inside[own] & (d <= th.bind_inside))
        ids.append(own[keep]); tris.append(tri[keep]); barys.append(bary[keep]); dists.append(d[keep])
    if not ids:
        return np.zeros(0, dtype=np.int64), np.zeros((0, 3), dtype=np.int64), np.zeros((0, 3)), np.zeros(0), shell
    return np.concatenate(ids), np.concatenate(tris), np.concatenate(barys), np.concatenate(dists), shell


def drifts(verts: np.ndarray, height: float, skel, skin: tuple, ids, tris, barys, rest) -> np.ndarray:
    """(A,) largest change of each anchor's distance to its anchored surface point / height over the poses."""
    from lazyrig.skin.metrics import bend_poses, pose_vertices

    worst = np.zeros(len(ids))
    for bend in bend_poses(skel):
        if bend.key not in skel.keys:
            continue
        x = pose_vertices(verts, skel, *skin, bend) / height
        q = np.einsum("ij,ijk->ik", barys, x[tris])
        worst = np.maximum(worst, np.abs(np.linalg.norm(x[ids] - q, axis=1) - rest))
    return worst


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bodies")
    ap.add_argument("--cache-dir")
    ap.add_argument("--sit", type=float, default=0.01, help="a loose vertex this near (of height) another shell's surface sits on it")
    ap.add_argument("--shells", type=int, default=0, help="list each body's N worst shells")
    args = ap.parse_args(argv)
    from lazyrig.fit.match import fit_skeleton
    from lazyrig.formats.motion_io import read_motion
    from lazyrig.mesh.prepare import prepare_cached
    from lazyrig.skin.attach import skin_prepared
    from lazyrig.skin.metrics import Skeleton
    from lazyrig.skin.thresholds import SKIN_THRESHOLDS as th

    canon = json.loads((bs.SHARED / "canon.json").read_text())
    motion = read_motion(bs.SHARED / "motions" / f"{bs.MOTION}.bvh")
    bodies = bs.bodies_with_skin()
    if args.bodies:
        bodies = [b for b in bodies if b.name in args.bodies.split(",")]
    print(f"{'body':20s} {'anchors':>13s} {'art a':>6s} | {'(a) max':>7s} {'p99':>6s} {'>lim':>6s} | {'(b) max':>7s} {'p99':>6s} {'>lim':>6s}")
    worst_a, worst_b = [], []
    for body in bodies:
        verts, faces = bs.read_obj(body / "mesh.obj")
        gt_skel, gt_skin, height = bs.load_gt(body, canon)
        if len(verts) != len(gt_skin[0]):
            continue
        ids, tris, barys, rest, shell = anchors(verts, faces, height, args.sit)
        if len(ids) == 0:
            continue
        prepared = prepare_cached(body / "mesh.obj", args.cache_dir)
        rows_of = cKDTree(prepared.input_vertices).query(verts)[1]
        art = drifts(verts, height, gt_skel, gt_skin, ids, tris, barys, rest)
        kept = art <= th.gap_limit
        tree, tree_parents, gt_work, tree_roles = bs.artist_skeleton(prepared, gt_skel, gt_skin)
        skin_a = skin_prepared(prepared, gt_work, tree_parents, tree_roles)
        da = drifts(verts, height, gt_skel, (tree[skin_a.joints[rows_of]], skin_a.weights[rows_of]), ids, tris, barys, rest)
        fit = fit_skeleton(prepared, motion.motion.skeleton, motion.motion, motion.path)
        fit_skel = Skeleton.from_names(list(fit.names), fit.parents, prepared.frame.to_input(fit.positions), canon["motions"][bs.MOTION])
        skin_b = skin_prepared(prepared, fit.positions, fit.parents, fit.roles)
        db = drifts(verts, height, fit_skel, (skin_b.joints[rows_of], skin_b.weights[rows_of]), ids, tris, barys, rest)
        k = kept if kept.any() else np.ones(len(ids), dtype=bool)
        line = f"{body.name:20s} {int(kept.sum()):6d}/{len(ids):6d} {art.max():6.4f} |"
        for d in (da, db):
            line += f" {d[k].max():7.4f} {np.percentile(d[k], 99):6.4f} {(d[k] > th.gap_limit).mean():6.2%} |"
        print(line.rstrip(" |"), flush=True)
        worst_a.append(da[k].max()); worst_b.append(db[k].max())
        for s in np.argsort(-np.bincount(shell[ids[k]], np.maximum(da[k], db[k]) > th.gap_limit, minlength=int(shell.max()) + 1))[:args.shells]:
            m = k & (shell[ids] == s)
            if not m.any():
                continue
            c = verts[shell == s].mean(axis=0) / height
            print(f"    shell {s:3d} ({int((shell == s).sum()):5d} verts, centre {c[0]:+.3f} {c[1]:+.3f} {c[2]:+.3f}): anchors {int(m.sum())}, "
                  f"(a) max {da[m].max():.4f} >lim {(da[m] > th.gap_limit).sum()}, (b) max {db[m].max():.4f} >lim {(db[m] > th.gap_limit).sum()}")
    if worst_a:
        print(f"worst drift (a) {max(worst_a):.4f}, (b) {max(worst_b):.4f} of height (gap_limit {th.gap_limit})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
