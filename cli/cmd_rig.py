"""`lazyrig rig MESH MOTION [MOTION ...] -o OUT.glb [...]`: the main job, one command."""
from __future__ import annotations

import argparse
import sys

from lazyrig.cli.main import HelpFormatter
from lazyrig.mesh import DEFAULT_FACE_BUDGET

EXAMPLES = """\
examples:
  lazyrig rig body.obj walk.bvh -o body.glb
  lazyrig rig body.obj walk.bvh run.bvh -o body.glb -o body.fbx --report report.json
  lazyrig rig body.obj 07.asf --amc 07_01.amc --amc 07_05.amc -o body.fbx
  lazyrig rig body.obj walk.bvh --in-place --frames 0:60 --fps 30 -o walk_loop.glb
  lazyrig rig body.obj walk.bvh --bind-pose-only -o body_bind.glb

The skeleton is fitted from the FIRST motion; every further motion must have the same joint
names and hierarchy (bone lengths may differ) and is retargeted onto that skeleton, one
animation (glTF) / AnimationStack (FBX) each, named after the motion file. A motion with
another skeleton is refused (exit 2, naming it): rig it in a separate run.
Every output path is checked before any work: known extension, folder (created if missing),
writable."""


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "rig",
        help="fit the motion's own skeleton in a skeleton-less mesh, skin it, export animated glTF/FBX",
        description="Fit the first MOTION's skeleton inside MESH (LMSA), skin the mesh, retarget every\n"
        "motion's frames onto it and write one or more outputs (.glb, .gltf, .fbx), optionally a JSON\n"
        "report and a PNG of the fit.",
        epilog=EXAMPLES, formatter_class=HelpFormatter,
    )
    p.add_argument("mesh", metavar="MESH", help="input mesh (OBJ, PLY, STL, OFF, glTF/GLB, FBX) without a skeleton")
    p.add_argument("motion", nargs="*", metavar="MOTION",
                   help="motion file(s): BVH, FBX, glTF/GLB, or ASF (frames from --amc); one clip each, the first gives the skeleton")
    p.add_argument("--motion", dest="more_motions", action="append", default=[], metavar="FILE",
                   help="a further motion file (repeatable; after the positional ones)")
    p.add_argument("-o", "--output", action="append", required=True, metavar="OUT",
                   help="output file, format by extension (.glb, .gltf, .fbx); repeat for several formats")
    p.add_argument("--amc", action="append", default=[], metavar="FILE",
                   help="AMC frames for an ASF skeleton (repeatable: with one ASF, one clip per AMC; with several "
                        "ASFs, one AMC each in order). An ASF without --amc gives the rest pose, with a warning")
    p.add_argument("--report", metavar="FILE", help="write the JSON report (schema lazyrig.report/1) here (default: none)")
    p.add_argument("--png", metavar="FILE", help="draw the fitted skeleton in the mesh, front and side, to this .png; joints of low confidence "
                   "as large yellow dots (default: none)")
    root = p.add_mutually_exclusive_group()
    root.add_argument("--in-place", action="store_true",
                      help="remove the root's travel on the ground plane (vertical motion kept)")
    root.add_argument("--root-motion", choices=("keep",), default="keep",
                      help="keep the root's travel as captured (default: keep)")
    p.add_argument("--frames", metavar="A:B",
                   help="keep frames A to B-1 of every motion (0-based; A: or :B allowed; default: all)")
    p.add_argument("--fps", type=float, metavar="N",
                   help="resample every clip to N frames per second (slerp rotations, lerp translations; "
                        "default: the motion's own rate)")
    p.add_argument("--bind-pose-only", action="store_true",
                   help="export the skinned mesh and skeleton in the bind pose, with no animation")
    p.add_argument("--face-budget", type=int, default=DEFAULT_FACE_BUDGET, metavar="N",
                   help=f"faces of the working mesh used for the analysis (default: {DEFAULT_FACE_BUDGET})")
    p.add_argument("--cache-dir", metavar="DIR", help="cache of mesh preparations, motion readings, skin weights and re-read meshes "
                        "(default: $LAZYRIG_CACHE_DIR or ~/.cache/lazyrig)")
    p.add_argument("--cache-limit", type=float, metavar="MB",
                   help="keep the cache folder's entries under MB megabytes, the least recently used deleted first "
                        "(0: no limit; default: $LAZYRIG_CACHE_LIMIT_MB or 2048)")
    p.add_argument("--strict", action="store_true",
                   help="treat motion-reader warnings (stale frame count, names with spaces, ...) as errors, exit 2 (default: warn)")
    p.add_argument("--no-cache", action="store_true", help="prepare the mesh (and read, skin) afresh, do not read or write the cache")
    p.add_argument("--up", type=_up_axis, metavar="AXIS",
                   help="the mesh's up axis, x, y or z with an optional sign (default: detected from the body)")
    p.add_argument("--unit", type=_unit, metavar="UNIT",
                   help="the mesh's unit: m, dm, cm, mm, in, ft or metres per unit (default: glTF metres, "
                        "otherwise the metric unit giving a human height); glTF output is converted to "
                        "+Y up metres, FBX declares it")
    p.add_argument("--match", choices=("default", "seed"), default="default",
                   help="seed: the paper's own match (every joint at the candidate of nearest quadruple "
                        "semantics, no landmark snapping), a baseline; default: landmark-settled")
    p.add_argument("--skin", choices=("gaussian", "heat"), default="gaussian",
                   help="ATTACH: heat = bone-heat diffusion within the body-part limits (closer to an artist's "
                        "weights in bend poses, slower); gaussian = normalised Gaussians of distance, smoothed "
                        "(default: gaussian)")
    p.set_defaults(func=run)


