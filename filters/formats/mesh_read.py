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
    """Nearest welded vertex of every source vertex (cKDTree). Welding only merged vertices at
    one position, so every referenced source vertex finds its own at distance 0, and the split
    copies of a UV seam find the same one: identical weights on both sides of the seam."""
    from scipy.spatial import cKDTree

    tree = cKDTree(np.asarray(welded_vertices, dtype=np.float64), balanced_tree=False, compact_nodes=False)
    d, near = tree.query(np.asarray(source_vertices, dtype=np.float64))
    return Transfer(near.astype(np.int64), d)
