"""The fast forms of the Gaussian ATTACH give the bits of the plain forms they replaced: each
plain form is written here as it was (one pass over (P, B) planes, argpartition on every
column, sparse products, k-d trees), and the fast one must equal it exactly, ties included (by the
tie rule since skin-9: equal kept weights lower joint first)."""
from __future__ import annotations

import numpy as np
import pytest
from scipy import sparse
from scipy.spatial import cKDTree

from lazyrig.mesh.vec import norm_rows
from lazyrig.model.prepared import CHAIN_ROLES
from lazyrig.skin.gaussian import BoneSet, body_bones, nearest_working, segment_distance, skin_vertices
from lazyrig.skin.smoothing import smooth_weights, smoothing_step
from lazyrig.skin.thresholds import SKIN_THRESHOLDS
from lazyrig.skin.weights import (MAX_INFLUENCES, as_sparse, final_weights, top_columns,
                                  top_of_entries, top_of_exponents, top_of_rows)

OTHER = CHAIN_ROLES.index("other")


def _plain_final_weights(joints, weights):
    """final_weights with numpy's row sums."""
    w = weights / weights.sum(axis=1, keepdims=True)
    w[w < SKIN_THRESHOLDS.min_weight] = 0.0
    w = w / w.sum(axis=1, keepdims=True)
    out_j = np.where(w > 0, joints, 0).astype(np.uint16)
    out_w = w.astype(np.float32)
    out_w[:, 0] += np.float32(1.0) - out_w.sum(axis=1, dtype=np.float32)
    return out_j, out_w


def _rule_top(w):
    """The tie rule as first written: per row the 4 largest of dense (P, U) weights, equal ones lower
    column first (a sort of every column by weight, then column), except where the fourth kept weight
    equals the fifth: there argpartition's (top_columns) pick and order, as before the rule."""
    if w.shape[1] <= MAX_INFLUENCES:
        return top_columns(w)
    by = np.lexsort((np.broadcast_to(np.arange(w.shape[1]), w.shape), -w), axis=1)
    top = by[:, :MAX_INFLUENCES]
    tw = np.take_along_axis(w, top, axis=1)
    fifth = np.take_along_axis(w, by[:, MAX_INFLUENCES : MAX_INFLUENCES + 1], axis=1)[:, 0]
    edge = (tw[:, -1] == fifth) & (tw[:, -1] / tw.sum(axis=1) >= SKIN_THRESHOLDS.min_weight)
    top[edge], tw[edge] = top_columns(w[edge])
    return top, tw


def _plain_gaussian(points, sigma, joint_positions, parents):
    """Every point against every bone as first written: (P, B) distances, np.minimum.reduceat
    per owner, exp of every column, argpartition (top_columns), final_weights."""
    child, owner, a, b = body_bones(joint_positions, parents)
    order = np.argsort(owner, kind="stable")
    owner, a, b = owner[order], a[order], b[order]
    d = segment_distance(points, a, b)
    starts = np.flatnonzero(np.r_[True, owner[1:] != owner[:-1]])
    dj = np.minimum.reduceat(d, starts, axis=1)
    nearest = dj.argmin(axis=1)
    dmin = np.take_along_axis(dj, nearest[:, None], axis=1)
    length = np.maximum.reduceat(np.linalg.norm(b - a, axis=1), starts)
    cap = np.maximum(SKIN_THRESHOLDS.blend_per_bone * np.maximum(length[None, :], length[nearest][:, None]),
                     SKIN_THRESHOLDS.min_sigma)
    s = np.minimum(sigma[:, None], cap)
    top, tw = _rule_top(np.exp(-0.5 * (dj * dj - dmin * dmin) / (s * s)))
    return _plain_final_weights(owner[starts][top], tw)


def _chain(n_joints, rng):
    """A random tree skeleton: joint i hangs from a random earlier joint, 0.1-0.3 away."""
    parents = np.r_[-1, [rng.integers(0, i) for i in range(1, n_joints)]]
    pos = np.zeros((n_joints, 3))
    for i in range(1, n_joints):
        pos[i] = pos[parents[i]] + rng.normal(size=3) * 0.1 + (0, 0.15, 0)
    pos[:, 1] += 0.5
    return pos, parents


