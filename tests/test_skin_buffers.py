"""`gaussian.skin_vertices` runs with numpy's ufunc buffer at UFUNC_BUFFER elements (`lazyrig.ufunc_buffer`):
the same bits as at numpy's default, on the procedural figure and on a shared body (the caller's size
restored after: `test_rematch_layouts`)."""
from __future__ import annotations

import numpy as np
import pytest

from skin_calls import captured_skin_calls
from lazyrig.skin.gaussian import skin_vertices
from lazyrig.ufunc_buffer import in_small_buffers
from test_skin_prune import _case


def _both(args, kwargs):
    """skin_vertices as it runs (small buffers) and its body at numpy's default buffer (8192)."""
    with np.errstate():
        np.setbufsize(8192)
        plain = skin_vertices.__wrapped__(*args, **kwargs)
        got = skin_vertices(*args, **kwargs)
        assert np.getbufsize() == 8192
    assert skin_vertices.__code__ is in_small_buffers(lambda: None).__code__
    return got, plain


@pytest.mark.parametrize("seed", [0, 1])
def test_small_buffers_give_the_default_buffer_s_bits(seed):
    """The procedural figure (past_end, tie_past_end, the facing flank, pruned labels, refits): bit for bit."""
    pts, labels, sigma, pos, parents, roles, roots, floor, normals = _case(seed)
    got, plain = _both((pts, labels, sigma, pos, parents, roles), dict(floor=floor, roots=roots, normals=normals))
    np.testing.assert_array_equal(got[0], plain[0])
    np.testing.assert_array_equal(got[1], plain[1])


def test_small_buffers_on_a_shared_body():
    """makehuman_base on a fitted CMU skeleton: every skin_vertices call of its skin, bit for bit."""
    calls = captured_skin_calls()
    assert calls
    for a, k in calls:
        got, plain = _both(a, k)
        np.testing.assert_array_equal(got[0], plain[0])
        np.testing.assert_array_equal(got[1], plain[1])
