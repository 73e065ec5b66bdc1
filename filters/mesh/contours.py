"""Join cut segments into loops and measure them.

Loops are the connected components of the graph whose nodes are the crossed mesh edges and
whose arcs are the cut segments (exact topology; no position tolerance). Segments from the
pymeshlab reference carry no edge ids and are joined by quantised position instead.

Open loops (a plane crossing a hole, or the rim of a separately modelled open shell) are
tolerated: loose ends on the same plane are bridged greedily, end to start, when closer than
`gap_tol`; a bridged or still-open loop gets `closed = False`.

Centroid: the perimeter-weighted curve centroid (each segment's midpoint weighted by its
length). The seed's eq. (4) averages the loop's points, which biases the centre towards
wherever the tessellation is dense; the area centroid is undefined for an open loop and
unstable for thin, nearly degenerate loops. The curve centroid is tessellation independent,
exists for open loops, and for the roughly convex limb sections it coincides with the area
centroid to within a small fraction of the radius.
Radius: the perimeter-weighted mean distance of the loop to that centroid (for a circle, its
radius). Area: |signed shoelace area| about the centroid in the cutting plane.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from lazyrig.mesh.inloop import AXIS_SWITCH_COS, outer_mask, plane_basis, point_in_loop  # noqa: F401  (re-exported)
from lazyrig.mesh.loopgraph import components, gap_pairs_on_planes
from lazyrig.mesh.slicing import Segments
from lazyrig.mesh.vec import cross_rows, norm_rows

_XYZ = np.arange(3)  # not tuning: coordinate offsets of a segment's three bins
FEW_SEGMENTS = 512  # not tuning: up to this many segments, one bincount of 3 S bins beats three of S
MANY_KEYS = 4096  # not tuning: from this many keys, sorting packed or 16-bit keys beats a plain argsort
PACK_BITS = 63  # not tuning: a packed (key, index) must stay a non-negative int64
SHORT_LABELS = 1 << 16  # not tuning: labels below this fit a uint16
AXIS_CACHE = 4096  # not tuning: in-plane axes remembered (the re-cuts ask for the same normals again)


@dataclass(frozen=True, eq=False)
class Loops:
    """Loops of one family of planes (all arrays indexed by loop)."""

    plane: np.ndarray  # (C,) plane index into segments.offsets
    offset: np.ndarray  # (C,) plane offset
    normal: np.ndarray  # (3,)
    centroid: np.ndarray  # (C, 3) perimeter-weighted curve centroid
    radius: np.ndarray  # (C,)
    perimeter: np.ndarray  # (C,)
    area: np.ndarray  # (C,)
    closed: np.ndarray  # (C,) bool
    face_ptr: np.ndarray  # (C+1,)
    face_ids: np.ndarray
    seg_ptr: np.ndarray  # (C+1,) CSR into seg_p0/seg_p1 (segments of each loop, unordered)
    seg_p0: np.ndarray
    seg_p1: np.ndarray
    outer: np.ndarray | None = None  # (C,) bool: not nested inside a larger loop of its plane
    sealed: np.ndarray | None = None  # (C,) bool: a closed curve (possibly through bridges)

    @property
    def n(self) -> int:
        """Number of loops."""
        return int(self.plane.shape[0])

    def of_plane(self, k: int) -> np.ndarray:
        """Ids of the loops of plane k."""
        return np.flatnonzero(self.plane == k)

    
def _node_keys(seg: Segments, quantum: float) -> tuple[np.ndarray, np.ndarray]:
    """Keys of the nodes at each segment's start and end: (plane, mesh edge), else (plane, quantised position)."""
    if seg.edge0 is not None:
        if len(seg.offsets) == 1:  # one plane (the re-cuts): the edge alone is the key, ranked alike
            return seg.edge0, seg.edge1
        top = np.int64(max(int(seg.edge0.max()), int(seg.edge1.max())) + 1)
        return seg.plane * top + seg.edge0, seg.plane * top + seg.edge1
    q0 = np.round(seg.p0 / quantum).astype(np.int64)
    q1 = np.round(seg.p1 / quantum).astype(np.int64)
    return np.column_stack([seg.plane, q0]), np.column_stack([seg.plane, q1])


