"""Is a point inside a triangle mesh? Ray parity along +X, +Y and +Z, majority vote, so a few
holes or loose parts (scans, separately modelled hands) do not flip the answer.

Triangles are binned once per axis into a 2-D grid across the ray, so a query only tests the
triangles in its cell (vectorized; no per-point Python loop). The bins are one counting pass
(the cell ids are small integers: numpy's radix sort), and a query computes the depth along the
ray only of the (point, triangle) pairs whose triangle surrounds the point across it."""
from __future__ import annotations

import numpy as np

from lazyrig.memo import remembered
from lazyrig.mesh.thresholds import MESH_THRESHOLDS as TOL

GRID = TOL.inside_grid  # cells per side of each axis's bins
# Cell ids fit 16 bits for any usual grid: their stable sort is then numpy's radix sort.
CELL_DTYPE = np.int16 if GRID * GRID <= np.iinfo(np.int16).max else np.int64
AXIS_PLANES = ((1, 2), (2, 0), (0, 1))  # per ray axis, the two in-plane axes (u, v) across it
BIN_ARRAYS = ("lo", "cell", "tri_ids", "ptr")  # what one axis's bins are
AXIS_ORDER = np.array([[1, 2, 0], [2, 0, 1], [0, 1, 2]])  # rows u, v, along; column: the ray axis
# Per ray axis, rows of InsideTester.coords (row 3 k + c: corner k's coordinate c; rows 9 + c and
# 12 + c: the triangle's smallest and largest coordinate c): its corners across the ray (u, v of
# a, b, c), their depths along it, and the triangle's box across it (u low, u high, v low, v high).
COORD_ROWS = 3 * 3 + 3 + 3  # rows of InsideTester.coords
CORNER_ROWS = np.array([[3 * k + c for k in range(3) for c in AXIS_PLANES[a]] for a in range(3)])
DEPTH_ROWS = np.array([[3 * k + a for k in range(3)] for a in range(3)])
BOX_ROWS = np.array([[3 * 3 + u, 3 * 4 + u, 3 * 3 + v, 3 * 4 + v] for u, v in AXIS_PLANES])
CELL_OFFSET = np.arange(3)[:, None] * (GRID * GRID)  # axis a's cells follow the earlier axes' in one table
# The two axes whose rays are cast first while a grid is still unbuilt (each grid is binned when first needed):
# across an upright working frame (x and z); the vertical ray's grid, the whole footprint of the body, only
# where those two disagree. Not tuning: any two rays first give the same majority of three.
FIRST_AXES = (0, 2)


def _lowest(x: np.ndarray) -> np.ndarray:
    """Per row of (N, 3) the smallest entry (exact: three columns, no per-row reduction)."""
    return np.minimum(np.minimum(x[:, 0], x[:, 1]), x[:, 2])


def _highest(x: np.ndarray) -> np.ndarray:
    """Per row of (N, 3) the largest entry."""
    return np.maximum(np.maximum(x[:, 0], x[:, 1]), x[:, 2])


