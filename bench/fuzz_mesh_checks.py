"""Fuzz the OBJ/PLY/STL/OFF structural checks that run before pymeshlab (lazyrig.mesh.io): only
InputError may escape. The first byte of an input picks the format; the rest is the file's bytes.
Checks that this build of mesh_io does not have (e.g. PLY) are listed at start and skipped.

Run: ``nice -n 15 python bench/fuzz_mesh_checks.py --runs 1000000`` (see bench/fuzzing.py)."""
from __future__ import annotations

import struct
import sys
from pathlib import Path

import fuzzing

SUFFIXES = (".obj", ".ply", ".stl", ".off")
OBJ = b"# cube\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvn 0 0 1\nf 1/1/1 2/1/1 3/1/1\nf 1 3 4\nf -1 -2 -3\n"
OFF = b"OFF\n4 2 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n3 0 1 2\n3 0 2 3\n"
PLY = (b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
       b"element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n")
STL = b"\0" * 80 + struct.pack("<I", 1) + struct.pack("<12fH", 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1, 0, 0)
SEEDS = [b"\0" + OBJ, b"\1" + PLY, b"\2" + STL, b"\2solid x\nfacet normal 0 0 1\nendsolid x\n", b"\3" + OFF]


def _checks():
    """{suffix: check(path, data)} for the checks this mesh_io has."""
    from lazyrig.mesh import io as mesh_io

    found = {}
    for suffix in SUFFIXES:
        name = suffix[1:]
        fn = getattr(mesh_io, f"_check_{name}_indices", None) or getattr(mesh_io, f"_check_{name}", None)
        if fn is not None:
            found[suffix] = fn
    stl = getattr(mesh_io, "_check_stl_size", None)
    if stl is not None:
        found[".stl"] = lambda path, data: stl(path, data[:84], len(data))
    return found


CHECKS: dict = {}


def target(data: bytes) -> None:
    if not data:
        return
    suffix = SUFFIXES[data[0] % len(SUFFIXES)]
    check = CHECKS.get(suffix)
    if check is not None:
        check(Path("fuzz" + suffix), data[1:])


if __name__ == "__main__":
    try:
        import atheris

        with atheris.instrument_imports(include=["lazyrig"]):
            import lazyrig.mesh.io  # noqa: F401
    except ImportError:
        pass
    CHECKS.update(_checks())
    print(f"mesh checks fuzzed: {sorted(CHECKS)}; without a check in this build: "
          f"{sorted(set(SUFFIXES) - set(CHECKS)) or 'none'}", flush=True)
    sys.exit(fuzzing.run("mesh_checks", target, SEEDS))
