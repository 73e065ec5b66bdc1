"""Surface stretch and floor contact of the exported rigs: how much the animated mesh's edges
change length, and how far its lowest point is off the floor.

For each shared body with ground truth and each shared motion, the rig `lazyrig rig` makes is
posed by linear blend skinning at FRAMES frames spread over the clip (the exported skin weights
and animation, as a glTF or FBX consumer plays them); per mesh edge and frame |log(posed length /
rest length)|. Printed per body x motion: the mean and the 99th percentile (a shoulder raised
into a peak or a head folded into the chest shows in both), then their means over the table;
and the median over those frames of the posed mesh's lowest point above the bind pose's floor,
in body heights (feet floating > 0, sinking < 0), with the mean of its magnitude.
Lower is better; bends at the joints keep it above 0. Not a target of an issue: a yardstick for
COMPUTE_TRANS and ATTACH changes, to read beside the pictures.

usage: python bench/bench_stretch.py [--bodies a,b] [--motions x,y]
"""
from __future__ import annotations

import argparse

import numpy as np

from bench_accuracy import SHARED, bodies_with_gt, body_dir, motion_files

FRAMES = 40  # frames posed per clip, evenly spread from the first to the last


def edges(faces: np.ndarray) -> np.ndarray:
    """Each undirected edge of the triangles once."""
    pairs = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    return np.unique(np.sort(pairs, axis=1), axis=0)


def posed_vertices(rigged, world_r: np.ndarray, world_p: np.ndarray) -> np.ndarray:
    """The rig's vertices under linear blend skinning for one frame's world joint transforms
    (bind world rotations are identity: a joint's skinning matrix is R (v - bind) + p)."""
    joints = rigged.skin_joints.astype(np.int64)
    local = rigged.vertices[:, None, :] - rigged.joint_positions[joints]
    posed = np.einsum("vkab,vkb->vka", world_r[joints], local) + world_p[joints]
    return np.einsum("vk,vka->va", rigged.skin_weights.astype(np.float64), posed)


def stretch_and_floor(rigged, height: float) -> tuple[float, float, float]:
    """(mean, 99th percentile) of |log(posed / rest edge length)| over edges and frames, and the
    median over frames of the lowest posed vertex above the bind floor / `height`."""
    from lazyrig.animate.floor import skinned_world

    frames = np.linspace(0, rigged.n_frames - 1, FRAMES).round().astype(np.int64)
    world_r, world_p = skinned_world(rigged.anim_rotations[frames], rigged.anim_translations[frames],
                                     rigged.joint_parents)
    e = edges(rigged.faces)
    rest = np.linalg.norm(rigged.vertices[e[:, 0]] - rigged.vertices[e[:, 1]], axis=1)
    e, rest = e[rest > 0], rest[rest > 0]
    up = np.asarray(rigged.up_axis, dtype=np.float64)
    floor = float((rigged.vertices @ up).min())
    out, lows = [], []
    for k in range(len(frames)):
        v = posed_vertices(rigged, world_r[k], world_p[k])
        out.append(np.abs(np.log(np.linalg.norm(v[e[:, 0]] - v[e[:, 1]], axis=1) / rest)))
        lows.append(float((v @ up).min()) - floor)
    s = np.concatenate(out)
    return float(s.mean()), float(np.percentile(s, 99)), float(np.median(lows)) / height


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bodies")
    ap.add_argument("--motions")
    args = ap.parse_args(argv)
    if not (SHARED / "motions").is_dir():
        print(f"shared data not found at {SHARED}")
        return 0
    from lazyrig.errors import LazyrigError
    from lazyrig.pipeline.rig import rig_mesh

    bodies = args.bodies.split(",") if args.bodies else bodies_with_gt()
    motions = [m for m in motion_files() if not args.motions or m[0] in args.motions.split(",")]
    head = f"{'body':20s} " + " ".join(f"{stem[:13]:>13s}" for stem, _, _ in motions)
    scores, floor_rows = [], []
    print(head)
    for body in bodies:
        cells, floors = [], []
        for _, path, amc in motions:
            try:
                run = rig_mesh(str(body_dir(body) / "mesh.obj"), str(path), amc=str(amc) if amc else None, outputs=[])
            except LazyrigError:
                cells.append(f"{'refused':>13s}")
                floors.append(f"{'refused':>13s}")
                continue
            mean, p99, floor = stretch_and_floor(run.rigged, run.prepared.height)
            scores.append((mean, p99, floor))
            cells.append(f"{mean:6.4f}/{p99:5.3f}")
            floors.append(f"{floor:+13.4f}")
        print(f"{body:20s} " + " ".join(cells), flush=True)
        floor_rows.append(f"{body:20s} " + " ".join(floors))
    table = np.array(scores)
    print(f"mean stretch {table[:, 0].mean():.4f}, mean 99th percentile {table[:, 1].mean():.3f}, "
          f"worst 99th percentile {table[:, 1].max():.3f} over {len(table)} rigs (mean / p99 per cell)")
    print("\nlowest point above the floor, median over the frames, body heights")
    print(head)
    print("\n".join(floor_rows))
    print(f"mean |floor offset| {np.abs(table[:, 2]).mean():.4f}, worst {np.abs(table[:, 2]).max():.4f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
