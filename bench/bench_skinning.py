"""Skin weights against the artist's (skin_gt.npz), with Blender's bone heat as an anchor.

For every shared body with skin_gt.npz (meshes/ and meshes_to_fit/), two settings:
  (a) weights computed on the artist's own skeleton (skeleton_gt.json joints and hierarchy;
      roles per joint from canon.json and the hierarchy; only the joints the artist deforms
      with, `deforming_tree`), which isolates the weighting;
  (b) end to end: lazyrig's fitted skeleton for cmu_cgspeed_01_01.bvh (canonical joints via
      canon.json's motion entry).
Columns per setting, lazyrig (lr) and Blender's automatic weights on the same skeleton and
mesh (bh): segment L1 (0 same .. 1 disjoint), dominant segment agreement (%), deformation
error (mean vertex distance / height over the bend poses; in (b) the artist's skin on its
skeleton against ours on the fitted one), and in (b) the largest gap / height that touching
points of different shells open to over the poses, over the pairs that the artist's own rig
keeps within 0.005 (pairs: kept / touching; a hand modelled apart resting on the thigh parts). Then
ATTACH times on makehuman_base and makehuman_dense (targets 0.2 s and 2 s): wall, cold; then CPU, cold and
for a new skeleton on a mesh skinned once (what a re-match pays: the mesh-only labels and operators kept).
Targets (issue 11): (a) lr below bh in L1 and deformation on every body; (b) L1 <= 0.10 and
agreement >= 95 %; gaps <= 0.005.

A contact sheet (artifacts/skinning_sheet.png, `bench/skinning_sheet.py`) shows the CMU pirouette
at four points of the clip on three bodies, the artist's weights against lazyrig's on lazyrig's
fitted skeleton, rendered by Blender (workbench, headless) from the FBX.

usage: python bench/bench_skinning.py [--bodies a,b] [--no-blender] [--cache-dir DIR] [--sheet PNG] [--pairs]
Blender results are cached under the cache dir (keyed by the input arrays' hash).
"""
from __future__ import annotations

import argparse
import hashlib
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

REPO = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("LAZYRIG_SHARED_DATA", REPO.parent / "shared" / "data"))
MOTION = "cmu_cgspeed_01_01"
BLENDER_HEIGHT = 1.75  # metres: bodies go to Blender upright at a human size (bone heat has absolute epsilons)
LEAF_BONE = 0.5  # a leaf bone continues its parent's bone for this share of its length
MIN_BONE = 0.01  # body heights: shortest bone Blender is given
SPEED_BODIES = ("makehuman_base", "makehuman_dense")
SHEET_BODIES = ("makehuman_parts", "gdquest_sophia", "sintel")
PAIR_TOP = 5  # `--pairs`: at most this many segment pairs per body and setting
PAIR_FLOOR = 0.004  # ... each carrying at least this much of the L1


def bodies_with_skin() -> list[Path]:
    out = []
    for folder in ("meshes", "meshes_to_fit"):
        root = SHARED / folder
        if root.is_dir():
            out += sorted(p for p in root.iterdir() if (p / "skin_gt.npz").exists())
    return out


