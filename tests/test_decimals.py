"""The fast readers of plain numbers and the entry-by-entry rotation products give the bits of
the readings and products they replace (float(), np.unique, matmul)."""
from __future__ import annotations

import itertools
import random
import re

import numpy as np
import pytest

from lazyrig.formats.decimals import plain_decimals
from lazyrig.formats.source_mesh import _first_and_inverse, unique_rows
from lazyrig.rotations import EULER_ORDERS, elementary_matrix, euler_to_matrix

ODD = ["0", "-0", "+0", "0.0", "-0.000000", "1.", ".5", "-.5", "+.25", "00012.50", "9007199254740993",
       "900719925474099.3", "123456789012345678", "0.1234567890123456789", "9007199254740992", "4503599627370497.5",
       "0.0000000000000000000001", "0.00000000000000000000001", "-", ".", "+", "1.2.3", "1-2", "--1", "1e5",
       "1E-3", "+-1", "-+1", "abc", "1..", "nan", "inf", "-.", "+.", "1_0", "\x0b"]


def _token(rng: random.Random) -> str:
    r = rng.random()
    if r < 0.3:
        return f"{rng.uniform(-1000, 1000):.{rng.randint(0, 8)}f}"
    if r < 0.5:
        return rng.choice(ODD)
    if r < 0.8:
        s = "".join(rng.choice("0123456789") for _ in range(rng.randint(1, 20)))
        if rng.random() < 0.7:
            p = rng.randint(0, len(s))
            s = s[:p] + "." + s[p:]
        return rng.choice(["", "-", "+"]) + s
    return repr(rng.uniform(-1, 1) * 10 ** rng.randint(-5, 5))


def test_plain_decimals_are_floats_bits():
    rng = random.Random(5)
    read = 0
    for _ in range(4000):
        toks = [_token(rng) for _ in range(rng.randint(0, 12))]
        text = "".join(t + rng.choice([" ", "  ", "\t", "\n", "\r\n", " \n "]) for t in toks)
        got = plain_decimals(text.encode())
        if got is None:
            continue
        read += 1
        want = np.array([float(t) for t in text.split()])  # raises if the fast path read a non-number
        assert got.tobytes() == want.tobytes(), text
        values, counts = plain_decimals(text.encode(), lines=True)
        assert list(counts) == [len(line.split()) for line in re.split(r"\r|\n", text)], text
    assert read > 500  # the fast path is taken, not only refused


@pytest.mark.parametrize("scale", range(23))
def test_plain_decimals_every_point_place(scale):
    m = np.random.default_rng(scale).integers(0, 2**53, 3000)
    strs = [s[:-scale] + "." + s[-scale:] if 0 < scale < len(s) else s for s in map(str, m)]
    got = plain_decimals(" ".join(strs).encode())
    assert got is not None and got.tobytes() == np.array([float(s) for s in strs]).tobytes()


@pytest.mark.parametrize("text", ["1.2.3", "1-2", "-", ".", "12345678901234567890", "2x", "9007199254740993", "1e", "e5",
                                  "1e5e5", "1e5.5", "1e+-5", "1e1234", "1e23", "1e-5-", ".e5", "-e5", "1e-30"])
def test_plain_decimals_refuse_what_they_do_not_read(text):
    assert plain_decimals(f"1.5 {text} 2".encode()) is None


@pytest.mark.parametrize("text", ["1e5", "1E-3", "1.21756e-014", "-2.5E+03", "+.5e1", "1.e22", "0e-22", "9.87654321e-7",
                                  "123456789012e-10", "-0e5", "7e0", "3.25E-020"])
def test_plain_decimals_read_exponents_as_float_does(text):
    """An exponent within the fast path (mantissa below 2**53, 10**|power - digits after the
    point| exact) is one IEEE product or quotient of exact values: float()'s bits."""
    got = plain_decimals(f"1.5 {text}\n2".encode(), lines=True)
    assert got is not None and got[0].tobytes() == np.array([1.5, float(text), 2.0]).tobytes() and list(got[1]) == [2, 1]


