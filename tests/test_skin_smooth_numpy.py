"""The numpy smoothing gives scipy's bits: its operator is laid out as scipy's two products lay
it, and each iteration adds a vertex's terms in the order scipy's csr product adds them; and a
process that smooths weights does not import scipy (its import was the largest piece of a new
motion on a cached mesh)."""
from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from scipy import sparse

from lazyrig.records import replaced
from lazyrig.skin import smoothing_layout
from lazyrig.skin.smoothing import smooth_weights, smoothing_step
from lazyrig.skin.thresholds import SKIN_THRESHOLDS
from lazyrig.skin.weights import MAX_INFLUENCES, as_sparse, final_weights, top_of_rows


def _grid(n: int):
    """A triangulated n x n grid, its faces and points (0.01 apart)."""
    i = np.arange(n * n).reshape(n, n)
    quads = np.stack([i[:-1, :-1].ravel(), i[:-1, 1:].ravel(), i[1:, 1:].ravel(), i[1:, :-1].ravel()], axis=1)
    faces = np.concatenate([quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]])
    ys, xs = np.divmod(np.arange(n * n), n)
    return faces, np.stack([xs, ys, np.zeros_like(xs)], axis=1) * 0.01


def _scipy_smooth(joints, weights, step, n_joints, iterations, allowed):
    """The weights through scipy's csr products on the same operator, then the allowed (or a
    vertex's own) entries' top 4 by top_of_rows' sort."""
    a = sparse.csr_matrix((step.data, step.indices, step.indptr), shape=step.shape)
    w = as_sparse(joints, weights, n_joints)
    w.eliminate_zeros()
    own = set(zip(*w.nonzero()))
    for _ in range(iterations):
        w = (a @ w).tocsr()
    c = w.tocoo()
    ok = np.array([allowed is None or allowed[r, k] or (r, k) in own for r, k in zip(c.row, c.col)], dtype=bool)
    return top_of_rows(c.row[ok], c.col[ok], c.data[ok], len(joints))


def _table(rng, n, n_joints):
    """Random top-4 weights, some joints named twice and some vertices with one joint."""
    joints = rng.integers(0, n_joints, size=(n, MAX_INFLUENCES))
    raw = -np.sort(-rng.random((n, MAX_INFLUENCES)), axis=1)
    raw[::5, 1:] = 0.0
    joints, weights = final_weights(joints, raw)
    joints[::11, 1] = joints[::11, 0]
    return joints, weights


@pytest.mark.parametrize("slot_rows", [0.0, 0.5, 2.0])
@pytest.mark.parametrize("n_joints, loop", [(12, False), (12, True), (70, False), (70, True)])
def test_numpy_smoothing_is_scipys_product(n_joints, loop, slot_rows, monkeypatch):
    monkeypatch.setattr(smoothing_layout, "SKIN_THRESHOLDS", replaced(SKIN_THRESHOLDS, smoothing_slot_rows=slot_rows))  # every slot a whole pass, the default, or all in the np.add.at tail
    rng = np.random.default_rng(n_joints + loop)
    faces, pts = _grid(30)
    n = len(pts) + 2  # two lonely vertices
    if loop:
        faces = np.concatenate([faces, [[7, 7, 8], [40, 40, 40]]])  # faces naming a vertex twice: self-loops
    step = smoothing_step(faces, n, 0.5)
    assert step.own_first is not loop
    joints, weights = _table(rng, n, n_joints)
    table = rng.random((5, n_joints)) < 0.5
    labels = rng.integers(0, 5, size=n)
    for iterations in (1, 2, 4):
        for allowed in (None, table[labels]):
            got = smooth_weights(joints, weights, faces, n_joints, allowed, iterations=iterations, step=step)
            want = _scipy_smooth(joints, weights, step, n_joints, iterations, allowed)
            np.testing.assert_array_equal(got[0], want[0])
            np.testing.assert_array_equal(got[1], want[1])
    got = smooth_weights(joints, weights, faces, n_joints, step=step, allowed_by=(table, labels))
    want = smooth_weights(joints, weights, faces, n_joints, table[labels], step=step)
    np.testing.assert_array_equal(got[0], want[0])
    np.testing.assert_array_equal(got[1], want[1])


def test_a_long_edge_row_and_a_lonely_vertex_keep_their_weights():
    faces, pts = _grid(6)
    pts = pts.astype(np.float64)
    pts[35] += [1.0, 1.0, 0.0]  # the corner vertex's edges are all longer than smoothing_reach
    n = len(pts) + 1  # and one vertex in no face
    pts = np.concatenate([pts, [[5.0, 5.0, 0.0]]])
    step = smoothing_step(faces, n, 0.5, pts)
    assert np.diff(step.indptr)[35] == 1 and np.diff(step.indptr)[-1] == 1  # only their own entries
    joints = np.zeros((n, MAX_INFLUENCES), dtype=np.uint16)
    weights = np.zeros((n, MAX_INFLUENCES), dtype=np.float32)
    joints[:, 0], weights[:, 0] = np.arange(n) % 3, 1.0
    got_j, got_w = smooth_weights(joints, weights, faces, 3, step=step)
    for v in (35, n - 1):
        assert got_j[v, 0] == joints[v, 0] and got_w[v, 0] == 1.0


def test_smoothing_imports_no_scipy():
    code = ("import sys, numpy as np\n"
            "from lazyrig.skin.smoothing import smooth_weights, smoothing_step\n"
            "faces = np.array([[0, 1, 2], [1, 3, 2]])\n"
            "j = np.array([[0, 0, 0, 0], [1, 0, 0, 0], [0, 1, 0, 0], [1, 0, 0, 0]], dtype=np.uint16)\n"
            "w = np.array([[1, 0, 0, 0], [1, 0, 0, 0], [0.5, 0.5, 0, 0], [1, 0, 0, 0]], dtype=np.float32)\n"
            "step = smoothing_step(faces, 4, 0.5, np.eye(4, 3) * 0.01)\n"
            "smooth_weights(j, w, faces, 2, step=step, allowed_by=(np.ones((1, 2), bool), np.zeros(4, int)))\n"
            "print(sorted(m for m in sys.modules if m.split('.')[0] == 'scipy'))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"
