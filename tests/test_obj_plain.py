"""The numpy read of a plain triangle OBJ gives exactly pymeshlab's load + cleaning, and
anything it does not read exactly is left to pymeshlab."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from conftest import SHARED
from lazyrig.mesh.io import clean_arrays
from lazyrig.mesh.obj_plain import clean_like_meshlab, read_plain_obj

SHARED_OBJS = sorted(SHARED.glob("meshes*/*/mesh.obj"))


def with_pymeshlab(path: Path) -> tuple[int, np.ndarray, np.ndarray]:
    """(faces read, vertices, faces) as read_working_mesh's pymeshlab branch gives them."""
    import pymeshlab

    ms = pymeshlab.MeshSet()
    ms.load_new_mesh(str(path))
    faces_in = ms.current_mesh().face_number()
    ms.meshing_remove_duplicate_vertices()
    ms.meshing_remove_unreferenced_vertices()
    ms.meshing_remove_duplicate_faces()
    ms.meshing_remove_null_faces()
    m = ms.current_mesh()
    v, f = clean_arrays(np.array(m.vertex_matrix(), dtype=np.float64), np.array(m.face_matrix(), dtype=np.int64))
    return faces_in, v, f


def with_numpy(path: Path) -> tuple[int, np.ndarray, np.ndarray] | None:
    """The same through obj_plain, or None where it leaves the file to pymeshlab."""
    loaded = read_plain_obj(path.read_bytes())
    cleaned = None if loaded is None else clean_like_meshlab(*loaded)
    if cleaned is None:
        return None
    return (len(loaded[1]), *clean_arrays(*cleaned))


def assert_same(path: Path) -> bool:
    """True when numpy read the file, after checking it matches pymeshlab bit for bit."""
    ours = with_numpy(path)
    if ours is None:
        return False
    theirs = with_pymeshlab(path)
    assert ours[0] == theirs[0], path
    np.testing.assert_array_equal(ours[1], theirs[1])
    np.testing.assert_array_equal(ours[2], theirs[2])
    return True


@pytest.mark.skipif(not SHARED_OBJS, reason="shared data absent")
@pytest.mark.parametrize("path", SHARED_OBJS, ids=lambda p: p.parent.name)
def test_shared_meshes_read_as_pymeshlab_reads_them(path):
    assert assert_same(path)


def random_obj(rng: np.random.Generator, path: Path) -> None:
    """A small OBJ full of what the cleaning must get right: duplicate and -0 vertices, faces
    repeating an index, null and tiny faces, unreferenced vertices, CRLF, vt/vn and groups."""
    n_v, n_f = int(rng.integers(3, 120)), int(rng.integers(1, 40))
    grid = rng.integers(-2, 3, size=(n_v, 3)).astype(float) * rng.choice([1.0, 0.5, 1e-170, 1e10])
    grid[rng.random((n_v, 3)) < 0.1] = -0.0
    faces = rng.integers(1, n_v + 1, size=(n_f, 3))
    textured = rng.random() < 0.3
    lines = ["# made by a test", "o thing"] + [
        "v " + " ".join(repr(float(x)) if rng.random() < 0.7 else f"{x:.6e}" for x in p) for p in grid
    ]
    lines += ["vt 0.5 0.5", "vt 0 1", "vt 1 0", "vn 0 0 1", "g part", "s off"] if textured else ["g part"]
    for f in faces:
        corners = (f"{i}/{k + 1}/1" for k, i in enumerate(f)) if textured else (str(i) for i in f)
        lines.append("f " + " ".join(corners))
    newline = "\r\n" if rng.random() < 0.2 else "\n"
    path.write_bytes((newline.join(lines) + newline).encode())


def test_random_meshes_read_as_pymeshlab_reads_them(tmp_path):
    rng = np.random.default_rng(7)
    read = 0
    for k in range(80):
        path = tmp_path / f"m{k}.obj"
        random_obj(rng, path)
        read += assert_same(path)
    assert read > 40  # most are plain; the rest have duplicate faces and go to pymeshlab


def test_cleaned_plain_faces_are_valid_for_clean_arrays(tmp_path):
    """clean_like_meshlab leaves only faces of three distinct in-range indices: clean_arrays'
    `valid` shortcut (the plain read's) gives what its full checks give, on random meshes with
    duplicate vertices, repeated indices and null faces."""
    rng = np.random.default_rng(8)
    cleaned = 0
    for k in range(60):
        path = tmp_path / f"m{k}.obj"
        random_obj(rng, path)
        read = read_plain_obj(path.read_bytes())
        got = None if read is None else clean_like_meshlab(*read)
        if got is None:
            continue
        v, f = got
        assert ((f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2])).all() and (f >= 0).all() and (f < len(v)).all()
        for a, b in zip(clean_arrays(v, f, valid=True), clean_arrays(v, f)):
            assert a.dtype == b.dtype and np.array_equal(a, b)
        cleaned += 1
    assert cleaned > 30