def read_obj(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """The OBJ's own vertices and triangles in file order (skin_gt.npz rows follow this order)."""
    verts, faces = [], []
    for line in path.read_text().splitlines():
        if line.startswith("v "):
            verts.append(line.split()[1:4])
        elif line.startswith("f "):
            faces.append([int(t.split("/")[0]) for t in line.split()[1:4]])
    f = np.asarray(faces, dtype=np.int64)
    return np.asarray(verts, dtype=np.float64), np.where(f > 0, f - 1, f + len(verts))


def load_gt(body: Path, canon: dict):
    """Artist skeleton (input coordinates) and skin, with canonical keys."""
    from lazyrig.skin.metrics import Skeleton

    gt = json.loads((body / "skeleton_gt.json").read_text())
    names = [j["name"] for j in gt["joints"]]
    index = {n: i for i, n in enumerate(names)}
    parents = np.array([index[j["parent"]] if j["parent"] in index else -1 for j in gt["joints"]])
    pos = np.array([j["position"] for j in gt["joints"]], dtype=np.float64)
    skel = Skeleton.from_names(names, parents, pos, canon["bodies"][body.name])
    skin = np.load(body / "skin_gt.npz")
    return skel, (skin["joint_index"].astype(np.int64), skin["weight"].astype(np.float64)), float(gt["sanity"]["height"])


def main_tree(parents: np.ndarray) -> np.ndarray:
    """Joints of the largest tree, parents first (index 0 its root): the deforming skeleton
    without stray roots such as IK targets, in the order lazyrig's skeletons have."""
    from lazyrig.model.skeleton import subtree_mask, topological_order

    roots = np.flatnonzero(parents < 0)
    trees = [np.flatnonzero(subtree_mask(parents, [r])) for r in roots]
    keep = set(max(trees, key=len).tolist())
    return np.array([j for j in topological_order(parents) if j in keep], dtype=np.int64)


def deforming_tree(parents: np.ndarray, tree: np.ndarray, used: np.ndarray) -> np.ndarray:
    """The joints of `tree` (main_tree order) the artist skins with: those the artist's weights
    use, their ancestors, and a leaf that is the only child of a kept joint (an end site, the tail
    of its parent's bone). Dropped: branches no weight uses, beside the deforming skeleton (IK and
    FK copies of a limb, pole targets, a tongue the mesh lacks), as Blender's bone heat skips bones
    that do not deform and an artist's rig deforms without them."""
    parents = np.asarray(parents, dtype=np.int64)
    keep = np.zeros(len(parents), dtype=bool)
    for j in np.flatnonzero(used):
        while j >= 0 and not keep[j]:
            keep[j] = True
            j = parents[j]
    children = np.bincount(parents[parents >= 0], minlength=len(parents))
    end = (children == 0) & (parents >= 0) & ~keep
    end[end] = keep[parents[end]] & (children[parents[end]] == 1)
    return tree[(keep | end)[tree]]


def sub_skeleton(parents: np.ndarray, subset: np.ndarray) -> np.ndarray:
    """Parents re-indexed into `subset` (main_tree order)."""
    index = {int(j): i for i, j in enumerate(subset)}
    return np.array([index.get(int(parents[j]), -1) for j in subset], dtype=np.int64)


def artist_body(body: Path, canon: dict, cache_dir):
    """(prepared mesh, artist's Skeleton, artist's skin, height, OBJ vertices, OBJ faces) of a body,
    or None when lazyrig refuses its mesh (said on stdout, as the benches report a body left out)."""
    from lazyrig.errors import LazyrigError
    from lazyrig.mesh.prepare import prepare_cached

    try:
        prepared = prepare_cached(body / "mesh.obj", cache_dir)
    except LazyrigError as exc:
        print(f"{body.name}: refused ({exc})")
        return None
    gt_skel, gt_skin, height = load_gt(body, canon)
    verts, faces = read_obj(body / "mesh.obj")
    return prepared, gt_skel, gt_skin, height, verts, faces

def artist_skeleton(prepared, gt_skel, gt_skin) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Setting (a)'s skeleton: the artist's deforming joints (`deforming_tree`, main_tree order),
    their parents re-indexed into them, their positions in the prepared mesh's working frame and
    their roles: what every bench skinning the artist's own skeleton hands to skin_prepared."""
    from lazyrig.skin.metrics import joint_roles

    used = np.zeros(len(gt_skel.parents), dtype=bool)
    used[gt_skin[0][gt_skin[1] > 0]] = True
    tree = deforming_tree(gt_skel.parents, main_tree(gt_skel.parents), used)
    return (tree, sub_skeleton(gt_skel.parents, tree), prepared.frame.to_working(gt_skel.positions[tree]),
            joint_roles(gt_skel.parents, gt_skel.keys)[tree])


def bone_tails(pos: np.ndarray, parents: np.ndarray, up: np.ndarray) -> np.ndarray:
    """A tail for every joint's bone: the child that best continues the parent bone (the most
    upward one at the root), a leaf continuing its parent's bone; never shorter than MIN_BONE."""
    n = len(parents)
    tails = np.zeros_like(pos)
    for j in range(n):
        kids = np.flatnonzero(parents == j)
        before = pos[j] - pos[parents[j]] if parents[j] >= 0 else up
        before = before / max(np.linalg.norm(before), 1e-12)
        if len(kids):
            d = pos[kids] - pos[j]
            length = np.linalg.norm(d, axis=1)
            score = (d @ before) / np.maximum(length, 1e-12) + (length > MIN_BONE)
            tail = pos[kids[np.argmax(score)]]
        else:
            length = np.linalg.norm(pos[j] - pos[parents[j]]) if parents[j] >= 0 else 0.0
            tail = pos[j] + before * LEAF_BONE * length
        if np.linalg.norm(tail - pos[j]) < MIN_BONE:
            tail = pos[j] + before * MIN_BONE
        tails[j] = tail
    return tails


def blender_jobs(jobs: list[dict], cache: Path) -> dict:
    """Run the bone-heat jobs not cached yet in one headless Blender; key -> (joints, weights)."""
    todo = [j for j in jobs if not (cache / f"{j['key']}.json").exists()]
    if todo:
        with tempfile.TemporaryDirectory() as tmp:
            spec = []
            for job in todo:
                src = Path(tmp) / f"{job['key']}_in.json"
                src.write_text(json.dumps({k: v.tolist() for k, v in job["arrays"].items()}))
                spec.append({"in": str(src), "out": str(cache / f"{job['key']}.json")})
            (Path(tmp) / "jobs.json").write_text(json.dumps(spec))
            run = subprocess.run(["blender", "-b", "--factory-startup", "--python-exit-code", "1", "--python",
                                  str(REPO / "bench" / "blender_bone_heat.py"), "--", str(Path(tmp) / "jobs.json")],
                                 capture_output=True, text=True)
            if run.returncode != 0 or not all((cache / f"{j['key']}.json").exists() for j in todo):
                raise SystemExit(f"blender bone heat failed:\n{run.stdout[-3000:]}\n{run.stderr[-3000:]}")
    out = {}
    for job in jobs:
        d = json.loads((cache / f"{job['key']}.json").read_text())
        out[job["key"]] = (np.asarray(d["joint_index"], dtype=np.int64), np.asarray(d["weight"], dtype=np.float64))
    return out


def blender_job(prepared, joints_work: np.ndarray, parents: np.ndarray) -> dict:
    """Arrays for one bone-heat job: the input mesh and skeleton, upright at BLENDER_HEIGHT."""
    verts = prepared.frame.to_working(prepared.input_vertices) * BLENDER_HEIGHT
    heads = np.asarray(joints_work) * BLENDER_HEIGHT
    tails = bone_tails(heads, parents, np.array([0.0, 1.0, 0.0]))
    arrays = {"vertices": verts, "faces": np.asarray(prepared.input_faces, dtype=np.int64), "heads": heads, "tails": tails,
              "parents": np.asarray(parents, dtype=np.int64)}
    h = hashlib.sha256()
    for k in sorted(arrays):
        h.update(np.ascontiguousarray(arrays[k]).tobytes())
    h.update((REPO / "bench" / "blender_bone_heat.py").read_bytes())
    return {"key": h.hexdigest()[:20], "arrays": arrays}


def pair_lines(name: str, verts: np.ndarray, height: float, gt_skel, gt_skin, settings: list) -> list[str]:
    """The segment pairs (ours -> artist's) that carry each setting's L1, largest first (at least
    PAIR_FLOOR of it), each with the artist's canonical joint nearest most of it; then how much
    of the L1 and of the disagreement lies on ties (`segment_ties` on that setting's skeleton:
    the vertices no rule of distance decides) (`--pairs`)."""
    from lazyrig.skin.metrics import SEGMENTS, joint_segments, segment_flows, segment_ties, segment_weights

    ref = segment_weights(*gt_skin, joint_segments(gt_skel.parents, gt_skel.keys))
    keys = sorted(gt_skel.keys)
    near = cKDTree(gt_skel.positions[[gt_skel.keys[k] for k in keys]]).query(verts)[1]
    lines = []
    for tag, skel, skin in settings:
        flow = segment_flows(ref, segment_weights(*skin, joint_segments(skel.parents, skel.keys)))
        pair = flow.sum(axis=0) / len(verts)
        parts = []
        for i, j in zip(*np.unravel_index(np.argsort(-pair, axis=None)[:PAIR_TOP], pair.shape)):
            if pair[i, j] < PAIR_FLOOR:
                break
            at = np.bincount(near, flow[:, i, j], minlength=len(keys))
            parts.append(f"{SEGMENTS[i]}->{SEGMENTS[j]} {pair[i, j]:.3f} (at {keys[int(at.argmax())]} {at.max() / at.sum():.0%})")
        lines.append(f"  {name} ({tag}) L1 {pair.sum():.3f}: " + "; ".join(parts))
        tie = segment_ties(verts, height, skel)
        l1 = flow.sum(axis=(1, 2))
        same = ref.argmax(axis=1) == segment_weights(*skin, joint_segments(skel.parents, skel.keys)).argmax(axis=1)
        lines.append(f"    ties {tie.mean():.1%} of the vertices carry L1 {l1[tie].sum() / len(verts):.3f}; agreement "
                     f"on them {same[tie].mean() if tie.any() else 1.0:.1%}, elsewhere {same[~tie].mean() if (~tie).any() else 1.0:.1%}")
    return lines


def scores(vertices, height, gt_skel, gt_skin, skel, skin, pairs=None) -> dict:
    """Segment L1, agreement, deformation error (and shell gap when pairs are given)."""
    from lazyrig.skin.metrics import (deformation_error, dominant_agreement, joint_segments, segment_l1, segment_weights,
                                      shell_gap)

    ref = segment_weights(*gt_skin, joint_segments(gt_skel.parents, gt_skel.keys))
    ours = segment_weights(*skin, joint_segments(skel.parents, skel.keys))
    out = {"l1": segment_l1(ref, ours), "agree": dominant_agreement(ref, ours),
           "deform": deformation_error(vertices, height, gt_skel, gt_skin, skel, skin)}
    if pairs is not None:
        out["gap"] = shell_gap(vertices, pairs, height, skel, skin)
    return out


def attach_time(prepared, fit, skin_prepared, kind: str | None = None, clock=time.perf_counter) -> float:
    """Best of three ATTACH runs on the fitted skeleton: cold (`kind` None: no weights, labels or
    operators kept from before), or with only the memo of `kind` forgotten ("skin": a new
    skeleton on a mesh already skinned once, as a re-match pays it); `clock` wall or CPU."""
    best = float("inf")
    from lazyrig.memo import forget

    skin_prepared(prepared, fit.positions, fit.parents, fit.roles)
    for _ in range(3):
        forget(prepared, kind)
        t0 = clock()
        skin_prepared(prepared, fit.positions, fit.parents, fit.roles)
        best = min(best, clock() - t0)
    return best


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bodies")
    ap.add_argument("--no-blender", action="store_true")
    ap.add_argument("--cache-dir")
    ap.add_argument("--sheet", default=str(REPO / "artifacts" / "skinning_sheet.png"), help="contact sheet PNG ('' for none)")
    ap.add_argument("--pairs", action="store_true", help="also print which segment pairs (ours -> artist's) carry the L1, and near which joint")
    ap.add_argument("--method", choices=("heat", "gaussian"), default="heat", help="ATTACH as lazyrig rig --skin METHOD: bone heat, or Gaussians with loose shells bound (the default)")
    args = ap.parse_args(argv)
    if not (SHARED / "canon.json").exists():
        print(f"shared data not found at {SHARED}")
        return 0
    from lazyrig.formats.motion_io import read_motion
    from lazyrig.fit.match import fit_skeleton
    from lazyrig.skin.metrics import Skeleton, pair_gaps, shell_pairs
    from lazyrig.skin.thresholds import SKIN_THRESHOLDS
    from lazyrig.skin.attach import skin_prepared as attach

    def skin_prepared(prepared, positions, parents, roles):
        return attach(prepared, positions, parents, roles, method=args.method)
    canon = json.loads((SHARED / "canon.json").read_text())
    motion = read_motion(SHARED / "motions" / f"{MOTION}.bvh")
    cache = Path(args.cache_dir or os.environ.get("LAZYRIG_CACHE_DIR") or Path.home() / ".cache" / "lazyrig") / "bench_bone_heat"
    cache.mkdir(parents=True, exist_ok=True)
    bodies = bodies_with_skin()
    if args.bodies:
        bodies = [b for b in bodies if b.name in args.bodies.split(",")]
    use_blender = not args.no_blender and subprocess.run(["which", "blender"], capture_output=True).returncode == 0
    rows, jobs, pair_text = [], [], []
    for body in bodies:
        loaded = artist_body(body, canon, args.cache_dir)
        if loaded is None:
            continue
        prepared, gt_skel, gt_skin, height, verts, faces = loaded
        if len(verts) != len(gt_skin[0]):
            print(f"{body.name}: {len(verts)} OBJ vertices but {len(gt_skin[0])} artist rows; skipped")
            continue
        # the weights are scored on the OBJ's own rows: each takes its nearest input vertex's
        rows_of = cKDTree(prepared.input_vertices).query(verts)[1]
        touching = shell_pairs(verts, faces, height)
        # the pairs the artist's own rig keeps together (a hand resting on the thigh may part)
        pairs = touching[pair_gaps(verts, touching, height, gt_skel, gt_skin) <= SKIN_THRESHOLDS.gap_limit]
        # (a) the artist's skeleton
        tree, tree_parents, gt_work, roles = artist_skeleton(prepared, gt_skel, gt_skin)
        t0 = time.perf_counter()
        skin_a = skin_prepared(prepared, gt_work, tree_parents, roles)
        t_a = time.perf_counter() - t0
        a = scores(verts, height, gt_skel, gt_skin, gt_skel, (tree[skin_a.joints[rows_of]], skin_a.weights[rows_of]), pairs)
        # (b) lazyrig's fitted skeleton
        fit = fit_skeleton(prepared, motion.motion.skeleton, motion.motion, motion.path)
        fit_skel = Skeleton.from_names(list(fit.names), fit.parents, prepared.frame.to_input(fit.positions), canon["motions"][MOTION])
        skin_b = skin_prepared(prepared, fit.positions, fit.parents, fit.roles)
        b = scores(verts, height, gt_skel, gt_skin, fit_skel, (skin_b.joints[rows_of], skin_b.weights[rows_of]), pairs)
        if args.pairs:
            pair_text += pair_lines(body.name, verts, height, gt_skel, gt_skin, [
                ("a", gt_skel, (tree[skin_a.joints[rows_of]], skin_a.weights[rows_of])),
                ("b", fit_skel, (skin_b.joints[rows_of], skin_b.weights[rows_of]))])
        row = {"body": body.name, "a": a, "b": b, "touching": len(touching), "pairs": len(pairs), "t": t_a, "v": len(verts),
               "gt_skel": gt_skel, "gt_skin": gt_skin, "verts": verts}
        if use_blender:
            ja, jb = blender_job(prepared, gt_work, tree_parents), blender_job(prepared, fit.positions, fit.parents)
            jobs += [ja, jb]
            row.update(ka=ja["key"], kb=jb["key"], gt_skel=gt_skel, fit_skel=fit_skel, gt_skin=gt_skin, height=height,
                       verts=verts, pairs_arr=pairs, rows_of=rows_of, tree=tree)
        rows.append(row)
        print(f"  {body.name}: done", file=sys.stderr, flush=True)
    if use_blender and jobs:
        t0 = time.perf_counter()
        heat = blender_jobs(jobs, cache)
        print(f"  blender: {time.perf_counter() - t0:.0f} s", file=sys.stderr)
        for row in rows:
            row["ba"] = scores(row["verts"], row["height"], row["gt_skel"], row["gt_skin"], row["gt_skel"], _rows(heat[row["ka"]], row["rows_of"], row["tree"]),
                               row["pairs_arr"])
            row["bb"] = scores(row["verts"], row["height"], row["gt_skel"], row["gt_skin"], row["fit_skel"], _rows(heat[row["kb"]], row["rows_of"]),
                               row["pairs_arr"])
    print_table(rows, use_blender)
    if pair_text:
        print("segment pairs carrying the L1 (ours -> artist's, share of the body's L1 mass, nearest artist joint):")
        print("\n".join(pair_text))
    if args.sheet and use_blender:
        from skinning_sheet import render_sheet

        print(render_sheet([b for b in bodies if b.name in SHEET_BODIES], SHARED, canon, Path(args.sheet), load_gt, read_obj))
    print_speed(args.cache_dir, motion, skin_prepared)
    return 0


def _rows(skin: tuple, rows: np.ndarray, joints: np.ndarray | None = None) -> tuple:
    """Skin rows for the OBJ's vertices, joint indices mapped back through `joints`."""
    j = skin[0][rows]
    return (j if joints is None else joints[j]), skin[1][rows]


def print_table(rows: list[dict], blender: bool) -> None:
    nan = {"l1": np.nan, "agree": np.nan, "deform": np.nan, "gap": np.nan}
    print("(a) artist's skeleton | (b) lazyrig's fitted skeleton (cmu_cgspeed_01_01); lr = lazyrig, bh = Blender bone heat")
    print(f"{'body':20s} | {'L1 lr':>6s} {'bh':>6s} {'agr lr':>6s} {'bh':>6s} {'def lr':>7s} {'bh':>7s} {'gap lr':>6s} {'bh':>6s} | "
          f"{'L1 lr':>6s} {'bh':>6s} {'agr lr':>6s} {'bh':>6s} {'def lr':>7s} {'bh':>7s} | {'gap lr':>6s} {'bh':>6s} {'pairs':>13s}")
    for r in rows:
        a, b = r["a"], r["b"]
        ba, bb = r.get("ba", nan), r.get("bb", nan)
        print(f"{r['body']:20s} | {a['l1']:6.3f} {ba['l1']:6.3f} {100 * a['agree']:6.1f} {100 * ba['agree']:6.1f} "
              f"{a['deform']:7.4f} {ba['deform']:7.4f} {a['gap']:6.4f} {ba['gap']:6.4f} | {b['l1']:6.3f} {bb['l1']:6.3f} {100 * b['agree']:6.1f} "
              f"{100 * bb['agree']:6.1f} {b['deform']:7.4f} {bb['deform']:7.4f} | {b['gap']:6.4f} {bb['gap']:6.4f} "
              f"{r['pairs']:6d}/{r['touching']:6d}")
    if not rows:
        return
    wins = sum(r["a"]["l1"] < r.get("ba", nan)["l1"] and r["a"]["deform"] < r.get("ba", nan)["deform"] for r in rows)
    ties = sum(r["a"]["l1"] <= r.get("ba", nan)["l1"] + 0.005 and r["a"]["deform"] <= r.get("ba", nan)["deform"] + 5e-5
               for r in rows)
    worst_l1 = max(r["b"]["l1"] for r in rows)
    worst_agree = min(r["b"]["agree"] for r in rows)
    print(f"(a) lazyrig below bone heat in L1 and deformation on {wins}/{len(rows)} bodies, within 0.005 / 0.00005 of it "
          f"on {ties}/{len(rows)}" + ("" if blender else " (no Blender)"))
    print(f"(b) worst segment L1 {worst_l1:.3f} (target <= 0.10), worst agreement {100 * worst_agree:.1f} % (target >= 95 %)")
    print(f"worst shell gap {max(r['a']['gap'] for r in rows):.4f} (a), {max(r['b']['gap'] for r in rows):.4f} (b) "
          "of height (target <= 0.005)")


def print_speed(cache_dir, motion, skin_prepared) -> None:
    from lazyrig.fit.match import fit_skeleton
    from lazyrig.mesh.prepare import prepare_cached

    for name in SPEED_BODIES:
        path = SHARED / "meshes" / name / "mesh.obj"
        if not path.exists():
            continue
        prepared = prepare_cached(path, cache_dir)
        fit = fit_skeleton(prepared, motion.motion.skeleton, motion.motion, motion.path)
        cpu_cold, cpu_new = (attach_time(prepared, fit, skin_prepared, kind, time.process_time) for kind in (None, "skin"))
        print(f"ATTACH {name}: {attach_time(prepared, fit, skin_prepared):.3f} s ({len(prepared.input_faces)} input faces, "
              f"{len(prepared.work_faces)} working faces); CPU: cold {cpu_cold:.3f} s, new skeleton {cpu_new:.3f} s")


if __name__ == "__main__":
    sys.path.insert(0, str(REPO))
    sys.exit(main())
