"""glTF 2.0 objects as plain dicts, serialised byte for byte as pygltflib 1.16 writes them, without
importing it (its import, with dataclasses_json and marshmallow, costs a cached rig ~60 ms).

Each object is a dict of its type's fields in pygltflib's dataclass order, every field present
(given or its default), then emptied as pygltflib's `delete_empty_keys` does (a None, or anything
iterable of length 0, is dropped; "extensions" dicts are kept as given). So the JSON is the
one pygltflib's `save_to_bytes` (GLB) and `to_json` (.gltf) print; `tests/test_gltf_doc.py`
checks both against pygltflib.
"""
from __future__ import annotations

import json
import struct

FLOAT, UNSIGNED_SHORT, UNSIGNED_INT = 5126, 5123, 5125  # accessor component types
SCALAR, VEC2, VEC3, VEC4, MAT4 = "SCALAR", "VEC2", "VEC3", "VEC4", "MAT4"
TRIANGLES = 4
GLB_MAGIC, GLB_VERSION, CHUNK_JSON, CHUNK_BIN = b"glTF", 2, b"JSON", b"BIN\x00"
ALIGNMENT = 4  # GLB chunks and buffer views start on 4 bytes (no extension asks for more)

_PROPERTY = (("extensions", dict), ("extras", dict))  # every object's first fields (pygltflib's Property)
# Per object type, its fields after Property's and their defaults (list/dict: a fresh empty one).
FIELDS: dict[str, tuple[tuple[str, object], ...]] = {
    "GLTF2": (("accessors", list), ("animations", list), ("asset", None), ("bufferViews", list), ("buffers", list),
              ("cameras", list), ("extensionsUsed", list), ("extensionsRequired", list), ("images", list),
              ("materials", list), ("meshes", list), ("nodes", list), ("samplers", list), ("scene", None),
              ("scenes", list), ("skins", list), ("textures", list)),
    "Asset": (("generator", "pygltflib@v1.16.5"), ("copyright", None), ("version", "2.0"), ("minVersion", None)),
    "Scene": (("name", None), ("nodes", list)),
    "Node": (("mesh", None), ("skin", None), ("rotation", None), ("translation", None), ("scale", None),
             ("children", list), ("matrix", None), ("camera", None), ("name", None)),
    "Mesh": (("primitives", list), ("weights", list), ("name", None)),
    "Primitive": (("attributes", None), ("indices", None), ("mode", TRIANGLES), ("material", None), ("targets", list)),
    "Material": (("pbrMetallicRoughness", None), ("normalTexture", None), ("occlusionTexture", None),
                 ("emissiveFactor", (0.0, 0.0, 0.0)), ("emissiveTexture", None), ("alphaMode", "OPAQUE"),
                 ("alphaCutoff", None), ("doubleSided", False), ("name", None)),
    "PbrMetallicRoughness": (("baseColorFactor", (1.0, 1.0, 1.0, 1.0)), ("metallicFactor", 1.0),
                             ("roughnessFactor", 1.0), ("baseColorTexture", None), ("metallicRoughnessTexture", None)),
    "TextureInfo": (("index", None), ("texCoord", 0)),
    "Image": (("uri", None), ("mimeType", None), ("bufferView", None), ("name", None)),
    "Texture": (("sampler", None), ("source", None), ("name", None)),
    "Sampler": (("input", None), ("interpolation", None), ("output", None), ("magFilter", None), ("minFilter", None),
                ("wrapS", 10497), ("wrapT", 10497)),
    "Skin": (("inverseBindMatrices", None), ("skeleton", None), ("joints", list), ("name", None)),
    "Animation": (("name", None), ("channels", list), ("samplers", list)),
    "AnimationSampler": (("input", None), ("interpolation", "LINEAR"), ("output", None)),
    "AnimationChannel": (("sampler", None), ("target", None)),
    "AnimationChannelTarget": (("node", None), ("path", None)),
    "Accessor": (("bufferView", None), ("byteOffset", 0), ("componentType", None), ("normalized", False),
                 ("count", None), ("type", None), ("sparse", None), ("max", list), ("min", list), ("name", None)),
    "BufferView": (("buffer", None), ("byteOffset", 0), ("byteLength", None), ("byteStride", None), ("target", None),
                   ("name", None)),
    "Buffer": (("uri", None), ("byteLength", None)),
}
ATTRIBUTES = ("POSITION", "NORMAL", "TANGENT", "TEXCOORD_0", "TEXCOORD_1", "COLOR_0", "JOINTS_0", "WEIGHTS_0")


def _default(value):
    """A field's default: a fresh empty list/dict for a factory, a list for a tuple, else the value."""
    if value is list or value is dict:
        return value()
    return list(value) if isinstance(value, tuple) else value


