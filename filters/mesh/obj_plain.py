"""A plain triangle OBJ read and cleaned in numpy, exactly as pymeshlab reads and cleans it,
so the common case needs no pymeshlab (0.23 s to import, 0.07 s to read 27k faces).

"Plain": every line is a vertex ("v x y z"), a texture coordinate, a normal, a group, object,
material, smoothing or comment line, or a triangle of positive indices. Anything else (polygons,
negative indices, colours, lines, curves) returns None, and pymeshlab reads the file as before.
The cleaning follows vcglib's filters in their order: duplicate vertices merged into the first
of equal position (with the faces that thereby repeat a vertex), null faces (zero cross product)
dropped, and the unreferenced vertices left to `io.clean_arrays`, which the reader runs after;
a mesh with duplicate faces returns None too, because which copy vcglib keeps is not specified.
"""
from __future__ import annotations

import re
import warnings

import numpy as np

from lazyrig.formats.decimals import plain_decimals
from lazyrig.row_hash import row_hash

_NEWLINE, _SPACE, _TAB = b"\n \t"  # file format: line and token separators
_VERTEX_BYTES = b"0123456789+-.eE \t\r\nv"  # file format: every byte a plain vertex line may hold
_FACE_BYTES = b"0123456789/ \t\r\nf"  # file format: every byte a plain face line may hold
POSITION_COLUMNS = 3  # file format: x y z
_KEY_LIMIT = 2_000_000  # not tuning: V**3 stays within int64 below this many vertices


def _line_spans(data: bytes) -> tuple[np.ndarray, np.ndarray]:
    """Start and end (exclusive, before the newline) of every line."""
    arr = np.frombuffer(data, dtype=np.uint8)
    newline = np.flatnonzero(arr == _NEWLINE)
    starts = np.concatenate([[0], newline + 1])
    ends = np.append(newline, len(arr))
    keep = starts < ends
    return starts[keep], ends[keep]


# A line that is neither geometry we read nor one we may ignore (a polygon's kind is checked later).
_OTHER_LINE = re.compile(rb"^(?!v[ \t]|f[ \t]|vt[ \t]|vn[ \t]|[gos](?:[ \t]|\r?$)|usemtl[ \t]|mtllib[ \t]|#|[ \t]*\r?$)", re.M)


def _kind_blocks(data: bytes) -> tuple[bytes, int, bytes, int, bytes] | None:
    """The vertex lines and the face lines joined, with their counts, and the other lines joined;
    None for a line of any other kind than the plain ones."""
    starts, ends = _line_spans(data)
    arr = np.frombuffer(data, dtype=np.uint8)
    first = arr[starts]
    second = arr[np.minimum(starts + 1, len(arr) - 1)]
    blank2 = ((second == _SPACE) | (second == _TAB)) & (starts + 1 < ends)
    is_v = (first == ord("v")) & blank2
    is_f = (first == ord("f")) & blank2
    rest = _joined(data, starts, ends, ~(is_v | is_f))
    if _OTHER_LINE.search(rest):
        return None
    return _joined(data, starts, ends, is_v), int(is_v.sum()), _joined(data, starts, ends, is_f), int(is_f.sum()), rest


def _joined(data: bytes, starts: np.ndarray, ends: np.ndarray, mask: np.ndarray) -> bytes:
    """The lines under `mask`, newline-joined, copied run by run of consecutive lines."""
    edge = np.diff(np.concatenate([[0], mask.view(np.int8), [0]]))
    first, stop = np.flatnonzero(edge == 1), np.flatnonzero(edge == -1)
    return b"\n".join(data[starts[i] : ends[j - 1]] for i, j in zip(first, stop))


def _tokens_per_line(block: bytes) -> np.ndarray:
    """How many blank-separated tokens each line of a newline-joined block holds: the token
    starts before each newline, found by one sorted search (no running count over the bytes)."""
    arr = np.frombuffer(block, dtype=np.uint8)
    solid = arr > _SPACE
    begins = np.empty(len(arr), dtype=bool)
    begins[:1] = solid[:1]
    np.greater(solid[1:], solid[:-1], out=begins[1:])  # solid after a blank: a token starts
    starts = np.flatnonzero(begins)
    at_ends = np.append(np.searchsorted(starts, np.flatnonzero(arr == _NEWLINE)), len(starts))
    return np.diff(at_ends, prepend=0).astype(np.int64)


