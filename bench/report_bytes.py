"""Fingerprint of what `lazyrig rig` writes, to show a refactor changed nothing a user gets.

For each body x motion: sha256 of the JSON report with `timings_s` removed, of the GLB and of
the FBX, one line each; plus the sample mannequin. Two runs are compared with `diff`:

    python bench/report_bytes.py > before.txt ; (change) ; python bench/report_bytes.py > after.txt
    diff before.txt after.txt   # empty: the same bytes

usage: python bench/report_bytes.py [--bodies a,b] [--motions x,y] [--keep DIR]
Each run prepares every mesh afresh (a private, empty cache), so the mesh path is covered too.
"""
from __future__ import annotations

import argparse
import contextlib
import io
import hashlib
import json
import os
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("LAZYRIG_SHARED_DATA", REPO.parent / "shared" / "data"))
BODY_DIRS = ("meshes", "meshes_to_fit")
DEFAULT_MOTIONS = ("cmu_cgspeed_01_01", "cmu_pirouette", "mixamo_rig_freebvh", "mocapbank_19j")


def without_timings(obj):
    """The report with every `timings_s` entry dropped (the only part allowed to change)."""
    if isinstance(obj, dict):
        return {k: without_timings(v) for k, v in obj.items() if k != "timings_s"}
    if isinstance(obj, list):
        return [without_timings(v) for v in obj]
    return obj


def sha(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()[:16]


def shared_bodies() -> list[Path]:
    return sorted(p for sub in BODY_DIRS if (SHARED / sub).is_dir()
                  for p in (SHARED / sub).iterdir() if (p / "mesh.obj").exists())


def motion_args(stem: str) -> list[str] | None:
    bvh = SHARED / "motions" / f"{stem}.bvh"
    if bvh.exists():
        return [str(bvh)]
    asf = SHARED / "motions" / f"{stem}.asf"
    if asf.exists():
        return [str(asf), "--amc", str(asf.with_suffix(".amc"))]
    return None


def rig_line(main, name: str, mesh: str, motion: list[str], work: Path, cache: str) -> str:
    """Run `lazyrig rig` in-process; one line of hashes (or the exit code when refused)."""
    glb, fbx, rep = work / "out.glb", work / "out.fbx", work / "report.json"
    for p in (glb, fbx, rep):
        p.unlink(missing_ok=True)
    with contextlib.redirect_stdout(io.StringIO()):
        code = main(["rig", mesh, *motion, "-o", str(glb), "-o", str(fbx), "--report", str(rep), "--cache-dir", cache])
    if code != 0:
        return f"{name} exit={code}"
    text = rep.read_text().replace(str(work), "<work>")  # the folder differs from run to run
    report = json.dumps(without_timings(json.loads(text)), sort_keys=True).encode()
    return f"{name} report={sha(report)} glb={sha(glb.read_bytes())} fbx={sha(fbx.read_bytes())}"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bodies")
    ap.add_argument("--motions", default=",".join(DEFAULT_MOTIONS))
    ap.add_argument("--keep", help="keep the sample files here (default: a temporary folder)")
    args = ap.parse_args(argv)
    from lazyrig.cli.main import main as cli_main

    with tempfile.TemporaryDirectory() as tmp:
        work = Path(args.keep or tmp)
        work.mkdir(parents=True, exist_ok=True)
        cache = str(Path(tmp) / "cache")
        for pose in ("A", "T", "V"):
            sample = work / f"sample_{pose}"
            extra = ["--textured"] if pose == "A" else []
            with contextlib.redirect_stdout(io.StringIO()):
                code = cli_main(["sample", "-o", str(sample), "--pose", pose, *extra])
            if code != 0:
                print("sample failed", file=sys.stderr)
                return 1
            walk = [str(sample / "walk.bvh")]
            for mesh in [*sorted(sample.glob("*.obj")), *sorted(sample.glob("*.glb"))]:
                print(rig_line(cli_main, f"sample_{pose}/{mesh.name}", str(mesh), walk, work, cache), flush=True)
        bodies = shared_bodies()
        if args.bodies:
            bodies = [b for b in bodies if b.name in args.bodies.split(",")]
        for body in bodies:
            for stem in args.motions.split(","):
                motion = motion_args(stem)
                if motion is not None:
                    print(rig_line(cli_main, f"{body.name}/{stem}", str(body / "mesh.obj"), motion, work, cache), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
