"""Fuzz the BVH reader (lazyrig.formats.bvh.parse_bvh): only InputError may escape.

Run: ``nice -n 15 python bench/fuzz_bvh.py --runs 1000000`` (see bench/fuzzing.py)."""
from __future__ import annotations

import sys

import fuzzing

SEEDS = [b"""HIERARCHY
ROOT Hips
{
  OFFSET 0 1 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT Spine
  {
    OFFSET 0 2 0
    CHANNELS 6 Xrotation Zposition Yrotation Xposition Yposition Zrotation
    End Site
    {
      OFFSET 0 1 0
    }
  }
  JOINT Left Arm
  {
    OFFSET 1 0 0
    CHANNELS 2 Zrotation Xrotation
    End Site Hand_end
    {
      OFFSET 1 0 0
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.1
0 0 0 0 0 0   0 3 0 1 2 0   0 0
1 2 3 90 0 0  30 3 0 1 2 0  90 90
""", b"HIERARCHY\nroot R\n{\noffset 0 0 0\nchannels 0\nend site\n{\noffset 0 1 0\n}\n}\nmotion\nframes: 3\nframe time: 0.5\n\n"]


def target(data: bytes) -> None:
    from lazyrig.formats.bvh import parse_bvh
    from lazyrig.formats.text import decode_motion_text

    parse_bvh(decode_motion_text(data), "fuzz.bvh", [])


if __name__ == "__main__":
    try:
        import atheris

        with atheris.instrument_imports(include=["lazyrig"]):
            import lazyrig.formats.bvh  # noqa: F401
    except ImportError:
        pass
    sys.exit(fuzzing.run("bvh", target, SEEDS))
