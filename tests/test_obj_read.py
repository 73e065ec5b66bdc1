"""formats.obj_read against a line-by-line reference reader: the same vertices, faces, UVs,
normals, colours and materials, bit for bit, on OBJ edge cases (negative indices, polygons,
missing vt/vn, mixed corners, comments, CRLF, tabs, interleaved records, usemtl/mtllib)."""
from __future__ import annotations

import numpy as np
import pytest

from lazyrig.errors import InputError
from lazyrig.formats.obj_read import read_obj

SQUARE = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\n"
UVS = "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n"
CASES = {
    "plain": SQUARE + "f 1 2 3\nf 1 3 4\n",
    "negative": SQUARE + "f -4 -3 -2\nf -4 -2 -1\n",
    "polygon": SQUARE + "v 0.5 0.5 1\nf 1 2 3 4 5\nf 1 2 5\n",
    "uv_normal": SQUARE + UVS + "vn 0 0 1\nf 1/1/1 2/2/1 3/3/1\nf 1/4/1 3/3/1 4/4/1\n",
    "normal_only": SQUARE + "vn 0 0 1\nf 1//1 2//1 3//1\nf 1//1 3//1 4//1\n",
    "uv_only": SQUARE + UVS + "f 1/1 2/2 3/3\nf 1/2 3/3 4/4\n",
    "mixed_corners": SQUARE + "vt 0 0\nf 1 2/1 3\nf 1 3 4\n",
    "unused_vt": SQUARE + UVS + "f 1 2 3\nf 1 3 4\n",
    "comments": "# head\n" + "v 0 0 0 # a\nv 1 0 0\nv 1 1 0#b\nv 0 1 0\n" + "f 1 2 3 # x\n#f 1 2 4\nf 1 3 4\n",
    "crlf_tabs": SQUARE.replace("\n", "\r\n").replace("v ", "v\t") + "f\t1 2 3\r\nf 1 3 4",
    "interleaved": "v 0 0 0\nv 1 0 0\nv 1 1 0\nf 1 2 3\ng b\nv 0 1 0\ns 1\nf 1 3 4\nvt 0 0\nv 2 2 2\nf 2 3 5\n",
    "colours": "v 0 0 0 1 0 0\nv 1 0 0 0 1 0\nv 1 1 0 0 0 1\nv 0 1 0 1 1 1\nf 1 2 3\nf 1 3 4\n",
    "exponent": "v 0 0 0\nv 1e0 0 0\nv 1 1.0E0 0\nv 0 1 0\nf 1 2 3\nf 1 3 4\n",
    "degenerate": SQUARE + "f 1 2 2\nf 1 2 3\nf 1 3 4\n",
    "materials": "mtllib m.mtl # lib\n" + SQUARE + "v 2 2 2\nf 1 2 3\nusemtl red # c\nf 1 3 4\n"
                 "usemtl blue\nf 2 3 5\nusemtl red\nf 1 4 5\n",
    "other_lines": "vp 0 0\nvertex 9 9 9\n" + SQUARE + " f 1 2 4\nl 1 2\nf 1 2 3\n",
}
ERRORS = {
    "no_faces": (SQUARE, "no faces"),
    "two_corners": (SQUARE + "f 1 2\n", "fewer than 3 corners"),
    "out_of_range": (SQUARE + "f 1 2 9\n", "does not exist"),
    "short_vertex": ("v 0 0\n" + SQUARE + "f 2 3 4\n", "fewer than 3 numbers"),
    "not_numbers": ("v 0 0 zz\n" + SQUARE + "f 2 3 4\n", "not a list of numbers"),
}


def _resolve(i: int, count: int) -> int:
    """The reference's OBJ index: 1-based or from the end; -1 absent or out of range."""
    k = i - 1 if i > 0 else count + i if i < 0 else -1
    return k if 0 <= k < count else -1


def _reference(text: str) -> tuple:
    """A line-by-line OBJ read: (vertices, faces, uvs, normals, colours, material names, face materials)."""
    rows = {"v": [], "vt": [], "vn": []}
    polygons, names, face_names = [], [], []
    current = None
    for line in text.replace("\t", " ").replace("\r", "").split("\n"):
        key, sep, rest = line.partition(" ")
        rest = rest.split("#")[0]
        if not sep:
            continue
        if key in rows:
            rows[key].append([float(x) for x in rest.split()])
        elif key == "usemtl":
            current = rest.strip()
            names += [current] if current not in names else []
        elif key == "f":
            polygons.append([[int(x or 0) for x in (c.replace("//", "/0/") + "/0/0").split("/")[:3]] for c in rest.split()])
            face_names.append(current)
    v, vt, vn = rows["v"], rows["vt"], rows["vn"]
    corners = [tuple(_resolve(c[j], n) for j, n in enumerate((len(v), len(vt), len(vn)))) for p in polygons for c in p]
    keys = sorted(set(corners))
    out = {key: k for k, key in enumerate(keys)}
    faces, face_of, at = [], [], 0
    for f, p in enumerate(polygons):
        ids = [out[c] for c in corners[at : at + len(p)]]
        at += len(p)
        for k in range(1, len(p) - 1):
            tri = (ids[0], ids[k], ids[k + 1])
            if len(set(tri)) == 3:
                faces.append(tri)
                face_of.append(f)
    pos = np.array([v[k[0]][:3] for k in keys])
    uvs = np.array([vt[k[1]][:2] for k in keys]) if vt and all(k[1] >= 0 for k in keys) else None
    normals = np.array([vn[k[2]][:3] for k in keys]) if vn and all(k[2] >= 0 for k in keys) else None
    colours = np.array([v[k[0]][3:6] for k in keys]) if all(len(r) >= 6 for r in v) else None
    if names:
        names = names + (["default"] if None in face_names else [])
        mats = np.array([names.index(face_names[f] or "default") for f in face_of])
    else:
        mats = None
    return pos, np.array(faces), uvs, normals, colours, names, mats


