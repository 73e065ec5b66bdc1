"""The Gaussian ATTACH's squared distances and whole-table minima give the bits of the plain forms."""
import numpy as np
import pytest

from lazyrig.skin.gaussian import BoneSet, bone_distances
from lazyrig.skin.weights import first_smallest


@pytest.mark.parametrize("k", [1, 3, 12, 300])
def test_first_smallest_is_argmin_down_the_columns(k):
    """The first row of each column's least and that least, as argmin(axis=0) and min(axis=0) give
    them: many ties (the first wins), inf entries, and more rows than a uint8 rank holds."""
    rng = np.random.default_rng(k)
    value = np.round(rng.random((k, 4000)) * 4) / 4
    value[rng.random(value.shape) < 0.2] = np.inf
    got, least = first_smallest(value)
    np.testing.assert_array_equal(got, value.argmin(axis=0))
    np.testing.assert_array_equal(least, value.min(axis=0))
    assert got.dtype == np.int64


def test_roots_of_least_squares_are_least_distances():
    """The root of each owner's least squared distance (past_end on) is the least of the distances:
    the bits `_gaussian_top` read before it took roots of the minima only."""
    rng = np.random.default_rng(16)
    points = rng.normal(size=(2000, 3))
    a, b = rng.normal(size=(12, 3)), rng.normal(size=(12, 3))
    b[4] = a[4]  # a zero-length bone
    owner = np.array([0, 0, 1, 2, 2, 2, 3, 4, 5, 5, 6, 7])
    ends = np.tile([0.0, 1.0], (12, 1))
    ends[0, 0], ends[11, 1] = -np.inf, np.inf
    past = np.where(rng.random(2000) < 0.5, 2.0, 0.0)
    bones = BoneSet.of(a, b, owner, np.arange(12), ends=ends)
    d = bone_distances(points, a, b, past, ends)
    sq = bone_distances(points, a, b, past, ends, squared=True)
    np.testing.assert_array_equal(np.sqrt(sq), d)
    np.testing.assert_array_equal(np.sqrt(bones.nearest_of_owner(sq)), bones.nearest_of_owner(d))

