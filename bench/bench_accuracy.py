"""Accuracy of the fitted skeleton against the shared bodies' ground truth.

For each body with skeleton_gt.json and each shared motion: mean distance between the fit's
canonical joints (hips, hip, knee, ankle, shoulder, elbow, wrist, neck; left and right; the
pairs come from canon.json) and the ground truth's, divided by body height; plus left/right
swaps (a fitted left joint nearer the right ground truth than the left). Targets: every body
<= 0.025 on average over the motions and <= 0.03 for every motion, median body <= 0.015, no
swaps; moonshot < 0.02.

Also printed: the same table's mean for `--match seed` (the paper's own match, no landmark
snapping: the gain over the paper as a measured column) and the Spearman rank correlation of
each scored joint's reported confidence with its error (negated: high confidence, low error).

`--dump` prints, per body and motion, each scored joint's signed offset from the ground truth
(body heights, the body's working axes): `out` lateral away from the mid-plane (left joints to
the left, right ones to the right), `up`, `front`, and `dist` along the ground truth's limb
toward its distal end (hip -> knee -> ankle -> its foot's continuation; shoulder -> elbow -> wrist),
with the landmark's evidence: which fitted joints are off, which way, and by which rule.

usage: python bench/bench_accuracy.py [--bodies a,b] [--motions x,y] [--per-joint] [--no-seed] [--dump]
"""
from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("LAZYRIG_SHARED_DATA", REPO.parent / "shared" / "data"))
BODY_DIRS = ("meshes", "meshes_to_fit")  # the development bodies and the held-out styles
UNSCORED = ("head",)  # printed per joint with --per-joint, kept out of the means (comparable with earlier tables)
SCORED = ("hips", "l_hip", "r_hip", "l_knee", "r_knee", "l_ankle", "r_ankle", "l_shoulder", "r_shoulder",
          "l_elbow", "r_elbow", "l_wrist", "r_wrist", "neck")


def body_dir(body: str) -> Path:
    """The shared folder holding `body` (meshes/ first, then meshes_to_fit/)."""
    for sub in BODY_DIRS:
        if (SHARED / sub / body / "skeleton_gt.json").exists():
            return SHARED / sub / body
    return SHARED / BODY_DIRS[0] / body


def bodies_with_gt() -> list[str]:
    """Every shared body with a ground-truth skeleton, over all body folders."""
    names = set()
    for sub in BODY_DIRS:
        root = SHARED / sub
        if root.is_dir():
            names.update(p.name for p in root.iterdir() if (p / "skeleton_gt.json").exists())
    return sorted(names)


def motion_files() -> list[tuple[str, Path, Path | None]]:
    out = []
    for p in sorted((SHARED / "motions").iterdir()):
        if p.suffix.lower() == ".bvh":
            out.append((p.stem, p, None))
        elif p.suffix.lower() == ".asf":
            amc = p.with_suffix(".amc")
            out.append((p.stem, p, amc if amc.exists() else None))
    return out


def score_fit(fit, prepared, body: str, motion_stem: str, canon: dict, keys: tuple = SCORED) -> tuple[dict, int]:
    """Per canonical joint error / height (of `keys`) and the number of left/right swaps."""
    gt = json.loads((body_dir(body) / "skeleton_gt.json").read_text())
    height = float(gt["sanity"]["height"])
    gpos = {j["name"]: np.asarray(j["position"], dtype=np.float64) for j in gt["joints"]}
    bmap, mmap = canon["bodies"][body], canon["motions"][motion_stem]
    fitted = prepared.frame.to_input(fit.positions)
    names = list(fit.names)
    errs, swaps = {}, 0
    for key in keys:
        p = fitted[names.index(mmap[key])]
        errs[key] = float(np.linalg.norm(p - gpos[bmap[key]]) / height)
        if key.startswith("l_"):
            other = "r_" + key[2:]
            q = fitted[names.index(mmap[other])]
            d_same = np.linalg.norm(p - gpos[bmap[key]]) + np.linalg.norm(q - gpos[bmap[other]])
            d_swap = np.linalg.norm(p - gpos[bmap[other]]) + np.linalg.norm(q - gpos[bmap[key]])
            swaps += int(d_swap < d_same)
    return errs, swaps


LIMB_NEXT = {"hip": "knee", "knee": "ankle", "shoulder": "elbow", "elbow": "wrist"}  # distal neighbour on a limb
LIMB_PREV = {"ankle": "knee", "wrist": "elbow"}  # ends: distal = away from this one


def distal_direction(key: str, gpos: dict, bmap: dict) -> np.ndarray | None:
    """Unit direction along the ground truth's limb toward its distal end at joint `key`, or None (axial)."""
    side, _, part = key.partition("_")
    if not part:
        return None
    if part in LIMB_NEXT:
        d = gpos[bmap[f"{side}_{LIMB_NEXT[part]}"]] - gpos[bmap[key]]
    else:
        d = gpos[bmap[key]] - gpos[bmap[f"{side}_{LIMB_PREV[part]}"]]
    return d / (np.linalg.norm(d) or 1.0)


