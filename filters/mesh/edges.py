"""A triangle mesh's directed edges as sorted keys, made once per prepared mesh for the skin's
three users of its adjacency: the trunk's surface graph (`skin.limits.trunk_other`), the
smoothing operator (`skin.smoothing.smoothing_step`) and the one-piece test
(`skin.loose.input_shells`). Each sorted the same face edges on its own (the smoothing's
sort of both directions, twice the keys, was the largest)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lazyrig.memo import forget, kept, remembered

KEY32_LIMIT = int(np.iinfo(np.uint32).max)  # not tuning: keys row * V + col up to this are sorted as uint32 (half the bytes, the same order)
WORK_EDGES = "work_edges"  # memo key (lazyrig.memo): the prepared mesh's EdgeKeys of its working faces


@dataclass(frozen=True, eq=False)
class EdgeKeys:
    """The directed edges (0, 1), (1, 2), (2, 0) of every face, as the sorted keys row * n + col
    (uint32 where n * n fits, else int64) split into their rows and columns."""

    rows: np.ndarray  # (3F,) each sorted key's row (key // n), in the keys' dtype
    cols: np.ndarray  # (3F,) its column (key % n)
    repeated: bool  # some directed edge is named twice (two faces turned alike over one edge, a face naming a vertex twice)
    symmetric: bool  # none repeated and every edge's reverse named (a closed, consistently turned surface)


def face_edges(faces: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """(3F,) rows and columns of the edges (0, 1), (1, 2), (2, 0), all faces' first edges first,
    as uint32 where n * n <= KEY32_LIMIT (every key row * n + col fits 32 bits)."""
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    g = f.astype(np.uint32) if n * n <= KEY32_LIMIT else f
    return np.concatenate([g[:, 0], g[:, 1], g[:, 2]]), np.concatenate([g[:, 1], g[:, 2], g[:, 0]])


def edge_keys(faces: np.ndarray, n: int) -> EdgeKeys:
    """The faces' directed edges over n vertices, sorted by row then column (`EdgeKeys`)."""
    rows, cols = face_edges(faces, n)
    kind = rows.dtype.type
    key = rows * kind(n) + cols
    key.sort()
    repeated = bool(np.any(key[1:] == key[:-1]))
    symmetric = False
    if not repeated:  # every reverse named: the reversed keys sorted are the keys themselves
        back = cols * kind(n) + rows
        back.sort()
        symmetric = bool(np.array_equal(back, key))
    r, c = np.divmod(key, kind(n))
    return EdgeKeys(r, c, repeated, symmetric)


def work_edges(prepared) -> EdgeKeys:
    """`edge_keys` of the prepared mesh's working faces, made once per mesh (lazyrig.memo)."""
    return remembered(prepared, WORK_EDGES, lambda: edge_keys(prepared.work_faces, len(prepared.work_vertices)))


def input_edges(prepared, last: bool = False) -> EdgeKeys | None:
    """`work_edges` where the input faces are the working faces (a body used as it came: prepare
    hands the one array on), else None (the caller sorts its own; also for a mesh without working
    faces). `last`: the caller is their last user (the smoothing step, made after the labels and the
    shells), so they are not kept past it (no memory held for the mesh's life)."""
    work = getattr(prepared, "work_faces", None)
    if work is None or prepared.input_faces is not work or len(prepared.input_vertices) != len(prepared.work_vertices):
        return None
    edges = work_edges(prepared)
    if last and kept(prepared, WORK_EDGES) is not None:  # (an owner the memo cannot hold kept nothing)
        forget(prepared, WORK_EDGES)
    return edges