def _layout(fields: tuple[tuple[str, object], ...]) -> tuple[frozenset, tuple[tuple[str, object, bool], ...]]:
    """A type's field names, and per field (name, default, whether _default makes a fresh one)."""
    fresh = tuple((name, d, d is list or d is dict or isinstance(d, tuple)) for name, d in fields)
    return frozenset(name for name, _ in fields), fresh


# Per object type its layout, worked out once (a GLB of a 2,752-frame walk makes ~2,600 objects).
_LAYOUTS = {kind: _layout(_PROPERTY + fields) for kind, fields in FIELDS.items()}


def obj(kind: str, **given) -> dict:
    """A glTF object of `kind` (pygltflib's class name): every field in order, given or default."""
    names, fields = _LAYOUTS[kind]
    if not names.issuperset(given):
        raise TypeError(f"{kind} has no field {sorted(set(given) - names)}")
    return {name: given[name] if name in given else (_default(d) if fresh else d) for name, d, fresh in fields}


def attributes(**given) -> dict:
    """A primitive's attributes (pygltflib's Attributes: the standard ones first, then others)."""
    out = {name: given.pop(name, None) for name in ATTRIBUTES}
    out.update(given)
    return out


def delete_empty_keys(dictionary: dict) -> dict:
    """pygltflib's delete_empty_keys, in place: None and empty values dropped, recursively (ints
    and floats, most of a document's values, are kept at once: never iterable)."""
    for key, value in list(dictionary.items()):
        if type(value) is int or type(value) is float:
            continue
        if value is None or (hasattr(value, "__iter__") and len(value) == 0):
            del dictionary[key]
        elif isinstance(value, dict) and key != "extensions":
            delete_empty_keys(value)
        elif isinstance(value, list):
            for item in value:
                if isinstance(item, dict):
                    delete_empty_keys(item)
    return dictionary


def json_text(doc: dict, binary: bool) -> bytes:
    """The document's JSON as pygltflib prints it (GLB: save_to_bytes; .gltf: to_json)."""
    options = {"allow_nan": False, "skipkeys": True} if binary else {}
    return json.dumps(delete_empty_keys(doc), separators=(",", ":"), **options).encode("utf-8")


def packed_blob(views: list[dict], blob: bytes) -> bytes:
    """pygltflib's buffers_to_binary_blob: every view's bytes, each padded to 4, offsets updated."""
    out, offset = bytearray(), 0
    if _packed_already(views, blob):  # the writer's own layout: each view where the packing puts it
        for view in views:
            view["byteOffset"], view["buffer"] = view.get("byteOffset") or 0, 0
        return blob
    for view in views:
        start, length = view.get("byteOffset") or 0, view["byteLength"]
        view["byteOffset"], view["buffer"] = offset, 0
        out += blob[start:start + length]
        padding = -length % ALIGNMENT
        out += b"\0" * padding
        offset += length + padding
    return bytes(out)


def _packed_already(views: list[dict], blob: bytes) -> bool:
    """Whether `blob` is already what packed_blob makes: the views in order from 0, each one
    starting where the one before ends padded to ALIGNMENT, the blob ending with the last one's
    padding (and zero padding bytes)."""
    if not (views_packed(views, len(blob)) and isinstance(blob, bytes)):
        return False
    return not any(any(blob[start + length : start + length + (-length % ALIGNMENT)])
                   for start, length in ((v.get("byteOffset") or 0, v["byteLength"]) for v in views))


def views_packed(views: list[dict], size: int) -> bool:
    """Whether the views lie in order from 0 over `size` bytes, each starting where the one before
    ends padded to ALIGNMENT, the last one's padding ending the buffer."""
    offset = 0
    for view in views:
        start, length = view.get("byteOffset") or 0, view["byteLength"]
        if start != offset:
            return False
        offset = start + length + (-length % ALIGNMENT)
    return offset == size


def glb_head(doc: dict, size: int) -> bytes:
    """A GLB file's bytes before its binary chunk's `size` bytes (header, JSON chunk, the binary
    chunk's header), as pygltflib's save_to_bytes writes them; the one buffer's length set in `doc`."""
    doc["buffers"] = [obj("Buffer", byteLength=size)]
    text = json_text(doc, binary=True)
    header_len, chunk_header_len = len(GLB_MAGIC) + 8, 8  # magic, version, length; chunk length, type
    text += b" " * (-(header_len + len(text)) % ALIGNMENT)
    length = header_len + 2 * chunk_header_len + len(text) + size
    return b"".join([GLB_MAGIC, struct.pack("<I", GLB_VERSION), struct.pack("<I", length),
                     struct.pack("<I", len(text)), CHUNK_JSON, text, struct.pack("<I", size), CHUNK_BIN])


def glb_container(doc: dict, blob: bytes) -> bytes:
    """The GLB file of `doc` (views packed into one buffer), as pygltflib's save_to_bytes."""
    packed = packed_blob(doc["bufferViews"], blob)
    return glb_head(doc, len(packed)) + packed
