"""`lazyrig prepare MESH [-o FILE]` and `lazyrig inspect-mesh MESH [--json] [--png FILE]`."""
from __future__ import annotations

import argparse
import json
import sys

from lazyrig.mesh import DEFAULT_FACE_BUDGET

# The method is imported inside each command, so `lazyrig --help` pays for none of it (no numpy).


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "prepare", help="prepare a mesh offline (candidate skeleton) and cache it",
        description="Run the offline steps on MESH (load, clean, decimate, frame, cut, candidate skeleton)\n"
                    "and cache the result by content hash, so later rigs of the same mesh start at MATCH.",
        epilog="example:\n  lazyrig prepare body.obj -o body_prepared.npz",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("mesh", help="OBJ, PLY, STL, OFF, glTF or GLB file")
    p.add_argument("-o", "--output", metavar="FILE.npz", help="also write the prepared mesh to this .npz file (default: none)")
    p.add_argument("--face-budget", type=int, default=DEFAULT_FACE_BUDGET, metavar="N",
                   help=f"faces of the working mesh (default: {DEFAULT_FACE_BUDGET})")
    p.add_argument("--no-cache", action="store_true", help="do not read or write the cache")
    p.set_defaults(func=run_prepare)
    q = subparsers.add_parser(
        "inspect-mesh", help="show the frame, pose and candidate chains of a mesh",
        description="Prepare MESH (from the cache when possible) and print its up and front axes, pose\n"
                    "(T, A, V), height and candidate chains, in the mesh's own coordinates.",
        epilog="example:\n  lazyrig inspect-mesh body.obj --png body_chains.png\n  lazyrig inspect-mesh body.obj --json",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    q.add_argument("mesh", help="OBJ, PLY, STL, OFF, glTF or GLB file")
    q.add_argument("--json", action="store_true", help="print JSON instead of a summary")
    q.add_argument("--png", metavar="FILE.png", help="write front and side views with the chains to this .png (default: none)")
    q.add_argument("--face-budget", type=int, default=DEFAULT_FACE_BUDGET, metavar="N",
                   help=f"faces of the working mesh (default: {DEFAULT_FACE_BUDGET})")
    q.add_argument("--no-cache", action="store_true", help="do not read or write the cache")
    q.set_defaults(func=run_inspect)


def check_face_budget(n: int) -> None:
    """--face-budget must be a positive number of faces."""
    from lazyrig.errors import InputError

    if n is None or n <= 0:
        raise InputError(None, f"--face-budget {n!r}: must be a positive number of faces")


PREPARE_STAGES = ("load", "decimate", "frame", "candidates", "klines", "semantics")  # prepare_mesh's laps


def _prepare(args):
    from lazyrig.mesh.prepare import STEP_HOOKS, prepare_mesh

    bar = None
    if sys.stderr.isatty():  # a dense scan takes a while: show the stage (tqdm), silent in pipes and logs
        from tqdm import tqdm

        bar = tqdm(total=len(PREPARE_STAGES), desc="prepare", unit="stage", file=sys.stderr, leave=False)

        def step(name: str) -> None:
            bar.set_postfix_str(f"{name} done", refresh=False)
            bar.update(1)

        STEP_HOOKS.append(step)
    try:
        if args.no_cache:
            return prepare_mesh(args.mesh, face_budget=args.face_budget)
        return _prepare_bounded(args.mesh, args.face_budget)
    finally:
        if bar is not None:
            STEP_HOOKS.remove(step)
            bar.close()


def _prepare_bounded(mesh: str, face_budget: int):
    """prepare_cached; a hit refreshes its entry, a miss brings the cache folder under its size
    bound afterwards (`lazyrig.pipeline.cache_limit`, $LAZYRIG_CACHE_LIMIT_MB)."""
    import time

    from lazyrig.mesh.prepare import cache_folder
    from lazyrig.pipeline.cache_limit import MTIME_SLACK_S, bound_cache, cache_limit_bytes
    from lazyrig.pipeline.rig import prepare_body

    started, limit = time.time(), cache_limit_bytes()
    prepared = prepare_body(mesh, face_budget, None, True)  # as `lazyrig rig` prepares: a hit refreshes its entry
    if not prepared.timings_s.get("cache_hit"):
        bound_cache(cache_folder(), limit, keep_since=started - MTIME_SLACK_S)
    return prepared


def chain_points_input(prepared, chain):
    """A chain's candidate positions in the input's coordinates, attachment point first."""
    return prepared.frame.to_input(prepared.skeleton.positions[chain.candidate_ids])


def inspect_dict(prepared) -> dict:
    """The `inspect-mesh --json` document."""
    def vec(v):
        return [round(float(x), 6) for x in v]

    return {
        "up": vec(prepared.frame.up),
        "front": vec(prepared.frame.front),
        "pose": prepared.pose,
        "height": float(prepared.height),
        "faces_in": int(prepared.faces_in),
        "faces_used": int(prepared.faces_used),
        "candidates": int(prepared.skeleton.positions.shape[0]),
        "chains": [
            {"role": c.role, "side": int(c.side), "points": [vec(p) for p in chain_points_input(prepared, c)]}
            for c in prepared.skeleton.chains
        ],
        "timings_s": dict(prepared.timings_s),
    }


def run_prepare(args) -> int:
    from lazyrig.mesh.prepare import save_prepared
    from lazyrig.outputs import PREPARED_EXTENSIONS, check_output_file

    check_face_budget(args.face_budget)
    if args.output:
        check_output_file(args.output, PREPARED_EXTENSIONS, "-o")
    prepared = _prepare(args)
    if args.output:
        save_prepared(prepared, args.output)
    hit = "cache hit" if prepared.timings_s.get("cache_hit") else f"{prepared.timings_s.get('total', 0):.2f} s"
    print(f"{args.mesh}: pose {prepared.pose}, {prepared.skeleton.positions.shape[0]} candidates, "
          f"{len(prepared.skeleton.chains)} chains ({hit})" + (f" -> {args.output}" if args.output else ""))
    return 0


def run_inspect(args) -> int:
    from lazyrig.outputs import PNG_EXTENSIONS, check_output_file

    check_face_budget(args.face_budget)
    if args.png:
        check_output_file(args.png, PNG_EXTENSIONS, "--png")
    prepared = _prepare(args)
    doc = inspect_dict(prepared)
    if args.png:
        from lazyrig.palette import ROLE_RGB
        from lazyrig.report.render import render_views

        polys = [(chain_points_input(prepared, c), ROLE_RGB.get(c.role, (0, 0, 0))) for c in prepared.skeleton.chains]
        dots = [(prepared.frame.to_input(prepared.skeleton.positions[[0]]), (0, 0, 0))]
        render_views(prepared.input_vertices, prepared.input_faces, polylines=polys, points=dots, path=args.png,
                     up=prepared.frame.up, front=prepared.frame.front)
    if args.json:
        json.dump(doc, sys.stdout, indent=1)
        sys.stdout.write("\n")
    else:
        print(f"{args.mesh}: up {doc['up']} front {doc['front']} pose {doc['pose']} height {doc['height']:.4g}")
        print(f"faces {doc['faces_in']} -> {doc['faces_used']}, {doc['candidates']} candidates")
        for c in doc["chains"]:
            print(f"  {c['role']:<10} side {c['side']:+d}  {len(c['points'])} points")
    return 0