def test_gaussian_weights_are_the_plain_ones_ties_included():
    rng = np.random.default_rng(9)
    pos, parents = _chain(30, rng)
    pts = rng.normal(size=(6000, 3)) * 0.3 + pos.mean(axis=0)
    pts[:30] = pos  # on the joints: nearest bones tie exactly (w = 1 twice)
    pts[30:60] = pos + (0.01, 0.0, 0.0)
    sigma = rng.uniform(0.005, 0.08, len(pts))
    labels = np.full(len(pts), OTHER)
    got = skin_vertices(pts, labels, sigma, pos, parents, np.zeros(len(parents), dtype=np.int64), refit=False)
    want = _plain_gaussian(pts, sigma, pos, parents)
    np.testing.assert_array_equal(got[0], want[0])
    np.testing.assert_array_equal(got[1], want[1])


@pytest.mark.parametrize("u", [1, 3, 4, 5, 6, 38])
def test_top_of_exponents_is_the_tie_rules_top_of_exp(u):
    rng = np.random.default_rng(u)
    q = -rng.exponential(20.0, size=(4000, u))
    q[::3, 0] = 0.0
    q[::5, -1] = 0.0  # two weights of 1
    q[::7, : min(u, 3)] = -1.5  # equal weights in the middle
    q[::11] = np.round(q[::11])  # many equal exponents
    q[::13, 1:] = -800.0  # exp underflows to 0: equal zeros
    top, tw = top_of_exponents(q)
    want_top, want_tw = _rule_top(np.exp(q))
    if u > 1:
        assert np.any((want_tw[:, :-1] == want_tw[:, 1:]) & (want_tw[:, 1:] > 0.01)), "kept weights must tie somewhere"
    got = final_weights(top, tw)
    want = final_weights(want_top, want_tw)
    np.testing.assert_array_equal(got[0], want[0])
    np.testing.assert_array_equal(got[1], want[1])


@pytest.mark.parametrize("u", [5, 6, 38])
def test_top_of_exponents_given_the_nearest_column(u):
    """`first`: any column of a row's 0 (the nearest joint; another 0 is a tie) gives the bits
    of the argmax pass it skips."""
    rng = np.random.default_rng(u)
    q = -rng.exponential(20.0, size=(4000, u))
    first = rng.integers(0, u, size=len(q))
    q[np.arange(len(q)), first] = -0.0
    q[::5, 0] = 0.0  # another joint as near: the first is not the argmax's
    q[::7, : min(u, 3)] = np.where(q[::7, : min(u, 3)] == 0, 0.0, -1.5)  # equal weights in the middle
    q[::13, 1:] = np.where(q[::13, 1:] == 0, 0.0, -800.0)
    got = final_weights(*top_of_exponents(q, first=first))
    want = final_weights(*_rule_top(np.exp(q)))
    np.testing.assert_array_equal(got[0], want[0])
    np.testing.assert_array_equal(got[1], want[1])


@pytest.mark.parametrize("u", [5, 6, 38])
def test_the_tie_rule_orders_equal_weights_by_joint_in_any_column_set(u):
    """Equal kept weights come lower column first (given a first column too), a fourth equal to a fifth
    is argpartition's; and a set of columns holding every row's kept ones gives the same joints and bits."""
    rng = np.random.default_rng(u + 40)
    q = -rng.exponential(3.0, size=(3000, u))
    first = rng.integers(0, u, size=len(q))
    q[np.arange(len(q)), first] = 0.0
    q[::3, u - 2 :] = np.where(q[::3, u - 2 :] == 0, 0.0, -0.5)  # a pair equal, high columns
    q[::4, 0] = 0.0  # another weight 1 at column 0: before the first pick
    top, tw = top_of_exponents(q, first=first)
    j, w = final_weights(top, tw)
    same = (w[:, :-1] == w[:, 1:]) & (w[:, 1:] > 0)
    assert same.sum() > 500 and np.all(j[:, :-1][same] < j[:, 1:][same]), "equal weights lower joint first"
    assert np.array_equal(j[::4, 0], np.zeros(len(j[::4]))), "a weight 1 at column 0 before the given first"
    kept = np.zeros(q.shape, dtype=bool)
    kept[np.arange(len(q))[:, None], top] = True
    cols = np.flatnonzero(kept.any(axis=0) | (np.arange(u) < MAX_INFLUENCES + 1))  # the columns any row keeps (a pruned block's owners)
    sub, sub_w = top_of_exponents(q[:, cols], first=np.searchsorted(cols, first))
    got = final_weights(cols[sub], sub_w)
    np.testing.assert_array_equal(got[0], j)
    np.testing.assert_array_equal(got[1], w)


