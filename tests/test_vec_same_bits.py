"""lazyrig.mesh.vec's median, percentile, unique and setdiff give numpy's bits without numpy.ma."""
from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from lazyrig.mesh.vec import FEW_VALUES, dot3, median, percentile, setdiff, unique

SPECIALS = np.array([0.0, 1.0, 2.5, -1.0, np.inf, -np.inf, np.nan, 1.0 / 3.0])


def _same(a, b) -> bool:
    """Equal bits as float64, any NaN equal to any NaN (numpy's NaN comes from the sorted data)."""
    a, b = np.float64(a), np.float64(b)
    return (np.isnan(a) and np.isnan(b)) or a.tobytes() == b.tobytes()


def _cases(seed: int, count: int, mixed_zeros: bool = True):
    """Random 1-D float samples: normals, rounded normals (ties, -0.0), specials (inf, NaN, repeats).
    Without mixed_zeros, none holds both -0.0 and 0.0: numpy's partition may order them otherwise
    than a sort, so a percentile landing on them may differ in sign there only (a median may not:
    numpy's mean, and vec.median, turn -0.0 into 0.0)."""
    rng = np.random.default_rng(seed)
    for k in range(count):
        n = int(rng.integers(1, 40))
        if k % 3 == 0:
            x = rng.choice(SPECIALS, n)
        elif k % 3 == 1:
            x = np.round(rng.normal(size=n) * 3.0) / 3.0
        else:
            x = rng.normal(size=n) * 10.0 ** rng.integers(-3, 4)
        zero = np.signbit(x[x == 0])
        if mixed_zeros or zero.all() or not zero.any():
            yield x


def test_percentile_matches_numpy_bit_for_bit():
    """Linear percentile by numpy's steps, including q = 0 and 100, integer q, ties, inf and NaN."""
    rng = np.random.default_rng(1)
    checked = 0
    for x in _cases(1, 6000, mixed_zeros=False):
        checked += 1
        for q in (0.0, 5.0, 50.0, 95.0, 100.0, float(rng.uniform(0, 100)), int(rng.integers(0, 101))):
            with np.errstate(invalid="ignore"):
                assert _same(percentile(x, q), np.percentile(x, q)), (x, q)
    assert checked > 4500


def test_percentile_past_the_end_is_numpys_lerp():
    """At q = 100 numpy lerps the last value with itself: inf gives NaN there, as in numpy."""
    with np.errstate(invalid="ignore"):
        assert np.isnan(percentile([1.0, np.inf], 100.0)) and np.isnan(np.percentile([1.0, np.inf], 100.0))
    assert percentile([3.0, 1.0, 2.0], 100.0) == 3.0


def test_median_matches_numpy_bit_for_bit():
    """Median of a 1-D sample (NaN gives NaN, -0.0 gives 0.0, empty gives NaN) and per column of rows."""
    rng = np.random.default_rng(2)
    for x in _cases(2, 6000):
        with np.errstate(invalid="ignore"):
            assert _same(median(x), np.median(x)), x
    for n in range(1, 30):
        rows = rng.normal(size=(n, 3))
        assert median(rows, axis=0).tobytes() == np.median(rows, axis=0).tobytes()
        rows[:, 0] = -0.0
        assert median(rows, axis=0).tobytes() == np.median(rows, axis=0).tobytes()
    assert _same(median([-0.0, 1.0, -1.0]), 0.0) and _same(median([-0.0, -0.0]), 0.0)
    for _ in range(3000):  # signed zeros in any order: the sort and numpy's partition agree after all
        x = rng.choice([0.0, -0.0, 1.0, -1.0], int(rng.integers(1, 30)))
        assert _same(median(x), np.median(x)), x
    assert np.isnan(median([])) and np.isnan(median(np.zeros((0, 3)), axis=0)).all()