def _each_line_holds(block: bytes, k: int) -> bool:
    """Whether every line of a newline-joined block holds exactly k blank-separated tokens:
    (_tokens_per_line(block) == k).all() without placing each token in its line. With k tokens
    per line there are k L starts (L lines), and the line j holds starts k j .. k j + k - 1 (they
    are in order); conversely when each such group's first start follows line j's opening and
    its last precedes line j's end, each line holds its group (the k starts between) and no
    other start."""
    arr = np.frombuffer(block, dtype=np.uint8)
    solid = arr > _SPACE
    begins = np.empty(len(arr), dtype=bool)
    begins[:1] = solid[:1]
    np.greater(solid[1:], solid[:-1], out=begins[1:])
    starts = np.flatnonzero(begins)
    newline = np.flatnonzero(arr == _NEWLINE)
    lines = len(newline) + 1
    if len(starts) != k * lines:
        return False
    if k == 0:
        return True
    opens = np.concatenate([[-1], newline])  # line j runs between opens[j] and ends[j]
    ends = np.append(newline, len(arr))
    return bool((starts[::k] > opens).all() and (starts[k - 1 :: k] < ends).all())


def _numbers(block: bytes, dtype, count: int) -> np.ndarray | None:
    """The `count` numbers of a block in one numpy parse; None if any token is not one."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        try:
            values = np.fromstring(block, dtype=dtype, sep=" ")
        except (ValueError, DeprecationWarning):
            return None
    return values if values.size == count else None


def read_plain_obj(data: bytes) -> tuple[np.ndarray, np.ndarray] | None:
    """(vertices (V, 3) float64, triangles (T, 3) int64, 0-based) of a plain OBJ as pymeshlab
    loads it (a triangle repeating a vertex index is skipped), or None."""
    read = plain_obj_and_rest(data)
    return None if read is None else read[:2]


def plain_obj_and_rest(data: bytes) -> tuple[np.ndarray, np.ndarray, bytes] | None:
    """read_plain_obj's arrays and the file's other lines (neither vertex nor face) joined: a
    few comment or group lines, or the texture coordinates, normals and materials it skips."""
    blocks = _kind_blocks(data)
    if blocks is None:
        return None
    vblock, n_vertices, fblock, n_faces, rest = blocks
    if n_vertices == 0 or n_faces == 0 or fblock.translate(None, _FACE_BYTES):
        return None
    if vblock.count(b"v") != n_vertices or fblock.count(b"f") != n_faces:
        return None
    if not (_each_line_holds(vblock, POSITION_COLUMNS + 1) and _each_line_holds(fblock, 4)):
        return None  # every vertex line "v x y z", every face line "f" and three corners
    vtext = vblock.replace(b"v", b" ")
    vertices = plain_decimals(vtext)  # the bits np.fromstring gives, faster; None for what it leaves to numpy
    if vertices is None or vertices.size != POSITION_COLUMNS * n_vertices:
        # (plain_decimals read only bytes of _VERTEX_BYTES but "v": the block's own check is needed only here)
        if vblock.translate(None, _VERTEX_BYTES):
            return None
        vertices = _numbers(vtext, np.float64, POSITION_COLUMNS * n_vertices)
    corners = re.sub(rb"/[^\s]*", b"", fblock) if b"/" in fblock else fblock  # no texture or normal indices: no pass
    indices = _numbers(corners.replace(b"f", b" "), np.int64, 3 * n_faces)
    if vertices is None or indices is None:
        return None
    if (indices < 1).any() or (indices > n_vertices).any():
        return None
    faces = indices.reshape(-1, 3) - 1
    repeated = (faces[:, 0] == faces[:, 1]) | (faces[:, 1] == faces[:, 2]) | (faces[:, 0] == faces[:, 2])
    return vertices.reshape(-1, POSITION_COLUMNS), np.compress(~repeated, faces, axis=0), rest


def _grouped_by_hash(key: np.ndarray):
    """(order, rows in that order, group starts) with equal rows of `key` (finite, zeros of one
    sign: equal values have equal bits) consecutive and in row order, by a stable sort of one
    64-bit hash of each row's bits; (None, None, None) when two different rows share a hash."""
    h = row_hash(key)
    # Each hash with its low bits replaced by the row's index, sorted by value: rows of one
    # (shortened) hash consecutive and in row order, as a stable sort by hash puts them, by
    # numpy's plain sort (several times faster); two different rows that share the shortened
    # hash are caught below like a full collision.
    shift = max(1, (len(h) - 1).bit_length())
    packed = np.sort(((h >> shift) << shift) | np.arange(len(h), dtype=np.int64))
    order, hs = packed & ((1 << shift) - 1), packed >> shift
    ranked = np.take(key, order, axis=0)
    same_hash = hs[1:] == hs[:-1]
    ne = ranked[1:] != ranked[:-1]
    differ = ne[:, 0] | ne[:, 1] | ne[:, 2]  # .any(axis=1), column by column (a reduction over three is slow)
    if (same_hash & differ).any():
        return None, None, None
    return order, ranked, np.concatenate([[True], ~same_hash])


