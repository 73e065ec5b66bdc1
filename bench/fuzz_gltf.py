"""Fuzz the glTF/GLB motion reader (lazyrig.formats.gltf_motion): only InputError may escape.
Seeds: a small GLB with a skinned three-joint chain and STEP/LINEAR/CUBICSPLINE channels, and
the same as .gltf JSON with a data: URI buffer.

Run: ``nice -n 15 python bench/fuzz_gltf.py --runs 1000000`` (see bench/fuzzing.py)."""
from __future__ import annotations

import base64
import json
import struct
import sys

import numpy as np

import fuzzing


def seed_parts() -> tuple[dict, bytes]:
    """glTF JSON (without buffer uri) and its binary buffer."""
    blobs, views, accessors = [], [], []

    def add(values, kind):
        data = np.asarray(values, dtype="<f4").tobytes()
        offset = sum(len(b) for b in blobs)
        blobs.append(data)
        views.append({"buffer": 0, "byteOffset": offset, "byteLength": len(data)})
        accessors.append({"bufferView": len(views) - 1, "componentType": 5126, "type": kind,
                          "count": len(values)})
        return len(accessors) - 1

    t = add([[0.0], [0.5], [1.0]], "SCALAR")
    rot = add([[0, 0, 0, 1], [0, 0.3826834, 0, 0.9238795], [0, 0.7071068, 0, 0.7071068]], "VEC4")
    tr = add([[0, 1, 0], [0, 1.2, 0], [0.1, 1, 0]], "VEC3")
    cub = add([[0, 0, 0], [0, 1, 0], [0, 0, 0]] * 3, "VEC3")
    doc = {"asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}],
           "nodes": [{"name": "Hips", "translation": [0, 1, 0], "children": [1]},
                     {"name": "Spine", "translation": [0, 0.5, 0], "rotation": [0, 0, 0, 1], "children": [2]},
                     {"name": "Head", "translation": [0, 0.4, 0], "scale": [1, 1, 1]}],
           "skins": [{"joints": [0, 1, 2]}],
           "animations": [{"name": "walk", "samplers": [
               {"input": t, "output": rot, "interpolation": "LINEAR"},
               {"input": t, "output": tr, "interpolation": "STEP"},
               {"input": t, "output": cub, "interpolation": "CUBICSPLINE"}],
               "channels": [{"sampler": 0, "target": {"node": 1, "path": "rotation"}},
                            {"sampler": 1, "target": {"node": 0, "path": "translation"}},
                            {"sampler": 2, "target": {"node": 2, "path": "translation"}}]}],
           "accessors": accessors, "bufferViews": views}
    return doc, b"".join(blobs)


def glb(doc: dict, blob: bytes) -> bytes:
    """GLB container bytes: header, JSON chunk, BIN chunk (both padded to 4 bytes)."""
    doc = dict(doc, buffers=[{"byteLength": len(blob)}])
    text = json.dumps(doc).encode()
    text += b" " * (-len(text) % 4)
    blob += b"\0" * (-len(blob) % 4)
    body = struct.pack("<II", len(text), 0x4E4F534A) + text + struct.pack("<II", len(blob), 0x004E4942) + blob
    return struct.pack("<4sII", b"glTF", 2, 12 + len(body)) + body


def seeds() -> list[bytes]:
    doc, blob = seed_parts()
    embedded = dict(doc, buffers=[{"byteLength": len(blob),
                                   "uri": "data:application/octet-stream;base64," + base64.b64encode(blob).decode()}])
    return [glb(doc, blob), json.dumps(embedded).encode()]


def target(data: bytes) -> None:
    from lazyrig.formats.gltf_motion import parse_gltf_motion

    parse_gltf_motion(data, "fuzz.glb", [])


if __name__ == "__main__":
    try:
        import atheris

        with atheris.instrument_imports(include=["lazyrig"]):
            import lazyrig.formats.gltf_motion  # noqa: F401
    except ImportError:
        pass
    sys.exit(fuzzing.run("gltf", target, seeds()))
