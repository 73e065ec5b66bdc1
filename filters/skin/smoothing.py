"""Weights averaged over the surface: neighbouring vertices that picked different bones (a
contour boundary, a Gaussian tie) would otherwise fold the surface into creases when posed.

Plain numpy (no scipy.sparse: its import was the largest piece of a new motion on a cached
mesh). The operator is laid out as scipy's `diags(share) @ adj + diags(keep)` lays it, and each
iteration adds a vertex's terms in that order, as scipy's csr product adds them: the same bits.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from lazyrig.mesh.edges import EdgeKeys, face_edges
from lazyrig.mesh.vec import edge_squares, unique
from lazyrig.skin.thresholds import SKIN_THRESHOLDS
from lazyrig.skin.weights import GATHER, top_of_entries

TAIL_ENTRIES = 4096  # not tuning: slots with fewer entries than this are added by one np.add.at (per-slot call overhead)
WORD_BITS = 64  # not tuning: bits of the uint64 words the supports are packed in
NARROW_ENTRIES = int(np.iinfo(np.uint16).max)  # not tuning: a layout of at most this many entries keeps its (V*J) position table in uint16 (a new skeleton faults its pages in afresh: half of int32's)


@dataclass(frozen=True, eq=False)
class SmoothingStep:
    """(V, V) averaging operator as csr arrays: each row's own entry first (in column order
    where a face names the vertex twice), then its neighbours in column order. Skeleton-free:
    made once per mesh."""

    indptr: np.ndarray  # (V + 1,) int64
    indices: np.ndarray  # (nnz,) int64
    data: np.ndarray  # (nnz,) float64
    by_size: np.ndarray  # (V,) the rows by entries, most first (stable): a layout's slot t is a prefix
    own_first: bool  # every row's own entry first (no self-loop): slot 0 is the vertex itself

    @property
    def shape(self) -> tuple[int, int]:
        n = len(self.indptr) - 1
        return n, n

    @functools.cached_property
    def ring(self) -> "Ring":
        """The operator laid out by slots once per mesh (`Ring`): the entries' by_size positions
        gathered in csr order first (int32 where they fit: half a mesh's bytes kept, fewer cache misses)."""
        size = np.diff(self.indptr)
        narrow = np.int32 if len(size) <= np.iinfo(np.int32).max else np.int64
        at = np.empty(len(size), dtype=narrow)
        at[self.by_size] = np.arange(len(size), dtype=narrow)  # each vertex's by_size position
        ptr, ordered = self.indptr[:-1][self.by_size], size[self.by_size]
        start = 1 if self.own_first else 0
        over = np.searchsorted(-ordered, -np.arange(start, int(size.max(initial=0))), side="left")  # rows with more than t entries
        near = np.take(at, self.indices)  # each entry's column's by_size position
        slots = [np.take(near, ptr[:m] + t) for t, m in enumerate(over, start=start)]
        factors = [None if self.own_first else np.take(self.data, ptr[:m] + t) for t, m in enumerate(over, start=start)]
        return Ring(at, slots, factors, np.take(self.data, ptr), np.take(self.data, ptr + 1, mode="clip"))


@dataclass(frozen=True, eq=False)
class Ring:
    """A SmoothingStep by slots, rows in by_size order: per slot t (own_first: from 1, slot 0 the
    row itself), the by_size positions of the t-th entry of the rows with more than t entries,
    and (not own_first) its factors: a pass over the neighbours is a few whole-array gathers
    (`_reach`, `_Slots.of`), the operator's rows gathered once per mesh, not per skin."""

    position: np.ndarray  # (V,) each vertex's by_size position
    slots: list  # per slot: (V_t,) the by_size positions its rows read
    factors: list  # per slot: None (own_first: `share`) or (V_t,) its factors
    own: np.ndarray  # (V,) each by_size row's first factor (own_first: its own share)
    share: np.ndarray  # (V,) each by_size row's second factor (own_first: its neighbours' share)


def smoothing_step(faces: np.ndarray, n: int, keep: float, points: np.ndarray | None = None,
                   edges: EdgeKeys | None = None) -> SmoothingStep:
    """`keep` of a vertex's own value plus the rest shared equally among its edge neighbours (a
    vertex in no face keeps all of its own). Given the points (body heights), an edge longer
    than smoothing_reach joins nothing: a coarse mesh's long edge (a box figure's shin, knee to
    ankle in one edge) is not a neighbourhood to average over, and a vertex with no shorter edge
    keeps its own weights. `edges`: `edge_keys(faces, n)` where made already (a symmetric one
    is the adjacency's entries, by row then column: both directions of every edge, once each)."""
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    short = edge_squares(points, f, np.float32) <= SKIN_THRESHOLDS.smoothing_reach ** 2 if points is not None and len(f) else None
    if edges is not None and edges.symmetric and (short is None or short.all()):
        return _with_own_share(edges.rows.astype(np.int64), edges.cols.astype(np.int64), n, keep)
    rows, cols = face_edges(f, n)
    rows, cols = np.concatenate([rows, cols]), np.concatenate([cols, rows])  # both directions of each face edge
    if short is not None and not short.all():
        short = np.tile(short.T.ravel(), 2)  # each edge once
        rows, cols = rows[short], cols[short]
    key = unique(rows * rows.dtype.type(n) + cols)  # the adjacency's entries once each, by row then column
    r, c = np.divmod(key, rows.dtype.type(n))
    return _with_own_share(r.astype(np.int64), c.astype(np.int64), n, keep)


def _with_own_share(r: np.ndarray, c: np.ndarray, n: int, keep: float) -> SmoothingStep:
    """diags(share) @ adj + diags(keep) of the 0/1 adjacency entries (r, c) (by row, then
    column), as scipy lays it: a row's own entry first, keep (1 for a lonely vertex), then its
    neighbours' share; a row with a self-loop (a face naming a vertex twice) keeps its column
    order, its own entry share + keep."""
    counts = np.bincount(r, minlength=n)
    loop = np.flatnonzero(r == c)
    own_first = np.ones(n, dtype=np.int64)
    own_first[r[loop]] = 0
    lonely = counts == 0
    share = np.where(lonely, 0.0, (1.0 - keep) / np.maximum(counts, 1).astype(np.float64))
    indptr = np.concatenate([[0], np.cumsum(counts + own_first)])
    indices = np.empty(indptr[-1], dtype=np.int64)
    data = np.empty(indptr[-1])
    if len(loop):
        first = indptr[:-1][own_first == 1]
        indices[first], data[first] = np.flatnonzero(own_first), np.where(lonely, 1.0, keep)[own_first == 1]
        at = np.arange(len(r)) + np.cumsum(own_first)[r]  # entry e of row r moves past the own entries up to r's
    else:  # every row's own entry first: row r's entries move past r + 1 own entries (no cumsum gathered)
        indices[indptr[:-1]], data[indptr[:-1]] = np.arange(n), np.where(lonely, 1.0, keep)
        at = np.arange(1, len(r) + 1) + r
    indices[at], data[at] = c, share[r]
    data[at[loop]] += keep
    size = counts + own_first
    most = int(size.max(initial=0))
    by_size = np.argsort((most - size).astype(np.uint16) if most <= np.iinfo(np.uint16).max else -size, kind="stable")  # 16 bits: a radix sort, the same order
    return SmoothingStep(indptr, indices, data, by_size, bool(own_first.all()))


def smooth_weights(joints: np.ndarray, weights: np.ndarray, faces: np.ndarray, n_joints: int,
                   allowed: np.ndarray | None = None, iterations: int = SKIN_THRESHOLDS.smoothing_iterations,
                   keep: float = SKIN_THRESHOLDS.smoothing_keep, step: SmoothingStep | None = None,
                   allowed_by: tuple[np.ndarray, np.ndarray] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Average each vertex's weights with its surface neighbours' a few times, then keep the 4
    largest again: neighbouring vertices that picked different bones (a contour boundary, a
    Gaussian tie) would otherwise fold the surface into creases and spikes when posed.
    `allowed` (V, J) bool limits what a vertex may pick up from its neighbours (a left-leg
    vertex never takes the right leg's joints across the crotch); its own joints stay allowed.
    `step`: `smoothing_step(faces, len(joints), keep)` when the caller already has it.
    `allowed_by`: (table (R, J), labels (V,)), `allowed` as table[labels] without making it."""
    n = len(joints)
    if iterations <= 0 or n == 0 or len(faces) == 0:
        return joints, weights
    if step is None:
        step = smoothing_step(faces, n, keep)
    own = weights > 0
    own_keys = (step.ring.position.astype(np.int64)[:, None] * n_joints + joints.astype(np.int64))[own]  # the layout's keys by_size position * J + joint, row-major
    slots = _Slots.of(step, _reach(joints, own, n_joints, step, iterations), n_joints)
    size = len(slots.row)
    w = np.zeros(size + 1)  # the last: the zero an absent neighbour entry reads
    own_at = slots.lookup[own_keys]
    w[:-1] = np.bincount(own_at, weights[own].astype(np.float64), minlength=size)
    spare = np.zeros_like(w)
    for _ in range(iterations):
        w, spare = slots.apply(w, spare), w
    w = w[:-1]
    row, col, start = slots.row, slots.col, slots.start
    del spare, slots  # fresh pages are dear: their memory (the lookup, the reads: most of a layout's bytes) serves what follows
    if allowed_by is None and allowed is not None:  # every vertex its own row of the table
        allowed_by = (allowed, np.arange(n))
    ok = w > 0
    if allowed_by is not None:
        own_entry = np.zeros(size + 1, dtype=bool)
        own_entry[own_at] = True  # a vertex's own joints stay allowed
        table, labels = allowed_by
        key = np.take(np.asarray(labels, dtype=np.int64), row)
        key *= table.shape[1]
        key += col  # each entry's (label, joint) in the table
        ok &= own_entry[:-1] | np.take(np.ascontiguousarray(table, dtype=bool).reshape(-1), key)
        del key, own_entry
    w[~ok] = -np.inf  # not allowed (or never positive): in place, no new (E,) array
    del ok
    return top_of_entries(row, col, w, n, start)


def _reach(joints: np.ndarray, own: np.ndarray, n_joints: int, step: SmoothingStep, iterations: int) -> np.ndarray:
    """(V, words) uint64 in `step.by_size`'s row order, bit j of a row's words: every entry (vertex,
    joint j) the iterations can make positive: a vertex's joints and its neighbours', `iterations`
    times (a joint once positive stays positive: every term is >= 0). `own` (V, 4): the positive
    weights. An operator with each row's own entry first ORs its neighbours
    slot by slot (`SmoothingStep.ring`: a gather a slot, 2x faster than a reduceat's call a row)."""
    n = len(joints)
    if n_joints <= WORD_BITS:  # one word a vertex, a table column at a time (rows once each in a column)
        reach = np.zeros(n, dtype=np.uint64)
        bit = np.left_shift(np.uint64(1), joints.astype(np.uint64))
        for k in range(joints.shape[1]):
            reach |= np.where(own[:, k], bit[:, k], np.uint64(0))
    else:
        words = -(-n_joints // WORD_BITS)
        bits = np.zeros((n, words * WORD_BITS), dtype=bool)
        bits[np.nonzero(own)[0], joints[own]] = True
        reach = np.packbits(bits, axis=1, bitorder="little").view(np.uint64)
    if not step.own_first:  # (a face naming a vertex twice) a row's segment: every row has its own entry, none empty
        for _ in range(iterations):
            reach = np.bitwise_or.reduceat(reach[step.indices], step.indptr[:-1], axis=0)
        return np.take(reach.reshape(n, -1), step.by_size, axis=0)
    reach = np.take(reach, step.by_size, axis=0)
    got = np.empty_like(reach)  # one buffer for every slot's gather
    for _ in range(iterations):
        out = reach.copy()  # slot 0: the row itself
        for at in step.ring.slots:
            m = len(at)
            np.bitwise_or(out[:m], np.take(reach, at, axis=0, out=got[:m], mode=GATHER), out=out[:m])
        reach = out
    return reach.reshape(n, -1)


@dataclass(frozen=True, eq=False)
class _Slots:
    """The entries (row i, joint k) laid out by rows with the most operator entries first, and
    for each slot t of an operator row, where each entry reads its t-th neighbour's (j, k)
    (an absent one reads the zero past the end): an iteration adds slot after slot, the
    order scipy's csr product adds a row's terms in, each entry a plain array operation."""

    lookup: np.ndarray  # (V * J,) uint16 (E <= NARROW_ENTRIES) or int32: an entry's position from by_size position * J + joint (E where absent)
    row: np.ndarray  # (E,) each entry's row (vertex)
    col: np.ndarray  # (E,) each entry's joint
    start: np.ndarray  # (V,) each row's first entry
    first: np.ndarray  # (E,) slot 0's factor (own_first: the vertex's own share)
    rest: np.ndarray  # (E,) the factor of slots 1..: each row's neighbour share (own_first)
    reads: list  # per slot t: (E_t,) positions read by the first E_t entries (own_first: from slot 1)
    factors: list  # per slot: None (own_first: `rest`) or (E_t,) factors
    tail: tuple  # the slots of fewer than TAIL_ENTRIES entries as one list: (entries, reads, factors), slot by slot
    own_first: bool

    @staticmethod
    def of(step: SmoothingStep, words: np.ndarray, n_joints: int) -> "_Slots":
        """The layout of the entries (V, n_joints) set in `words` (`_reach`'s bits, rows in by_size
        order: 8 bytes a row unpacked, not J) for the operator `step`, read off its `ring`."""
        n, ring = len(words), step.ring
        flags = np.unpackbits(words.view(np.uint8), axis=1, count=n_joints, bitorder="little").view(bool)
        at = np.flatnonzero(flags)  # by_size position * J + joint: by rows in by_size order, then joint
        del flags
        pos, col = np.divmod(at, n_joints)
        ends = np.cumsum(np.bincount(pos, minlength=n))  # entries of the first r + 1 rows in by_size order
        start = np.empty(n, dtype=np.int64)
        start[step.by_size] = ends
        start[step.by_size] -= np.diff(ends, prepend=0)
        lookup = np.full(n * n_joints, len(at), dtype=np.uint16 if len(at) <= NARROW_ENTRIES else np.int32)
        lookup[at] = np.arange(len(at))
        del at
        first, rest = np.take(ring.own, pos), np.take(ring.share, pos)
        reads, factors, tail = [], [], ([], [], [])
        key = np.empty(len(pos), dtype=ring.position.dtype if n * n_joints <= np.iinfo(ring.position.dtype).max else np.int64)
        for t, near in enumerate(ring.slots):
            m = int(ends[len(near) - 1]) if len(near) else 0
            k = key[:m]
            np.take(near, pos[:m], out=k, mode=GATHER) if near.dtype == k.dtype else np.copyto(k, np.take(near, pos[:m]))
            k *= n_joints
            np.add(k, col[:m], out=k)
            read = np.take(lookup, k).astype(np.int64)
            factor = rest[:m] if step.own_first else np.take(ring.factors[t], pos[:m])
            if m >= TAIL_ENTRIES:
                reads.append(read)
                factors.append(None if step.own_first else factor)
            else:
                for part, a in zip(tail, (np.arange(m), read, factor)):
                    part.append(a)
        tail = tuple(np.concatenate(part) if part else np.zeros(0, dtype=int) for part in tail)
        return _Slots(lookup, np.take(step.by_size, pos), col, start, first, rest, reads, factors, tail, step.own_first)

    def apply(self, w: np.ndarray, out: np.ndarray) -> np.ndarray:
        """One iteration from w (E + 1,) into out: slot 0, then each slot's terms added in turn
        (the tail's by np.add.at, in its order)."""
        body = out[:-1]
        if self.own_first:
            np.multiply(self.first, w[:-1], out=body)
        else:
            body[:] = 0.0
        term = np.empty(len(self.reads[0]) if self.reads else 0)
        for reads, factor in zip(self.reads, self.factors):
            m = len(reads)
            t = term[:m]
            np.take(w, reads, out=t, mode=GATHER)
            np.multiply(t, self.rest[:m] if factor is None else factor, out=t)
            np.add(body[:m], t, out=body[:m])
        entries, reads, factors = self.tail
        if len(entries):
            np.add.at(body, entries, w[reads] * factors)
        out[-1] = 0.0
        return out