def _grid_frame(lu: np.ndarray, hu: np.ndarray, lv: np.ndarray, hv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(lo, cell) of one axis's grid from its triangles' lows and highs across it: the least low
    (every corner's least coordinate), and GRID cells over the span to the greatest high."""
    lo = np.array([lu.min(), lv.min()])
    return lo, np.maximum((np.array([hu.max(), hv.max()]) - lo) / GRID, 1e-12)


def _cell_index(x: np.ndarray, lo: float, cell: float) -> np.ndarray:
    """Grid cell of coordinates x along one in-plane axis (clamped to the grid)."""
    out = ((x - lo) / cell).astype(np.int64)
    return np.minimum(np.maximum(out, 0, out=out), GRID - 1, out=out)  # np.clip's ints, without its overhead


class _AxisGrid:
    """Triangles binned by their bounding box in the plane across one axis."""

    def __init__(self, tri: np.ndarray, axis: int, low: np.ndarray | None = None, high: np.ndarray | None = None):
        """Bin the triangles across `axis` into a GRID x GRID grid; `low`, `high` (3, T): each
        triangle's smallest and largest coordinates when made already (`InsideTester.coords`'
        rows: the same values, min and max being exact), else made from `tri`."""
        self.axis = axis
        self.u, self.v = AXIS_PLANES[axis]
        if low is None or high is None:
            tu, tv = tri[:, :, self.u], tri[:, :, self.v]
            lu, hu, lv, hv = _lowest(tu), _highest(tu), _lowest(tv), _highest(tv)
        else:
            lu, hu, lv, hv = low[self.u], high[self.u], low[self.v], high[self.v]
        self.lo, self.cell = _grid_frame(lu, hu, lv, hv)
        iu0 = self._index(lu, 0)
        iu1 = self._index(hu, 0)
        iv0 = self._index(lv, 1)
        iv1 = self._index(hv, 1)
        nu, nv = iu1 - iu0 + 1, iv1 - iv0 + 1
        count = nu * nv
        tid = np.repeat(np.arange(len(tri)), count)  # one entry per (triangle, cell of its box)
        # (np.take, not [tid]: integer gathers, the same values at half the cost of an index)
        k = np.arange(len(tid)) - np.take(np.cumsum(count) - count, tid)  # the entry's place in its triangle's box
        dv, du = np.divmod(k, np.take(nu, tid))
        # cell (iu0 + du) * GRID + (iv0 + dv), by integers: per-triangle values gathered, not repeated
        cells = (np.take(iu0 * GRID + iv0, tid) + du * GRID + dv).astype(CELL_DTYPE)
        order = np.argsort(cells, kind="stable")  # within a cell, triangles stay in index order
        self.tri_ids = np.take(tid, order)
        self.ptr = np.zeros(GRID * GRID + 1, dtype=np.int64)
        np.cumsum(np.bincount(cells, minlength=GRID * GRID), out=self.ptr[1:])

    @classmethod
    def restored(cls, axis: int, lo: np.ndarray, cell: np.ndarray, tri_ids: np.ndarray, ptr: np.ndarray,
                 n_tri: int) -> "_AxisGrid":
        """The bins of an earlier build (`InsideTester.arrays`), checked to fit `n_tri` triangles
        (ValueError otherwise)."""
        lo, cell = np.asarray(lo, dtype=np.float64), np.asarray(cell, dtype=np.float64)
        tri_ids, ptr = np.asarray(tri_ids, dtype=np.int64), np.asarray(ptr, dtype=np.int64)
        if lo.shape != (2,) or cell.shape != (2,) or ptr.shape != (GRID * GRID + 1,) or tri_ids.ndim != 1 \
                or ptr[0] != 0 or ptr[-1] != len(tri_ids) or np.any(np.diff(ptr) < 0) \
                or (len(tri_ids) and (tri_ids.min() < 0 or tri_ids.max() >= n_tri)):
            raise ValueError("inside-test bins that do not fit the mesh")
        grid = cls.__new__(cls)
        grid.axis = axis
        grid.u, grid.v = AXIS_PLANES[axis]
        grid.lo, grid.cell, grid.tri_ids, grid.ptr = lo, cell, tri_ids, ptr
        return grid

    def _index(self, x: np.ndarray, k: int) -> np.ndarray:
        """Grid cell of coordinates x along in-plane axis k (clamped to the grid)."""
        return _cell_index(x, self.lo[k], self.cell[k])

    def candidates(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(point index, triangle index) pairs sharing a cell."""
        cu = self._index(points[:, self.u], 0)
        cv = self._index(points[:, self.v], 1)
        c = cu * GRID + cv
        start, stop = self.ptr[c], self.ptr[c + 1]
        n = stop - start
        pi = np.repeat(np.arange(len(points)), n)
        k = np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n)
        return pi, self.tri_ids[np.repeat(start, n) + k]


class InsideTester:
    """Reusable inside test for one mesh."""

    def __init__(self, vertices: np.ndarray, faces: np.ndarray, bins: dict | None = None):
        """Triangles and one grid per axis, built once (or `bins`, the `arrays` of an earlier
        build of the same mesh: ValueError when they do not fit it)."""
        v = np.asarray(vertices, dtype=np.float64)
        f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
        self.coords = np.empty((COORD_ROWS, len(f)))  # corners' coordinates, then per coordinate low and high
        corners, low, high = self.coords[:3 * 3], self.coords[3 * 3:3 * 4], self.coords[3 * 4:]
        columns, corner_ids = np.ascontiguousarray(v.T), np.ascontiguousarray(f.T)  # whole rows: contiguous gathers
        for k in range(3):
            for c in range(3):
                np.take(columns[c], corner_ids[k], out=corners[3 * k + c])
        for c in range(3):
            np.minimum(np.minimum(corners[c], corners[3 + c], out=low[c]), corners[3 * 2 + c], out=low[c])
            np.maximum(np.maximum(corners[c], corners[3 + c], out=high[c]), corners[3 * 2 + c], out=high[c])
        scale = float(np.array([np.ptp(x) for x in columns]).max()) if len(v) else 1.0  # per column: an axis-0 reduction over three is slow
        self.jitter = np.array([0.7071e-7, 0.3183e-7, 0.5772e-7]) * (scale or 1.0)  # keeps rays off shared edges
        self._grids: list[_AxisGrid | None] = [None] * 3  # each axis's bins, made when first needed (`grid`)
        if bins is not None:
            self._grids = [_AxisGrid.restored(a, *(bins[f"{a}_{k}"] for k in BIN_ARRAYS), n_tri=len(self.coords[0]))
                           for a in range(3)]
        self._join_grids()

    def grid(self, axis: int) -> _AxisGrid:
        """Axis `axis`'s bins, binned on first use (a few queried points need only some of them)."""
        if self._grids[axis] is None:
            self._grids[axis] = _AxisGrid(self.tri, axis, self.coords[3 * 3:3 * 4], self.coords[3 * 4:])
            self._join_grids()
        return self._grids[axis]

    @property
    def grids(self) -> list[_AxisGrid]:
        """The three axes' bins (each made now where not yet)."""
        return [self.grid(a) for a in range(3)]

    def _join_grids(self) -> None:
        """The grids made as one list of cells (axis a's after the earlier axes'; an unmade one's
        cells empty), their triangle ids one array (each grid's a view of it)."""
        made = [g for g in self._grids if g is not None]
        self.lo = np.array([(0.0, 0.0) if g is None else g.lo for g in self._grids])
        self.cell = np.array([(1.0, 1.0) if g is None else g.cell for g in self._grids])
        sizes = np.cumsum([0] + [0 if g is None else len(g.tri_ids) for g in self._grids])
        self.ptr = np.concatenate([np.full(GRID * GRID, off) if g is None else g.ptr[:-1] + off
                                   for g, off in zip(self._grids, sizes)] + [sizes[-1:]])
        self.tri_ids = np.concatenate([g.tri_ids for g in made]) if made else np.zeros(0, dtype=np.int64)
        for g, s0, s1 in zip(self._grids, sizes, sizes[1:]):
            if g is not None:
                g.tri_ids = self.tri_ids[s0:s1]

    def cell_members(self, axis: int, point: np.ndarray) -> np.ndarray:
        """The triangle ids axis `axis`'s bins list in `point`'s cell, ascending (their stable order):
        the grid's where made, else each triangle whose box's cells hold that cell (the binning's own
        rule, by the same cell arithmetic), with no grid made for one ray."""
        if self._grids[axis] is not None:
            return self._grids[axis].candidates(np.asarray(point, dtype=np.float64).reshape(1, 3))[1]
        u, v = AXIS_PLANES[axis]
        lu, hu, lv, hv = self.coords[3 * 3 + u], self.coords[3 * 4 + u], self.coords[3 * 3 + v], self.coords[3 * 4 + v]
        lo, cell = _grid_frame(lu, hu, lv, hv)
        p = np.asarray(point, dtype=np.float64).reshape(1, 3)
        cu, cv = _cell_index(p[:, u], lo[0], cell[0])[0], _cell_index(p[:, v], lo[1], cell[1])[0]
        return np.flatnonzero((_cell_index(lu, lo[0], cell[0]) <= cu) & (cu <= _cell_index(hu, lo[0], cell[0]))
                              & (_cell_index(lv, lo[1], cell[1]) <= cv) & (cv <= _cell_index(hv, lo[1], cell[1])))

    @property
    def tri(self) -> np.ndarray:
        """(T, 3, 3) the triangles' corners (a view of `coords`)."""
        return self.coords[:3 * 3].T.reshape(-1, 3, 3)

    def arrays(self) -> dict:
        """The bins as named arrays (what `bins` takes back): a cache keeps them with the mesh."""
        return {f"{g.axis}_{k}": getattr(g, k) for g in self.grids for k in BIN_ARRAYS}

    def _cells(self, q: np.ndarray) -> np.ndarray:
        """(3 P,) each ray's cell in the joined table: ray a * P + i is point i along axis a, `q`
        (3, 3, P) its coordinates across (u, v) and along each axis."""
        cu = ((q[0] - self.lo[:, :1]) / self.cell[:, :1]).astype(np.int64)
        cv = ((q[1] - self.lo[:, 1:]) / self.cell[:, 1:]).astype(np.int64)
        np.minimum(np.maximum(cu, 0, out=cu), GRID - 1, out=cu)  # np.clip's ints, without its overhead
        np.minimum(np.maximum(cv, 0, out=cv), GRID - 1, out=cv)
        return (cu * GRID + cv + CELL_OFFSET).ravel()

    def _pairs(self, c: np.ndarray, rays: np.ndarray, n_pts: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(ray, pairs per ray, triangle, where each axis's pairs start and end) of the (ray,
        triangle) pairs sharing a cell, for the rays `rays` (ascending, so axis by axis) of cells `c`."""
        start = self.ptr[c[rays]]
        n = self.ptr[c[rays] + 1] - start
        ri = np.repeat(rays, n)
        ends = np.cumsum(n)
        tri = self.tri_ids[np.arange(len(ri)) + np.repeat(start - (ends - n), n)]
        axis_ends = np.concatenate(([0], ends))[np.searchsorted(rays, np.arange(4) * n_pts)]
        return ri, n, tri, axis_ends

    def _rows(self, rows: np.ndarray, tri: np.ndarray, ends: np.ndarray) -> np.ndarray:
        """(R, pairs) `rows[a]` of `coords` for the pairs of each axis a (tri[ends[a]:ends[a + 1]])."""
        flat, at = self.coords.reshape(-1), rows[:, :, None] * self.coords.shape[1]  # row r starts at r * T
        return np.concatenate([np.take(flat, at[a] + tri[ends[a]:ends[a + 1]]) for a in range(3)], axis=1)

    def _odd(self, q: np.ndarray, c: np.ndarray, rays: np.ndarray, odd: np.ndarray) -> None:
        """Add to `odd` (3 P,) 1 for each ray of `rays` (ascending) that crosses the surface an odd
        number of times; `q` (3, 3 P) the rays' coordinates across (u, v) and along."""
        ri, _, tri, ends = self._pairs(c, rays, len(c) // 3)
        qu, qv = q[0][ri], q[1][ri]
        u0, u1, v0, v1 = self._rows(BOX_ROWS, tri, ends)
        # a triangle whose box across the ray misses the point cannot surround it
        near = np.flatnonzero((u0 <= qu) & (qu <= u1) & (v0 <= qv) & (qv <= v1))
        tri, ri, qu, qv, ends = tri[near], ri[near], qu[near], qv[near], np.searchsorted(near, ends)
        au, av, bu, bv, cu, cv = self._rows(CORNER_ROWS, tri, ends)
        e0 = (bu - au) * (qv - av) - (bv - av) * (qu - au)  # signed areas of the point against each edge
        e1 = (cu - bu) * (qv - bv) - (cv - bv) * (qu - bu)
        e2 = (au - cu) * (qv - cv) - (av - cv) * (qu - cu)
        low, high = np.minimum(np.minimum(e0, e1), e2), np.maximum(np.maximum(e0, e1), e2)
        hit = np.flatnonzero((low > 0) | (high < 0))  # the triangle surrounds the point across the ray
        # only those pairs: their depth along the ray
        e0, e1, e2, ri = e0[hit], e1[hit], e2[hit], ri[hit]
        aa, ba, ca = self._rows(DEPTH_ROWS, tri[hit], np.searchsorted(hit, ends))
        area = e0 + e1 + e2
        ok = np.abs(area) > 0
        depth = (e1 * aa + e2 * ba + e0 * ca) / np.where(ok, area, 1.0)
        cross = ok & (depth > q[2][ri])
        odd += np.bincount(ri[cross], minlength=len(odd)) % 2

    def __call__(self, points: np.ndarray) -> np.ndarray:
        """(P,) bool: inside by the majority of the three axis rays (each an odd number of
        crossings). Each point's two rays with the fewest candidate triangles are cast first (the
        FIRST_AXES' while a grid is unmade), its third only where those two disagree: the same
        majority, with less pair work (and the third grid made only then)."""
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 3) + self.jitter
        if len(pts) == 0:
            return np.zeros(0, dtype=bool)
        n_pts = len(pts)
        q3 = pts.T[AXIS_ORDER]  # (u, v, along) x axis x point
        q = q3.reshape(3, -1)
        if any(g is None for g in self._grids):
            for a in FIRST_AXES:
                self.grid(a)
            c = self._cells(q3)
            third = next(a for a in range(3) if a not in FIRST_AXES)
            last = third * n_pts + np.arange(n_pts)
        else:
            c = self._cells(q3)
            load = (self.ptr[c + 1] - self.ptr[c]).reshape(3, n_pts)
            last = np.argmax(load, axis=0) * n_pts + np.arange(n_pts)  # each point's busiest ray, cast last
        first = np.ones(3 * n_pts, dtype=bool)
        first[last] = False
        odd = np.zeros(3 * n_pts, dtype=np.int64)
        self._odd(q, c, np.flatnonzero(first), odd)
        votes = odd.reshape(3, n_pts).sum(axis=0)
        split = np.flatnonzero(votes == 1)
        if len(split):
            if any(g is None for g in self._grids):
                for a in range(3):  # the third axis's bins, made now
                    self.grid(a)
                c = self._cells(q3)
            self._odd(q, c, np.sort(last[split]), odd)
            votes = odd.reshape(3, n_pts).sum(axis=0)
        return votes >= 2


def prepared_inside_tester(prepared) -> InsideTester:
    """The inside test of a prepared mesh's working surface, built once per prepared mesh."""
    return remembered(prepared, "inside_tester", lambda: InsideTester(prepared.work_vertices, prepared.work_faces))


def inside_mesh(vertices: np.ndarray, faces: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(P,) bool: True where at least two of the three axis rays see an odd number of crossings."""
    return InsideTester(vertices, faces)(points)
