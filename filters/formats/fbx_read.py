"""FBX node-tree reader: binary FBX 7.x and ASCII FBX 7.x into one tree of :class:`FbxNode`.

Generic (no knowledge of meshes or animation), shared by the motion and mesh readers::

    doc = read_fbx_document("clip.fbx")      # FbxDocument (an FbxNode named "")
    objects = doc.find("Objects")            # first child called "Objects", or None
    for model in objects.find_all("Model"):  # every child called "Model"
        uid, name, kind = model.props[0], split_object_name(model.props[1])[0], model.props[2]
    props70 = properties70(model)            # {"Lcl Translation": [..., 0.0, 90.0, 0.0], ...}

Property values: int (``Y C I L``; ``C`` as int 0/1), float (``F D``), str (``S``, decoded UTF-8
with Latin-1 fallback), bytes (``R``), 1-D numpy arrays (``f d l i b``). Binary object names keep
FBX's ``Name\\x00\\x01Class`` form and ASCII ones ``Class::Name``: :func:`split_object_name`
reads both. ASCII arrays (``*N { a: ... }``) become numpy arrays like binary ones.

Any damage (bad magic, truncation, offsets out of range, bad zlib data, array sizes that
disagree, nesting deeper than :data:`MAX_DEPTH`, text that is not FBX) raises
:class:`InputError` naming the file (and the byte offset or line).
"""
from __future__ import annotations

import re
import struct
import zlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from lazyrig.errors import InputError
from lazyrig.formats.text import read_motion_bytes

BINARY_MAGIC = b"Kaydara FBX Binary  \x00"
BINARY_HEADER_BYTES = 27  # magic (21) + 0x1a 0x00 (2) + uint32 version
LARGE_HEADER_VERSION = 7500  # from 7.5 on, record headers use 64-bit fields
MIN_VERSION = 7000  # FBX 6 and older store objects by name, not by id: not read here
MAX_DEPTH = 64  # real files nest < 10 deep; deeper is damage (and would blow the stack)
SNIFF_BYTES = 4096  # how much of a file is looked at to tell ASCII FBX from something else
MAX_ARRAY_BYTES = 1 << 30  # one decoded array above 1 GiB is damage, not a real file
_ARRAY_CODES = {ord("f"): "<f4", ord("d"): "<f8", ord("l"): "<i8", ord("i"): "<i4", ord("b"): "u1"}
_SCALAR_CODES = {ord("Y"): ("<h", 2), ord("C"): ("<B", 1), ord("I"): ("<i", 4), ord("F"): ("<f", 4),
                 ord("D"): ("<d", 8), ord("L"): ("<q", 8)}


@dataclass(eq=False)
class FbxNode:
    """One FBX record: a name, its property values and nested records (file order)."""

    name: str
    props: list = field(default_factory=list)
    children: list["FbxNode"] = field(default_factory=list)

    def find(self, name: str) -> "FbxNode | None":
        """The first child called `name`, or None."""
        for child in self.children:
            if child.name == name:
                return child
        return None

    def find_all(self, name: str) -> list["FbxNode"]:
        """Every child called `name`, in file order."""
        return [c for c in self.children if c.name == name]

    def prop(self, index: int, default=None):
        """Property `index`, or `default` when the record has fewer properties."""
        return self.props[index] if index < len(self.props) else default


@dataclass(eq=False)
class FbxDocument(FbxNode):
    """The whole file: top-level records as children, plus the file version and encoding."""

    version: int = 0
    binary: bool = True
    path: str | None = None


def split_object_name(value) -> tuple[str, str]:
    """(name, class) of an object name: binary ``Name\\x00\\x01Class`` or ASCII ``Class::Name``."""
    text = value if isinstance(value, str) else str(value)
    if "\x00\x01" in text:
        name, _, cls = text.partition("\x00\x01")
        return name, cls
    if "::" in text:
        cls, _, name = text.partition("::")
        return name, cls
    return text, ""


def properties70(node: FbxNode) -> dict[str, list]:
    """A record's ``Properties70`` as {name: values after the 4 type/flag fields} (empty when absent)."""
    p70 = node.find("Properties70")
    out: dict[str, list] = {}
    if p70 is None:
        return out
    for p in p70.children:
        if p.name == "P" and p.props and isinstance(p.props[0], str):
            out[p.props[0]] = p.props[4:]
    return out


