"""`lazyrig rig MESH MOTION -o OUT.glb [...]`: the main job, one command."""
from __future__ import annotations

import argparse
import sys


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "rig",
        help="fit the motion's own skeleton in a skeleton-less mesh, skin it, export animated glTF/FBX",
        description="Fit MOTION's skeleton inside MESH (LMSA), skin the mesh, retarget every frame and "
        "write one or more outputs (.glb, .gltf, .fbx), optionally a JSON report and a PNG of the fit.",
    )
    p.add_argument("mesh", help="input mesh (OBJ, PLY, STL, OFF, glTF/GLB) without a skeleton")
    p.add_argument("motion", help="motion file: BVH, FBX, glTF/GLB, or ASF (give the AMC with --amc)")
    p.add_argument("-o", "--output", action="append", required=True, metavar="OUT",
                   help="output file, format by extension (.glb, .gltf, .fbx); repeat for several")
    p.add_argument("--amc", help="AMC motion for an ASF skeleton")
    p.add_argument("--report", metavar="FILE", help="write the JSON report (schema lazyrig.report/1)")
    p.add_argument("--png", metavar="FILE", help="draw the fitted skeleton in the mesh, front and side")
    p.add_argument("--face-budget", type=int, default=50000, metavar="N", help="working face budget (default 50000)")
    p.add_argument("--cache-dir", metavar="DIR", help="preparation cache (default $LAZYRIG_CACHE_DIR or ~/.cache/lazyrig)")
    p.add_argument("--strict", action="store_true", help="treat motion-reader warnings as errors (exit 2)")
    p.add_argument("--no-cache", action="store_true", help="prepare the mesh afresh, do not read or write the cache")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from lazyrig.rig import rig_mesh

    result = rig_mesh(
        args.mesh, args.motion, amc=args.amc, outputs=args.output, report_path=args.report,
        png_path=args.png, face_budget=args.face_budget, cache_dir=args.cache_dir, use_cache=not args.no_cache,
        strict=args.strict,
    )
    rep = result.report
    for warning in rep["motion"].get("warnings", ()):
        print(f"warning: {warning}", file=sys.stderr)
    n_un = len(rep["unmatched"])
    print(f"rigged {args.mesh} with {rep['motion']['joints']} joints x {rep['motion']['frames']} frames "
          f"({n_un} unmatched) -> {', '.join(args.output)}")
    return 0
