"""Planar sections of a triangle mesh.

`slice_planes` is the fast path: one vectorized pass cuts a whole family of parallel planes
(n . x = offset_k) and returns every cut segment with the plane it belongs to, the face it
crosses and the two mesh edges it joins, so loops can later be joined by exact topology
(shared mesh edges) rather than by comparing floating-point positions.
`slice_with_pymeshlab` is the reference: MeshLab's "Compute Planar Section"
(`generate_polyline_from_planar_section`), one plane at a time.

Conventions: a vertex with n . x >= offset counts as above the plane, so a plane through a
vertex still gives a consistent cut. Segments are oriented so that (p1 - p0) x n points along
the face normal, i.e. a cut through a consistently outward-oriented closed surface runs
counter-clockwise seen from +n and has positive signed area.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lazyrig.mesh.vec import norm


@dataclass(frozen=True, eq=False)
class Segments:
    """Cut segments of a family of parallel planes."""

    normal: np.ndarray  # (3,) unit plane normal
    offsets: np.ndarray  # (K,) plane offsets along normal
    plane: np.ndarray  # (S,) int64 index into offsets
    p0: np.ndarray  # (S, 3)
    p1: np.ndarray  # (S, 3)
    face: np.ndarray  # (S,) int64 face crossed (-1 when unknown)
    edge0: np.ndarray | None  # (S,) int64 key of the mesh edge p0 lies on (None: join by position)
    edge1: np.ndarray | None

    @property
    def n(self) -> int:
        """Number of segments."""
        return int(self.plane.shape[0])


SEARCH_DIRECT = 256  # not tuning: below this many values, numpy's sorted search is as quick as the bin table
BINS_PER_OFFSET = 4  # not tuning: table bins per plane offset (about one offset per bin: one correction step)
# Not tuning: tables indexed by a face's corner code (bit i set: corner i is above the plane).
_CROSSES = np.array([False, True, True, True, True, True, True, False])  # 1 or 2 corners above: the plane cuts it
# The corners in segment order: the lone corner a (alone on its side), then b and c in the
# face's order after it with one corner above, or swapped with two above (so that the segment
# runs from edge a-b to edge a-c with (p1 - p0) x n along the face normal). Unused for 0 and 7.
_ORDER = np.array([[0, 1, 2], [0, 1, 2], [1, 2, 0], [2, 1, 0], [2, 0, 1], [1, 0, 2], [0, 2, 1], [0, 1, 2]])


def unit_normal(v) -> np.ndarray:
    """A plane normal scaled to unit length; ValueError for a zero vector."""
    v = np.asarray(v, dtype=np.float64).reshape(3)
    length = norm(v)
    if length == 0:
        raise ValueError("plane normal must be non-zero")
    return v / length


def count_at_or_below(offsets: np.ndarray, x: np.ndarray) -> np.ndarray:
    """np.searchsorted(offsets, x, side="right") for ascending offsets: each x's count of
    offsets <= x. Many finite x: a table of bins over the offsets' range gives each a first
    guess, which exact comparisons with its neighbouring offsets then move to the count (a
    sorted search of many values among few offsets is several times slower, its branches
    unpredictable)."""
    k = len(offsets)
    span = float(offsets[-1] - offsets[0]) if k else 0.0
    if k < 2 or len(x) < SEARCH_DIRECT or not span > 0.0 or not (np.isfinite(x).all() and np.isfinite(span)):
        return np.searchsorted(offsets, x, side="right")
    bins = BINS_PER_OFFSET * k
    scale = bins / span
    lower = offsets[0] + (np.arange(bins + 2) - 1.0) / scale  # bin j starts here (bin 0: below the range)
    t = (x - offsets[0]) * scale
    np.maximum(t, -1.0, out=t)  # clipped to the table (np.clip is several times slower)
    np.minimum(t, bins, out=t)
    at = (t + 1.0).astype(np.int64)
    count = np.take(offsets.searchsorted(lower, side="right"), at)  # a guess: any count is corrected below
    above = np.append(offsets, np.inf)  # above[i]: the offset after the first i
    while True:
        up = above.take(count) <= x
        if not up.any():
            break
        count += up
    below = np.concatenate([[-np.inf], offsets])  # below[i]: the i-th offset, the last one counted
    while True:
        down = below.take(count) > x
        if not down.any():
            return count
        count -= down


def _plane_range(offsets: np.ndarray, sf: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per face, the first plane above its lowest corner and the count of planes at or below
    its highest corner (planes lo..hi-1 cross it); elementwise min/max, cheaper than axis reductions."""
    smin = np.minimum(sf[:, 0], sf[:, 1])
    np.minimum(smin, sf[:, 2], out=smin)
    smax = np.maximum(sf[:, 0], sf[:, 1])
    np.maximum(smax, sf[:, 2], out=smax)
    return count_at_or_below(offsets, smin), count_at_or_below(offsets, smax)


