"""The --png picture shows the joints of low confidence, so a user sees which parts to check."""
from __future__ import annotations

import dataclasses
import struct
import zlib

import numpy as np

from lazyrig.fit.thresholds import FIT_THRESHOLDS
from lazyrig.formats.motion_io import read_motion
from lazyrig.mesh.prepare import prepare_cached
from lazyrig.palette import WEAK_JOINT_RGB
from lazyrig.pipeline.assemble import fit_motion_skeleton, render_fit_png
from lazyrig.sample import write_sample


def decode_png(data: bytes) -> np.ndarray:
    """(H, W, 3) of the renderer's own PNGs (8-bit RGB, filter 0 on every row)."""
    w, h = struct.unpack(">II", data[16:24])
    pos, idat = 8, b""
    while pos < len(data):
        n = struct.unpack(">I", data[pos:pos + 4])[0]
        if data[pos + 4:pos + 8] == b"IDAT":
            idat += data[pos + 8:pos + 8 + n]
        pos += 12 + n
    rows = np.frombuffer(zlib.decompress(idat), dtype=np.uint8).reshape(h, 1 + 3 * w)
    return rows[:, 1:].reshape(h, w, 3)


def weak_pixels(png: bytes) -> int:
    return int(np.all(decode_png(png) == np.array(WEAK_JOINT_RGB, dtype=np.uint8), axis=2).sum())


def test_low_confidence_joints_are_drawn_apart(tmp_path):
    paths = write_sample(tmp_path, pose="A")
    prepared = prepare_cached(paths["mesh"], tmp_path / "cache")
    fit = fit_motion_skeleton(prepared, read_motion(paths["motion"]))
    sure = dataclasses.replace(fit, confidence=np.ones_like(fit.confidence))
    assert weak_pixels(render_fit_png(prepared, sure)) == 0
    knee = fit.names.index("LeftLeg")
    doubt = sure.confidence.copy()
    doubt[knee] = 0.5 * FIT_THRESHOLDS.low_confidence
    one = weak_pixels(render_fit_png(prepared, dataclasses.replace(fit, confidence=doubt)))
    assert one > 20  # a dot in each view
    doubt[fit.names.index("RightLeg")] = 0.5 * FIT_THRESHOLDS.low_confidence
    assert weak_pixels(render_fit_png(prepared, dataclasses.replace(fit, confidence=doubt))) > one  # the side view overlaps them
