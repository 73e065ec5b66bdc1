"""How our blend across each limb joint differs from the artist's and from Blender's bone heat, in
setting (a) of `bench/bench_skinning.py` (the artist's skeleton, our weights).

For each body with skin_gt.npz and each canonical limb joint (hip, knee, ankle, shoulder, elbow,
wrist; both sides), the vertices the artist gives to the two segments that meet there (at least
REGION_SHARE of their weight) within REGION_REACH of the joint are placed along the child bone
(x, body heights; negative: before the joint) and the child segment's share of the two is averaged
in bins of BIN: each profile's centre (x of 50 %) and width (15-85 %), the pair's L1 mass against
the artist (x 1000, over all the body's vertices, as the bench's L1) and its signed bias (mean
share ours - artist's where either blends: + gives more to the child). Bone heat's columns come
from the bench's Blender cache (run bench_skinning.py once first; --no-blender: lazyrig only).

usage: python bench/blend_profiles.py [--bodies a,b] [--joints hip,knee] [--bins BODY:SIDE_JOINT]
--bins prints one joint's binned profiles (x, vertices, artist / lazyrig / bone heat shares).
"""
from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

REPO = Path(__file__).resolve().parents[1]
BIN = 0.004  # body heights: bin of the profiles along the bone
REGION_SHARE = 0.9  # a vertex counts for a joint's profile when the artist gives the two segments this much
REGION_REACH = 0.2  # ... and it lies this near the joint along the bone (body heights) ...
REGION_RADIUS = 0.12  # ... and this near the bone's line
BLENDING = 0.02  # a share strictly between this and 1 - this is blending (for the signed bias)
JOINTS = (("hip", "trunk", "thigh", "knee"), ("knee", "thigh", "shin", "ankle"), ("ankle", "shin", "foot", "-knee"),
          ("shoulder", "trunk", "upper_arm", "elbow"), ("elbow", "upper_arm", "forearm", "wrist"), ("wrist", "forearm", "hand", "-elbow"))


def setting_a(body: Path, canon: dict, cache: Path | None):
    """(vertices in the working frame, {"gt", "lr"[, "bh"]: (V, 13) segment weights}, canonical keys, joint positions)."""
    import bench_skinning as bs
    from lazyrig.mesh.prepare import prepare_cached
    from lazyrig.skin.attach import skin_prepared
    from lazyrig.skin.metrics import joint_segments, segment_weights

    prepared = prepare_cached(body / "mesh.obj", None)
    gt_skel, gt_skin, _ = bs.load_gt(body, canon)
    verts, _ = bs.read_obj(body / "mesh.obj")
    rows_of = cKDTree(prepared.input_vertices).query(verts)[1]
    tree, parents, work, roles = bs.artist_skeleton(prepared, gt_skel, gt_skin)
    skin = skin_prepared(prepared, work, parents, roles, method="gaussian")
    seg = joint_segments(gt_skel.parents, gt_skel.keys)
    out = {"gt": segment_weights(*gt_skin, seg), "lr": segment_weights(tree[skin.joints[rows_of]], skin.weights[rows_of], seg)}
    if cache is not None:
        done = cache / f"{bs.blender_job(prepared, work, parents)['key']}.json"
        if done.exists():
            d = json.loads(done.read_text())
            out["bh"] = segment_weights(*bs._rows((np.asarray(d["joint_index"]), np.asarray(d["weight"])), rows_of, tree), seg)
    return prepared.frame.to_working(verts), out, gt_skel.keys, prepared.frame.to_working(gt_skel.positions)


def joint_frame(verts, keys, positions, side: str, joint: str, toward: str):
    """(x along the child bone from the joint, distance from its line) of every vertex, or None."""
    k = f"{side}_{joint}"
    other = f"{side}_{toward.lstrip('-')}"
    if k not in keys or other not in keys:
        return None
    j = positions[keys[k]]
    u = positions[keys[other]] - j if not toward.startswith("-") else j - positions[keys[other]]
    u = u / max(float(np.linalg.norm(u)), 1e-12)
    x = (verts - j) @ u
    return x, np.linalg.norm((verts - j) - x[:, None] * u, axis=1)