@pytest.mark.parametrize("u", [3, 5, 6, 38])
def test_top_of_exponents_consuming_its_input_gives_the_same(u):
    """`consume`: the exponents spent in place (no copy), the tie rows' picks put back first: the
    same tops as on a copy, ties (done the plain way) and a row with fewer finite exponents than
    picks (a spent column picked again) included."""
    rng = np.random.default_rng(u)
    q = -rng.exponential(20.0, size=(3000, u))
    first = rng.integers(0, u, size=len(q))
    q[np.arange(len(q)), first] = 0.0
    q[::7, : min(u, 3)] = np.where(q[::7, : min(u, 3)] == 0, 0.0, -1.5)  # equal weights kept: ties
    q[::17, 2:] = -np.inf  # fewer finite exponents than picks
    q[::17, :2] = np.where(q[::17, :2] == 0, 0.0, -0.5)
    want = top_of_exponents(q, first=first)
    spent = q.copy()
    got = top_of_exponents(spent, first=first, consume=True)
    np.testing.assert_array_equal(got[0], want[0])
    np.testing.assert_array_equal(got[1], want[1])
    if u > 5:
        assert not np.array_equal(spent, q), "consume spends the input"


@pytest.mark.parametrize("n", [1, 7, 5000])
def test_row_sums_and_norms_are_numpys(n):
    rng = np.random.default_rng(n)
    x = rng.normal(size=(n, 3)) * 10.0 ** rng.integers(-6, 3, size=(n, 3))
    np.testing.assert_array_equal(norm_rows(x), np.linalg.norm(x, axis=1))
    w = rng.random((n, 4)) * 10.0 ** rng.integers(-9, 1, size=(n, 4))
    w = -np.sort(-w, axis=1)
    j = rng.integers(0, 40, size=(n, 4))
    for got, want in zip(final_weights(j, w), _plain_final_weights(j, w)):
        np.testing.assert_array_equal(got, want)


@pytest.mark.parametrize("n", [1, 9, 20000])
def test_pair_lengths_are_the_gathered_norms(n):
    """vertex_labels' and trunk_other's lengths an axis at a time: the bits of the (E, 3) gathers' norms."""
    from lazyrig.skin.limits import _pair_lengths

    rng = np.random.default_rng(n)
    x = rng.normal(size=(300, 3)) * 10.0 ** rng.integers(-4, 2, size=(300, 3))
    y = rng.normal(size=(40, 3))
    i, j = rng.integers(0, 300, size=n), rng.integers(0, 40, size=n)
    np.testing.assert_array_equal(_pair_lengths(x, i, y, j), np.linalg.norm(x[i] - y[j], axis=1))
    np.testing.assert_array_equal(_pair_lengths(x, i, x, i[::-1]), np.linalg.norm(x[i] - x[i[::-1]], axis=1))


def test_bone_tree_samples_are_each_bones_linspace():
    """The k-d tree's points along the bones: np.linspace per bone as first written, bit for bit."""
    from lazyrig.skin.bone_samples import bone_samples

    rng = np.random.default_rng(5)
    a = rng.normal(size=(40, 3)) * 0.3
    b = a + rng.normal(size=(40, 3)) * 10.0 ** rng.integers(-4, 0, size=(40, 1))
    length = np.linalg.norm(b - a, axis=1)
    n = np.maximum(2, np.ceil(length / SKIN_THRESHOLDS.bone_sampling).astype(np.int64) + 1)
    t = np.concatenate([np.linspace(0.0, 1.0, k) for k in n])
    idx = np.repeat(np.arange(len(a)), n)
    want = a[idx] + t[:, None] * (b - a)[idx]
    np.testing.assert_array_equal(bone_samples(a, b).data, want)


