"""glTF 2.0 JSON and GLB documents read with every index and accessor checked (no pygltflib: a
damaged file is an InputError naming what is wrong). Buffers: the GLB ``BIN`` chunk, ``data:``
URIs, or files next to a ``.gltf``."""
from __future__ import annotations

import base64
import json
import struct
from pathlib import Path

import numpy as np

from lazyrig.errors import InputError

GLB_MAGIC = b"glTF"
CHUNK_JSON, CHUNK_BIN = 0x4E4F534A, 0x004E4942
COMPONENTS = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16, 5125: np.uint32, 5126: np.float32}
NORMALIZE = {5120: 127.0, 5121: 255.0, 5122: 32767.0, 5123: 65535.0}
TYPE_SIZES = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}


class Gltf:
    """The JSON document and its buffers, with checked accessors."""

    def __init__(self, doc: dict, buffers: list[bytes], path: str):
        self.doc, self.buffers, self.path = doc, buffers, path

    def fail(self, message: str) -> InputError:
        """The InputError for a damaged document, naming the file."""
        return InputError(self.path, f"glTF: {message}")

    def items(self, key: str) -> list:
        """The top-level list `key` (empty when absent); else InputError."""
        value = self.doc.get(key, [])
        if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
            raise self.fail(f"'{key}' is not a list of objects")
        return value

    def index(self, value, key: str, what: str) -> int:
        """`value` checked as an index into the list `key`."""
        n = len(self.items(key))
        if not isinstance(value, int) or isinstance(value, bool) or not 0 <= value < n:
            raise self.fail(f"{what} {value!r} is not an index into '{key}' ({n} entries)")
        return value

    def accessor(self, index, what: str) -> np.ndarray:
        """Accessor values as float64 (count, components), normalized integers scaled to [-1, 1]."""
        acc = self.items("accessors")[self.index(index, "accessors", what)]
        ctype, atype, count = acc.get("componentType"), acc.get("type"), acc.get("count")
        if ctype not in COMPONENTS or atype not in TYPE_SIZES or not isinstance(count, int) or count < 0:
            raise self.fail(f"{what}: accessor {index} has a bad componentType/type/count")
        if "sparse" in acc:
            raise self.fail(f"{what}: sparse accessors are not supported")
        dtype = np.dtype(COMPONENTS[ctype]).newbyteorder("<")
        width = TYPE_SIZES[atype]
        if "bufferView" not in acc:
            return np.zeros((count, width))
        view = self.items("bufferViews")[self.index(acc["bufferView"], "bufferViews", f"{what} bufferView")]
        buf = self.buffers[self.index(view.get("buffer"), "buffers", f"{what} buffer")]
        offset = view.get("byteOffset", 0)
        length = view.get("byteLength")
        extra = acc.get("byteOffset", 0)
        stride = view.get("byteStride") or dtype.itemsize * width
        ints = (offset, length, extra, stride)
        if not all(isinstance(v, int) and not isinstance(v, bool) and v >= 0 for v in ints) or stride == 0:
            raise self.fail(f"{what}: bufferView offsets are not non-negative integers")
        if offset + length > len(buf):
            raise self.fail(f"{what}: bufferView runs past its buffer ({offset + length} > {len(buf)} bytes)")
        row = dtype.itemsize * width
        if count and extra + stride * (count - 1) + row > length:
            raise self.fail(f"{what}: accessor {index} runs past its bufferView")
        if count == 0:
            return np.zeros((0, width))
        raw = np.frombuffer(buf, dtype=np.uint8, count=length, offset=offset)[extra:extra + stride * (count - 1) + row]
        if stride == row:
            values = raw.view(dtype).reshape(count, width)
        else:
            values = np.lib.stride_tricks.as_strided(raw, shape=(count, row), strides=(stride, 1)).copy()
            values = values.view(dtype).reshape(count, width)
        with np.errstate(invalid="ignore"):
            out = values.astype(np.float64)
        if acc.get("normalized") and ctype in NORMALIZE:
            out = np.maximum(out / NORMALIZE[ctype], -1.0)
        if not np.all(np.isfinite(out)):
            raise self.fail(f"{what}: accessor {index} holds non-finite values")
        return out


def load_gltf(data: bytes, path: str) -> Gltf:
    """Parse GLB or glTF JSON bytes (external buffers resolved next to `path`)."""
    bin_chunk = None
    if data[:4] == GLB_MAGIC:
        if len(data) < 20:
            raise InputError(path, "not a GLB file: shorter than its 12-byte header and first chunk")
        _, version, length = struct.unpack_from("<4sII", data, 0)
        if version != 2:
            raise InputError(path, f"GLB version {version} is not supported (glTF 2.0 is read)")
        if length > len(data):
            raise InputError(path, f"GLB header says {length} bytes but the file has {len(data)} (truncated?)")
        pos, chunks = 12, []
        while pos + 8 <= length:
            size, kind = struct.unpack_from("<II", data, pos)
            if pos + 8 + size > length:
                raise InputError(path, f"GLB chunk at byte {pos} runs past the end of the file")
            chunks.append((kind, data[pos + 8:pos + 8 + size]))
            pos += 8 + size
        if not chunks or chunks[0][0] != CHUNK_JSON:
            raise InputError(path, "GLB file does not start with a JSON chunk")
        text = chunks[0][1]
        bin_chunk = next((c for k, c in chunks[1:] if k == CHUNK_BIN), None)
    else:
        if not data.lstrip(b"\xef\xbb\xbf \t\r\n").startswith(b"{"):
            raise InputError(path, "not a GLB file (no 'glTF' magic) nor glTF JSON")
        text = data
    try:
        doc = json.loads(text.decode("utf-8-sig"))
    except (UnicodeDecodeError, ValueError, RecursionError) as exc:
        raise InputError(path, f"glTF JSON is not valid: {str(exc).splitlines()[0][:120]}") from None
    if not isinstance(doc, dict):
        raise InputError(path, "glTF JSON is not an object")
    asset = doc.get("asset")
    version = str(asset.get("version", "")) if isinstance(asset, dict) else ""
    if not version.startswith("2"):
        raise InputError(path, f"glTF asset version {version or '(missing)'!r} is not supported (2.0 is read)")
    g = Gltf(doc, [], path)
    for k, buf in enumerate(g.items("buffers")):
        uri = buf.get("uri")
        if uri is None:
            if bin_chunk is None:
                raise InputError(path, f"glTF buffer {k} has no uri and the file has no BIN chunk")
            g.buffers.append(bin_chunk)
        elif isinstance(uri, str) and uri.startswith("data:"):
            try:
                g.buffers.append(base64.b64decode(uri.split(",", 1)[1], validate=True))
            except (IndexError, ValueError):
                raise InputError(path, f"glTF buffer {k} has a damaged data: URI") from None
        elif isinstance(uri, str):
            ext = Path(path).parent / uri
            try:
                g.buffers.append(ext.read_bytes())
            except OSError:
                raise InputError(path, f"glTF buffer {k}: cannot read {str(ext)!r}") from None
        else:
            raise InputError(path, f"glTF buffer {k} has a uri that is not a string")
    return g