def _bridge_gaps(node_pos, node_plane, out_deg, in_deg, gap_tol):
    """Greedy end->start bridges between loose ends on the same plane closer than gap_tol."""
    loose_end = np.flatnonzero((in_deg > out_deg))  # a path ends here
    loose_start = np.flatnonzero((out_deg > in_deg))  # a path starts here
    if len(loose_end) == 0 or len(loose_start) == 0 or gap_tol <= 0:
        return np.zeros((0, 2), dtype=np.int64)
    cand = gap_pairs_on_planes(node_pos[loose_end], node_plane[loose_end], node_pos[loose_start], node_plane[loose_start], gap_tol)
    if len(cand) == 0:
        return np.zeros((0, 2), dtype=np.int64)
    dist = norm_rows(node_pos[loose_end[cand[:, 0]]] - node_pos[loose_start[cand[:, 1]]])
    used_e = np.zeros(len(loose_end), dtype=bool)
    used_s = np.zeros(len(loose_start), dtype=bool)
    bridges = []
    for idx in dist.argsort(kind="stable"):
        i, j = cand[idx]
        if not used_e[i] and not used_s[j]:
            used_e[i] = used_s[j] = True
            bridges.append((loose_end[i], loose_start[j]))
    return np.array(bridges, dtype=np.int64).reshape(-1, 2)


def _empty_loops(normal: np.ndarray) -> Loops:
    """No segments: no loops (of planes with this normal)."""
    z = np.zeros(0, dtype=np.int64)
    e3 = np.zeros((0, 3))
    return Loops(z, np.zeros(0), normal, e3, np.zeros(0), np.zeros(0), np.zeros(0), np.zeros(0, bool),
                 np.zeros(1, np.int64), z, np.zeros(1, np.int64), e3, e3)