def objects_by_id(doc: FbxNode) -> dict[int, FbxNode]:
    """Every record under ``Objects`` keyed by its integer id (first property)."""
    objects = doc.find("Objects")
    out: dict[int, FbxNode] = {}
    if objects is None:
        return out
    for obj in objects.children:
        uid = obj.prop(0)
        if isinstance(uid, int):
            out[uid] = obj
    return out


def connections(doc: FbxNode) -> list[tuple[str, int, int, str | None]]:
    """``Connections`` as (kind "OO"/"OP", child id, parent id, property name or None)."""
    conns = doc.find("Connections")
    out = []
    if conns is None:
        return out
    for c in conns.find_all("C"):
        if len(c.props) >= 3 and isinstance(c.props[1], int) and isinstance(c.props[2], int):
            prop = c.props[3] if len(c.props) > 3 and isinstance(c.props[3], str) else None
            out.append((str(c.props[0]), c.props[1], c.props[2], prop))
    return out


# --------------------------------------------------------------------------- binary

def _decode_str(raw: bytes) -> str:
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError:
        return raw.decode("latin-1")


class _Binary:
    """Cursor over a binary FBX buffer, raising InputError with the byte offset on damage."""

    def __init__(self, data: bytes, path: str | None, version: int):
        self.data = data
        self.path = path
        self.wide = version >= LARGE_HEADER_VERSION
        self.header = struct.Struct("<QQQB" if self.wide else "<IIIB")
        self.null_len = self.header.size  # a null record is an all-zero record header

    def fail(self, message: str, offset: int) -> InputError:
        return InputError(self.path, f"damaged binary FBX at byte {offset}: {message}")

    def props(self, pos: int, end: int, count: int) -> list:
        data = self.data
        out = []
        for _ in range(count):
            if pos >= end:
                raise self.fail("property list runs past its record", pos)
            code = data[pos]
            pos += 1
            scalar = _SCALAR_CODES.get(code)
            if scalar is not None:
                fmt, size = scalar
                if pos + size > end:
                    raise self.fail("property value runs past its record", pos)
                out.append(struct.unpack_from(fmt, data, pos)[0])
                pos += size
            elif code in _ARRAY_CODES:
                if pos + 12 > end:
                    raise self.fail("array header runs past its record", pos)
                length, encoding, size = struct.unpack_from("<III", data, pos)
                pos += 12
                if pos + size > end:
                    raise self.fail(f"array of {size} bytes runs past its record", pos)
                dtype = np.dtype(_ARRAY_CODES[code])
                want = length * dtype.itemsize
                if want > MAX_ARRAY_BYTES:
                    raise self.fail(f"array of {length} values is implausibly large", pos)
                blob = data[pos:pos + size]
                if encoding == 1:
                    try:
                        inflater = zlib.decompressobj()
                        blob = inflater.decompress(blob, want + 1)
                    except zlib.error as exc:
                        raise self.fail(f"compressed array is corrupt ({exc})", pos) from None
                elif encoding != 0:
                    raise self.fail(f"unknown array encoding {encoding}", pos)
                if len(blob) != want:
                    raise self.fail(f"array says {length} values but holds {len(blob)} bytes", pos)
                out.append(np.frombuffer(blob, dtype=dtype).copy())
                pos += size
            elif code in (ord("S"), ord("R")):
                if pos + 4 > end:
                    raise self.fail("string length runs past its record", pos)
                (size,) = struct.unpack_from("<I", data, pos)
                pos += 4
                if pos + size > end:
                    raise self.fail(f"string of {size} bytes runs past its record", pos)
                raw = data[pos:pos + size]
                out.append(_decode_str(raw) if code == ord("S") else bytes(raw))
                pos += size
            else:
                raise self.fail(f"unknown property type {chr(code)!r}", pos - 1)
        return out

    def nodes(self, pos: int, end: int, depth: int, top: bool) -> tuple[list[FbxNode], int]:
        """Records from `pos` until a null record (or `end` at the top level); (nodes, next pos)."""
        if depth > MAX_DEPTH:
            raise self.fail(f"records nested deeper than {MAX_DEPTH}", pos)
        data = self.data
        hsize = self.header.size
        out: list[FbxNode] = []
        while True:
            if pos + hsize > end:
                if top:
                    return out, pos
                raise self.fail("nested records end without their terminator (truncated file?)", pos)
            end_offset, n_props, props_len, name_len = self.header.unpack_from(data, pos)
            if end_offset == 0 and n_props == 0 and props_len == 0 and name_len == 0:
                return out, pos + self.null_len
            name_at = pos + hsize
            props_at = name_at + name_len
            props_end = props_at + props_len
            if not props_at <= props_end <= end_offset <= end:
                raise self.fail(f"record end offset {end_offset} is outside its parent (ends at {end})", pos)
            name = _decode_str(data[name_at:props_at])
            node = FbxNode(name, self.props(props_at, props_end, n_props))
            if props_end < end_offset:
                node.children, child_end = self.nodes(props_end, end_offset, depth + 1, False)
                if child_end != end_offset:
                    raise self.fail(f"record {name!r} has {end_offset - child_end} stray bytes after its children",
                                    child_end)
            out.append(node)
            pos = end_offset