@pytest.mark.parametrize("width", range(1, 13))
def test_plain_decimals_word_and_column_widths(width):
    """Numbers of every width about the word (WORD bytes) read as float() reads them, every place
    of the point, signed or not; a second point or a sign in any place refused."""
    rng = random.Random(width)
    strs = []
    for _ in range(400):
        digits = "".join(rng.choice("0123456789") for _ in range(width))
        p = rng.randint(0, width)
        s = digits if rng.random() < 0.3 else digits[:p] + "." + digits[p:]
        strs.append(rng.choice(["", "-", "+"]) + s)
    text = "".join(s + rng.choice([" ", "\n", "\t", "  "]) for s in strs)
    got = plain_decimals(text.encode())
    assert got is not None and got.tobytes() == np.array([float(s) for s in strs]).tobytes()
    for k in range(1, width + 1):
        for bad in (".", "-", "+"):
            token = "7" * width
            token = token[:k] + bad + token[k:] + ("." if bad == "." else "")
            assert plain_decimals(f"1.5 {token} 2\n3".encode()) is None, token


def test_plain_decimals_empty():
    assert plain_decimals(b"").size == 0
    values, counts = plain_decimals(b" \n\n", lines=True)
    assert values.size == 0 and list(counts) == [0, 0, 0]


@pytest.mark.parametrize("order", EULER_ORDERS)
def test_euler_to_matrix_is_the_three_products(order):
    """Within rounding (entry by entry: the sums in another order than matmul's)."""
    special = np.array([0.0, -0.0, 90, -90, 180, -180, 270, 360, 45, 1e-300, -5e-324, 1e-20, 30, 1e10])
    rng = np.random.default_rng(1)
    angles = np.concatenate([np.array(list(itertools.product(special, repeat=3))),
                             rng.uniform(-400, 400, (5004, 3)), np.round(rng.uniform(-200, 200, (5000, 3)), 4)])
    want = (elementary_matrix(order[0], angles[:, 0]) @ elementary_matrix(order[1], angles[:, 1])
            @ elementary_matrix(order[2], angles[:, 2]))
    got = euler_to_matrix(angles.reshape(-1, 4, 3), order).reshape(-1, 3, 3)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-15)


def test_first_and_inverse_is_uniques():
    rng = np.random.default_rng(0)
    for _ in range(500):
        key = rng.integers(0, rng.integers(1, 1000), rng.integers(0, 300))
        first, inverse = _first_and_inverse(key)
        _, want_first, want_inverse = np.unique(key, return_index=True, return_inverse=True)
        assert np.array_equal(first, want_first) and np.array_equal(inverse, want_inverse)


def test_unique_rows_with_absent_columns():
    rng = np.random.default_rng(2)
    vi = rng.integers(0, 50, 400)
    for ti, ni in ((np.full(400, -1), np.full(400, -1)), (rng.integers(-1, 9, 400), np.full(400, -1)),
                   (rng.integers(-1, 9, 400), rng.integers(-1, 3, 400))):
        rows, inverse = unique_rows(vi, ti, ni)
        want, want_inverse = np.unique(np.stack([vi, ti, ni], axis=1), axis=0, return_inverse=True)
        assert np.array_equal(rows, want) and np.array_equal(inverse, want_inverse.reshape(-1))


@pytest.mark.parametrize("v_line", ["v 1 2 3", "v 1 2 3 # a comment", "v 1.5e0 2 3#c"])
def test_obj_read_cuts_comments_after_records_only(tmp_path, v_line):
    from lazyrig.formats.obj_read import read_obj

    path = tmp_path / "m.obj"
    path.write_text(f"# header # with hashes\n{v_line}\nv 0 0 0\nv 0 1 0\n# f 9 9 9\nf 1 2 3\n")
    mesh = read_obj(path)
    assert mesh.vertices.tolist() == [[float(x) for x in v_line.split("#")[0].split()[1:]], [0, 0, 0], [0, 1, 0]]
    assert mesh.faces.tolist() == [[0, 1, 2]]


