"""`lazyrig inspect-motion`: a motion file's skeleton, rest positions and joint semantics."""
from __future__ import annotations

import argparse
import json
import sys

from lazyrig.errors import RefusedError

# numpy and the readers are imported inside the command, so `lazyrig --help` pays for neither.

TABLE_MAX_COLLISIONS = 12


def register(subparsers) -> None:
    """Add the `inspect-motion` sub-command."""
    p = subparsers.add_parser(
        "inspect-motion",
        help="show a motion file's joints, rest positions and LMSA joint semantics",
        description="Read a BVH, FBX or glTF/GLB file (or an ASF skeleton with an optional AMC motion) and print\n"
                    "its joints, rest positions and joint semantics as a table, or as JSON with --json.",
        epilog="examples:\n  lazyrig inspect-motion walk.bvh\n  lazyrig inspect-motion 07.asf --amc 07_01.amc --json",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("file", metavar="FILE", help="motion file: .bvh, .fbx, .glb, .gltf or .asf")
    p.add_argument("--amc", metavar="FILE", default=None, help="AMC motion for an .asf skeleton (default: none, the rest pose)")
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    p.add_argument("--strict", action="store_true",
                   help="treat the reader's warnings (stale frame count, names with spaces, ...) as errors, exit 2 (default: warn)")
    p.set_defaults(func=run_inspect_motion)


def _semantics(loaded):
    """Joint semantics of the loaded motion, via lazyrig.fit.semantics (imported lazily)."""
    from lazyrig.fit import semantics as sem

    try:
        motion_semantics = getattr(sem, "motion_semantics", None)
        if motion_semantics is not None:
            pose = "rest"
            if hasattr(sem, "semantics_pose"):
                label = sem.semantics_pose(loaded.motion)[-1]
                pose = label if isinstance(label, str) else "rest"
            return motion_semantics(loaded.motion), pose
        return sem.skeleton_semantics(loaded.motion.skeleton), "rest"
    except ValueError as exc:
        raise RefusedError(loaded.path, f"cannot compute joint semantics: {exc}") from None


def _vec(v) -> list[float]:
    import numpy as np

    return [float(x) for x in np.asarray(v, dtype=np.float64).reshape(-1)]


def inspect_motion_report(loaded) -> dict:
    """The JSON-ready report of `inspect-motion` for a LoadedMotion."""
    motion = loaded.motion
    sk = motion.skeleton
    sem, pose = _semantics(loaded)
    rest = sk.rest_positions
    joints = []
    for j, name in enumerate(sk.names):
        parent = int(sk.parents[j])
        joints.append({
            "name": name,
            "parent": None if parent < 0 else sk.names[parent],
            "offset": _vec(sk.offsets[j]),
            "rest_position": _vec(rest[j]),
            "end_effector": bool(sk.end_effector[j]),
            "semantics": {
                "orientation": int(sem.orientation[j]),
                "degree": int(sem.degree[j]),
                "distance": float(sem.distance[j]),
                "magic_number": int(sem.magic_number[j]),
            },
        })
    return {
        "format": loaded.format,
        "path": loaded.path,
        "amc": loaded.amc_path,
        "sha256": loaded.sha256,
        "joints": joints,
        "n_joints": sk.n_joints,
        "n_end_effectors": int(sk.end_effector.sum()),
        "frames": motion.n_frames,
        "frame_time": float(motion.frame_time),
        "up": _vec(sem.up),
        "facing": _vec(sem.facing),
        "collisions": [[sk.names[a], sk.names[b]] for a, b in sem.collisions],
        "semantics_pose": pose,
        "warnings": list(loaded.warnings) + _tilt_warning(sk),
    }


def _tilt_warning(skeleton) -> list[str]:
    """The rest pose's tilt, when `lazyrig rig` would refuse the file for it (semantics above are then unreliable)."""
    from lazyrig.fit.upright import tilt_note

    note = tilt_note(skeleton.rest_positions, skeleton.parents)
    return [note + "; `lazyrig rig` refuses it"] if note else []


def _fmt3(v) -> str:
    return " ".join(f"{x:9.3f}" for x in v)


def format_table(report: dict) -> str:
    """Readable table of an `inspect_motion_report`."""
    fps = 1.0 / report["frame_time"] if report["frame_time"] > 0 else float("nan")
    src = report["path"] + (f" + {report['amc']}" if report.get("amc") else "")
    lines = [
        f"{src} ({report['format']}): {report['n_joints']} joints ({report['n_end_effectors']} end effectors), "
        f"{report['frames']} frames at {report['frame_time']:.6g} s ({fps:.2f} fps)",
        f"up {_fmt3(report['up'])}   facing {_fmt3(report['facing'])}   semantics on the {report['semantics_pose']} pose",
    ]
    width = max(len("joint"), *(len(j["name"]) for j in report["joints"]))
    pwidth = max(len("parent"), *(len(j["parent"] or "-") for j in report["joints"]))
    lines.append(f"{'#':>4}  {'joint':<{width}}  {'parent':<{pwidth}}  EE  {'rest position (x y z)':^29}  "
                 f"ori  deg  distance  magic")
    for i, j in enumerate(report["joints"]):
        s = j["semantics"]
        lines.append(f"{i:>4}  {j['name']:<{width}}  {(j['parent'] or '-'):<{pwidth}}  "
                     f"{'*' if j['end_effector'] else ' ':>2}  {_fmt3(j['rest_position'])}  "
                     f"{s['orientation']:>+3d}  {s['degree']:>3d}  {s['distance']:>8.4f}  {s['magic_number']:>5d}")
    collisions = report["collisions"]
    if collisions:
        shown = ", ".join(f"{a} ~ {b}" for a, b in collisions[:TABLE_MAX_COLLISIONS])
        more = f", ... ({len(collisions) - TABLE_MAX_COLLISIONS} more; --json lists all)" \
            if len(collisions) > TABLE_MAX_COLLISIONS else ""
        lines.append(f"semantic collisions, {len(collisions)} pairs (ties broken deterministically): {shown}{more}")
    else:
        lines.append("semantic collisions: none (every joint has distinct semantics)")
    lines.extend(f"warning: {w}" for w in report.get("warnings", ()))
    return "\n".join(lines)


def run_inspect_motion(args) -> int:
    """Read the motion file and print the report."""
    from lazyrig.formats.motion_io import read_motion

    loaded = read_motion(args.file, amc=args.amc, strict=args.strict)
    report = inspect_motion_report(loaded)
    text = json.dumps(report, indent=1) if args.json else format_table(report)
    try:
        sys.stdout.write(text + "\n")
        sys.stdout.flush()
    except BrokenPipeError:  # e.g. piped into `head`: not an error of ours
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    return 0