def _sorted_keys(keys: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(a permutation sorting `keys` (non-negative int64), the sorted keys). Many keys: each key
    and its index packed into one int64 and sorted by value, which numpy's vectorised sort does
    several times faster than an argsort (the permutation may order equal keys differently,
    which no caller sees: they only rank the distinct keys)."""
    n = len(keys)
    shift = max(1, (n - 1).bit_length())
    if n < MANY_KEYS or int(keys.max()) >= 1 << (PACK_BITS - shift):
        perm = keys.argsort()
        return perm, keys[perm]
    packed = np.sort((keys << shift) | np.arange(n, dtype=np.int64))
    return packed & ((1 << shift) - 1), packed >> shift


def group_order(label: np.ndarray, n_groups: int) -> np.ndarray:
    """np.argsort(label, kind="stable") of labels 0 .. n_groups-1: the one stable order, on 16
    bits when many labels fit them (numpy's radix sort, several times faster)."""
    if len(label) >= MANY_KEYS and n_groups <= SHORT_LABELS:
        return np.argsort(label.astype(np.uint16), kind="stable")
    return label.argsort(kind="stable")


def _nodes(seg: Segments, quantum: float | None) -> tuple[np.ndarray, np.ndarray, int]:
    """Graph node of each segment's start and end (a crossed mesh edge, else a quantised position)."""
    if quantum is None and seg.edge0 is None:  # joined by position: quantise relative to the extent
        span = float(np.ptp(np.vstack([seg.p0, seg.p1]), axis=0).max()) or 1.0
        quantum = span * 1e-7
    key0, key1 = _node_keys(seg, quantum)
    if key0.ndim == 1:  # np.unique's inverse (rank among the distinct keys), with less overhead
        keys = np.concatenate([key0, key1])
        perm, ordered = _sorted_keys(keys)
        first = np.empty(len(keys), dtype=bool)
        first[0] = True
        np.not_equal(ordered[1:], ordered[:-1], out=first[1:])
        inverse = np.empty(len(keys), dtype=np.int64)
        inverse[perm] = first.cumsum() - 1
        return inverse[: seg.n], inverse[seg.n :], int(first.sum())
    keys, inverse = np.unique(np.vstack([key0, key1]), axis=0, return_inverse=True)
    inverse = inverse.reshape(-1)
    return inverse[: seg.n], inverse[seg.n :], len(keys)


@dataclass(frozen=True, eq=False)
class _Graph:
    """Segments (real, then bridges) as arcs between nodes, grouped into components (loops)."""

    a: np.ndarray  # (S,) start node of each arc
    b: np.ndarray  # (S,) end node
    face: np.ndarray  # (S,) face crossed, -1 for a bridge
    node_pos: np.ndarray
    node_plane: np.ndarray
    n_comp: int
    label: np.ndarray  # (S,) component of each arc
    closed: np.ndarray  # (n_comp,) bool: no loose end and no bridge
    sealed: np.ndarray  # (n_comp,) bool: no loose end


def _graph(seg: Segments, start_node: np.ndarray, end_node: np.ndarray, n_nodes: int, gap_tol: float) -> _Graph:
    """Bridge small gaps, then the connected components of the segment graph."""
    node_pos = np.zeros((n_nodes, 3))
    node_pos[start_node] = seg.p0
    node_pos[end_node] = seg.p1  # a node both ends and starts segments: the end's point
    node_plane = np.zeros(n_nodes, dtype=np.int64)
    node_plane[start_node] = seg.plane
    node_plane[end_node] = seg.plane
    out_deg = np.bincount(start_node, minlength=n_nodes)
    in_deg = np.bincount(end_node, minlength=n_nodes)
    bridges = _bridge_gaps(node_pos, node_plane, out_deg, in_deg, gap_tol)
    # All segments, real then bridges.
    if len(bridges):
        a = np.concatenate([start_node, bridges[:, 0]])
        b = np.concatenate([end_node, bridges[:, 1]])
        face = np.concatenate([seg.face, np.full(len(bridges), -1, dtype=np.int64)])
        out_deg = out_deg + np.bincount(bridges[:, 0], minlength=n_nodes)
        in_deg = in_deg + np.bincount(bridges[:, 1], minlength=n_nodes)
    else:
        a, b, face = start_node, end_node, seg.face
    n_comp, node_label = components(a, b, n_nodes)
    # Open: any node whose in/out degree differ after bridging.
    comp_open = np.zeros(n_comp, dtype=bool)
    comp_open[node_label[out_deg != in_deg]] = True
    comp_bridged = np.zeros(n_comp, dtype=bool)
    comp_bridged[node_label[bridges[:, 0]]] = True
    return _Graph(a, b, face, node_pos, node_plane, n_comp, node_label[a], ~(comp_open | comp_bridged), ~comp_open)


def _sums3(label: np.ndarray, x: np.ndarray, n_comp: int) -> np.ndarray:
    """Per component, the sums of the rows x (S, 3), segment by segment as np.bincount adds
    them: one bincount over bins 3 c + i for a few segments (fewer calls), one per coordinate
    for many (cheaper than forming the bins)."""
    if len(label) > FEW_SEGMENTS:
        return np.stack([np.bincount(label, weights=x[:, i], minlength=n_comp) for i in range(3)], 1)
    label3 = (3 * label[:, None] + _XYZ).reshape(-1)
    return np.bincount(label3, weights=x.reshape(-1), minlength=3 * n_comp).reshape(n_comp, 3)


def _normal_cross(a: np.ndarray, b: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """Row by row (a x b) . normal; for a coordinate axis (a family's planes, the up test's) just
    that component of the cross product, cross_rows' very operations: the other two terms of the
    dot product are products with zero, which change no sum they enter (a zero's sign aside)."""
    if normal.ndim == 1 and np.count_nonzero(normal) == 1 and float(normal.max()) == 1.0:
        i = int(np.argmax(normal))
        j, k = (i + 1) % 3, (i + 2) % 3
        return a[:, j] * b[:, k] - a[:, k] * b[:, j]
    return np.einsum("ij,j->i" if normal.ndim == 1 else "ij,ij->i", cross_rows(a, b), normal)


def _measure(p0: np.ndarray, p1: np.ndarray, label: np.ndarray, n_comp: int, normal: np.ndarray):
    """Perimeter, curve centroid, |area| and radius of each component (see the module docstring);
    `normal` (3,), or (S, 3) per segment (several cuts at once: the same bits row by row)."""
    length = norm_rows(p1 - p0)
    mid = 0.5 * (p0 + p1)
    perim = np.bincount(label, weights=length, minlength=n_comp)
    safe = np.where(perim > 0, perim, 1.0)
    cent = _sums3(label, length[:, None] * mid, n_comp) / safe[:, None]
    fallback = perim <= 0  # degenerate loop of zero-length segments: vertex mean
    if fallback.any():
        cnt = np.bincount(label, minlength=n_comp).astype(float)
        cent[fallback] = (_sums3(label, mid, n_comp) / np.maximum(cnt, 1)[:, None])[fallback]
    at = cent[0] if n_comp == 1 else cent.take(label, axis=0)  # each segment's loop centre
    signed = 0.5 * _normal_cross(p0 - at, p1 - at, normal)
    area = np.abs(np.bincount(label, weights=signed, minlength=n_comp))
    radius = np.bincount(label, weights=length * norm_rows(mid - at), minlength=n_comp) / safe
    radius[fallback] = 0.0
    return perim, cent, area, radius


def in_plane_axis(normal: np.ndarray) -> np.ndarray:
    """The fixed in-plane axis loops are ordered along: normal x (the x axis, or y when the
    normal is near x), as cross_rows computes it; remembered per normal (read-only)."""
    return _in_plane_axis_cached(float(normal[0]), float(normal[1]), float(normal[2]))


@functools.lru_cache(maxsize=AXIS_CACHE)
def _in_plane_axis_cached(x: float, y: float, z: float) -> np.ndarray:
    """in_plane_axis of the normal (x, y, z)."""
    normal = np.array([x, y, z])
    u = cross_rows(normal[None], np.array([[1.0, 0.0, 0.0] if abs(normal[0]) < AXIS_SWITCH_COS else [0.0, 1.0, 0.0]]))[0]
    u.setflags(write=False)
    return u


def cut_order(normal: np.ndarray, cent: np.ndarray) -> np.ndarray:
    """_loop_order's order of the loops of one plane: np.lexsort by (centroid along the
    in-plane axis, one plane) is the stable sort of the first key alone."""
    return np.argsort(cent @ in_plane_axis(normal), kind="stable")


def _loop_order(normal: np.ndarray, cent: np.ndarray, comp_plane: np.ndarray, label: np.ndarray):
    """Loops ordered by plane, then by centroid along a fixed in-plane axis (deterministic):
    (order of the components, each segment's loop in that order, segments grouped by loop)."""
    n_comp = len(cent)
    if n_comp == 1:  # one loop (most re-cuts): every permutation is the identity
        return np.zeros(1, dtype=np.int64), label, np.arange(len(label))
    order = np.lexsort((cent @ in_plane_axis(normal), comp_plane))
    rank = np.empty(n_comp, dtype=np.int64)
    rank[order] = np.arange(n_comp)
    label = rank[label]
    return order, label, group_order(label, n_comp)


def _pointers(label: np.ndarray, n_comp: int, face: np.ndarray, sort_seg: np.ndarray | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(seg_ptr, face ids, face_ptr) of loops `label`led 0 .. n_comp-1 whose segments `sort_seg`
    orders loop by loop (None: they are in that order): each loop's segments and crossed faces
    (bridges have none) as ranges."""
    seg_ptr = np.zeros(n_comp + 1, dtype=np.int64)
    np.cumsum(np.bincount(label, minlength=n_comp), out=seg_ptr[1:])
    sorted_face = face if sort_seg is None else face[sort_seg]  # gathered once
    real = sorted_face >= 0
    face_ptr = np.zeros(n_comp + 1, dtype=np.int64)
    np.cumsum(np.bincount((label if sort_seg is None else label[sort_seg])[real], minlength=n_comp), out=face_ptr[1:])
    return seg_ptr, sorted_face[real], face_ptr


def join_loops(seg: Segments, gap_tol: float = 0.0, quantum: float | None = None) -> Loops:
    """Group segments into loops per plane, bridge small gaps, and measure each loop."""
    if seg.n == 0:
        return _empty_loops(seg.normal)
    start_node, end_node, n_nodes = _nodes(seg, quantum)
    g = _graph(seg, start_node, end_node, n_nodes, gap_tol)
    n_comp, label = g.n_comp, g.label
    p0 = g.node_pos.take(g.a, axis=0)
    p1 = g.node_pos.take(g.b, axis=0)
    perim, cent, area, radius = _measure(p0, p1, label, n_comp, seg.normal)
    comp_plane = np.zeros(n_comp, dtype=np.int64)
    comp_plane[label] = g.node_plane[g.a]

    if n_comp == 1:  # one loop (most re-cuts): nothing to reorder, nothing nested
        real = g.face >= 0
        faces = g.face if real.all() else g.face[real]
        fields = dict(plane=comp_plane, offset=seg.offsets[comp_plane], centroid=cent, radius=radius, perimeter=perim,
                      area=area, closed=g.closed, face_ptr=np.array([0, len(faces)], dtype=np.int64), face_ids=faces,
                      seg_ptr=np.array([0, len(label)], dtype=np.int64), seg_p0=p0, seg_p1=p1, sealed=g.sealed)
        return Loops(normal=seg.normal, outer=np.ones(1, dtype=bool), **fields)
    order, label, sort_seg = _loop_order(seg.normal, cent, comp_plane, label)
    seg_ptr, f_sorted, face_ptr = _pointers(label, n_comp, g.face, sort_seg)
    fields = dict(plane=comp_plane[order], offset=seg.offsets[comp_plane[order]], centroid=cent[order],
                  radius=radius[order], perimeter=perim[order], area=area[order], closed=g.closed[order],
                  face_ptr=face_ptr, face_ids=f_sorted, seg_ptr=seg_ptr, seg_p0=p0.take(sort_seg, axis=0), seg_p1=p1.take(sort_seg, axis=0),
                  sealed=g.sealed[order])
    return _with_outer(Loops(normal=seg.normal, **fields))


def _with_outer(loops: Loops) -> Loops:
    """`loops` with its outer mask (outer_mask reads every field but `outer`), set on the
    object itself: one Loops built, not a second one to carry the mask (and the crossing
    tests' projections of `loops` made while classifying it stay remembered for it)."""
    loops.__dict__["outer"] = outer_mask(loops)
    return loops


def _cut_loops(normal: np.ndarray, offset: float, fields: dict) -> Loops:
    """One cut's loops from its rows of a joined batch (`fields`: Loops fields but plane,
    offset and outer), nested shells marked as join_loops marks them."""
    n = len(fields["centroid"])
    if n == 1:  # most re-cuts: the one-row arrays built directly (np.full and np.ones are Python-level)
        return Loops(normal=normal, outer=np.array([True]), plane=np.zeros(1, dtype=np.int64), offset=np.array([float(offset)]),
                     **fields)
    return _with_outer(Loops(normal=normal, plane=np.zeros(n, dtype=np.int64), offset=np.full(n, offset), **fields))


def join_cuts(seg: Segments, normals: list, gap_tol: float = 0.0) -> list[Loops]:
    """join_loops of each cut of `seg` (slicing.slice_cuts: plane = cut, one normal per cut) in
    one pass: per cut the same loops, in the same order, with the same bits as its own call
    (nodes, bridges and components never span two cuts; sums run segment by segment)."""
    k_cuts = len(normals)
    if seg.n == 0:
        return [_empty_loops(n) for n in normals]
    start_node, end_node, n_nodes = _nodes(seg, None)
    g = _graph(seg, start_node, end_node, n_nodes, gap_tol)
    arc_cut = g.node_plane[g.a]
    p0, p1 = g.node_pos.take(g.a, axis=0), g.node_pos.take(g.b, axis=0)
    perim, cent, area, radius = _measure(p0, p1, g.label, g.n_comp, np.take(np.array(normals), arc_cut, axis=0))
    comp_cut = np.zeros(g.n_comp, dtype=np.int64)
    comp_cut[g.label] = arc_cut
    first = comp_cut.searchsorted(np.arange(k_cuts + 1))  # a cut's components are consecutive
    label, closed, sealed = g.label, g.closed, g.sealed
    multi = np.flatnonzero(np.diff(first) > 1).tolist()
    if multi:  # (no cut with several loops: the components are in output order already)
        order = np.arange(g.n_comp)
        for k in multi:  # each cut's loops ordered as _loop_order orders them
            lo, hi = first[k], first[k + 1]
            order[lo:hi] = lo + cut_order(normals[k], cent[lo:hi])
        rank = np.empty(g.n_comp, dtype=np.int64)
        rank[order] = np.arange(g.n_comp)
        label = rank[label]
        # Every loop's measures in output order once; each cut's rows are then a slice of them.
        cent, radius, perim, area = cent.take(order, axis=0), radius[order], perim[order], area[order]
        closed, sealed = closed[order], sealed[order]
    # Segments grouped by loop: already so when their labels do not decrease (one loop per cut
    # and no bridge: group_order's stable sort is then the identity).
    sort_seg = None if not (label[1:] < label[:-1]).any() else group_order(label, g.n_comp)
    seg_ptr, f_sorted, face_ptr = _pointers(label, g.n_comp, g.face, sort_seg)
    sp0, sp1 = (p0, p1) if sort_seg is None else (p0.take(sort_seg, axis=0), p1.take(sort_seg, axis=0))
    # A one-loop cut's pointer pairs [0, count] and its one-row plane / outer arrays are rows of
    # arrays made once per batch (each cut its own rows, as the arrays it had alone).
    ptrs = np.zeros((g.n_comp, 2, 2), dtype=np.int64)
    ptrs[:, 0, 1], ptrs[:, 1, 1] = np.diff(face_ptr), np.diff(seg_ptr)
    ones, zeros = np.ones(g.n_comp, dtype=bool), np.zeros(g.n_comp, dtype=np.int64)
    first, seg_at, face_at = first.tolist(), seg_ptr.tolist(), face_ptr.tolist()
    out = []
    for k in range(k_cuts):
        lo, hi = first[k], first[k + 1]
        if lo == hi:
            out.append(_empty_loops(normals[k]))  # (a cut's normal alone: no copy of the batch's segments)
            continue
        s_lo, s_hi, f_lo, f_hi = seg_at[lo], seg_at[hi], face_at[lo], face_at[hi]
        if hi - lo == 1:  # most re-cuts: one loop, nothing nested
            out.append(_one_loop(normals[k], seg.offsets[k : k + 1], centroid=cent[lo:hi], radius=radius[lo:hi],
                                 perimeter=perim[lo:hi], area=area[lo:hi], closed=closed[lo:hi], sealed=sealed[lo:hi],
                                 face_ptr=ptrs[lo, 0], face_ids=f_sorted[f_lo:f_hi], seg_ptr=ptrs[lo, 1],
                                 seg_p0=sp0[s_lo:s_hi], seg_p1=sp1[s_lo:s_hi], outer=ones[lo:hi], plane=zeros[lo:hi]))
            continue
        fields = dict(centroid=cent[lo:hi], radius=radius[lo:hi], perimeter=perim[lo:hi], area=area[lo:hi],
                      closed=closed[lo:hi], sealed=sealed[lo:hi], face_ptr=face_ptr[lo : hi + 1] - f_lo,
                      face_ids=f_sorted[f_lo:f_hi], seg_ptr=seg_ptr[lo : hi + 1] - s_lo, seg_p0=sp0[s_lo:s_hi], seg_p1=sp1[s_lo:s_hi])
        out.append(_cut_loops(normals[k], float(seg.offsets[k]), fields))
    return out


def _one_loop(normal: np.ndarray, offset: np.ndarray, **fields) -> Loops:
    """A one-loop cut's Loops from its fields (every one given, `offset` its one-row array),
    made without the dataclass's per-field frozen assignments: the same object as Loops(...)."""
    loops = object.__new__(Loops)
    loops.__dict__.update(fields, normal=normal, offset=offset)
    return loops
