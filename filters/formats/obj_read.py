"""Wavefront OBJ source meshes with their MTL materials, corners kept (one output vertex per
distinct v/vt/vn triple, so UV seams stay split)."""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from lazyrig.errors import InputError
from lazyrig.formats.decimals import plain_decimals
from lazyrig.formats.source_mesh import SourceMesh, fan_triangles, read_texture, unique_rows, with_default_material
from lazyrig.model.rigged import Material

MTL_DEFAULT_KD = (0.8, 0.8, 0.8)  # MTL's diffuse colour when a material gives no Kd

_OBJ_LINES = {key: re.compile(b"\n" + key + rb" ([^\n]*)") for key in (b"v", b"vt", b"vn", b"f", b"mtllib")}
_OBJ_FACE_OR_MTL = re.compile(rb"\n(f|usemtl) ([^\n]*)")
_RECORD_COMMENT = re.compile(rb"\n(?:v|vt|vn|f|mtllib) [^\n]*#")  # a comment after one of _OBJ_LINES' records


def _obj_records(data: bytes) -> dict[bytes, list]:
    """Lines by keyword (v, vt, vn, mtllib), bodies without the keyword, comments and line
    ends; f and usemtl in file order under "f|usemtl" as (keyword, body) pairs. Literal
    "\\nv " searches (a ^-anchored multi-line regex is ~5x slower, a Python loop ~10x)."""
    text = b"\n" + data.replace(b"\t", b" ")
    if b"\r" in text:
        text = text.replace(b"\r", b"")
    out: dict[bytes, list] = {key: pattern.findall(text) for key, pattern in _OBJ_LINES.items()}
    out[b"f|usemtl"] = _OBJ_FACE_OR_MTL.findall(text) if b"\nusemtl " in text else []
    for key in (b"v", b"vt", b"vn", b"f", b"mtllib") if _RECORD_COMMENT.search(text) else ():
        if b"#" in b"".join(out[key]):  # comments after values
            out[key] = [x.split(b"#")[0] for x in out[key]]
    out[b"f|usemtl"] = [(k, b.split(b"#")[0]) for k, b in out[b"f|usemtl"]]
    return out


def _number_rows(lines: list[bytes], width: int, path: Path, what: str) -> np.ndarray:
    """Rows of the first `width` numbers of each line (numpy parse; a per-line one when ragged)."""
    if not lines:
        return np.zeros((0, width))
    counts = {len(lines[0].split()), len(lines[-1].split())}
    flat = _numbers(b" ".join(lines)) if len(counts) == 1 else None
    n = counts.pop() if flat is not None else 0
    if flat is not None and n >= width and flat.size == n * len(lines):
        return flat.reshape(len(lines), n)[:, :width] if n == width else flat.reshape(len(lines), n)
    try:
        rows = [[float(x) for x in ln.split()] for ln in lines]
    except ValueError:
        raise InputError(str(path), f"a {what} line is not a list of numbers") from None
    if min(len(r) for r in rows) < width:
        raise InputError(str(path), f"a {what} line has fewer than {width} numbers")
    m = max(len(r) for r in rows)
    return np.array([r + [np.nan] * (m - len(r)) for r in rows])


def _numbers(blob: bytes) -> np.ndarray:
    """The numbers of `blob`, as np.fromstring reads them: by plain_decimals (the same bits,
    float()'s) when they are plain decimals, else np.fromstring itself."""
    fast = plain_decimals(blob)
    return fast if fast is not None else np.fromstring(blob, dtype=np.float64, sep=" ")