@pytest.mark.parametrize(
    "text",
    [
        "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\n",  # a quad: pymeshlab triangulates it
        "v 0 0 0\nv 1 0 0\nv 1 1 0\nf -3 -2 -1\n",  # relative indices
        "v 0 0 0 1 0 0\nv 1 0 0 1 0 0\nv 1 1 0 1 0 0\nf 1 2 3\n",  # vertex colours
        "v 0 0 0\nv 1 0 0\nv 1 1 0\nf 1 2 3\nl 1 2\n",  # a polyline
        "v 0 0 0\nv 1 0 0\nv 1 1 0\n  f 1 2 3\n",  # an indented line
        "v 0 0 0\nv 1 0 0\nv 1 1 0\nf 1 2 3 # a comment\n",  # a trailing comment
        "v 0 0 nan\nv 1 0 0\nv 1 1 0\nf 1 2 3\n",  # not a number we read
        "v 0 0 0\nv 1 0 0\nv 1 1 0\nf 1 2 3\nf 3 2 1\n",  # a duplicate face
    ],
)
def test_what_is_not_plain_is_left_to_pymeshlab(text):
    loaded = read_plain_obj(text.encode())
    assert loaded is None or clean_like_meshlab(*loaded) is None


def test_a_plain_obj_is_read_without_importing_pymeshlab(tmp_path):
    path = tmp_path / "tri.obj"
    path.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 3 4\nf 1 4 2\nf 2 4 3\n")
    code = (
        "import sys; from lazyrig.mesh.io import read_working_mesh; "
        f"m = read_working_mesh({str(path)!r}); print(len(m.faces), 'pymeshlab' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.split() == ["4", "False"]


def _bits(a: np.ndarray) -> np.ndarray:
    """The float64 values as their bit patterns (so -0.0 and 0.0 differ)."""
    return np.ascontiguousarray(a, dtype=np.float64).view(np.int64)


def test_decimals_parse_with_the_bits_of_numpy_fromstring():
    """The array parse of plain decimals that the OBJ reader uses (formats.decimals) gives strtod's
    correctly rounded bits: random numbers of every length up to 15 digits, signs, zeros, points
    at either end, mixed blanks."""
    from lazyrig.formats.decimals import plain_decimals

    rng = np.random.default_rng(15)
    tokens = []
    for _ in range(50_000):
        whole = str(int(rng.integers(0, 10 ** int(rng.integers(0, 9)))))
        frac = "".join(rng.choice(list("0123456789"), size=int(rng.integers(0, 16 - len(whole)))))
        token = [whole, f"{whole}.{frac}", f".{frac or '0'}", f"{whole}."][int(rng.integers(4))]
        tokens.append(("-" if rng.random() < 0.5 else "") + token)
    tokens += ["-0", "-0.000000", "0.0", "999999999999999", "0.00000000000001", "-.5", "5."]
    blanks = rng.choice([" ", "  ", "\t", "\n", "\r\n", " \n "], size=len(tokens))
    block = ("".join(t + b for t, b in zip(tokens, blanks))).encode()
    got = plain_decimals(block)
    assert got is not None and got.size == len(tokens)
    assert np.array_equal(_bits(got), _bits(np.fromstring(block, dtype=np.float64, sep=" ")))


@pytest.mark.parametrize("block", [b"1e999 2 3", b"1E-40 2 3", b"1-2 3 4", b"1..2 3 4", b"1.2.3 4 5",
                                   b"--1 2 3", b"- 2 3", b". 2 3", b"12345678901234567 1 2"])
def test_decimals_leave_other_numbers_to_numpy(block):
    """Exponents out of the fast path's reach, a sign or point out of place, a mantissa of 2**53 or
    more: None (numpy reads them)."""
    from lazyrig.formats.decimals import plain_decimals

    assert plain_decimals(block) is None


@pytest.mark.parametrize("block", [b"1e3 2 3", b"1E3 2 3", b"-1.5e-7 2.25E+2 3", b"6.02e22 1e-22 0e5"])
def test_decimals_read_exponents_as_numpy_does(block):
    """An exponent within the fast path's reach (formats.decimals): the bits numpy's parse gives."""
    from lazyrig.formats.decimals import plain_decimals

    got = plain_decimals(block)
    assert got is not None and np.array_equal(_bits(got), _bits(np.fromstring(block, dtype=np.float64, sep=" ")))


def test_tokens_per_line_counts_each_line():
    """Tokens per line, blank runs of any kind, empty lines and a block without a final newline."""
    from lazyrig.mesh.obj_plain import _tokens_per_line

    assert _tokens_per_line(b"v 1 2 3\n\nv  1\t2 3 4\n  f 1 2").tolist() == [4, 0, 5, 3]
    assert _tokens_per_line(b"").tolist() == [0]
    assert _tokens_per_line(b"a\n").tolist() == [1, 0]


def test_each_line_holds_is_the_token_count_check():
    """_each_line_holds(block, k) answers (_tokens_per_line(block) == k).all() on random blocks
    of tokens, blanks, carriage returns and newlines (empty lines and a last line without one)."""
    import random

    from lazyrig.mesh.obj_plain import _each_line_holds, _tokens_per_line

    rnd = random.Random(7)
    pieces = [b"v", b"1", b"-2.5", b" ", b"\t", b"  ", b"\n", b"\r", b"f"]
    for _ in range(20000):
        block = b"".join(rnd.choice(pieces) for _ in range(rnd.randint(0, 14)))
        for k in range(6):
            assert _each_line_holds(block, k) == bool((_tokens_per_line(block) == k).all()), (block, k)
