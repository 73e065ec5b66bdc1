"""Fuzz the ASF/AMC reader (lazyrig.formats.asf parse_asf, lazyrig.formats.amc parse_amc + asf_motion): only
InputError, and RefusedError for the well-formed files the reader declines by design (e.g.
translation/length dofs, exit 3), may escape. An input is ASF text, optionally followed by
SEPARATOR and AMC text.

Run: ``nice -n 15 python bench/fuzz_asf.py --runs 1000000`` (see bench/fuzzing.py)."""
from __future__ import annotations

import sys

import fuzzing

SEPARATOR = b"\n%AMC%\n"
ASF = b""":version 1.10
:name fuzz
:units
  mass 1.0
  length 0.45
  angle deg
:root
   order TX TY TZ RX RY RZ
   axis XYZ
   position 0 0 0
   orientation 0 0 0
:bonedata
  begin
     id 1
     name lhip
     direction 0.5 -0.8 0.1
     length 2.5
     axis 0 0 20  XYZ
    dof rx ry rz
    limits (-160.0 20.0)
           (-70.0 70.0)
           (-60.0 70.0)
  end
  begin
     id 2
     name lknee
     direction 0 -1 0
     length 3
     axis 0 0 20  ZXY
    dof rx
    limits (-10 170)
  end
:hierarchy
  begin
    root lhip
    lhip lknee
  end
"""
AMC = b""":FULLY-SPECIFIED
:DEGREES
1
root 1 2 3 10 20 30
lhip 5 6 7
lknee 40
2
root 1 2 3.5 11 20 30
lhip 5 6 8
lknee 45
"""
SEEDS = [ASF + SEPARATOR + AMC, ASF, ASF.replace(b"angle deg", b"angle rad") + SEPARATOR + AMC.replace(b":DEGREES", b":RADIANS")]


def target(data: bytes) -> None:
    from lazyrig.formats.amc import asf_motion, parse_amc
    from lazyrig.formats.asf import parse_asf
    from lazyrig.formats.text import decode_motion_text

    asf_bytes, sep, amc_bytes = data.partition(SEPARATOR)
    skeleton = parse_asf(decode_motion_text(asf_bytes), "fuzz.asf")
    frames = parse_amc(decode_motion_text(amc_bytes), skeleton, "fuzz.amc") if sep else None
    asf_motion(skeleton, frames)


if __name__ == "__main__":
    try:
        import atheris

        with atheris.instrument_imports(include=["lazyrig"]):
            import lazyrig.formats.amc  # noqa: F401
    except ImportError:
        pass
    from lazyrig.errors import RefusedError

    sys.exit(fuzzing.run("asf", target, SEEDS, allowed=(RefusedError,)))
