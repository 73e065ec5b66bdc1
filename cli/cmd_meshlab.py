"""`lazyrig filters`, `lazyrig run-mlx`, `lazyrig batch`, `lazyrig report diff` and `lazyrig report html`."""
from __future__ import annotations

import argparse
import json
import os
import sys
import time

from lazyrig.errors import InputError
from lazyrig.formats.registry import extensions
from lazyrig.mesh import DEFAULT_FACE_BUDGET


def _filters(args) -> int:
    from lazyrig.meshlab import registry

    if args.json:
        specs = registry.describe_filters() if not args.name else [registry.get_filter(args.name).as_dict()]
        sys.stdout.write(json.dumps(specs, indent=1) + "\n")
    elif args.name:
        sys.stdout.write(registry.filter_parameter_list_text(args.name))
    else:
        sys.stdout.write(registry.filter_list_text())
    return 0


def _run_mlx(args) -> int:
    from lazyrig.meshlab.mlx import check_mlx, mlx_variables, run_mlx_on_file

    out = args.output or os.path.join(os.path.dirname(os.path.abspath(args.mesh)), "mlx_out")
    if args.check:
        plan = check_mlx(args.script, mlx_variables(args.mesh, out, args.motion, args.amc))
        for kind, items in plan:
            print(f"{kind}: {', '.join(f.name for f, _ in items)}")
        return 0
    from lazyrig.outputs import ensure_folder

    check_mlx(args.script, mlx_variables(args.mesh, out, args.motion, args.amc))  # a bad script: before any folder
    ensure_folder(out)
    t0 = time.perf_counter()
    run, saved = run_mlx_on_file(args.script, args.mesh, out, motion=args.motion, amc=args.amc,
                                 save_layers=not args.no_layers)
    if not args.quiet:
        for step in run.steps:
            print(f"[{step['kind']}] {', '.join(step['filters'])} ({step['seconds']:.2f} s)")
            for line in str(step["log"]).splitlines():
                print(f"    {line}")
    for path in saved:
        print(f"wrote {path}")
    if not args.quiet:
        print(f"done in {time.perf_counter() - t0:.2f} s", file=sys.stderr)
    return 0


def _batch(args) -> int:
    from lazyrig.batch.run import batch_exit_code, check_motion, run_batch
    from lazyrig.outputs import ensure_folder

    if not args.motion and not args.script:
        raise InputError(None, "batch needs --motion (or a --script that does not rig)")
    if args.jobs is None or args.jobs < 1:
        raise InputError(None, f"--jobs {args.jobs!r}: must be at least 1")
    if args.face_budget is None or args.face_budget <= 0:
        raise InputError(None, f"--face-budget {args.face_budget!r}: must be a positive number of faces")
    if not args.timeout >= 0:
        raise InputError(None, f"--timeout {args.timeout!r}: must be 0 (never) or a positive number of seconds")
    if args.motion:
        check_motion(args.motion, args.amc)  # a bad motion is one error, and leaves no output folder behind
    ensure_folder(args.output)
    t0 = time.perf_counter()
    summary = run_batch(args.scans_dir, args.output, args.motion or "", amc=args.amc, script=args.script,
                        jobs=args.jobs, formats=tuple(args.format or ["glb"]), face_budget=args.face_budget,
                        cache_dir=args.cache_dir, retry_failed=args.retry_failed,
                        timeout=args.timeout if args.timeout and args.timeout > 0 else None,
                        scheduler=args.scheduler, quiet=args.quiet, png=not args.no_png, html=not args.no_html)
    c = summary["counts"]
    if not args.quiet:
        page = "" if args.no_html else f", review page {os.path.join(args.output, 'index.html')}"
        print(f"{c['total']} scans: {c['ok']} ok, {c['refused']} refused, {c['failed']} failed "
              f"({c['skipped']} skipped as up to date) in {time.perf_counter() - t0:.1f} s; "
              f"summary {os.path.join(args.output, 'summary.json')}{page}", file=sys.stderr)
    return batch_exit_code(summary)