def parse_binary_fbx(data: bytes, path: str | None = None) -> FbxDocument:
    """Parse binary FBX bytes into a document; InputError on damage."""
    if len(data) < BINARY_HEADER_BYTES or not data.startswith(BINARY_MAGIC):
        raise InputError(path, "not a binary FBX file (no 'Kaydara FBX Binary' header)")
    (version,) = struct.unpack_from("<I", data, 23)
    if version < MIN_VERSION:
        raise InputError(path, f"FBX version {version} is not supported (FBX 7.0 or newer is read; "
                               "re-export as FBX 2011 or later)")
    reader = _Binary(data, path, version)
    children, _ = reader.nodes(BINARY_HEADER_BYTES, len(data), 0, True)
    return FbxDocument("", [], children, version=version, binary=True, path=path)


# --------------------------------------------------------------------------- ASCII

_ASCII_TOKEN = re.compile(r"""
    [ \t\r\n]+ | ;[^\n]*                                  # whitespace, comments
  | (?P<key>[A-Za-z_][\w|.\-]*)[ \t]*:                      # record name
  | (?P<str>"[^"]*")
  | (?P<num>[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?(?![\w.]))
  | (?P<arr>\*\d+)
  | (?P<word>[A-Za-z_][\w]*)
  | (?P<punct>[{},])
""", re.VERBOSE)
_ARRAY_BODY = re.compile(r"\s*a\s*:([^}]*)\}")


def _line_of(text: str, pos: int) -> int:
    """1-based line number of offset `pos`."""
    return text.count("\n", 0, pos) + 1


def parse_ascii_fbx(text: str, path: str | None = None) -> FbxDocument:
    """Parse ASCII FBX 7.x text into a document; InputError (with line) when it is not FBX."""
    p = _AsciiParser(text, path)
    pos, n = 0, len(text)
    match = _ASCII_TOKEN.match
    while pos < n:
        m = match(text, pos)
        if m is None:
            raise InputError(path, f"ASCII FBX: unexpected {text[pos:pos + 20]!r}", _line_of(text, pos))
        kind = m.lastgroup
        start, pos = pos, m.end()
        if kind is not None:
            pos = p.token(kind, m.group(kind), start, pos)
    return p.finish()