def _merge_duplicate_vertices(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """vcglib RemoveDuplicateVertex: equal positions (-0 equals 0) become the first of them, and
    the faces that then repeat a vertex are removed; vertex order kept."""
    key = np.ascontiguousarray(vertices + 0.0)  # -0.0 + 0.0 is +0.0, so the two zeros group together as vcglib's == does
    order, ranked, new_group = _grouped_by_hash(key)
    if order is None:  # two positions share a hash: group by sorting the coordinates
        order = np.lexsort(key.T[::-1])  # stable: equal positions stay in vertex order
        ranked = np.take(key, order, axis=0)
        new_group = np.concatenate([[True], (ranked[1:] != ranked[:-1]).any(axis=1)])
    first_of_group = order[np.flatnonzero(new_group)]
    target = np.empty(len(key), dtype=np.int64)
    target[order] = first_of_group[np.cumsum(new_group) - 1]
    faces = np.take(target, faces)
    ok = (faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2]) & (faces[:, 0] != faces[:, 2])
    return vertices, np.compress(ok, faces, axis=0)


def _has_duplicate_faces(faces: np.ndarray, n_vertices: int) -> bool:
    """Two faces on the same three vertices, in any order."""
    if n_vertices < _KEY_LIMIT:  # one int64 key per face: a 1-D sort instead of a row sort
        a, b, c = faces[:, 0], faces[:, 1], faces[:, 2]
        lo, hi = np.minimum(np.minimum(a, b), c), np.maximum(np.maximum(a, b), c)
        key = np.sort((lo * n_vertices + (a + b + c - lo - hi)) * n_vertices + hi)  # the sorted triple, column-wise
        return bool((key[1:] == key[:-1]).any())  # a repeated key (numpy's sort: faster than np.unique's hashing)
    triples = np.sort(faces, axis=1)
    return len(np.unique(triples, axis=0)) != len(triples)


def _drop_null_faces(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """vcglib RemoveZeroAreaFace: faces whose doubled area sqrt(x*x + y*y + z*z) of the cross
    product (p1 - p0) ^ (p2 - p0) is 0, computed in vcglib's operation order."""
    # Column by column (each coordinate and each corner a contiguous 1-D array): the same
    # products and differences, without strided (n, 3) columns.
    columns = np.ascontiguousarray(vertices.T)
    corners = [np.ascontiguousarray(faces[:, i]) for i in range(3)]
    a = [np.take(col, corners[1]) - np.take(col, corners[0]) for col in columns]
    b = [np.take(col, corners[2]) - np.take(col, corners[0]) for col in columns]
    cx = a[1] * b[2] - a[2] * b[1]
    cy = a[2] * b[0] - a[0] * b[2]
    cz = a[0] * b[1] - a[1] * b[0]
    return np.compress((cx * cx + cy * cy + cz * cz) > 0.0, faces, axis=0)


def clean_like_meshlab(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """The four pymeshlab cleaning filters of `read_working_mesh`, in numpy, but for the
    unreferenced vertices, which `io.clean_arrays` drops after it (order kept, as vcglib's
    filter); None where vcglib's result is not determined by the data (duplicate faces) or not
    finite."""
    if not np.isfinite(vertices).all():
        return None
    vertices, faces = _merge_duplicate_vertices(vertices, faces)
    if _has_duplicate_faces(faces, len(vertices)):
        return None
    return vertices, _drop_null_faces(vertices, faces)