def _report_html(args) -> int:
    from lazyrig.report.html import write_review_page

    path = write_review_page(args.folder, base=args.base, tol=args.tol)
    print(path)
    return 0


def _report_diff(args) -> int:
    from lazyrig.report.diff import changes_json, changes_text, diff_paths

    if not args.tol >= 0:
        raise InputError(None, f"--tol must be >= 0 (got {args.tol})")
    changes = diff_paths(args.base, args.new, args.tol)
    sys.stdout.write(changes_json(changes, args.tol) if args.json else changes_text(changes, args.tol))
    return 1 if changes else 0


def register(subparsers) -> None:
    raw = argparse.RawDescriptionHelpFormatter
    p = subparsers.add_parser("filters", help="list the LMSA filters (or one filter's parameters)",
                              description="List the LMSA MeshLab filters like pymeshlab.print_filter_parameter_list.",
                              epilog="examples:\n  lazyrig filters\n  lazyrig filters compute_skeleton_match --json",
                              formatter_class=raw)
    p.add_argument("name", nargs="?", help="filter (Python or display name) whose parameters to print (default: list all)")
    p.add_argument("--json", action="store_true", help="machine-readable description")
    p.set_defaults(func=_filters)

    p = subparsers.add_parser(
        "run-mlx", help="run a MeshLab .mlx script (stock + LMSA filters) on a mesh",
        description="Validate the whole script, then run it on MESH: stock MeshLab filters through pymeshlab,\n"
                    "LMSA filters through lazyrig. Every resulting layer is saved as PLY in the output folder.",
        epilog="examples:\n  lazyrig run-mlx mlx_scripts/rig.mlx body.obj --motion walk.bvh -o out/\n"
               "  lazyrig run-mlx --check mlx_scripts/rig.mlx body.obj --motion walk.bvh\n"
               "  lazyrig run-mlx --quiet mlx_scripts/clean_and_decimate.mlx body.obj -o out/",
        formatter_class=raw)
    p.add_argument("script", help=".mlx file (MeshLab filter script)")
    p.add_argument("mesh", help="input mesh (OBJ, PLY, STL, OFF, glTF/GLB)")
    p.add_argument("-o", "--output", metavar="DIR", help="output folder, created if missing (default: mlx_out beside the mesh)")
    p.add_argument("--motion", metavar="FILE", help="motion file for ${MOTION} in the script (default: none)")
    p.add_argument("--amc", metavar="FILE", help="AMC file for ${AMC} in the script (default: none)")
    p.add_argument("--no-layers", action="store_true", help="do not save the layers as PLY")
    p.add_argument("--check", action="store_true", help="only validate the script and print its run plan")
    p.add_argument("-q", "--quiet", action="store_true", help="print only the files written (no per-filter log)")
    p.set_defaults(func=_run_mlx)

    p = subparsers.add_parser(
        "batch", help="rig (or run a script on) every mesh in a folder, in parallel, locally or on a dask cluster",
        description="Rig every mesh under SCANS_DIR on a dask.distributed cluster (a local one with --jobs, or\n"
                    "--scheduler ADDRESS): a report per scan, summary.json and the review page index.html;\n"
                    "a rerun skips scans whose outputs are up to date. Exit 0 when all are ok, 1 otherwise.",
        epilog="examples:\n  lazyrig batch scans/ --motion walk.bvh -o out/ --jobs 2 --format glb --format fbx\n"
               "  lazyrig batch scans/ --script mlx_scripts/rig.mlx --motion walk.bvh -o out/\n"
               "  lazyrig batch /shared/scans --motion /shared/walk.bvh -o /shared/out --scheduler tcp://HOST:8786",
        formatter_class=raw)
    p.add_argument("scans_dir", metavar="SCANS_DIR", help=f"folder searched recursively for {' '.join(extensions('mesh'))}")
    p.add_argument("--motion", metavar="FILE", help="motion file (BVH or ASF)")
    p.add_argument("--amc", metavar="FILE", help="AMC frames for an ASF motion (default: none)")
    p.add_argument("--script", metavar="FILE.mlx", help=".mlx script to run on each scan instead of the plain rig (default: none)")
    p.add_argument("-o", "--output", metavar="DIR", required=True, help="output folder (created if missing)")
    p.add_argument("--jobs", "-j", type=int, default=os.cpu_count() or 1, metavar="N",
                   help=f"worker processes of the local dask cluster, ignored with --scheduler "
                        f"(default: the number of CPUs, here {os.cpu_count() or 1})")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="run on an existing dask.distributed cluster, e.g. tcp://HOST:8786 (workers must see "
                        "SCANS_DIR, the motion and OUT at the same paths) (default: a local cluster)")
    p.add_argument("--format", action="append", choices=tuple(e.lstrip(".") for e in extensions("rig")), help="output format(s), repeatable (default: glb)")
    p.add_argument("--face-budget", type=int, default=DEFAULT_FACE_BUDGET, metavar="N",
                   help=f"working-mesh face budget (default: {DEFAULT_FACE_BUDGET})")
    p.add_argument("--cache-dir", metavar="DIR", help="preparation cache folder (default: $LAZYRIG_CACHE_DIR or ~/.cache/lazyrig)")
    p.add_argument("--retry-failed", action="store_true", help="re-run scans that failed last time even if up to date")
    p.add_argument("--timeout", type=float, default=900.0, metavar="S",
                   help="seconds of a scan's own wall time after which it is stopped and marked failed "
                        "(0 = never; default: 900)")
    p.add_argument("--quiet", "-q", action="store_true", help="no progress bar and no closing line")
    p.add_argument("--no-png", action="store_true", help="do not draw rig.png per scan (default: drawn)")
    p.add_argument("--no-html", action="store_true", help="do not write the review page index.html (default: written)")
    p.set_defaults(func=_batch)

    p = subparsers.add_parser("report", help="work with reports (diff, html)",
                              description="Work with lazyrig reports.",
                              epilog="examples:\n  lazyrig report diff base/ new/ --tol 0.01\n"
                                     "  lazyrig report html out/ [base/]", formatter_class=raw)
    sub = p.add_subparsers(dest="report_command", metavar="SUBCOMMAND")
    d = sub.add_parser("diff", help="compare two reports, summaries or batch output folders",
                       description="Compare two reports, batch summaries or output folders. Exit 0 when equal within\n"
                                   "tolerance, 1 when not, 2 on unreadable input. Timings never count.",
                       epilog="examples:\n  lazyrig report diff base/report.json new/report.json\n"
                              "  lazyrig report diff base/ new/ --tol 0.02 --json", formatter_class=raw)
    d.add_argument("base", help="report .json, summary.json or output folder")
    d.add_argument("new", help="the same kind of file or folder to compare with")
    d.add_argument("--tol", type=float, default=0.01, help="allowed joint move as a fraction of body height (default: 0.01)")
    d.add_argument("--json", action="store_true", help="print the changes as JSON")
    d.set_defaults(func=_report_diff)
    h = sub.add_parser("html", help="write the review page index.html of a batch output folder",
                       description="Write FOLDER/index.html: a card per scan (status, reason, joint confidence, "
                                   "rig picture, 3D viewer), filters, and a diff against BASE when given.")
    h.add_argument("folder", help="batch output folder (with summary.json)")
    h.add_argument("base", nargs="?", help="another batch output folder to diff against")
    h.add_argument("--tol", type=float, default=0.01, help="diff: allowed joint move as a fraction of body height (default: 0.01)")
    h.set_defaults(func=_report_html)