class _AsciiParser:
    """The record tree being built from ASCII tokens, with the record whose properties are read."""

    def __init__(self, text: str, path: str | None) -> None:
        self.text, self.path = text, path
        self.root = FbxDocument("", [], [], binary=False, path=path)
        self.stack: list[FbxNode] = [self.root]
        self.node: FbxNode | None = None  # record whose property list is being read
        self.want_value = False  # after a comma

    def fail(self, message: str, start: int) -> InputError:
        """The InputError for a defect at offset `start`, naming the line."""
        return InputError(self.path, f"ASCII FBX: {message}", _line_of(self.text, start))

    def token(self, kind: str, value: str, start: int, pos: int) -> int:
        """Take one token found at `start`; returns where reading goes on (after an array body)."""
        if kind == "key":
            if self.want_value:
                raise self.fail("a value is missing after ','", start)
            self.node = FbxNode(value)
            self.stack[-1].children.append(self.node)
        elif kind == "punct" and value == "{":
            return self.open(start, pos)
        elif kind == "punct" and value == "}":
            if len(self.stack) == 1 or self.want_value:
                raise self.fail("unbalanced '}'", start)
            self.stack.pop()
            self.node = None
        elif kind == "punct":  # ","
            if self.node is None or self.want_value or not self.node.props:
                raise self.fail("misplaced ','", start)
            self.want_value = True
        else:
            self.value(kind, value, start)
        return pos

    def open(self, start: int, pos: int) -> int:
        """A '{': the children of the current record, or the 'a: ...' body of an array '*N'."""
        node = self.node
        if node is None:
            raise self.fail("'{' without a record name", start)
        if len(self.stack) > MAX_DEPTH:
            raise self.fail(f"records nested deeper than {MAX_DEPTH}", start)
        if node.props and isinstance(node.props[-1], str) and node.props[-1].startswith("*") \
                and node.props[-1][1:].isascii() and node.props[-1][1:].isdigit() and len(node.props) == 1:
            body = _ARRAY_BODY.match(self.text, pos)
            if body is None:
                raise self.fail(f"array {node.name!r} has no 'a: ...' body", start)
            node.props = [_ascii_array(body.group(1), int(node.props[0][1:]), self.path, self.text, start)]
            self.node, self.want_value = None, False
            return body.end()
        self.stack.append(node)
        self.node, self.want_value = None, False
        return pos

    def value(self, kind: str, value: str, start: int) -> None:
        """A property value of the current record: a string, a number, '*N' or a bare word."""
        node = self.node
        if node is None or (node.props and not self.want_value):
            raise self.fail(f"unexpected value {value!r} (missing ','?)", start)
        if kind == "str":
            node.props.append(value[1:-1].replace("&quot;", '"'))
        elif kind == "num":
            node.props.append(float(value) if any(c in value for c in ".eE") else int(value))
        else:  # "arr" ("*N") or a bare word (T, Y, W, N flags in old files)
            node.props.append(value)
        self.want_value = False

    def finish(self) -> FbxDocument:
        """The document once every record is closed, its version read and checked."""
        root, path = self.root, self.path
        if len(self.stack) != 1:
            raise self.fail(f"{len(self.stack) - 1} record(s) not closed (truncated file?)", len(self.text))
        header = root.find("FBXHeaderExtension")
        version = header.find("FBXVersion") if header is not None else None
        root.version = int(version.prop(0, 0)) if version is not None and isinstance(version.prop(0), int) else 0
        if not root.children:
            raise InputError(path, "ASCII FBX: no records")
        if root.version and root.version < MIN_VERSION:
            raise InputError(path, f"FBX version {root.version} is not supported (FBX 7.0 or newer is read; "
                                   "re-export as FBX 2011 or later)")
        return root


def _ascii_array(body: str, count: int, path: str | None, text: str, start: int) -> np.ndarray:
    """The numbers of an ASCII ``a: ...`` array body, checked against its ``*N`` count."""
    parts = body.split(",") if body.strip() else []
    is_float = any(c in body for c in ".eEnN")
    try:
        values = np.array(parts, dtype=np.float64 if is_float else np.int64)
    except (ValueError, OverflowError):
        raise InputError(path, "ASCII FBX: array holds a value that is not a number", _line_of(text, start)) from None
    if values.size != count:
        raise InputError(path, f"ASCII FBX: array says {count} values but holds {values.size}", _line_of(text, start))
    return values


# --------------------------------------------------------------------------- entry points

def parse_fbx_bytes(data: bytes, path: str | None = None) -> FbxDocument:
    """Binary or ASCII FBX bytes into a document (binary when the Kaydara header is there)."""
    if data.startswith(BINARY_MAGIC):
        return parse_binary_fbx(data, path)
    head = data[:SNIFF_BYTES].lstrip(b"\xef\xbb\xbf \t\r\n")
    if not (head.startswith(b";") or re.match(rb"[A-Za-z_]\w*\s*:", head)):
        raise InputError(path, "not an FBX file (neither the binary header nor ASCII FBX records)")
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError:
        text = data.decode("latin-1")
    return parse_ascii_fbx(text, path)


def read_fbx_document(path: str | Path) -> FbxDocument:
    """Read an FBX file (binary or ASCII 7.x) into a node tree; InputError naming the file."""
    data = read_motion_bytes(path, empty_line=None)
    return parse_fbx_bytes(data, str(Path(path)))