def test_bone_samples_brute_force_is_the_k_d_trees_distance():
    """BoneSamples' numpy search (a new skeleton on a cached mesh, no scipy.spatial loaded) gives
    cKDTree.query's distances bit for bit: random scales, samples on a grid (exact ties), query
    points on samples and a hair off them, more points than one block."""
    from scipy.spatial import cKDTree

    from lazyrig.skin.bone_samples import BoneSamples

    rng = np.random.default_rng(11)
    for trial in range(40):
        s = rng.normal(size=(int(rng.integers(2, 700)), 3)) * 10.0 ** rng.integers(-3, 1)
        if trial % 3 == 0:
            s = np.round(s, 2)
        near = s[:50] + 1e-9 * rng.normal(size=s[:50].shape)
        p = np.concatenate([rng.normal(size=(300 if trial else 3000, 3)) * s.std(), near, s[:20]])
        got = BoneSamples(s).brute_force_distance(p)
        assert got.tobytes() == cKDTree(s).query(p)[0].tobytes()


def test_nearest_of_owner_is_reduceat():
    rng = np.random.default_rng(3)
    owner = np.sort(rng.integers(0, 9, size=25))
    a, b = rng.normal(size=(25, 3)), rng.normal(size=(25, 3))
    bones = BoneSet.of(a, b, owner, np.arange(25))
    d = rng.random((25, 300))
    np.testing.assert_array_equal(bones.nearest_of_owner(d), np.minimum.reduceat(d, bones.starts, axis=0))


def test_top_of_entries_is_top_of_rows():
    rng = np.random.default_rng(4)
    n, j = 3000, 20
    m = sparse.random(n, j, density=0.25, random_state=5, format="csr")
    m.data = np.round(m.data * 8) / 8 + 0.125  # many ties, all positive
    m = (m + sparse.csr_matrix((np.full(n, 0.25), (np.arange(n), np.zeros(n, dtype=np.int64))), shape=(n, j))).tocsr()
    m.sort_indices()
    keep = rng.random((n, j)) < 0.8
    keep[:, 0] = True  # every row keeps something (as a vertex keeps its own joints)
    c = m.tocoo()
    ok = keep[c.row, c.col]
    want = top_of_rows(c.row[ok], c.col[ok], c.data[ok], n)
    row = np.repeat(np.arange(n), np.diff(m.indptr))
    got = top_of_entries(row, m.indices.astype(np.int64), np.where(keep[row, m.indices], m.data, -np.inf), n)
    np.testing.assert_array_equal(got[0], want[0])
    np.testing.assert_array_equal(got[1], want[1])


def _csr(step):
    """The operator as a scipy csr matrix (its arrays as they are)."""
    return sparse.csr_matrix((step.data, step.indices, step.indptr), shape=step.shape)


def _plain_smooth(joints, weights, step, n_joints, allowed):
    """smooth_weights as first written: eliminate_zeros, own keys searched, top_of_rows."""
    w = as_sparse(joints, weights, n_joints)
    w.eliminate_zeros()
    own_keys = np.sort(w.tocoo().row.astype(np.int64) * n_joints + w.tocoo().col)
    for _ in range(SKIN_THRESHOLDS.smoothing_iterations):
        w = (_csr(step) @ w).tocsr()
    w = w.tocoo()
    keys = w.row.astype(np.int64) * n_joints + w.col
    pos = np.minimum(np.searchsorted(own_keys, keys), len(own_keys) - 1)
    ok = allowed[w.row, w.col] | (own_keys[pos] == keys)
    return top_of_rows(w.row[ok], w.col[ok], w.data[ok], len(joints))


def _grid(n):
    """A triangulated n x n grid, its faces and points."""
    i = np.arange(n * n).reshape(n, n)
    quads = np.stack([i[:-1, :-1].ravel(), i[:-1, 1:].ravel(), i[1:, 1:].ravel(), i[1:, :-1].ravel()], axis=1)
    faces = np.concatenate([quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]])
    ys, xs = np.divmod(np.arange(n * n), n)
    return faces, np.stack([xs, ys, np.zeros_like(xs)], axis=1) * 0.01