def slice_planes(
    vertices: np.ndarray,
    faces: np.ndarray,
    normal,
    offsets,
    face_subset: np.ndarray | None = None,
) -> Segments:
    """Cut the mesh with the planes n . x = offsets[k] (offsets ascending); all planes at once."""
    v = np.asarray(vertices, dtype=np.float64)
    f_all = np.asarray(faces, dtype=np.int64)
    n = unit_normal(normal)
    offsets = np.asarray(offsets, dtype=np.float64).reshape(-1)
    if offsets.size > 1 and np.any(np.diff(offsets) < 0):
        raise ValueError("offsets must be ascending")
    face_ids = None if face_subset is None else np.asarray(face_subset, dtype=np.int64)
    f = f_all if face_ids is None else f_all.take(face_ids, axis=0)
    s = v @ n
    sf = s.take(f)  # (F, 3); np.take: a plain gather, faster than indexing
    lo, hi = _plane_range(offsets, sf)
    counts = np.maximum(hi - lo, 0)
    total = int(counts.sum())
    empty = np.zeros((0, 3))
    if total == 0:
        z = np.zeros(0, dtype=np.int64)
        return Segments(n, offsets, z, empty, empty, z, z, z)
    rep = np.repeat(np.arange(len(f)), counts)
    starts = counts.cumsum() - counts
    plane = lo[rep] + (np.arange(total) - starts[rep])
    d = offsets[plane]
    up = sf.take(rep, axis=0) >= d[:, None]
    code = up[:, 0].astype(np.int8) + 2 * up[:, 1] + 4 * up[:, 2]
    face = rep if face_ids is None else face_ids[rep]
    return _segments_from(v, n, offsets, _corners(f, sf, rep, code, d), face, plane.astype(np.int64))


def slice_one_plane(vertices: np.ndarray, faces: np.ndarray, normal, offset: float, face_subset: np.ndarray) -> Segments:
    """slice_planes for one plane through a subset of faces (the limb re-cuts), the same
    segments in the same order with fewer array passes."""
    n = unit_normal(normal)
    offsets = np.array([float(offset)])
    d = offsets[0]
    face_ids = np.asarray(face_subset, dtype=np.int64)
    f = faces.take(face_ids, axis=0)
    sf = np.take(vertices @ n, f)  # all vertices at once: cheaper than gathering the subset's corners first
    up = sf >= d
    code = up[:, 0].astype(np.int8) + 2 * up[:, 1] + 4 * up[:, 2]  # elementwise: cheaper than axis sums
    rep = np.flatnonzero(_CROSSES[code])  # a plane in (min, max]: some corner above, some below
    if rep.size == 0:
        z = np.zeros(0, dtype=np.int64)
        return Segments(n, offsets, z, np.zeros((0, 3)), np.zeros((0, 3)), z, z, z)
    corners = _corners(f, sf, rep, code[rep], d)
    return _segments_from(vertices, n, offsets, corners, face_ids[rep])


def slice_cuts(vertices: np.ndarray, faces: np.ndarray, normals: list, offsets: list, subsets,
               unit: bool = False) -> tuple[Segments, list]:
    """slice_one_plane for several planes at once, each through its own subset of faces (the
    limb re-cuts of several limbs in one pass): segment i belongs to cut `plane[i]`, and each
    cut's segments are the same, in the same order, with the same bits as its own call.
    `subsets`: a list of face id arrays, or (all of them concatenated, their lengths); `unit`:
    the normals are unit_normal's already (scaling them again could change their last bits).
    Returns the segments (`normal`: the first cut's) and the unit normal of every cut."""
    units = list(normals) if unit else [unit_normal(n) for n in normals]
    d_cut = np.array([float(d) for d in offsets])
    if isinstance(subsets, tuple):
        face_ids, counts = subsets
    else:
        counts = np.array([len(s) for s in subsets], dtype=np.int64)
        face_ids = np.concatenate([np.asarray(s, dtype=np.int64) for s in subsets])
    f = faces.take(face_ids, axis=0)
    sf = _corner_distances(vertices, f, units, counts)
    cut = np.repeat(np.arange(len(units)), counts)
    d = d_cut[cut]
    up = sf >= d[:, None]
    code = up[:, 0].astype(np.int8) + 2 * up[:, 1] + 4 * up[:, 2]
    rep = np.flatnonzero(_CROSSES[code])
    if rep.size == 0:
        z = np.zeros(0, dtype=np.int64)
        return Segments(units[0], d_cut, z, np.zeros((0, 3)), np.zeros((0, 3)), z, z, z), units
    corners = _corners(f, sf, rep, code[rep], d[rep])
    return _segments_from(vertices, units[0], d_cut, corners, face_ids[rep], cut[rep]), units


