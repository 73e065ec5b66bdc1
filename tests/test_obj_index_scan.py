"""The OBJ index check's block parse (numpy line starts, one np.fromstring) reads exactly what
the per-line regex reads, or leaves the file to the regex."""
import random

import numpy as np
import pytest

from lazyrig.mesh.io import _obj_lines_fast, _obj_lines_regex

TRIANGLE = b"v 0 0 0\nv 1 0 0\nv 0 1 0\n"


def same_as_regex(data: bytes) -> bool:
    """Whether the fast reading, when it answers, equals the regex reading (True when it defers)."""
    try:
        ref = _obj_lines_regex(data)
    except OverflowError:
        ref = "overflow"
    try:
        got = _obj_lines_fast(data)
    except OverflowError:
        got = "overflow"
    if got is None:
        return True
    if isinstance(ref, str) or isinstance(got, str):
        return ref == got
    if ref[0] != got[0] or (ref[1] is None) != (got[1] is None):
        return False
    return ref[1] is None or np.array_equal(ref[1], got[1])


@pytest.mark.parametrize("faces", [
    b"f 1 2 3\n", b"f 1/1 2/2 3/3\r\nf 3 2 1\r\n", b"f -1 -2 -3", b"f\t1\t2\t3\n", b"f 1 2 3\ng x\nf 1 2 3\n",
    b"f  1  2 3 \n", b"f 1 2 3\n\n", b"f 1//4 2//5 3//6\nvn 0 0 1\nf 3 2 1\n",
])
def test_plain_faces_read_by_the_block_parse(faces):
    data = TRIANGLE + faces
    got = _obj_lines_fast(data)
    assert got is not None and same_as_regex(data)


@pytest.mark.parametrize("faces", [
    b"f 1 2 3 # comment\n", b"f 1 2\r3\n", b"f /1 2 3\n", b"f 1-2 3\n", b"f 1 2 x\n", b"f +1 2 3\n", b"f 1 2 3 f\n",
])
def test_odd_face_lines_left_to_the_regex(faces):
    assert _obj_lines_fast(TRIANGLE + faces) is None


def test_no_faces_and_vertex_count():
    assert _obj_lines_fast(TRIANGLE) == (3, None)
    assert _obj_lines_fast(b"") == (0, None)
    assert _obj_lines_fast(b"v\t0 0 0\nvt 0 0\nv 1 1 1") == (2, None)


def test_random_bytes_agree_with_the_regex():
    alphabet = [b"f", b"v", b" ", b"\t", b"\n", b"\r", b"1", b"2", b"3", b"-", b"/", b"#", b"9", b"0", b"x",
                b"vt", b"f ", b"\nf ", b"\nv ", b"+"]
    rng = random.Random(15)
    for _ in range(20000):
        data = b"".join(rng.choice(alphabet) for _ in range(rng.randint(0, 30)))
        assert same_as_regex(data), data