def _same(a, b) -> bool:
    """Equal arrays (dtype-free, bits of the values) or both None."""
    return (a is None and b is None) or (a is not None and b is not None and np.array_equal(np.asarray(a, float), np.asarray(b, float)))


@pytest.mark.parametrize("name", sorted(CASES))
def test_read_obj_matches_a_line_by_line_reader(tmp_path, name):
    (tmp_path / "m.mtl").write_text("newmtl red\nKd 1 0 0\nnewmtl blue\nKd 0 0 1\nd 0.5\n")
    (tmp_path / "m.obj").write_bytes(CASES[name].encode())
    src = read_obj(tmp_path / "m.obj")
    pos, faces, uvs, normals, colours, names, mats = _reference(CASES[name])
    assert src.vertices.dtype == np.float64 and src.faces.dtype == np.int64
    assert _same(src.vertices, pos) and _same(src.faces, faces)
    assert _same(src.uvs, uvs) and _same(src.normals, normals)
    assert _same(None if src.colors is None else src.colors[:, :3], colours)
    assert [m.name for m in src.materials] == names and _same(src.face_materials, mats)
    if name == "materials":
        assert [m.base_color for m in src.materials] == [(1.0, 0.0, 0.0, 1.0), (0.0, 0.0, 1.0, 0.5), (0.8, 0.8, 0.8, 1.0)]


def test_read_obj_reads_numbers_to_float_bits(tmp_path):
    text = "v 0.1 -2.675 7e-1\nv 0.30000000000000004 1 2\nv 3 4 5\nf 1 2 3\n"
    (tmp_path / "m.obj").write_text(text)
    src = read_obj(tmp_path / "m.obj")
    assert sorted(src.vertices.ravel().tolist()) == sorted([0.1, -2.675, 0.7, 0.30000000000000004, 1.0, 2.0, 3.0, 4.0, 5.0])


@pytest.mark.parametrize("name", sorted(ERRORS))
def test_read_obj_rejects_broken_files(tmp_path, name):
    text, message = ERRORS[name]
    (tmp_path / "m.obj").write_text(text)
    with pytest.raises(InputError, match=message):
        read_obj(tmp_path / "m.obj")


def test_unique_rows_of_one_column_match_the_general_path(monkeypatch):
    from lazyrig.formats import source_mesh
    rng = np.random.default_rng(7)
    cols = [rng.integers(-1, int(rng.integers(0, 300)) + 1, int(rng.integers(1, 60))) for _ in range(200)]
    cols += [np.array([5, 5, 5]), np.array([-1, -1]), np.array([1000, 0])]  # one value, all absent, a sparse range
    fast = [source_mesh.unique_rows(c) for c in cols]
    monkeypatch.setattr(source_mesh, "_dense_unique", lambda col: None)
    for c, (rows, inverse) in zip(cols, fast):
        slow_rows, slow_inverse = source_mesh.unique_rows(c)
        assert rows.dtype == slow_rows.dtype and inverse.dtype == slow_inverse.dtype
        assert np.array_equal(rows, slow_rows) and rows.shape == slow_rows.shape and np.array_equal(inverse, slow_inverse)


def test_fan_triangles_of_triangles_match_the_general_fan():
    from lazyrig.formats import source_mesh
    corners = np.random.default_rng(3).integers(0, 50, 31)
    tri, face_of = source_mesh.fan_triangles(np.full(9, 3), corners[:27])  # all triangles: the shortcut
    mixed_tri, mixed_face_of = source_mesh.fan_triangles(np.array([3] * 9 + [4]), corners)  # the general fan
    assert np.array_equal(tri, mixed_tri[:9]) and np.array_equal(face_of, mixed_face_of[:9])
    assert np.array_equal(tri, corners[:27].reshape(-1, 3)) and np.array_equal(mixed_face_of[9:], [9, 9])
    assert tri.dtype == mixed_tri.dtype and face_of.dtype == mixed_face_of.dtype
