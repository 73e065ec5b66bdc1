"""Wavefront OBJ source meshes with their MTL materials, corners kept (one output vertex per
distinct v/vt/vn triple, so UV seams stay split)."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lazyrig.errors import InputError
from lazyrig.formats.decimals import plain_decimals
from lazyrig.formats.source_mesh import SourceMesh, fan_triangles, read_texture, unique_rows, with_default_material
from lazyrig.model.rigged import Material

MTL_DEFAULT_KD = (0.8, 0.8, 0.8)  # MTL's diffuse colour when a material gives no Kd

_NEWLINE, _SPACE, _HASH = b"\n #"  # file format: line and token separators, comment start
_RECORD_KEYS = (b"v", b"vt", b"vn", b"f")  # the records read as number blocks
_NAMED_KEYS = (b"mtllib", b"usemtl")  # the records read as names (a few lines)


@dataclass(frozen=True)
class _Records:
    """An OBJ's records: per keyword of _RECORD_KEYS the line bodies newline-joined (keyword,
    comment and line end cut) and their line count; mtllib bodies; usemtl names; per face line
    the index of the last usemtl line before it (-1 for none)."""

    blocks: dict[bytes, bytes]
    counts: dict[bytes, int]
    mtllib: list[bytes]
    usemtl: list[bytes]
    face_usemtl: np.ndarray


def _line_table(text: bytes) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per line of `text` (which ends in a newline): start, end before the newline, and end
    before the first "#" (the comment cut)."""
    raw = np.frombuffer(text, dtype=np.uint8)
    ends = np.flatnonzero(raw == _NEWLINE)
    starts = np.concatenate([[0], ends[:-1] + 1])
    hashes = np.flatnonzero(raw == _HASH)
    if not len(hashes):
        return starts, ends, ends
    k = np.searchsorted(hashes, starts)
    first_hash = hashes[np.minimum(k, len(hashes) - 1)]
    return starts, ends, np.where((k < len(hashes)) & (first_hash < ends), first_hash, ends)


def _obj_records(data: bytes) -> _Records:
    """The records of an OBJ by each line's first bytes (tabs read as spaces, CRs dropped), a
    numpy pass over the line starts; the bodies copied run by run of consecutive lines."""
    text = data.replace(b"\t", b" ")
    if b"\r" in text:
        text = text.replace(b"\r", b"")
    if not text.endswith(b"\n"):
        text += b"\n"
    starts, ends, cut = _line_table(text)
    raw = np.frombuffer(text, dtype=np.uint8)
    b0, b1, b2 = (raw[np.minimum(starts + k, len(raw) - 1)] for k in range(3))  # the last byte is a newline
    vertexish = (b0 == ord("v")) & (b2 == _SPACE)
    masks = {b"v": (b0 == ord("v")) & (b1 == _SPACE), b"vt": vertexish & (b1 == ord("t")),
             b"vn": vertexish & (b1 == ord("n")), b"f": (b0 == ord("f")) & (b1 == _SPACE)}
    blocks = {key: _bodies(text, starts, ends, cut, masks[key], key) for key in _RECORD_KEYS}
    named: dict[bytes, list[bytes]] = {key: [] for key in _NAMED_KEYS}
    named_at: dict[bytes, list[int]] = {key: [] for key in _NAMED_KEYS}
    for line in np.flatnonzero((b0 == ord("m")) | (b0 == ord("u"))).tolist():  # a few lines
        s, c = int(starts[line]), int(cut[line])
        for key in (k for k in _NAMED_KEYS if text.startswith(k + b" ", s)):
            named[key].append(text[s + len(key) + 1 : max(c, s + len(key) + 1)])
            named_at[key].append(line)
    face_usemtl = np.searchsorted(np.asarray(named_at[b"usemtl"], dtype=np.int64), np.flatnonzero(masks[b"f"])) - 1
    return _Records(blocks, {key: int(masks[key].sum()) for key in _RECORD_KEYS}, named[b"mtllib"],
                    named[b"usemtl"], face_usemtl)


def _bodies(text: bytes, starts: np.ndarray, ends: np.ndarray, cut: np.ndarray, mask: np.ndarray,
            key: bytes) -> bytes:
    """The bodies (after "key ", before a comment) of the lines under `mask`, newline-joined:
    each run of consecutive lines copied at once, the keyword's letters made spaces (when no
    body holds one of them); line by line when a comment follows values."""
    lines = np.flatnonzero(mask)
    if not len(lines):
        return b""
    if not (cut[lines] < ends[lines]).any():
        new_run = np.flatnonzero(np.diff(lines) != 1) + 1
        first, last = lines[np.concatenate([[0], new_run])], lines[np.append(new_run - 1, len(lines) - 1)]
        blob = b"\n".join(text[s:e] for s, e in zip(starts[first].tolist(), ends[last].tolist()))
        if all(blob.count(bytes([c])) == len(lines) for c in key):
            return blob.translate(bytes.maketrans(key, b" " * len(key)))
    skip = len(key) + 1
    return b"\n".join(text[s + skip : max(c, s + skip)] for s, c in zip(starts[lines].tolist(), cut[lines].tolist()))


