"""Binary FBX 7.4 records: typed properties, nodes, Properties70 entries and the file encoding
(32-bit record headers, zlib-compressed arrays, the SDK's header and footer)."""
from __future__ import annotations

import struct
import zlib
from dataclasses import dataclass, field

import numpy as np

FBX_VERSION = 7400
HEADER_MAGIC = b"Kaydara FBX Binary  \x00\x1a\x00"
SENTINEL = b"\x00" * 13
FOOTER_ID = bytes.fromhex("fabcab09d0c8d466b176fb831cf7267e")
FOOTER_MAGIC = bytes.fromhex("f85a8c6adef5d97eece90ce3758f290b")
COMPRESS_ABOVE_BYTES = 128
ZLIB_LEVEL = 6  # zlib's default: the SDK's size at a fraction of level 9's time
# Nodes that always carry a nested-list terminator even when empty (the SDK expects it).
ALWAYS_NESTED = {b"AnimationStack", b"AnimationLayer"}


# --------------------------------------------------------------------------- records

@dataclass
class Node:
    """One FBX node record: a name, typed properties and nested nodes."""

    name: bytes
    props: list[tuple[bytes, bytes]] = field(default_factory=list)
    children: list["Node"] = field(default_factory=list)

    def add(self, name: bytes, *props: tuple[bytes, bytes]) -> "Node":
        """Append and return a child node."""
        child = Node(name, list(props))
        self.children.append(child)
        return child


def i32(v: int) -> tuple[bytes, bytes]:
    """int32 property ('I')."""
    return b"I", struct.pack("<i", int(v))


def i64(v: int) -> tuple[bytes, bytes]:
    """int64 property ('L'): object ids and KTime values."""
    return b"L", struct.pack("<q", int(v))


def f64(v: float) -> tuple[bytes, bytes]:
    """float64 property ('D')."""
    return b"D", struct.pack("<d", float(v))


def boolean(v: bool) -> tuple[bytes, bytes]:
    """bool property ('C', one byte)."""
    return b"C", b"\x01" if v else b"\x00"


def string(v: str | bytes) -> tuple[bytes, bytes]:
    """String property ('S': uint32 length + UTF-8 bytes, no terminator)."""
    data = v.encode("utf-8") if isinstance(v, str) else v
    return b"S", struct.pack("<I", len(data)) + data


def raw(v: bytes) -> tuple[bytes, bytes]:
    """Raw bytes property ('R')."""
    return b"R", struct.pack("<I", len(v)) + v


_ARRAY_TYPES = {b"d": "<f8", b"f": "<f4", b"i": "<i4", b"l": "<i8"}


def array(code: bytes, values) -> tuple[bytes, bytes]:
    """Typed array property; zlib-compressed (encoding 1) when larger than 128 bytes."""
    flat = np.ascontiguousarray(np.asarray(values).ravel(), dtype=_ARRAY_TYPES[code])
    data = flat.tobytes()
    encoding = 0
    if len(data) > COMPRESS_ABOVE_BYTES:
        data, encoding = zlib.compress(data, ZLIB_LEVEL), 1
    return code, struct.pack("<3I", flat.size, encoding, len(data)) + data


def object_name(name: str, cls: str) -> tuple[bytes, bytes]:
    """Binary FBX spelling of "Class::Name": name, 0x00 0x01, class."""
    return string(name.encode("utf-8") + b"\x00\x01" + cls.encode("ascii"))


def encode_node(node: Node, offset: int) -> bytes:
    """Serialise one node starting at absolute file `offset` (end offsets are absolute)."""
    props = b"".join(code + payload for code, payload in node.props)
    head_len = 13 + len(node.name) + len(props)
    parts = []
    pos = offset + head_len
    for child in node.children:
        blob = encode_node(child, pos)
        parts.append(blob)
        pos += len(blob)
    if node.children or not node.props or node.name in ALWAYS_NESTED:
        parts.append(SENTINEL)
        pos += len(SENTINEL)
    if pos > 0xFFFFFFFF:
        raise OverflowError("FBX 7.4 file larger than 4 GiB")
    header = struct.pack("<3IB", pos, len(node.props), len(props), len(node.name))
    return header + node.name + props + b"".join(parts)


def encode_document(top_level: list[Node], version: int = FBX_VERSION) -> bytes:
    """Whole file: magic header, top-level nodes, terminating null record and footer."""
    out = bytearray(HEADER_MAGIC + struct.pack("<I", version))
    for node in top_level:
        out += encode_node(node, len(out))
    out += SENTINEL
    out += FOOTER_ID + b"\x00" * 4
    pad = (16 - len(out) % 16) % 16 or 16
    out += b"\x00" * pad
    out += struct.pack("<I", version) + b"\x00" * 120 + FOOTER_MAGIC
    return bytes(out)


# --------------------------------------------------------------------------- properties

def p_node(parent: Node) -> Node:
    """A Properties70 block under `parent`."""
    return parent.add(b"Properties70")


def prop(p70: Node, name: str, ptype: str, label: str, flags: str, *values) -> None:
    """One Properties70 'P' record: name, type, label, flags, then the typed values."""
    p70.add(b"P", string(name), string(ptype), string(label), string(flags), *values)


def prop_vec(p70: Node, name: str, ptype: str, vec, flags: str = "A") -> None:
    """A three-double 'P' record (vectors, colours, Lcl transforms)."""
    prop(p70, name, ptype, "", flags, *(f64(v) for v in vec))