def binned(x: np.ndarray, share: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Bin centres, counts and mean shares of the non-empty bins."""
    edges = np.arange(-REGION_REACH, REGION_REACH + BIN / 2, BIN)
    idx = np.digitize(x, edges)
    count = np.bincount(idx, minlength=len(edges) + 1)[1:len(edges)]
    total = np.bincount(idx, share, minlength=len(edges) + 1)[1:len(edges)]
    keep = count > 0
    return (0.5 * (edges[1:] + edges[:-1]))[keep], count[keep], total[keep] / count[keep]


def crossings(x: np.ndarray, share: np.ndarray) -> tuple[float, float]:
    """(centre, width): x of 50 % and of 85 % minus 15 % on the binned profile (bins of >= 3 vertices), made
    monotone from the parent side; nan where it never crosses."""
    c, n, m = binned(x, share)
    c, m = c[n >= 3], np.maximum.accumulate(m[n >= 3])
    at = []
    for level in (0.15, 0.5, 0.85):
        k = np.flatnonzero(m >= level)
        if not len(k) or k[0] == 0:
            at.append(np.nan)
            continue
        k = k[0]
        at.append(c[k - 1] + (level - m[k - 1]) / max(m[k] - m[k - 1], 1e-9) * (c[k] - c[k - 1]))
    return at[1], at[2] - at[0]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bodies")
    ap.add_argument("--joints")
    ap.add_argument("--bins", help="BODY:SIDE_JOINT, e.g. quaternius_male:l_knee")
    ap.add_argument("--no-blender", action="store_true")
    args = ap.parse_args(argv)
    sys.path.insert(0, str(REPO / "bench"))
    import bench_skinning as bs
    from lazyrig.skin.metrics import SEGMENTS

    if not (bs.SHARED / "canon.json").exists():
        print(f"shared data not found at {bs.SHARED}")
        return 0
    canon = json.loads((bs.SHARED / "canon.json").read_text())
    cache = None if args.no_blender else Path(os.environ.get("LAZYRIG_CACHE_DIR") or Path.home() / ".cache" / "lazyrig") / "bench_bone_heat"
    bodies = bs.bodies_with_skin()
    if args.bins:
        args.bodies = args.bins.split(":")[0]
    if args.bodies:
        bodies = [b for b in bodies if b.name in args.bodies.split(",")]
    wanted = set(args.joints.split(",")) if args.joints else None
    for body in bodies:
        verts, w, keys, positions = setting_a(body, canon, cache)
        print(f"{body.name} (a): x along the child bone (body heights); c: 50 % at, w: 15-85 % over; "
              "m: the pair's L1 mass x 1000; b: mean bias of the child's share (+: more to the child)")
        for side in ("l", "r"):
            for joint, parent, child, toward in JOINTS:
                if wanted and joint not in wanted:
                    continue
                frame = joint_frame(verts, keys, positions, side, joint, toward)
                if frame is None:
                    continue
                x, r = frame
                p = 0 if parent == "trunk" else SEGMENTS.index(f"{side}_{parent}")
                c = SEGMENTS.index(f"{side}_{child}")
                both = w["gt"][:, p] + w["gt"][:, c]
                region = (both >= REGION_SHARE) & (np.abs(x) < REGION_REACH) & (r < REGION_RADIUS)
                ref = w["gt"][:, c] / np.maximum(both, 1e-12)
                if args.bins and args.bins.split(":")[1] == f"{side}_{joint}":
                    rows = {k: binned(x[region], (v[:, c] / np.maximum(v[:, p] + v[:, c], 1e-12))[region]) for k, v in w.items()}
                    print("    x       n  " + "  ".join(f"{k:>5s}" for k in rows))
                    for i, xc in enumerate(rows["gt"][0]):
                        if all(rows[k][2][i] < BLENDING or rows[k][2][i] > 1 - BLENDING for k in rows):
                            continue  # nobody blends there
                        print(f"  {xc:+.3f} {rows['gt'][1][i]:4d}  " + "  ".join(f"{rows[k][2][i]:5.2f}" for k in rows))
                line = f"  {side}_{joint:9s}"
                for k, v in w.items():
                    share = v[:, c] / np.maximum(v[:, p] + v[:, c], 1e-12)
                    centre, width = crossings(x[region], share[region])
                    line += f" | {k} c{centre:+.3f} w{width:.3f}"
                    if k != "gt":
                        blend = region & (((share > BLENDING) & (share < 1 - BLENDING)) | ((ref > BLENDING) & (ref < 1 - BLENDING)))
                        mass = 1000 * np.sum(np.abs(v[:, c] - w["gt"][:, c]) * region) / len(verts)
                        line += f" m{mass:4.1f} b{np.mean((share - ref)[blend]) if blend.any() else np.nan:+.2f}"
                print(line)
    return 0


if __name__ == "__main__":
    sys.exit(main())