def _tokens_per_line(block: bytes) -> np.ndarray:
    """How many blank-separated tokens each line of a newline-joined block holds: k each when
    token k*i starts after line i's head and token k*i + k - 1 before its end (the common case,
    two strided compares), else by one sorted search of the token starts."""
    raw = np.frombuffer(block, dtype=np.uint8)
    solid = (raw != _NEWLINE) & (raw != _SPACE)
    begins = np.empty(len(raw), dtype=bool)
    begins[:1] = solid[:1]
    np.greater(solid[1:], solid[:-1], out=begins[1:])  # solid after a blank: a token starts
    starts, newlines = np.flatnonzero(begins), np.flatnonzero(raw == _NEWLINE)
    k = len(starts) // (len(newlines) + 1)
    if k and len(starts) == k * (len(newlines) + 1):
        if (starts[::k][1:] > newlines).all() and (starts[k - 1 :: k][:-1] < newlines).all():
            return np.full(len(newlines) + 1, k, dtype=np.int64)
    return np.diff(np.append(np.searchsorted(starts, newlines), len(starts)), prepend=0).astype(np.int64)


def _numbers_and_counts(block: bytes) -> tuple[np.ndarray | None, np.ndarray]:
    """(the numbers of a newline-joined block, how many tokens each line holds): plain_decimals
    (float()'s bits), else np.fromstring's parse (None when a token is not a number)."""
    fast = plain_decimals(block, lines=True)
    if fast is not None:
        return fast
    try:
        return np.fromstring(block, dtype=np.float64, sep=" "), _tokens_per_line(block)
    except ValueError:  # numpy 2 raises on unmatched text: the per-line parse says which line
        return None, _tokens_per_line(block)


def _number_rows(block: bytes, n_lines: int, width: int, path: Path, what: str) -> np.ndarray:
    """Rows of the first `width` numbers of each line (numpy parse; a per-line one when ragged)."""
    if not n_lines:
        return np.zeros((0, width))
    flat, counts = _numbers_and_counts(block)
    n = int(counts[0])
    if flat is not None and n >= width and flat.size == n * n_lines and (counts == n).all():
        return flat.reshape(n_lines, n)
    lines = block.split(b"\n")
    try:
        rows = [[float(x) for x in ln.split()] for ln in lines]
    except ValueError:
        raise InputError(str(path), f"a {what} line is not a list of numbers") from None
    if min(len(r) for r in rows) < width:
        raise InputError(str(path), f"a {what} line has fewer than {width} numbers")
    m = max(len(r) for r in rows)
    return np.array([r + [np.nan] * (m - len(r)) for r in rows])


def _face_corners(text: bytes) -> tuple[np.ndarray, np.ndarray]:
    """(corner count per face line, (C, 3) v/vt/vn indices with 0 for an absent one; (C, 1)
    v indices when no corner has a vt or vn)."""
    counts = _tokens_per_line(text)
    if b"/" not in text:  # corners of vertex indices only: the numbers as they stand, no token list
        idx = np.fromstring(text, dtype=np.int64, sep=" ")
        if len(idx) == counts.sum():
            return counts, idx[:, None]
    tokens = text.split()
    blob = b" ".join(tokens).replace(b"//", b"/0/")
    parts = tokens[0].replace(b"//", b"/0/").count(b"/") + 1 if tokens else 1
    if blob.count(b"/") == len(tokens) * (parts - 1):
        idx = np.fromstring(blob.replace(b"/", b" "), dtype=np.int64, sep=" ").reshape(len(tokens), parts)
    else:  # mixed "v", "v/vt" and "v/vt/vn" corners in one file
        rows = [(t.replace(b"//", b"/0/") + b"/0/0").split(b"/")[:3] for t in tokens]
        idx = np.array([[int(x or 0) for x in r] for r in rows], dtype=np.int64)
    out = np.zeros((len(tokens), 3), dtype=np.int64)
    out[:, : idx.shape[1]] = idx[:, :3]
    return counts, out


def _resolve(index: np.ndarray, count: int) -> np.ndarray:
    """OBJ 1-based (or negative, from the end) indices to 0-based; -1 where absent (0)."""
    if len(index) and index.min() > 0 and index.max() <= count:  # all positive and in range
        return index - 1
    out = np.where(index > 0, index - 1, np.where(index < 0, count + index, -1))
    return np.where((out >= 0) & (out < count), out, -1)