def dump_offsets(fit, prepared, body: str, motion_stem: str, canon: dict) -> list[str]:
    """One line per scored joint: error, signed offset (out, up, front, dist) / height, evidence."""
    gt = json.loads((body_dir(body) / "skeleton_gt.json").read_text())
    height = float(gt["sanity"]["height"])
    gpos = {j["name"]: np.asarray(j["position"], dtype=np.float64) for j in gt["joints"]}
    bmap, mmap = canon["bodies"][body], canon["motions"][motion_stem]
    fitted = prepared.frame.to_input(fit.positions)
    rot = prepared.frame.rotation
    names = list(fit.names)
    lines = []
    for key in SCORED:
        delta = fitted[names.index(mmap[key])] - gpos[bmap[key]]
        left, up, front = rot @ delta / height
        out = left if key.startswith("l_") else -left if key.startswith("r_") else left
        d = distal_direction(key, gpos, bmap)
        dist = float(delta @ d / height) if d is not None else float("nan")
        ev = fit.landmarks.evidence.get(key, "")
        lines.append(f"  {body:20s} {motion_stem[:10]:10s} {key:11s} {np.linalg.norm(delta) / height:.4f}  out {out:+.4f}"
                     f" up {up:+.4f} front {front:+.4f} dist {dist:+.4f}  {ev}")
    return lines


def scored_confidence(fit, motion_stem: str, canon: dict) -> dict:
    """Reported confidence of each scored joint of a fit."""
    mmap = canon["motions"][motion_stem]
    names = list(fit.names)
    return {key: float(fit.confidence[names.index(mmap[key])]) for key in SCORED}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bodies")
    ap.add_argument("--motions")
    ap.add_argument("--per-joint", action="store_true")
    ap.add_argument("--cache-dir")
    ap.add_argument("--no-seed", action="store_true", help="skip the --match seed baseline column")
    ap.add_argument("--dump", action="store_true", help="per body and motion, each joint's signed offset and evidence")
    args = ap.parse_args(argv)
    if not (SHARED / "canon.json").exists():
        print(f"shared data not found at {SHARED}")
        return 0
    from lazyrig.errors import LazyrigError
    from lazyrig.formats.motion_io import read_motion
    from lazyrig.fit.match import fit_skeleton
    from lazyrig.mesh.prepare import prepare_cached

    canon = json.loads((SHARED / "canon.json").read_text())
    bodies = bodies_with_gt()
    if args.bodies:
        bodies = [b for b in bodies if b in args.bodies.split(",")]
    motions = motion_files()
    if args.motions:
        motions = [m for m in motions if m[0] in args.motions.split(",")]
    loaded = {stem: read_motion(p, amc) for stem, p, amc in motions}
    stems = [m[0] for m in motions]
    short = {s: s[:10] for s in stems}
    print(f"{'body':22s} " + " ".join(f"{short[s]:>10s}" for s in stems) + f" {'mean':>7s} {'worst':>7s} swaps {'seed':>7s}")
    per_joint_all: dict[str, list[float]] = {k: [] for k in SCORED + UNSCORED}
    worst_overall = 0.0
    conf_all: list[float] = []
    err_all: list[float] = []
    body_means: list[float] = []
    dumped: list[str] = []
    for body in bodies:
        try:
            prepared = prepare_cached(body_dir(body) / "mesh.obj", args.cache_dir)
        except LazyrigError as exc:
            print(f"{body:22s} refused: {exc}")
            continue
        row, seed_row, swaps_total = [], [], 0
        for stem in stems:
            lm = loaded[stem]
            fit = fit_skeleton(prepared, lm.motion.skeleton, lm.motion, lm.path)
            errs, swaps = score_fit(fit, prepared, body, stem, canon, SCORED + UNSCORED)
            if args.dump:
                dumped += dump_offsets(fit, prepared, body, stem, canon)
            conf = scored_confidence(fit, stem, canon)
            for k, v in errs.items():
                per_joint_all[k].append(v)
                if k in SCORED:
                    err_all.append(v)
                    conf_all.append(conf[k])
            row.append(float(np.mean([errs[k] for k in SCORED])))
            swaps_total += swaps
            if not args.no_seed:
                seed = fit_skeleton(prepared, lm.motion.skeleton, lm.motion, lm.path, match="seed")
                seed_row.append(float(np.mean(list(score_fit(seed, prepared, body, stem, canon)[0].values()))))
        worst_overall = max(worst_overall, max(row))
        body_means.append(float(np.mean(row)))
        seed_txt = f" {np.mean(seed_row):7.4f}" if seed_row else ""
        print(f"{body:22s} " + " ".join(f"{v:10.4f}" for v in row) + f" {np.mean(row):7.4f} {max(row):7.4f} {swaps_total:5d}" + seed_txt)
    if dumped:
        print("signed offsets from the ground truth (body heights; out = away from the mid-plane, dist = toward the limb's end):")
        print("\n".join(dumped))
    if args.per_joint:
        print("per canonical joint, mean over bodies x motions:")
        for k, v in per_joint_all.items():
            if v:
                note = "  not in the means" if k in UNSCORED else ""
                print(f"  {k:11s} {np.mean(v):.4f}  (max {np.max(v):.4f}){note}")
    print(f"worst body x motion mean error: {worst_overall:.4f} (target <= 0.03)")
    if body_means:
        print(f"worst body mean error (over the motions): {max(body_means):.4f} (target <= 0.025)")
        print(f"median body mean error: {np.median(body_means):.4f} (target <= 0.015)")
    if len(err_all) > 2:
        from scipy.stats import spearmanr

        rho = float(spearmanr(conf_all, -np.asarray(err_all)).statistic)
        print(f"Spearman(confidence, -error) over {len(err_all)} scored joints: {rho:.3f} (target >= 0.4)")
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(REPO))
    sys.exit(main())
