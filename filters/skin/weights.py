"""Skin weight tables: at most MAX_INFLUENCES joints per vertex, largest first, summing to 1.

The steps every ATTACH method shares: keep the largest influences of a dense or sparse table,
normalise them, and move between the (V, 4) table and a sparse (V, J) matrix.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lazyrig.skin.thresholds import SKIN_THRESHOLDS

GATHER = "wrap"  # not tuning: np.take's mode where it writes into `out=` and every index is in range by construction (the same values): the default "raise" takes into a temporary first and copies it over (an (E,) copy per gather: top_of_exponents' picks, smoothing's apply: its 24 gathers 35 -> 17 us each, 1.17 -> 0.51 M instructions)

MAX_INFLUENCES = 4  # glTF's JOINTS_0 / WEIGHTS_0: four influences per vertex
EXP_NEAR = 1e-12  # not tuning: exponents this far apart (relative) never round to one exp (numpy's exp errs by a few ulps, 2^-52 ~ 2.2e-16 each)


@dataclass(frozen=True, eq=False)
class SkinWeights:
    """Per-vertex joint indices (V, 4) uint16 and weights (V, 4) float32 summing to 1."""

    joints: np.ndarray
    weights: np.ndarray
    labels: np.ndarray  # (V,) role index of each vertex's contour (CHAIN_ROLES order)
    method: str = "gaussian"  # which ATTACH made them (SKIN_METHODS)

    @property
    def max_influences(self) -> int:
        return int((self.weights > 0).sum(axis=1).max()) if len(self.weights) else 0

    @property
    def unweighted(self) -> int:
        return int((self.weights.sum(axis=1) <= 0).sum())


def final_weights(joints: np.ndarray, weights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per row, weights sorted largest first -> normalised, tiny ones dropped, float32 summing
    to 1 (the largest absorbs rounding); an unused slot is joint 0 with weight 0 (glTF)."""
    w = np.empty(weights.shape)
    _divide_rows(weights, _row_sums(weights), w)
    np.putmask(w, w < SKIN_THRESHOLDS.min_weight, 0.0)  # (np.where's scalar and the masked assignment are slower; the same values)
    _divide_rows(w, _row_sums(w), w)
    out_j = joints.astype(np.uint16)
    out_j *= w > 0  # (an unused slot's joint 0)
    out_w = w.astype(np.float32)
    out_w[:, 0] += np.float32(1.0) - _row_sums(out_w)
    return out_j, out_w


def _divide_rows(w: np.ndarray, by: np.ndarray, out: np.ndarray) -> None:
    """out = w / by[:, None] a column at a time: a (n, 1) divisor over a few columns takes numpy's buffered
    loop (a copy per row); a column's divide is one strided loop, the same values."""
    for k in range(w.shape[1]):
        np.divide(w[:, k], by, out=out[:, k])


def _row_sums(w: np.ndarray) -> np.ndarray:
    """Each row's sum of a few columns, added in column order: the bits of `w.sum(axis=1)` (which
    sums a narrow table a column at a time), without its per-row reduction."""
    if w.shape[1] == 0:
        return np.zeros(len(w), dtype=w.dtype)
    total = w[:, 0].copy()
    for k in range(1, w.shape[1]):
        total += w[:, k]
    return total