def test_median_both_sides_of_few_values():
    """The Python-float median (up to vec.FEW_VALUES values or rows) and the sorted-array one
    beyond it both give numpy's bits: ties, signed zeros, inf, NaN (any NaN, as _same), and
    columns of rows."""
    rng = np.random.default_rng(7)
    for n in list(range(FEW_VALUES - 3, FEW_VALUES + 4)) + [1, 2, 3, 150]:
        for _ in range(40):
            x = rng.choice(SPECIALS, n) if rng.random() < 0.3 else np.round(rng.normal(size=n) * 2.0) / 2.0
            with np.errstate(invalid="ignore"):
                assert _same(median(x), np.median(x)), x
                assert _same(median(list(x)), np.median(x)), x
                rows = np.c_[x, -x, np.abs(x)]
                assert all(_same(a, b) for a, b in zip(median(rows, axis=0), np.median(rows, axis=0))), x


def test_unique_matches_numpy_bit_for_bit():
    """Sorted uniques of floats (signed zeros, NaNs kept once, inf) and of integers, dtype kept."""
    rng = np.random.default_rng(3)
    zeros = np.array([0.0, -0.0, 1.0, np.nan, -1.0])
    for x in _cases(3, 3000):
        assert unique(x).tobytes() == np.unique(x).tobytes(), x
    for _ in range(3000):
        z = rng.choice(zeros, int(rng.integers(0, 30)))
        u = unique(z)
        assert u.dtype == np.float64 and u.tobytes() == np.unique(z).tobytes(), z
        for dtype in (np.int64, np.int32):
            i = rng.integers(-50, 50, int(rng.integers(0, 60))).astype(dtype)
            assert unique(i).dtype == dtype and unique(i).tobytes() == np.unique(i).tobytes()
    assert unique(np.arange(6).reshape(2, 3)[::-1]).tolist() == [0, 1, 2, 3, 4, 5]  # flattened, as numpy


def test_setdiff_matches_numpy():
    """np.setdiff1d of joint indices (repeats, empty sides) and of floats."""
    rng = np.random.default_rng(4)
    for _ in range(2000):
        a = rng.integers(0, 40, int(rng.integers(0, 30)))
        b = rng.integers(0, 40, int(rng.integers(0, 30)))
        got, want = setdiff(a, b), np.setdiff1d(a, b)
        assert got.dtype == want.dtype and got.tobytes() == want.tobytes(), (a, b)
        f = rng.choice(SPECIALS[:-1], int(rng.integers(0, 20)))
        assert setdiff(f, f[:3]).tobytes() == np.setdiff1d(f, f[:3]).tobytes()


@pytest.mark.parametrize("call", ["median(x)", "median(np.c_[x, x], axis=0)", "percentile(x, 5.0)",
                                  "unique(x)", "unique(x.astype(np.int64))", "setdiff(x.astype(np.int64), [1, 2])",
                                  "setdiff(x, x[:3])"])
def test_helpers_do_not_import_numpy_ma(call):
    """The point of the helpers: numpy's own versions import numpy.ma (~15 ms of a cached command)."""
    code = ("import sys, numpy as np\nfrom lazyrig.mesh.vec import median, percentile, setdiff, unique\n"
            f"x = np.linspace(0.0, 9.0, 10)\n{call}\nprint('numpy.ma' in sys.modules)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "False"


def test_dot3_has_the_einsum_s_and_the_row_sum_s_bits():
    """dot3 of the components: np.einsum's order over a last axis of three by default, (x * y).sum(-1)'s
    with in_order (the bits the skin's bounds, the floor's heights and the k-lines rely on)."""
    rng = np.random.default_rng(31)
    for shape in ((1, 3), (257, 3), (40, 17, 3)):
        x, y = rng.standard_normal(shape) * 10.0 ** rng.integers(-3, 3, size=shape), rng.standard_normal(shape)
        cx, cy = np.moveaxis(x, -1, 0), np.moveaxis(y, -1, 0)
        assert dot3(cx, cy).tobytes() == np.einsum("...k,...k->...", x, y).tobytes()
        assert dot3(cx, cy, in_order=True).tobytes() == (x * y).sum(axis=-1).tobytes()
        out = np.empty(shape[:-1])
        assert dot3(cx, cy, in_order=True, out=out) is out and out.tobytes() == (x * y).sum(axis=-1).tobytes()