def _unique_corners(vi: np.ndarray, ti: np.ndarray | None, ni: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """unique_rows(vi, ti, ni) with -1 for an absent (None) column, which is left out of the
    ranking: a column of one value adds nothing to unique_rows' keys, so the same rows and inverse."""
    columns = (vi, ti, ni)
    rows, inverse = unique_rows(*(c for c in columns if c is not None))
    keys = np.full((len(rows), 3), -1, dtype=np.int64)
    keys[:, [j for j, c in enumerate(columns) if c is not None]] = rows
    return keys, inverse


def _read_mtl(path: Path) -> dict[str, Material]:
    """Materials of one MTL file: Kd, d / Tr, map_Kd (options before the file name skipped)."""
    try:
        text = path.read_text(encoding="utf-8", errors="replace")
    except OSError:
        return {}
    out: dict[str, dict] = {}
    current = None
    for line in text.splitlines():
        words = line.split("#")[0].split()
        if not words:
            continue
        key, rest = words[0], words[1:]
        if key == "newmtl" and rest:
            current = out.setdefault(" ".join(rest), {"kd": MTL_DEFAULT_KD, "d": 1.0, "map": None})
        elif current is None:
            continue
        elif key == "Kd" and len(rest) >= 3:
            current["kd"] = tuple(float(x) for x in rest[:3])
        elif key == "d" and rest:
            current["d"] = float(rest[-1])
        elif key == "Tr" and rest:
            current["d"] = 1.0 - float(rest[-1])
        elif key == "map_Kd" and rest:
            current["map"] = line.split("#")[0].strip().split(None, 1)[1].split()[-1]
    mats = {}
    for name, m in out.items():
        tex = read_texture(path.parent / m["map"]) if m["map"] else None
        colour = (1.0, 1.0, 1.0) if tex is not None and tex.mime else m["kd"]  # a texture replaces Kd in viewers
        mats[name] = Material(name=name, base_color=(*colour, float(m["d"])), texture=tex)
    return mats



def read_obj(path: Path) -> SourceMesh:
    """OBJ with its corners kept: one output vertex per distinct (v, vt, vn) triple."""
    records = _obj_records(path.read_bytes())
    v_rows = _number_rows(records.blocks[b"v"], records.counts[b"v"], 3, path, "v")
    positions = v_rows[:, :3]
    colours = v_rows[:, 3:6] if v_rows.shape[1] >= 6 and np.isfinite(v_rows[:, 3:6]).all() else None
    uv_all = _number_rows(records.blocks[b"vt"], records.counts[b"vt"], 2, path, "vt")[:, :2]
    vn_all = _number_rows(records.blocks[b"vn"], records.counts[b"vn"], 3, path, "vn")[:, :3]
    face_mtl, names = _face_materials(records)
    if not records.counts[b"f"]:
        raise InputError(str(path), "mesh has no faces")
    counts, corners = _face_corners(records.blocks[b"f"])
    if (counts < 3).any():
        raise InputError(str(path), "a face has fewer than 3 corners")
    vi = _resolve(corners[:, 0], len(positions))
    ti = _resolve(corners[:, 1], len(uv_all)) if len(uv_all) and corners.shape[1] > 1 else None
    ni = _resolve(corners[:, 2], len(vn_all)) if len(vn_all) and corners.shape[1] > 1 else None
    if (vi < 0).any():
        raise InputError(str(path), "face refers to a vertex that does not exist")
    keys, inverse = _unique_corners(vi, ti, ni)
    tri, face_of = fan_triangles(counts, inverse)
    ok = (tri[:, 0] != tri[:, 1]) & (tri[:, 1] != tri[:, 2]) & (tri[:, 0] != tri[:, 2])
    tri, face_of = tri[ok], face_of[ok]
    uvs = uv_all[np.maximum(keys[:, 1], 0)] if len(uv_all) and (keys[:, 1] >= 0).all() else None
    normals = vn_all[np.maximum(keys[:, 2], 0)] if len(vn_all) and (keys[:, 2] >= 0).all() else None
    colors = None
    if colours is not None:
        colors = np.concatenate([np.clip(colours[keys[:, 0]], 0, 1), np.ones((len(keys), 1))], axis=1)
    materials, face_materials = _materials(records, path, names, face_mtl, face_of)
    return SourceMesh(positions[keys[:, 0]].astype(np.float64), tri.astype(np.int64), normals, uvs, colors,
                      face_materials, materials)


def _face_materials(records: _Records) -> tuple[np.ndarray, list[str]]:
    """(per face the index of its usemtl name or -1, the names in first-use order)."""
    names: list[str] = []
    name_of_line = np.full(len(records.usemtl), -1, dtype=np.int64)
    for k, body in enumerate(records.usemtl):  # one step per usemtl line, not per face
        name = body.decode("utf-8", "replace").strip()
        if name not in names:
            names.append(name)
        name_of_line[k] = names.index(name)
    last = records.face_usemtl  # each face takes the last usemtl before it
    return np.where(last >= 0, name_of_line[np.maximum(last, 0)] if len(name_of_line) else -1, -1), names


def _materials(records: _Records, path: Path, names: list[str], face_mtl: np.ndarray,
               face_of: np.ndarray) -> tuple[tuple[Material, ...], np.ndarray | None]:
    """The used materials from the mtllib files (a bare one when missing) and each triangle's."""
    library: dict[str, Material] = {}
    for lib in records.mtllib:
        for name in lib.decode("utf-8", "replace").split():
            library.update(_read_mtl(path.parent / name))
    if not names:
        return (), None
    materials = tuple(library.get(n, Material(name=n)) for n in names)
    # Faces before the first usemtl get a default material of their own.
    return with_default_material(materials, np.asarray(face_mtl, dtype=np.int64)[face_of])