def top_of_rows(rows: np.ndarray, cols: np.ndarray, vals: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """The (row, joint, weight) entries of n rows as (n, 4) joints and weights: per row the 4
    largest, ties by joint index, then `final_weights`. Each row's entries are laid in one
    padded row of an (n, most entries of a row) table and sorted there (a few entries a row:
    far cheaper than one sort of all entries by three keys; the same order)."""
    rows, cols = np.asarray(rows, dtype=np.int64), np.asarray(cols, dtype=np.int64)
    if len(rows) and np.any(rows[1:] < rows[:-1]):
        by_row = np.argsort(rows, kind="stable")
        rows, cols, vals = rows[by_row], cols[by_row], vals[by_row]
    counts = np.bincount(rows, minlength=n)
    slot = np.arange(len(rows)) - (np.cumsum(counts) - counts)[rows]
    value = np.full((n, max(int(counts.max(initial=0)), 1)), -np.inf)
    joint = np.zeros(value.shape, dtype=np.int64)
    value[rows, slot], joint[rows, slot] = vals, cols
    order = np.lexsort((joint, -value), axis=1)[:, :MAX_INFLUENCES]  # per row: largest first, ties by joint index
    tv, tj = np.take_along_axis(value, order, axis=1), np.take_along_axis(joint, order, axis=1)
    tw = np.zeros((n, MAX_INFLUENCES))
    top = np.zeros((n, MAX_INFLUENCES), dtype=np.int64)
    real = tv > -np.inf
    tw[:, : tv.shape[1]], top[:, : tv.shape[1]] = np.where(real, tv, 0.0), np.where(real, tj, 0)
    return final_weights(top, tw)


def top_weights(w, allowed: np.ndarray | None, fallback: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per row of the (V, J) sparse weights: only the allowed joints, the 4 largest, normalised
    (`final_weights`); a row left with nothing follows its `fallback` joint alone."""
    w = w.tocoo()
    n = w.shape[0]
    rows, cols, vals = w.row.astype(np.int64), w.col.astype(np.int64), w.data
    ok = vals > 0
    if allowed is not None:
        ok &= allowed[rows, cols]
    rows, cols, vals = rows[ok], cols[ok], vals[ok]
    empty = np.setdiff1d(np.arange(n), rows)
    rows = np.concatenate([rows, empty])
    cols = np.concatenate([cols, np.asarray(fallback, dtype=np.int64)[empty]])
    vals = np.concatenate([vals, np.ones(len(empty))])
    return top_of_rows(rows, cols, vals, n)


def top_columns(w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Columns (P, k) of each row's k = min(4, U) largest entries of dense (P, U) weights,
    largest first (argpartition, then a stable sort), and those entries."""
    k = min(MAX_INFLUENCES, w.shape[1])
    top = np.argpartition(-w, k - 1, axis=1)[:, :k] if w.shape[1] > k else np.tile(np.arange(w.shape[1]), (len(w), 1))
    tw = np.take_along_axis(w, top, axis=1)
    order = np.argsort(-tw, axis=1, kind="stable")
    return np.take_along_axis(top, order, axis=1), np.take_along_axis(tw, order, axis=1)


def top_of_exponents(q: np.ndarray, first: np.ndarray | None = None, consume: bool = False,
                     ties: list | None = None) -> tuple[np.ndarray, np.ndarray]:
    """`top_columns(np.exp(q))` with exp taken on 5 columns a row, not all: each row's
    MAX_INFLUENCES + 1 largest exponents (argmax passes: the first on a tie), their exp. The tie
    rule (skin-9): two equal weights both kept in a row's top 4 (by final_weights) are ordered
    lower column first (columns run in joint order), so any set of columns holding the kept ones
    orders them alike (argpartition's order depends on every column); where the fourth kept weight
    equals the fifth (which joint is fourth is argpartition's pick) the row is done the plain way.
    exp never reorders, so the other rows' columns are top_columns' own, or differ only where
    final_weights drops an equal weight; each value is the same exp of the same exponent: the same
    bits. `first` (P,): a column known to hold each row's largest, 0 (the nearest joint's: every
    other exponent is <= 0), taken without a pass (another 0 is a tie, ordered by the rule).
    `consume`: q is the caller's scratch, spent in place (no copy; a plain row's picks are put back).
    `ties`: given, the plain rows are appended there and left undone (a caller weighs them again).
    (Off the pipeline's path since session 20: `top_of_exponent_columns` is what skin_vertices takes, and
    this row form the reference its tests hold it to, bit for bit.)"""
    n, u = q.shape
    if u <= MAX_INFLUENCES:
        return top_columns(np.exp(q))
    k = MAX_INFLUENCES
    rest = q if consume else q.copy()
    flat, base = rest.reshape(-1), np.arange(n) * u
    cols = np.empty((k, n), dtype=np.int64)
    w = np.empty((k, n))
    for i in range(k):
        cols[i] = first if i == 0 and first is not None else rest.argmax(axis=1)
        at = base + cols[i]
        np.take(flat, at, out=w[i], mode=GATHER)  # the exponent picked, read before it is spent
        flat[at] = -np.inf
    picked, kept, top, tw = _weigh_picks(cols, w)  # (picked: the exponents spent in q, for a plain row)
    edge = _fourth_tied(rest, picked[-1], w[-1], kept[-1])
    cols = cols[:, edge]  # (the picks to put back)
    if len(edge) and ties is not None:
        ties.append(edge)
    elif len(edge):
        if consume:
            for i in reversed(range(k)):  # the first pick last: a spent column picked again read -inf
                q[edge, cols[i]] = picked[i, edge]
        top[edge], tw[edge] = top_columns(np.exp(q[edge]))
    return top, tw


def top_of_exponent_columns(q: np.ndarray, first: np.ndarray | None = None, ties: list | None = None,
                            whole: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """`top_of_exponents(q.T, first, consume=True, ties)` of (U, P) exponents `q` (a point a column; spent in
    place, a plain row's picks put back): no transposed copy; its argmax passes `whole`-table passes down the
    columns (`_first_largest`: a few calls, no per-row loop), else `argmax(axis=0)` (one call: a small table's);
    each the first row on a tie, argmax's pick: the same picks, the same exps, the same bits."""
    u, n = q.shape
    if u <= MAX_INFLUENCES:
        return top_columns(np.exp(q.T))
    k = MAX_INFLUENCES
    flat, base, rank = q.reshape(-1), np.arange(n), _descending_ranks(u) if whole else None
    cols = np.empty((k, n), dtype=np.int64)
    w = np.empty((k, n))
    for i in range(k):
        cols[i] = first if i == 0 and first is not None else _first_largest(q, rank, w[i]) if whole else q.argmax(axis=0)
        at = cols[i] * n
        at += base
        np.take(flat, at, out=w[i], mode=GATHER)  # the entry itself (a maximum of 0 and -0 may be either)
        flat[at] = -np.inf
    picked, kept, top, tw = _weigh_picks(cols, w)  # (picked: the exponents spent in q, for a plain row)
    edge = _fourth_tied_columns(q, picked[-1], w[-1], kept[-1])
    if len(edge) and ties is not None:
        ties.append(edge)
    elif len(edge):
        for i in reversed(range(k)):  # the first pick last: a spent column picked again read -inf
            q[cols[i, edge], edge] = picked[i, edge]
        top[edge], tw[edge] = top_columns(np.exp(np.ascontiguousarray(q[:, edge].T)))
    return top, tw


def _weigh_picks(cols: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The (k, n) picked columns and exponents `w` (exp'd in place) of `top_of_exponents`' passes as
    (the exponents picked, which weights final_weights keeps (k, n), the (n, k) columns and weights
    with the tie rule applied: equal kept weights lower column first)."""
    picked = w.copy()
    np.exp(w, out=w)
    kept = w / _row_sums(w.T) >= SKIN_THRESHOLDS.min_weight  # as final_weights normalises them
    top, tw = np.ascontiguousarray(cols.T), np.ascontiguousarray(w.T)
    inner = _out_of_order(w, kept, cols)
    if len(inner):  # the tie rule: equal weights lower column first
        by = np.lexsort((top[inner], -tw[inner]), axis=-1)
        top[inner], tw[inner] = np.take_along_axis(top[inner], by, axis=1), np.take_along_axis(tw[inner], by, axis=1)
    return picked, kept, top, tw


def _fourth_tied_columns(rest: np.ndarray, fourth: np.ndarray, weight: np.ndarray, kept: np.ndarray) -> np.ndarray:
    """`_fourth_tied(rest.T, ...)` of the (U, P) spent exponents (a point a column): the comparison's limits
    broadcast along the table's rows (one contiguous loop), the rows found the same, in order."""
    lim = np.where(kept, fourth - EXP_NEAR * (1.0 + np.abs(fourth)), np.inf)
    near = (rest >= lim).ravel().nonzero()[0]
    if not len(near):
        return near
    rows = np.bincount(near % rest.shape[1], minlength=rest.shape[1]).nonzero()[0]
    return rows[np.exp(rest[:, rows].max(axis=0)) == weight[rows]]


def _fourth_tied(rest: np.ndarray, fourth: np.ndarray, weight: np.ndarray, kept: np.ndarray) -> np.ndarray:
    """Rows whose kept fourth weight (exp of the exponent `fourth`) equals the exp of one left in `rest`
    (P, U) (its picks spent): which joint is fourth is then argpartition's. Only a row with an exponent
    left within EXP_NEAR (relative) of its fourth can (exp, within a few ulps, moves by ~1e-12 there: thousands of
    ulps), found by one comparison of the whole table, no per-row reduction; those rows' largest left is checked exactly."""
    lim = np.where(kept, fourth - EXP_NEAR * (1.0 + np.abs(fourth)), np.inf)  # (exponents are <= 0: none reaches inf)
    near = (rest >= lim[:, None]).ravel().nonzero()[0]
    if not len(near):
        return near
    rows = np.bincount(near // rest.shape[1], minlength=len(rest)).nonzero()[0]
    return rows[np.exp(rest[rows].max(axis=1)) == weight[rows]]


def _out_of_order(w: np.ndarray, kept: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """Rows (columns of the (k, n) weights, largest first, and their `cols`) where a weight kept by
    final_weights (`kept` (k, n)) equals the next one at a lower column: argmax passes order equal
    exponents lower column first, so only a given first pick or equal exps of unequal exponents can."""
    bad = w[:-1] == w[1:]  # (k - 1, n): every neighbouring pair at once
    bad &= kept[:-1]
    bad &= cols[:-1] > cols[1:]
    return bad.any(axis=0).nonzero()[0]


def top_of_entries(rows: np.ndarray, cols: np.ndarray, vals: np.ndarray, n: int,
                   starts: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """`top_of_rows` of entries each row's together, by column within it (no duplicates; -inf:
    not allowed; no NaN; `starts` (n,): each row's first entry, when rows are not in order): each
    row's 4 largest by passes over a padded (most entries of a row, n) table, slot by slot, the
    first slot of a row's largest on a tie (so the lowest joint): the order top_of_rows' sort
    gives, without sorting every entry by three keys. A pass is a few whole-table operations down
    the slots (`_first_largest`), not an argmax per row (short rows: ~20 ns of overhead each). A
    pick's joint is read from `cols` at its row's start + slot (no padded joint table: fresh memory
    costs page faults, a new skeleton's ATTACH pays them). (Off the pipeline's path since session 20:
    the smoothing takes `smoothing_layout.top_of_rounds`, and this form is the reference its tests hold it to.)"""
    counts = np.bincount(rows, minlength=n)
    width = max(int(counts.max(initial=0)), MAX_INFLUENCES)
    if starts is None:
        starts = np.cumsum(counts) - counts
    at = np.arange(len(rows))
    at -= np.take(starts, rows)
    at *= n
    at += rows  # slot * n + row
    flat = np.full(width * n, -np.inf)
    flat[at] = vals
    del at
    slot = np.empty((MAX_INFLUENCES, n), dtype=np.int64)
    tv = np.empty((MAX_INFLUENCES, n))
    pick_slots(flat.reshape(width, n), slot, tv)
    del flat
    slot += starts
    tv[~(tv > -np.inf)] = 0.0  # final_weights gives a weight 0 joint 0
    return final_weights(np.take(cols, slot.T, mode="clip"), tv.T)  # an empty row's start may be past the entries: clipped


def pick_slots(value: np.ndarray, slot: np.ndarray, tv: np.ndarray) -> None:
    """The 4 picks of each column of the C-contiguous `value` (depth, m), spent in place: their
    rows into `slot` and values into `tv` (4, m), the first row of a column's largest on a tie (a
    column out of entries picks a spent row: -inf, not real)."""
    depth, m = value.shape
    flat = value.reshape(-1)
    rank, base = _descending_ranks(depth), np.arange(m)
    for i in range(MAX_INFLUENCES):
        s = _first_largest(value, rank, tv[i])
        slot[i] = s
        s *= m
        s += base
        flat[s] = -np.inf


def _first_largest(value: np.ndarray, rank: np.ndarray, out: np.ndarray) -> np.ndarray:
    """(n,) int64 each column's first row holding its largest of the (k, n) `value` (no NaN), as
    `value.argmax(axis=0)` picks it, that largest written to `out`: the maximum, then of the rows
    equal to it the highest `rank` (k, k - 1, ..., 1 down the rows: the first), by whole-table
    operations (argmax down a column works column by column)."""
    np.max(value, axis=0, out=out)
    return len(value) - _top_rank(value == out, rank)


def _descending_ranks(k: int) -> np.ndarray:
    """(k, 1) the ranks k, k - 1, ..., 1 down the rows (the first row highest) that `_top_rank` takes,
    uint8 where they fit (its one-byte loop)."""
    return np.arange(k, 0, -1, dtype=np.uint8 if k <= np.iinfo(np.uint8).max else np.int64)[:, None]


def _top_rank(equal: np.ndarray, rank: np.ndarray) -> np.ndarray:
    """(n,) int64 the highest `rank` (k, 1) of each column's True rows of `equal` (k, n): a uint8
    rank multiplies the bools' bytes in place (one uint8 loop, no cast of a bool table)."""
    if rank.dtype == np.uint8:
        np.multiply(equal.view(np.uint8), rank, out=equal.view(np.uint8))
        return equal.view(np.uint8).max(axis=0).astype(np.int64)
    return np.multiply(equal, rank).max(axis=0).astype(np.int64)


def first_smallest(value: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(n,) int64 each column's first row holding its least of the (k, n) `value` (no NaN), as
    `value.argmin(axis=0)` picks it, and that least: by whole-table passes down the rows (the
    minimum, then of the rows equal to it the highest rank k, k - 1, ..., 1: the first), not
    argmin's transposed copy and a call per column."""
    least = value.min(axis=0)
    k = len(value)
    return k - _top_rank(value == least, _descending_ranks(k)), least


def top_dense(x: np.ndarray, columns: np.ndarray, allowed: np.ndarray | None, fallback: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """`top_weights` for dense (V, U) weights of the joints `columns`: allowed only, the 4
    largest (argpartition), normalised; a row left with nothing follows its `fallback` joint."""
    w = np.where(allowed[:, columns], x, 0.0) if allowed is not None else x.copy()
    top, tw = top_columns(w)
    k = top.shape[1]
    joints = np.zeros((len(w), MAX_INFLUENCES), dtype=np.int64)
    weights = np.zeros((len(w), MAX_INFLUENCES))
    joints[:, :k], weights[:, :k] = columns[top], tw
    empty = weights[:, 0] <= 0
    joints[empty, 0], weights[empty, 0] = fallback[empty], 1.0
    return final_weights(joints, weights)


def row_argmax(m) -> np.ndarray:
    """Column of each row's largest entry in a sparse matrix (0 for an empty row), vectorised."""
    c = m.tocoo()
    order = np.lexsort((-c.data, c.row))
    first = np.r_[True, c.row[order][1:] != c.row[order][:-1]] if len(order) else np.zeros(0, dtype=bool)
    out = np.zeros(m.shape[0], dtype=np.int64)
    out[c.row[order][first]] = c.col[order][first]
    return out


def as_sparse(joints: np.ndarray, weights: np.ndarray, n_joints: int):
    """The (V, 4) table as a (V, J) csr matrix of weights (float64)."""
    from scipy import sparse

    n = len(joints)
    return sparse.csr_matrix((weights.astype(np.float64).ravel(), (np.repeat(np.arange(n), joints.shape[1]),
                                                                    joints.astype(np.int64).ravel())), shape=(n, n_joints))