def test_plain_decimals_in_blocks_read_as_one(monkeypatch):
    """Blocks of BLOCK_BYTES cut at line breaks give the numbers and line counts of one pass."""
    from lazyrig.formats import decimals

    rng = random.Random(9)
    for _ in range(300):
        toks = [_token(rng) for _ in range(rng.randint(0, 60))]
        text = "".join(t + rng.choice([" ", "\n", "\r\n", "\r", " \n "]) for t in toks).encode()
        whole = plain_decimals(text, lines=True)
        with monkeypatch.context() as m:
            m.setattr(decimals, "BLOCK_BYTES", rng.randint(1, 40))
            blocks = plain_decimals(text, lines=True)
        assert (whole is None) == (blocks is None), text
        if whole is not None:
            assert whole[0].tobytes() == blocks[0].tobytes() and list(whole[1]) == list(blocks[1]), text


def test_the_swar_bit_count_is_numpys_for_numpy_before_2():
    """numpy 1.26 (pyproject's floor) has no bitwise_count: the SWAR count gives the same integers,
    and the word parse reads the same values through it."""
    import numpy as np
    from lazyrig.formats import decimals

    rng = np.random.default_rng(12)
    words = rng.integers(0, 2**63, size=5000, dtype=np.uint64) * np.uint64(2) + rng.integers(0, 2, size=5000, dtype=np.uint64)
    words = np.concatenate([words, np.array([0, 1, 2**64 - 1, 2**63, 0xFF, 0xFFFF], dtype=np.uint64)])
    expect = np.array([bin(int(w)).count("1") for w in words])
    assert np.array_equal(decimals._swar_bit_count(words).astype(np.int64), expect)
    text = b"1.5 -0.25 12345678 3.1415926 7 .5 +2. 1.21756e-014\n0.0 42\n"
    fast = decimals.plain_decimals(text, lines=True)
    saved = decimals._bit_count
    try:
        decimals._bit_count = decimals._swar_bit_count
        slow = decimals.plain_decimals(text, lines=True)
    finally:
        decimals._bit_count = saved
    assert np.array_equal(fast[0], slow[0]) and np.array_equal(fast[1], slow[1])
    assert fast[0].tolist() == [float(t) for t in text.split()]


def test_plain_decimals_from_a_start_read_as_the_tail_alone(monkeypatch):
    """`start` reads data[start:] in place: the numbers and line counts of the tail copied out,
    whatever the head before it holds (letters, a stray byte), blocks or not; a bad byte in the
    tail still gives None."""
    from lazyrig.formats import decimals

    rng = random.Random(21)
    heads = [b"", b"MOTION\nFrames: 3\nFrame Time: 0.04\n", b"x\xff{}\n", b"12 13\n"]
    for _ in range(200):
        toks = [_token(rng) for _ in range(rng.randint(0, 40))]
        tail = "".join(t + rng.choice([" ", "\n", "\r\n", "\r"]) for t in toks).encode()
        if rng.random() < 0.1:
            tail += b"q1\n"
        head = rng.choice(heads)
        with monkeypatch.context() as m:
            m.setattr(decimals, "BLOCK_BYTES", rng.choice([1, 7, 40, 1 << 17]))
            alone = plain_decimals(tail, lines=True)
            inside = plain_decimals(head + tail, lines=True, start=len(head))
        assert (alone is None) == (inside is None), (head, tail)
        if alone is not None:
            assert alone[0].tobytes() == inside[0].tobytes() and list(alone[1]) == list(inside[1])


