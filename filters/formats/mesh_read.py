"""The user's mesh exactly as given, read at rig time by the reader the format registry names
for its extension (see :mod:`.source_mesh`), and carried onto the welded mesh.

Nothing is cached: the source is re-read from the file, and only used when its sha256 is the one
the preparation saw.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lazyrig.formats.registry import reader
from lazyrig.formats.source_mesh import SourceMesh
from lazyrig.mesh.nearest import kd_tree
from lazyrig.row_hash import row_hash

PYMESHLAB_SUFFIX = ".ply"  # whose reader (pymeshlab) takes any other extension, as it always did


def read_source_mesh(path: str) -> SourceMesh:
    """The mesh at `path` with everything the user gave (see lazyrig.formats.source_mesh)."""
    p = Path(path)
    return reader("mesh", p, fallback=PYMESHLAB_SUFFIX)(p)


@dataclass(frozen=True, eq=False)
class Transfer:
    """Per source vertex, the welded (prepared) input vertex it takes its skin from."""

    nearest: np.ndarray  # (V_source,) int64 into the prepared input vertices
    distance: np.ndarray  # (V_source,) float64, input units


def transfer_map(source_vertices: np.ndarray, welded_vertices: np.ndarray) -> Transfer:
    """Nearest welded vertex of every source vertex. Welding only merged vertices at one
    position, so every referenced source vertex finds its own at distance 0, and the split
    copies of a UV seam find the same one: identical weights on both sides of the seam. Those
    are found by their exact coordinates (`_identical_rows`); only the rest (none, usually)
    are looked up in a cKDTree, which would have given each exact one the same answer."""
    src = np.asarray(source_vertices, dtype=np.float64)
    welded = np.asarray(welded_vertices, dtype=np.float64)
    near = _identical_rows(src, welded)
    dist = np.zeros(len(src))
    rest = np.flatnonzero(near < 0)
    if rest.size:
        tree = kd_tree(welded, balanced_tree=False, compact_nodes=False)
        dist[rest], near[rest] = tree.query(src[rest])
    return Transfer(near, dist)


def _identical_rows(points: np.ndarray, table: np.ndarray) -> np.ndarray:
    """Per row of `points` (N, 3), the row of `table` (M, 3) with the same coordinates, or -1
    where there is none, or more than one (a nearest-point search must then decide) or the row
    is not finite. By a hash of the coordinates' bits (+ 0.0: -0.0 is 0.0), each hit checked."""
    if len(table) == 0:
        return np.full(len(points), -1, dtype=np.int64)
    p_key, t_key = (np.ascontiguousarray(a + 0.0) for a in (points, table))  # one zero: equal values, equal bits
    p_bits, t_bits = p_key.view(np.int64), t_key.view(np.int64)
    p_hash, t_hash = row_hash(p_key), row_hash(t_key)
    order = np.argsort(t_hash, kind="stable")
    sorted_hash = t_hash[order]
    at = np.minimum(np.searchsorted(sorted_hash, p_hash), len(table) - 1)
    found = order[at].astype(np.int64)
    unique = np.ones(len(table), dtype=bool)
    unique[1:] = sorted_hash[1:] != sorted_hash[:-1]
    unique[:-1] &= sorted_hash[:-1] != sorted_hash[1:]
    ok = (sorted_hash[at] == p_hash) & unique[at] & (t_bits[found] == p_bits).all(axis=1)
    ok &= np.isfinite(points).all(axis=1)
    return np.where(ok, found, -1)