def _face_corners(lines: list[bytes]) -> tuple[np.ndarray, np.ndarray]:
    """(corner count per face line, (C, 3) v/vt/vn indices with 0 for an absent one)."""
    text = b"\n".join(lines)
    raw = np.frombuffer(text, dtype=np.uint8)
    gap = (raw == 10) | (raw == 32)
    token_at = np.flatnonzero(~gap & np.concatenate([[True], gap[:-1]]))  # first byte of each token
    line_at = np.concatenate([[0], np.flatnonzero(raw == 10) + 1, [len(raw)]])
    counts = np.diff(np.searchsorted(token_at, line_at)).astype(np.int64)
    if b"/" not in text:  # corners of vertex indices only: the numbers as they stand, no token list
        idx = np.fromstring(text, dtype=np.int64, sep=" ")
        if len(idx) == counts.sum():
            return counts, np.stack([idx, np.zeros_like(idx), np.zeros_like(idx)], axis=1)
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
    out = np.where(index > 0, index - 1, np.where(index < 0, count + index, -1))
    return np.where((out >= 0) & (out < count), out, -1)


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
    v_rows = _number_rows(records[b"v"], 3, path, "v")
    positions = v_rows[:, :3]
    colours = v_rows[:, 3:6] if v_rows.shape[1] >= 6 and np.isfinite(v_rows[:, 3:6]).all() else None
    uv_all = _number_rows(records[b"vt"], 2, path, "vt")[:, :2]
    vn_all = _number_rows(records[b"vn"], 3, path, "vn")[:, :3]
    face_lines, face_mtl, names = _faces_and_materials(records)
    if not face_lines:
        raise InputError(str(path), "mesh has no faces")
    counts, corners = _face_corners(face_lines)
    if (counts < 3).any():
        raise InputError(str(path), "a face has fewer than 3 corners")
    vi = _resolve(corners[:, 0], len(positions))
    ti = _resolve(corners[:, 1], len(uv_all)) if len(uv_all) else np.full(len(vi), -1)
    ni = _resolve(corners[:, 2], len(vn_all)) if len(vn_all) else np.full(len(vi), -1)
    if (vi < 0).any():
        raise InputError(str(path), "face refers to a vertex that does not exist")
    keys, inverse = unique_rows(vi, ti, ni)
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


def _faces_and_materials(records: dict[bytes, list]) -> tuple[list[bytes], np.ndarray, list[str]]:
    """(face lines, per face the index of its usemtl name or -1, the names in first-use order)."""
    items = records[b"f|usemtl"]
    face_lines = records[b"f"]  # the common case (no usemtl): no per-line bookkeeping
    is_mtl = np.array([kind == b"usemtl" for kind, _ in items], dtype=bool)
    names: list[str] = []
    mtl_of_item = np.full(len(items), -1, dtype=np.int64)
    for k in np.flatnonzero(is_mtl):  # one step per usemtl line, not per face
        name = items[k][1].decode("utf-8", "replace").strip()
        if name not in names:
            names.append(name)
        mtl_of_item[k] = names.index(name)
    # Each face takes the last usemtl before it.
    last = np.maximum.accumulate(np.where(is_mtl, np.arange(len(items)), -1)) if len(items) else np.zeros(0, np.int64)
    current = np.where(last >= 0, mtl_of_item[np.maximum(last, 0)], -1)
    if items:
        keep = [k for k, (kind, _) in enumerate(items) if kind == b"f"]
        face_lines = [items[k][1] for k in keep]
        face_mtl = current[keep]
    else:
        face_mtl = np.full(len(face_lines), -1, dtype=np.int64)
    return face_lines, face_mtl, names


def _materials(records: dict[bytes, list], path: Path, names: list[str], face_mtl: np.ndarray,
               face_of: np.ndarray) -> tuple[tuple[Material, ...], np.ndarray | None]:
    """The used materials from the mtllib files (a bare one when missing) and each triangle's."""
    library: dict[str, Material] = {}
    for lib in records[b"mtllib"]:
        for name in lib.decode("utf-8", "replace").split():
            library.update(_read_mtl(path.parent / name))
    if not names:
        return (), None
    materials = tuple(library.get(n, Material(name=n)) for n in names)
    # Faces before the first usemtl get a default material of their own.
    return with_default_material(materials, np.asarray(face_mtl, dtype=np.int64)[face_of])