def _up_axis(text: str):
    from lazyrig.pipeline.units import parse_up

    try:
        return parse_up(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _unit(text: str):
    from lazyrig.pipeline.units import parse_unit

    try:
        return parse_unit(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def clip_options(args: argparse.Namespace):
    """The ClipOptions of the command line, validated (InputError on a bad value)."""
    from lazyrig.pipeline.clips import ClipOptions, check_fps, parse_frame_range

    check_fps(args.fps)
    frames = parse_frame_range(args.frames) if args.frames is not None else None
    return ClipOptions(in_place=bool(args.in_place), frames=frames, fps=args.fps, bind_pose_only=bool(args.bind_pose_only))


def run(args: argparse.Namespace) -> int:
    from lazyrig.errors import InputError
    from lazyrig.pipeline.clips import motion_pairs
    from lazyrig.pipeline.rig import rig_mesh

    motions = list(args.motion) + list(args.more_motions)
    if not motions:
        raise InputError(None, "no motion given: rig MESH MOTION [MOTION ...] (or --motion FILE)")
    options = clip_options(args)
    pairs = motion_pairs(motions, args.amc)
    result = rig_mesh(
        args.mesh, pairs[0][0], amc=pairs[0][1], outputs=args.output, report_path=args.report,
        png_path=args.png, face_budget=args.face_budget, cache_dir=args.cache_dir, use_cache=not args.no_cache,
        extra_motions=pairs[1:], options=options, up=args.up, unit_m=args.unit, match=args.match,
        skin_method=args.skin, strict=args.strict, cache_limit_mb=args.cache_limit,
        keep_memo=False,  # the command matches no further motion on this prepared mesh
    )
    motion = result.loaded_motion.motion  # the summary reads what the report would copy (none is built without --report)
    for warning in (*result.warnings, *getattr(result.loaded_motion, "warnings", ())):
        print(f"lazyrig: warning: {warning}", file=sys.stderr)
    clips = result.rigged.animation_clips()
    if len(pairs) == 1 and options.is_default:
        anim = f"{int(motion.n_frames)} frames"
    elif not clips:
        anim = "bind pose only"
    else:
        anim = ", ".join(f"{c.name} {c.n_frames} frames" for c in clips)
    print(f"rigged {args.mesh} with {int(motion.skeleton.n_joints)} joints x {anim} "
          f"({result.unmatched} unmatched) -> {', '.join(args.output)}")
    return 0