def _corner_distances(vertices: np.ndarray, f: np.ndarray, units: list, counts) -> np.ndarray:
    """(F, 3) n . x of the corners of faces f, cut by cut (`counts` faces each, its unit normal):
    the corners' rows gathered once and each cut's rows multiplied alone, not every vertex per
    cut. A row's product does not depend on the other rows when the vertices are C-ordered
    float64 rows like the gathered ones (the same product kernel): the bits of (v @ n)[f].
    Other layouts take the product another way: for them, every vertex per cut as before."""
    if not (vertices.dtype == np.float64 and vertices.flags.c_contiguous):
        ends = counts.cumsum()
        return np.concatenate([np.take(vertices @ n, f[lo:hi]) for n, lo, hi in zip(units, ends - counts, ends)])
    corners = vertices.take(f.reshape(-1), axis=0)
    sf = np.empty(len(corners))
    lo = 0
    for n, hi in zip(units, (3 * counts.cumsum()).tolist()):
        np.matmul(corners[lo:hi], n, out=sf[lo:hi])
        lo = hi
    return sf.reshape(-1, 3)


def _corners(f: np.ndarray, sf: np.ndarray, rep: np.ndarray, code: np.ndarray, d) -> tuple:
    """Of each crossed face rep[i] (its corner code, plane offset d): the vertex ids a, b, c in
    segment order (_ORDER) and their signed distances to the plane."""
    order = _ORDER[code]
    base = 3 * rep
    at, nxt, last = base + order[:, 0], base + order[:, 1], base + order[:, 2]
    ff, ss = f.reshape(-1), sf.reshape(-1)
    return ff[at], ff[nxt], ff[last], ss[at] - d, ss[nxt] - d, ss[last] - d


def _segments_from(v, n, offsets, corners: tuple, face, plane: np.ndarray | None = None) -> Segments:
    """Segments from each crossed face's corners in segment order (`_corners`) and their signed
    distances to its plane (`plane`: each segment's plane index, default 0): from edge a-b
    to edge a-c, which orients them by the face's vertex order (equivalent to (p1 - p0) x n .
    face normal > 0 but also defined for zero-length segments where a vertex lies on the plane)."""
    a, b, c, sa, sb, sc = corners
    pa = v.take(a, axis=0)
    p0 = pa + (sa / (sa - sb))[:, None] * (v.take(b, axis=0) - pa)  # on edge a-b
    p1 = pa + (sa / (sa - sc))[:, None] * (v.take(c, axis=0) - pa)  # on edge a-c
    nv = np.int64(len(v))
    e0 = np.minimum(a, b) * nv + np.maximum(a, b)
    e1 = np.minimum(a, c) * nv + np.maximum(a, c)
    plane = np.zeros(len(a), dtype=np.int64) if plane is None else plane
    return Segments(n, offsets, plane, p0, p1, face, e0, e1)


def slice_with_pymeshlab(vertices: np.ndarray, faces: np.ndarray, normal, offsets) -> Segments:
    """Reference cut through MeshLab's planar section filter, one plane per call.

    Segments carry no face or edge ids (the filter does not report them), so loops built from
    them are joined by position; orientation is MeshLab's own."""
    import pymeshlab

    n = unit_normal(normal)
    offsets = np.asarray(offsets, dtype=np.float64).reshape(-1)
    ms = pymeshlab.MeshSet()
    ms.add_mesh(
        pymeshlab.Mesh(vertex_matrix=np.asarray(vertices, dtype=np.float64), face_matrix=np.asarray(faces, dtype=np.int32))
    )
    base = ms.current_mesh_id()
    planes, p0s, p1s = [], [], []
    for k, d in enumerate(offsets):
        ms.set_current_mesh(base)
        ms.generate_polyline_from_planar_section(
            planeaxis="Custom Axis", customaxis=n, planeoffset=float(d), relativeto="Origin"
        )
        section = ms.current_mesh()
        if section.id() == base:
            continue
        pv = np.array(section.vertex_matrix(), dtype=np.float64)
        ev = np.array(section.edge_matrix(), dtype=np.int64).reshape(-1, 2)
        ms.delete_current_mesh()
        if len(ev) == 0:
            continue
        planes.append(np.full(len(ev), k, dtype=np.int64))
        p0s.append(pv[ev[:, 0]])
        p1s.append(pv[ev[:, 1]])
    if not planes:
        z = np.zeros(0, dtype=np.int64)
        return Segments(n, offsets, z, np.zeros((0, 3)), np.zeros((0, 3)), z, None, None)
    plane = np.concatenate(planes)
    return Segments(
        n, offsets, plane, np.concatenate(p0s), np.concatenate(p1s), np.full(len(plane), -1, dtype=np.int64), None, None
    )