def test_a_bvh_read_from_its_ascii_bytes_is_the_text_reading():
    """parse_bvh with the ASCII bytes it was decoded from (the frames read in place) gives the
    text reading's arrays and warnings; a non-ASCII file keeps the text path."""
    import numpy as np
    from lazyrig.formats.bvh import parse_bvh, parse_bvh_data

    head = ("HIERARCHY\nROOT Hips\n{\n\tOFFSET 0 0 0\n\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n"
            "\tJOINT Leg\n\t{\n\t\tOFFSET 0 -1 0\n\t\tCHANNELS 3 Zrotation Xrotation Yrotation\n"
            "\t\tEnd Site\n\t\t{\n\t\t\tOFFSET 0 -1 0\n\t\t}\n\t}\n}\nMOTION\nFrames: 3\nFrame Time: 0.04\n")
    frames = "0 1 2 10 20 30 5 6 7\n0.5 1.5 2.5 -10 -20.25 30 5 6 7\r\n\n1 1 1 0 0 0 0 0 1e-3\n"
    for text in (head + frames, head.replace("Frame Time: 0.04\n", "Frame Time: 0.04\r\n") + frames):
        data = text.encode("ascii")
        said_a, said_b = [], []
        a, b = parse_bvh(text, "x.bvh", said_a), parse_bvh_data(data, "x.bvh", said_b)
        for x, y in ((a.rotations, b.rotations), (a.root_translation, b.root_translation)):
            assert x.tobytes() == y.tobytes()
        assert said_a == said_b and np.isclose(a.root_translation[1, 0], 0.5)
    latin = (head.replace("Leg", "L\xe9g") + frames).encode("latin-1")
    assert parse_bvh_data(latin, "x.bvh").skeleton.names[1] == "L\xe9g"


def test_the_ascii_frame_time_line_is_the_text_patterns():
    """The bytes pattern finds the 'Frame Time:' line where the text pattern does on ASCII text
    (str's whitespace but CR and LF: tab, VT, FF, space and 0x1c-0x1f), and the bytes reading
    gives the text reading's motion on each."""
    from lazyrig.errors import InputError
    from lazyrig.formats import bvh

    lines = ["Frame Time: 0.04", "FRAME\tTIME : 0.04", "frame\x1ctime:0.04", " \x0bFrame\x1f Time\x0c:0.04",
             "Frame\rTime: 0.04", "Frame\nTime: 0.04", "xFrame Time: 0.04", "Frame\x85Time: 0.04", "Frames: 2"]
    for line in lines:
        text = "MOTION\nFrames: 1\n" + line + "\n0 0 0\n"
        a = bvh._FRAME_TIME_LINE.search(text)
        if not text.isascii():
            continue
        b = bvh._FRAME_TIME_ASCII.search(text.encode("ascii"))
        assert (a is None) == (b is None) and (a is None or a.span() == b.span()), repr(line)
    head = ("HIERARCHY\nROOT Hips\n{\n\tOFFSET 0 0 0\n\tCHANNELS 3 Xposition Yposition Zposition\n"
            "\tEnd Site\n\t{\n\t\tOFFSET 0 1 0\n\t}\n}\nMOTION\nFrames: 2\n")
    for line in lines[:2]:
        text = head + line + "\n1 2 3\n4 5 6\n"
        a, b = bvh.parse_bvh(text, "x.bvh"), bvh.parse_bvh_data(text.encode("ascii"), "x.bvh")
        assert a.frame_time == b.frame_time == 0.04 and a.root_translation.tobytes() == b.root_translation.tobytes()
    for line in lines[2:4]:  # str.splitlines breaks the line at a separator: both readings refuse it alike
        text = head + line + "\n1 2 3\n4 5 6\n"
        with pytest.raises(InputError) as a:
            bvh.parse_bvh(text, "x.bvh")
        with pytest.raises(InputError) as b:
            bvh.parse_bvh_data(text.encode("ascii"), "x.bvh")
        assert str(a.value) == str(b.value)
