"""The smoothing's layouts: the operator's rows by slot, once per mesh (`Neighbours`), and a skin's
(vertex, joint) entries by rank in their row, once per skin (`Entries`), with its iteration and top 4.

Everything runs in vertex order: a slot is one pass over every entry (a row past its last
neighbour reads the zero past the end: +0.0, exact), so the entries need no operator order and
lie by rank (round i: each row's i-th lowest joint, rows with most entries first, so a round is
a prefix of the rows): a round is found by one lowest-bit pass over the reach words, and it is
one slice of the top-4 table (no scatter). The terms still add in scipy's csr order.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lazyrig.bit_count import bit_count
from lazyrig.skin.thresholds import SKIN_THRESHOLDS
from lazyrig.skin.weights import GATHER, MAX_INFLUENCES, final_weights, pick_slots

WORD_BITS = 64  # not tuning: bits of the uint64 words the supports are packed in
NARROW_ENTRIES = int(np.iinfo(np.uint16).max)  # not tuning: a layout of at most this many entries keeps its (J*(V+1)) position table in uint16 (a new skeleton faults its pages in afresh: half of int32's)


@dataclass(frozen=True, eq=False)
class Neighbours:
    """A SmoothingStep's rows by slot, in vertex order, made once per mesh: the slots most rows
    have as whole (S, V) tables (V past a row's end: a vertex with nothing, the zero), the rarer
    ones (a fan's hub) as a tail of (rows, columns, factors) slot by slot."""

    near: np.ndarray  # (S, V) intp the column of each row's slot (own_first: from slot 1; V: none)
    factor: np.ndarray | None  # (S, V) each slot's factor (None: own_first, every neighbour's is the row's `share`)
    own: np.ndarray  # (V,) the row's own factor (own_first: slot 0, the row itself)
    share: np.ndarray  # (V,) the row's neighbour share (own_first)
    tail: list  # per slot past S: (rows, columns, factors or None) intp, intp, float64
    own_first: bool

    @staticmethod
    def of(indptr: np.ndarray, indices: np.ndarray, data: np.ndarray, own_first: bool) -> "Neighbours":
        """The csr operator (each row's own entry first when own_first) by slots."""
        n, indices = len(indptr) - 1, np.asarray(indices, dtype=np.intp)
        size = np.diff(indptr)
        first = 1 if own_first else 0
        ge = np.bincount(size, minlength=1)[::-1].cumsum()[::-1]  # ge[s]: rows with at least s entries
        have = ge[1:]  # have[t]: rows with a slot t
        whole = [t for t in range(first, len(have)) if have[t] >= SKIN_THRESHOLDS.smoothing_slot_rows * n]  # a prefix (have falls)
        ptr = indptr[:-1]
        near = np.full((len(whole), n), n, dtype=np.intp)
        factor = None if own_first else np.zeros((len(whole), n))
        for k, t in enumerate(whole):  # a slot at a time: (V,) temporaries, not (S, V) ones (fresh pages)
            at, past = ptr + t, size <= t  # (past the last row's entries: clipped, not read)
            np.take(indices, at, out=near[k], mode="clip")
            near[k][past] = n
            if factor is not None:
                np.take(data, at, out=factor[k], mode="clip")
                factor[k][past] = 0.0
        tail = []
        for s in range(first + len(whole), len(have)):
            rows = np.flatnonzero(size > s)
            tail.append((rows, indices[ptr[rows] + s], None if own_first else data[ptr[rows] + s]))
        own = np.take(data, ptr, mode="clip") if len(data) else np.zeros(n)
        share = np.take(data, ptr + 1, mode="clip") if len(data) else np.zeros(n)
        return Neighbours(near, factor, own, share, tail, own_first)

    def reach(self, own_bits: np.ndarray, iterations: int) -> np.ndarray:
        """(V, words) the bits the iterations can make positive: each row's and its neighbours',
        `iterations` times (a row's own entry is one of its entries: the OR is the same)."""
        n, words = own_bits.shape
        reach = np.zeros((n + 1, words) if words > 1 else n + 1, dtype=np.uint64)  # the last: the vertex V of nothing
        reach[:n] = own_bits if words > 1 else own_bits[:, 0]
        for _ in range(iterations):
            out = np.bitwise_or.reduce(np.take(reach, self.near, axis=0), axis=0) if len(self.near) else np.zeros_like(reach[:n])
            out |= reach[:n]
            for rows, cols, _ in self.tail:
                out[rows] |= reach[cols]
            reach[:n] = out
        return reach[:n].reshape(n, words)


def own_bits(joints: np.ndarray, own: np.ndarray, n_joints: int) -> np.ndarray:
    """(V, words) uint64, bit j of a row's words: the row holds joint j with a positive weight (`own`)."""
    n = len(joints)
    if n_joints <= WORD_BITS:  # one word a vertex
        bit = np.left_shift(np.uint64(1), joints.astype(np.uint64))
        reach = np.zeros(n, dtype=np.uint64)
        for k in range(joints.shape[1]):  # a table column at a time (a reduce along rows of 4 pays a call a row)
            reach |= np.where(own[:, k], bit[:, k], np.uint64(0))
        return reach.reshape(n, 1)
    words = -(-n_joints // WORD_BITS)
    bits = np.zeros((n, words * WORD_BITS), dtype=bool)
    bits[np.nonzero(own)[0], joints[own]] = True
    return packed(bits)


def packed(flags: np.ndarray) -> np.ndarray:
    """(R, words) uint64 of the (R, J) bools, joint j as bit j % 64 of word j // 64."""
    words = -(-flags.shape[1] // WORD_BITS)
    wide = np.zeros((len(flags), words * WORD_BITS), dtype=bool)
    wide[:, : flags.shape[1]] = flags
    return np.packbits(wide, axis=1, bitorder="little").view(np.uint64).reshape(len(flags), words)


@dataclass(frozen=True, eq=False)
class Entries:
    """A skin's (vertex, joint) entries, the bits of the reach words, by rounds: round i holds
    each row's i-th lowest joint, the rows with most entries first (`order`), so its rows are
    the first ends[i + 1] - ends[i] of `order` and a row's entries ascend by joint round by round."""

    order: np.ndarray  # (V,) intp the rows by entries, most first (stable)
    ends: np.ndarray  # (rounds + 1,) intp round i's entries are ends[i]:ends[i + 1]
    vert: np.ndarray  # (E,) intp each entry's vertex
    col: np.ndarray  # (E,) intp each entry's joint
    counts: np.ndarray  # (V,) intp each row's entries
    place: np.ndarray  # (V,) intp each vertex's place in `order`

    @staticmethod
    def of(words: np.ndarray) -> "Entries":
        """The entries of (V, words) uint64 reach bits: a lowest-bit pass a round over a prefix of the rows."""
        n = len(words)
        counts = bit_count(words).sum(axis=1, dtype=np.intp) if words.shape[1] > 1 else bit_count(words[:, 0]).astype(np.intp)
        most = int(counts.max(initial=0))
        order = np.argsort((most - counts).astype(np.uint8) if most <= np.iinfo(np.uint8).max else -counts, kind="stable")  # 8 bits: a radix sort
        rows = n - np.cumsum(np.bincount(counts, minlength=most + 1))[:most]  # rows with more than i entries
        ends = np.concatenate([[0], np.cumsum(rows)]).astype(np.intp)
        col = np.empty(int(ends[-1]), dtype=np.intp)
        left = np.take(words, order, axis=0)
        for i, m in enumerate(rows):
            _lowest_bits(left[:m], col[ends[i]:ends[i + 1]])
        col -= 1
        vert = np.concatenate([order[:m] for m in rows]) if most else np.zeros(0, dtype=np.intp)
        place = np.empty(n, dtype=np.intp)
        place[order] = np.arange(n)
        return Entries(order, ends, vert, col, counts, place)

    def positions(self, n_joints: int) -> np.ndarray:
        """(J * (V + 1),) each entry's position from joint * (V + 1) + vertex, E where absent (vertex V: none)."""
        size, n = len(self.col), len(self.order)
        lookup = np.full(n_joints * (n + 1), size, dtype=np.uint16 if size <= NARROW_ENTRIES else np.int32 if size <= np.iinfo(np.int32).max else np.int64)
        lookup[self.col * (n + 1) + self.vert] = np.arange(size)
        return lookup


def _lowest_bits(left: np.ndarray, out: np.ndarray) -> None:
    """Each row's lowest set bit of its (m, words) words into `out` (m,) as its joint + 1, cleared in place."""
    if left.shape[1] == 1:
        word = left[:, 0]
        below = word - np.uint64(1)
        bit_count(word ^ below, out=out)  # the lowest bit's joint + 1 (`Entries.of` takes the 1 off once)
        word &= below
        return
    at = np.arange(len(left))
    k = np.argmax(left != 0, axis=1)  # the first word with a bit left
    word = left[at, k]
    below = word - np.uint64(1)
    bit_count(word ^ below, out=out)
    out += k * WORD_BITS
    left[at, k] = word & below


@dataclass(frozen=True, eq=False)
class Terms:
    """An iteration's reads: per whole slot, the position each entry reads its neighbour's (same
    joint) at (E: absent, the zero past the end), and the tail's (entries, reads, factors) in slot order."""

    reads: np.ndarray  # (S, E) intp
    first: np.ndarray  # (E,) slot 0's factor (own_first: the row's own)
    rest: np.ndarray  # (E,) the row's neighbour share (own_first)
    factors: np.ndarray | None  # (S, E) per slot (None: own_first, `rest`)
    tail: tuple  # (entries, reads, factors)
    own_first: bool

    @staticmethod
    def of(entries: Entries, neighbours: Neighbours, lookup: np.ndarray) -> "Terms":
        """The reads of `entries` on the operator `neighbours` (`lookup`: `Entries.positions`)."""
        n, ends = len(entries.order), entries.ends
        near = np.take(neighbours.near, entries.order, axis=1)  # round i's rows: the first ends[i + 1] - ends[i] columns
        joint = entries.col * (n + 1)
        keys = np.empty((len(near), len(joint)), dtype=np.intp)
        for i in range(len(ends) - 1):  # each round's keys: a block of columns, neighbour + joint * (V + 1)
            np.add(near[:, : ends[i + 1] - ends[i]], joint[ends[i]:ends[i + 1]], out=keys[:, ends[i]:ends[i + 1]])
        reads = keys  # the keys' memory holds the reads (a fresh (S, E) array's pages cost more than the copy)
        np.copyto(reads, np.take(lookup, keys))
        first, rest = np.take(neighbours.own, entries.vert), np.take(neighbours.share, entries.vert)
        factors = None if neighbours.own_first else np.take(neighbours.factor, entries.vert, axis=1)
        return Terms(reads, first, rest, factors, _tail(entries, neighbours, lookup, rest), neighbours.own_first)

    def apply(self, w: np.ndarray, out: np.ndarray) -> np.ndarray:
        """One iteration from w (E + 1,) into out: slot 0, then each slot's terms added in turn
        (the tail's by np.add.at, in its order)."""
        body = out[:-1]
        if self.own_first:
            np.multiply(self.first, w[:-1], out=body)
        else:
            body[:] = 0.0
        term = np.empty(len(body))
        for t, reads in enumerate(self.reads):
            np.take(w, reads, out=term, mode=GATHER)
            np.multiply(term, self.rest if self.factors is None else self.factors[t], out=term)
            np.add(body, term, out=body)
        entries, reads, factors = self.tail
        if len(entries):
            np.add.at(body, entries, np.take(w, reads) * factors)
        out[-1] = 0.0
        return out


def _tail(entries: Entries, neighbours: Neighbours, lookup: np.ndarray, rest: np.ndarray) -> tuple:
    """The tail slots' (entries, reads, factors), slot by slot: every entry of each row the slot has."""
    n, spos = len(entries.order), entries.place
    parts = ([], [], [])
    for rows, cols, factor in neighbours.tail:  # (np.take throughout: a fancy index costs twice on these few thousand)
        count = np.take(entries.counts, rows)
        row = np.repeat(np.arange(len(rows)), count)
        rank = np.arange(len(row)) - np.repeat(np.cumsum(count) - count, count)
        at = np.take(entries.ends, rank) + np.take(spos, np.take(rows, row))
        parts[0].append(at)
        parts[1].append(np.take(lookup, np.take(entries.col, at) * (n + 1) + np.take(cols, row)).astype(np.intp))
        parts[2].append(np.take(rest, at) if factor is None else np.take(factor, row))
    return tuple(np.concatenate(p) if p else np.zeros(0, dtype=np.intp if k < 2 else np.float64) for k, p in enumerate(parts))


def top_of_rounds(entries: Entries, w: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """`top_of_entries` of the entries' values w (E,) (-inf: not allowed): each row's 4 largest, the
    first (lowest joint) on a tie, by passes down a (rounds, rows) table whose round i is one slice
    (rows in `order`: round i's are its first), then `final_weights`, rows back in vertex order. The
    rows of at most 4 entries (most) take a table 4 rounds deep, not the widest row's."""
    ends = entries.ends
    rounds = len(ends) - 1
    wide = int(ends[MAX_INFLUENCES + 1] - ends[MAX_INFLUENCES]) if rounds > MAX_INFLUENCES else 0  # rows of more than 4 entries
    slot = np.empty((MAX_INFLUENCES, n), dtype=np.intp)
    tv = np.empty((MAX_INFLUENCES, n))
    if wide:
        pick_slots(_block(w, ends.tolist(), 0, wide, rounds), slot[:, :wide], tv[:, :wide])
    if n > wide:
        _sort_block(_block(w, ends.tolist(), wide, n, MAX_INFLUENCES), slot[:, wide:], tv[:, wide:])
    at = np.take(np.concatenate([ends, np.full(MAX_INFLUENCES, ends[-1])]), slot)
    at += np.arange(n)
    np.maximum(tv, 0.0, out=tv)  # -inf (nothing: every real value is > 0) -> 0, final_weights gives a weight 0 joint 0
    joints, weights = final_weights(np.take(entries.col, at.T, mode="clip") if len(entries.col) else np.zeros((n, MAX_INFLUENCES), dtype=np.intp), tv.T)
    return np.take(joints, entries.place, axis=0), np.take(weights, entries.place, axis=0)  # rows back in vertex order: a take a row (a row scatter costs 10x)


def _block(w: np.ndarray, ends: list, lo: int, hi: int, depth: int) -> np.ndarray:
    """(depth, hi - lo) the rounds' values of the rows lo:hi in `order` (-inf past a row's entries;
    `ends`: `Entries.ends` as ints)."""
    value = np.full((depth, hi - lo), -np.inf)
    for i, (a, b) in enumerate(zip(ends[:depth], ends[1:])):
        have = min(b - a, hi) - lo  # round i's rows in this block
        if have > 0:
            value[i, :have] = w[a + lo:a + lo + have]
    return value


def _sort_block(value: np.ndarray, slot: np.ndarray, tv: np.ndarray) -> None:
    """`pick_slots` of a table 4 rounds deep: its columns sorted largest first by neighbouring
    swaps (odd-even transposition, strictly larger only: stable, so a tie keeps the lower round
    first), 6 compare-swaps of whole rows, not 4 picks' passes over all 4 rows; the rounds ride
    along as bytes, swapped by xor (no masked selects)."""
    rounds = np.repeat(np.arange(MAX_INFLUENCES, dtype=np.uint8)[:, None], value.shape[1], axis=1)
    for a in (0, 2, 1, 0, 2, 1):
        up = value[a + 1] > value[a]
        top = np.maximum(value[a], value[a + 1])
        np.minimum(value[a], value[a + 1], out=value[a + 1])
        value[a] = top
        swap = rounds[a] ^ rounds[a + 1]
        swap *= up.view(np.uint8)
        rounds[a] ^= swap
        rounds[a + 1] ^= swap
    slot[:] = rounds
    tv[:] = value


def shut_entries(words: np.ndarray, open_bits: np.ndarray, lookup: np.ndarray, n_joints: int) -> np.ndarray:
    """Positions of the entries whose bits `words` (V, words) holds outside `open_bits` (a row's
    allowed or own joints): a few rows' bits unpacked, not every entry's (label, joint) read."""
    n = len(words)
    bad = words & ~open_bits
    rows = np.flatnonzero(bad.any(axis=1))
    flags = np.unpackbits(bad[rows].view(np.uint8), axis=1, count=n_joints, bitorder="little").view(bool)
    r, k = np.divmod(np.flatnonzero(flags), n_joints)
    return np.take(lookup, k * (n + 1) + rows[r]).astype(np.intp)
