"""`lazyrig sample`: write the procedural sample (mannequin mesh, its ground truth, a walk)."""
from __future__ import annotations

import argparse

from lazyrig.errors import InputError


def register(subparsers) -> None:
    """Add the `sample` sub-command."""
    p = subparsers.add_parser(
        "sample",
        help="write the procedural sample: a watertight mannequin, its joints, a walk-cycle BVH",
        description="Write mannequin.obj (watertight, ~20k triangles, Y up, facing +Z), mannequin_joints.json\n"
                    "(ground-truth joints, skeleton_gt.json shape) and walk.bvh (a looping walk on a skeleton\n"
                    "of its own) into DIR. Same arguments give the same bytes.",
        epilog="example:\n  lazyrig sample -o sample --pose T --height 1.8\n"
               "  lazyrig rig sample/mannequin.obj sample/walk.bvh -o sample/rigged.glb",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("-o", "--output", metavar="DIR", required=True, help="output folder (created if missing)")
    p.add_argument("--pose", default="A", type=str.upper, choices=("T", "A", "V"),
                   help="arm pose of the mesh: T (horizontal), A (45 deg down), V (18 deg from vertical) (default: A)")
    p.add_argument("--height", type=float, default=1.75, help="body height in metres, 0.1 to 10 (default: 1.75)")
    p.add_argument("--textured", action="store_true",
                   help="also write mannequin_textured.obj/.mtl, mannequin_texture.png, mannequin_textured.glb/.gltf "
                        "(UV-mapped, checker texture) (default: off)")
    p.set_defaults(func=run_sample)


def run_sample(args) -> int:
    from lazyrig.sample import write_sample

    if not (args.height == args.height and 0.1 <= args.height <= 10.0):
        raise InputError(None, f"--height {args.height!r} out of range (0.1 .. 10 m)")
    from lazyrig.outputs import ensure_folder

    ensure_folder(args.output)  # before building the sample
    paths = write_sample(args.output, args.pose, args.height, textured=args.textured)
    for role in paths:
        print(paths[role])
    return 0