def test_smoothing_is_the_plain_one():
    rng = np.random.default_rng(6)
    faces, pts = _grid(40)
    n, n_joints = len(pts), 12
    joints = rng.integers(0, n_joints, size=(n, MAX_INFLUENCES))
    raw = -np.sort(-rng.random((n, MAX_INFLUENCES)), axis=1)
    joints, weights = final_weights(joints, raw)
    joints[::9, 1] = joints[::9, 0]  # a joint named twice (the as_sparse path)
    allowed = rng.random((n, n_joints)) < 0.6
    step = smoothing_step(faces, n, SKIN_THRESHOLDS.smoothing_keep, pts)
    for j in (joints, final_weights(np.argsort(rng.random((n, n_joints)), axis=1)[:, :4], raw)[0]):
        got = smooth_weights(j, weights, faces, n_joints, allowed, step=step)
        want = _plain_smooth(j, weights, step, n_joints, allowed)
        np.testing.assert_array_equal(got[0], want[0])
        np.testing.assert_array_equal(got[1], want[1])
    table = rng.random((5, n_joints)) < 0.4  # per label, as skin_prepared_gaussian passes it
    labels = rng.integers(0, 5, size=n)
    got = smooth_weights(joints, weights, faces, n_joints, step=step, allowed_by=(table, labels))
    want = _plain_smooth(joints, weights, step, n_joints, table[labels])
    np.testing.assert_array_equal(got[0], want[0])
    np.testing.assert_array_equal(got[1], want[1])
    assert not np.array_equal(got[0], smooth_weights(joints, weights, faces, n_joints, step=step)[0])


@pytest.mark.parametrize("lonely_count", [3, 70000])  # V * V within 32 bits (uint32 keys) and beyond (int64)
@pytest.mark.parametrize("loop", [False, True])
def test_smoothing_operator_is_the_two_products(loop, lonely_count):
    faces, _ = _grid(12)
    n = 12 * 12 + lonely_count  # lonely vertices
    if loop:
        faces = np.concatenate([faces, [[5, 5, 6]], [[140, 140, 140]]])  # faces naming a vertex twice: self-loops
    f = faces.astype(np.int64)
    rows = np.concatenate([f[:, 0], f[:, 1], f[:, 2], f[:, 1], f[:, 2], f[:, 0]])
    cols = np.concatenate([f[:, 1], f[:, 2], f[:, 0], f[:, 0], f[:, 1], f[:, 2]])
    adj = sparse.csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(n, n))
    adj.data[:] = 1.0
    degree = np.asarray(adj.sum(axis=1)).ravel()
    lonely = degree == 0
    want = sparse.diags(np.where(lonely, 0.0, 0.5 / np.maximum(degree, 1))) @ adj + sparse.diags(np.where(lonely, 1.0, 0.5))
    got = smoothing_step(faces, n, 0.5)
    assert got.own_first is not loop
    for k in ("indptr", "indices", "data"):
        np.testing.assert_array_equal(getattr(got, k), getattr(want, k))
    assert got.indices.dtype == np.int64 and got.indptr.dtype == np.int64


def test_nearest_working_is_the_tree_query():
    rng = np.random.default_rng(8)
    work = rng.normal(size=(2000, 3))
    np.testing.assert_array_equal(nearest_working(work.copy(), work), np.arange(len(work)))
    twice = work.copy()
    twice[7] = twice[3]  # two vertices coincide: the tree's pick, not the identity
    np.testing.assert_array_equal(nearest_working(twice.copy(), twice), cKDTree(twice).query(twice)[1])
    pts = rng.normal(size=(500, 3))
    np.testing.assert_array_equal(nearest_working(pts, work), cKDTree(work).query(pts)[1])


def test_unlabelled_vertices_of_a_body_match_the_plain_pass(sample_fit):
    """The 'other' vertices of a real body (every bone allowed) against the plain pass."""
    from lazyrig.memo import remembered
    from lazyrig.skin.gaussian import _mesh_labels

    prepared, fit = sample_fit
    pts, labels, sigma = remembered(prepared, "gaussian_labels", lambda: _mesh_labels(prepared))
    parents = np.asarray(fit.parents, dtype=np.int64)
    got = skin_vertices(pts, labels, sigma, fit.positions, parents, fit.roles)
    every = labels == OTHER
    assert every.sum() > 100
    want = _plain_gaussian(pts[every], sigma[every], fit.positions, parents)
    np.testing.assert_array_equal(got[0][every], want[0])
    np.testing.assert_array_equal(got[1][every], want[1])
