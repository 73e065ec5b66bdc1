"""Load a triangle mesh through pymeshlab (OBJ, PLY, STL, OFF; glTF/GLB and FBX through
lazyrig.formats.mesh_read, node transforms applied) and clean it; a plain triangle OBJ is read
and cleaned in numpy to the same arrays (`mesh.obj_plain`), without importing pymeshlab.

Cleaning removes duplicate and unreferenced vertices, duplicate and null (zero-area) faces,
and nothing else: separately modelled shells (a head, hands, eyes) are kept, because the
method needs them to be present. The input file is only read, never written.
"""
from __future__ import annotations

import hashlib
import os
import re
import time
import warnings
import weakref
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lazyrig.errors import InputError
from lazyrig.formats.mesh_read import read_source_mesh
from lazyrig.formats.registry import extensions, listing
from lazyrig.mesh.file_stamp import HASH_BLOCK, FileStamp
from lazyrig.mesh.obj_plain import clean_like_meshlab, plain_obj_and_rest

STL_HEADER = 80  # file format: a binary STL's header bytes ...
STL_PREAMBLE = 84  # ... then the triangle count (4 bytes)
STL_TRIANGLE = 50  # file format: bytes per binary STL triangle
PLACED_SUFFIXES = (".gltf", ".glb", ".fbx")  # read by the project's readers (node transforms, bind pose), not pymeshlab
EXPORT_ONLY_RECORDS = (b"vt", b"vn", b"usemtl")  # file format: what formats.obj_read keeps and obj_plain skips (looked for in its other lines: a comment holding one only costs the reuse)
AS_READ_KEPT = 4  # not tuning: OBJ paths whose as-read arrays are remembered (weakly: no memory held)
_AS_READ: dict[str, tuple] = {}  # path -> (FileStamp, weak refs to the vertices and faces read)


@dataclass(frozen=True, eq=False)
class LoadedMesh:
    """A cleaned triangle mesh in the input's own coordinates and units."""

    path: str
    sha256: str
    vertices: np.ndarray  # (V, 3) float64
    faces: np.ndarray  # (T, 3) int64
    faces_in: int  # faces as read, before cleaning
    stamp: FileStamp | None = None  # the stamp `sha256`'s bytes were read under, where settled (`_read_stamped`)


def file_sha256(path: str | os.PathLike) -> str:
    """Hex sha256 of the file's bytes (the cache key of a mesh)."""
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(HASH_BLOCK), b""):
            digest.update(block)
    return digest.hexdigest()


def check_readable(path: Path) -> None:
    """InputError unless `path` is a non-empty regular file with a mesh extension."""
    if not path.exists():
        raise InputError(str(path), "no such file")
    if not path.is_file():
        raise InputError(str(path), "not a regular file")
    if path.stat().st_size == 0:
        raise InputError(str(path), "file is empty")
    if path.suffix.lower() not in extensions("mesh"):
        raise InputError(str(path), f"unsupported mesh format {path.suffix!r}; use one of {listing('mesh')}")


_OBJ_FACE_LINE = re.compile(rb"^f[ \t]+([^\r\n#]*)", re.M)
_OBJ_VERTEX_LINE = re.compile(rb"^v[ \t]", re.M)
_OBJ_INDEX = re.compile(rb"(-?\d+)(?:/[^\s]*)?")
_NEWLINE, _SPACE, _TAB, _V, _F = b"\n \tvf"  # file format: the bytes that start OBJ vertex and face lines
_FACE_BYTES = b"0123456789-/ \t\r\nf"  # file format: every byte a plain face line may hold
# A face line the block parse could read otherwise than the per-line regex: a token starting
# with a slash, a sign inside a token or alone, a carriage return not ending the line.
_OBJ_ODD_FACE = re.compile(rb"(?:^|\s)/|[^\s]-|-(?!\d)|\r(?!\n|\Z)")


def _check_obj_indices(path: Path, data: bytes) -> None:
    """Face indices must name existing vertices (pymeshlab crashes on one that does not)."""
    try:
        found = _obj_lines_fast(data)
        if found is None:
            n_vertices, indices = _obj_lines_regex(data)
        else:
            n_vertices, indices = found
    except OverflowError:  # found by bench/fuzz_mesh_checks.py
        raise InputError(str(path), "a face index is too large for any mesh") from None
    if indices is None:
        return
    bad = (indices == 0) | (indices > n_vertices) | (indices < -n_vertices)
    if bad.any():
        first = int(indices[np.argmax(bad)])
        line = _line_of_index(data, first)
        raise InputError(str(path), f"face refers to vertex {first} but the file has {n_vertices} vertices", line)


def _obj_lines_regex(data: bytes) -> tuple[int, np.ndarray | None]:
    """Vertex count and the first index of every face token (None: no faces), by regex."""
    # bytes.count is ~5x faster than a regex scan on a 15 MB file (same lines: "v " or "v\t"
    # at the start of a line).
    n_vertices = data.count(b"\nv ") + data.count(b"\nv\t") + (data[:2] in (b"v ", b"v\t"))
    faces = b" ".join(_OBJ_FACE_LINE.findall(data))
    return n_vertices, (_face_indices(faces) if faces else None)


def _obj_lines_fast(data: bytes) -> tuple[int, np.ndarray | None] | None:
    """_obj_lines_regex from line starts found with numpy, the face lines parsed as blocks of
    consecutive lines; None (use the regex) when a face line holds anything but "f", digits,
    signs, slashes and blanks (a comment, a stray letter)."""
    arr = np.frombuffer(data, dtype=np.uint8)
    starts = np.flatnonzero(arr == _NEWLINE) + 1
    starts = np.concatenate([[0], starts[starts < len(arr)]]) if len(arr) else starts
    ends = np.append(starts[1:] - 1, len(arr))  # each line's end (its newline, or the file's end)
    c1 = arr[np.minimum(starts + 1, max(len(arr) - 1, 0))] if len(arr) else arr
    blank = ((c1 == _SPACE) | (c1 == _TAB)) & (starts + 1 < len(arr))
    head = arr[starts] if len(arr) else arr
    n_vertices = int(np.count_nonzero(blank & (head == _V)))
    is_face = blank & (head == _F)
    if not is_face.any():
        return n_vertices, None
    edge = np.diff(np.concatenate([[0], is_face.view(np.int8), [0]]))
    first, stop = np.flatnonzero(edge == 1), np.flatnonzero(edge == -1)  # runs of face lines [first, stop)
    block = b"\n".join(data[starts[i] : ends[j - 1]] for i, j in zip(first, stop))
    if block.translate(None, _FACE_BYTES) or block.count(b"f") != int(is_face.sum()):
        return None
    if (b"/" in block or b"-" in block or b"\r" in block) and _OBJ_ODD_FACE.search(block):
        return None
    if b"/" in block:
        block = re.sub(rb"/[^\s]*", b"", block)
    plain = block.translate(None, b"f")
    nonblank = np.frombuffer(plain, dtype=np.uint8) > _SPACE
    tokens = int(nonblank[0]) + int(np.count_nonzero(nonblank[1:] & ~nonblank[:-1])) if len(nonblank) else 0
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            indices = np.fromstring(plain, dtype=np.int64, sep=" ")
    except (ValueError, DeprecationWarning):
        return None
    return (n_vertices, indices) if indices.size == tokens and tokens else None


def _face_indices(faces: bytes) -> np.ndarray:
    """First (vertex) index of every face token; a numpy parse, the regex only as fallback."""
    plain = re.sub(rb"/[^\s]*", b"", faces)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            fast = np.fromstring(plain, dtype=np.int64, sep=" ")
        if fast.size == plain.count(b" ") + 1 - plain.count(b"  ") and fast.size:
            return fast
    except (ValueError, DeprecationWarning):
        pass
    return np.array(_OBJ_INDEX.findall(faces), dtype=np.int64)


def _line_of_index(data: bytes, index: int) -> int | None:
    """Line number of the first face line using vertex `index` (for the error message)."""
    token = re.compile(rb"(?<![\w/-])" + str(index).encode() + rb"(?![\w])")
    for match in _OBJ_FACE_LINE.finditer(data):
        if token.search(match.group(1)):
            return data.count(b"\n", 0, match.start()) + 1
    return None


def _check_off_indices(path: Path, data: bytes) -> None:
    """OFF: the counts line and face indices must be consistent with the vertex list."""
    lines = [ln.split(b"#")[0].strip() for ln in data.splitlines()]
    lines = [ln for ln in lines if ln]
    if not lines:
        return
    head = lines[0]
    body = lines[1:]
    if head.upper().endswith(b"OFF") and len(head.split()) == 1:
        pass
    elif head.upper().startswith(b"OFF"):
        body = [head[3:].strip()] + body
    else:
        return  # not a plain OFF header (COFF, NOFF...): leave it to pymeshlab
    try:
        n_v, n_f = (int(x) for x in body[0].split()[:2])
    except (ValueError, IndexError):
        raise InputError(str(path), "OFF counts line must start with the vertex and face counts", 2) from None
    if len(body) < 1 + n_v + n_f:
        raise InputError(str(path), f"OFF file is truncated: expected {n_v} vertices and {n_f} faces")
    rows = [row.split() for row in body[1 + n_v : 1 + n_v + n_f]]
    try:
        counts = np.array([int(r[0]) for r in rows], dtype=np.int64)
        indices = np.array([int(v) for r, c in zip(rows, counts) for v in r[1 : 1 + c]], dtype=np.int64)
    except (ValueError, IndexError, OverflowError):
        raise InputError(str(path), "a face line is not a list of integers") from None
    short = np.array([len(r) - 1 for r in rows]) < counts
    if short.any() or (counts < 0).any():  # found by bench/fuzz_mesh_checks.py: np.repeat/indexing crashed
        raise InputError(str(path), f"face {int(np.argmax(short | (counts < 0)))} lists fewer vertex indices "
                                    "than its count")
    face_of = np.repeat(np.arange(len(rows)), counts)
    bad = np.zeros(len(rows), dtype=bool)
    bad |= short
    bad[face_of[(indices < 0) | (indices >= n_v)]] = True
    if bad.any():
        raise InputError(str(path), f"face {int(np.argmax(bad))} refers to a vertex outside 0..{n_v - 1}")


def _check_stl_size(path: Path, data_head: bytes, size: int) -> None:
    """A binary STL's triangle count must match its size (a lying count hangs pymeshlab)."""
    if size < STL_PREAMBLE:
        if not data_head.lstrip().lower().startswith(b"solid"):
            raise InputError(str(path), "STL file is too short to hold a header")
        return
    count = int.from_bytes(data_head[STL_HEADER:STL_PREAMBLE], "little")
    if size == STL_PREAMBLE + STL_TRIANGLE * count:
        return
    if data_head.lstrip().lower().startswith(b"solid"):
        return  # ASCII STL
    raise InputError(str(path), f"binary STL header says {count} triangles but the file holds {(size - STL_PREAMBLE) // STL_TRIANGLE}")


def _check_structure(path: Path, data: bytes | None) -> None:
    """Cheap structural checks before pymeshlab sees the file (it crashes or hangs on some
    malformed files instead of raising); `data`: the bytes of an OBJ, read once."""
    suffix = path.suffix.lower()
    if suffix == ".obj":
        _check_obj_indices(path, data)
    elif suffix == ".off":
        _check_off_indices(path, path.read_bytes())
    elif suffix == ".stl":
        with open(path, "rb") as handle:
            head = handle.read(STL_PREAMBLE)
        _check_stl_size(path, head, path.stat().st_size)


def _read_with_pymeshlab(path: Path):
    """The file in a pymeshlab MeshSet (one merged layer)."""
    import pymeshlab

    ms = pymeshlab.MeshSet()
    if path.suffix.lower() in PLACED_SUFFIXES:
        # pymeshlab ignores glTF node transforms and reads no FBX; the project's readers place
        # every mesh (skinned ones in their bind pose), so the analysis sees what is exported.
        source = read_source_mesh(str(path))
        ms.add_mesh(pymeshlab.Mesh(vertex_matrix=source.vertices, face_matrix=source.faces.astype(np.int32)))
        return ms
    try:
        ms.load_new_mesh(str(path))
    except Exception as exc:  # pymeshlab raises its own PyMeshLabException
        first = (str(exc).strip().splitlines() or ["unknown error"])[0]
        raise InputError(str(path), f"cannot read mesh: {first}") from None
    if ms.mesh_number() > 1:  # glTF scenes load one layer per primitive: merge them
        ms.generate_by_merging_visible_meshes()
    return ms


def clean_arrays(vertices: np.ndarray, faces: np.ndarray, valid: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Drop faces with repeated or out-of-range indices and unreferenced vertices (pure numpy);
    `valid`: every face is known to hold three distinct in-range indices (a plain OBJ's, cleaned
    by `obj_plain.clean_like_meshlab`), so only the unreferenced vertices are looked for."""
    faces = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    if not valid:
        ok = (faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2]) & (faces[:, 0] != faces[:, 2])
        inside = (faces >= 0) & (faces < len(vertices))
        ok &= inside[:, 0] & inside[:, 1] & inside[:, 2]  # .all(axis=1), column by column (a reduction over three is slow)
        faces = np.compress(ok, faces, axis=0)
    used = np.zeros(len(vertices), dtype=bool)
    used[faces.ravel()] = True
    remap = np.cumsum(used) - 1
    return np.compress(used, np.asarray(vertices, dtype=np.float64), axis=0), np.take(remap, faces)


def _read_plain(data: bytes | None) -> tuple[np.ndarray, np.ndarray, int, bytes] | None:
    """(vertices, faces, faces read, the other lines) of a plain triangle OBJ, cleaned as
    pymeshlab cleans it, without pymeshlab; None for any other file (pymeshlab reads it)."""
    loaded = None if data is None else plain_obj_and_rest(data)
    if loaded is None or len(loaded[1]) == 0 or len(loaded[0]) < 3:
        return None
    cleaned = clean_like_meshlab(*loaded[:2])
    return None if cleaned is None else (*cleaned, len(loaded[1]), loaded[2])


def _read_and_clean_with_pymeshlab(p: Path) -> tuple[np.ndarray, np.ndarray, int]:
    """(vertices, faces, faces read) after pymeshlab's cleaning filters."""
    ms = _read_with_pymeshlab(p)
    mesh = ms.current_mesh()
    faces_in = int(mesh.face_number())
    if faces_in == 0 or mesh.vertex_number() < 3:
        raise InputError(str(p), "mesh has no triangles (a point cloud or an empty scene)")
    ms.meshing_remove_duplicate_vertices()
    ms.meshing_remove_unreferenced_vertices()
    ms.meshing_remove_duplicate_faces()
    ms.meshing_remove_null_faces()
    mesh = ms.current_mesh()
    return np.array(mesh.vertex_matrix(), dtype=np.float64), np.array(mesh.face_matrix(), dtype=np.int64), faces_in


def _read_stamped(p: Path) -> tuple[bytes, FileStamp | None]:
    """A file's bytes and the FileStamp they were read under; None for the stamp unless it had
    settled before the read (`FileStamp.settled_before`, the rule a remembered hash is trusted by:
    a stamp taken within RACY_NS of a change may miss a later one)."""
    with open(p, "rb") as handle:
        stamp = FileStamp.of(handle.fileno())
        start = time.time_ns()
        data = handle.read()
    return data, stamp if stamp.settled_before(start) else None


def _remember_as_read(path: str, stamp: FileStamp, vertices: np.ndarray, faces: np.ndarray) -> None:
    """Note that `vertices` and `faces` are a plain OBJ's arrays as read (`read_as_exported`)."""
    _AS_READ.pop(path, None)
    while len(_AS_READ) >= AS_READ_KEPT:
        del _AS_READ[next(iter(_AS_READ))]
    _AS_READ[path] = (stamp, weakref.ref(vertices), weakref.ref(faces))


def read_as_exported(path: str | os.PathLike, vertices: np.ndarray, faces: np.ndarray) -> bool:
    """Whether `vertices` and `faces` are the very arrays read_working_mesh made from the plain OBJ
    at `path`, its cleaning having dropped no vertex and no face, the file holding no texture
    coordinates, normals or materials, and still under the stamp it was read under: then they
    are what the export's reader (formats.obj_read) reads from it, corners being the vertices,
    and the OBJ need not be parsed again."""
    entry = _AS_READ.get(str(Path(path)))
    if entry is None or entry[1]() is not vertices or entry[2]() is not faces:
        return False
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_BINARY", 0))
    except OSError:
        return False
    try:
        return FileStamp.of(fd) == entry[0]
    finally:
        os.close(fd)


def read_working_mesh(path: str | os.PathLike) -> LoadedMesh:
    """Read and clean a mesh; InputError for a missing, empty, corrupt or face-less file."""
    p = Path(path)
    check_readable(p)
    data, stamp = _read_stamped(p) if p.suffix.lower() == ".obj" else (None, None)
    sha = file_sha256(p) if data is None else hashlib.sha256(data).hexdigest()  # an OBJ's bytes are read once
    read = _read_plain(data)  # its own index checks are stricter than _check_structure's
    plain = read is not None
    if read is None:
        _check_structure(p, data)
        read = _read_and_clean_with_pymeshlab(p)
    vertices, faces = clean_arrays(read[0], read[1], valid=plain)
    faces_in = read[2]
    if len(faces) == 0:
        raise InputError(str(p), "mesh has no non-degenerate triangles")
    if not plain and not np.isfinite(vertices).all():  # (a plain OBJ's cleaning has checked them)
        raise InputError(str(p), "mesh has non-finite vertex coordinates")
    if max(float(np.ptp(vertices[:, i])) for i in range(3)) <= 0.0:  # column by column: an axis-0 reduction over three is slow
        raise InputError(str(p), "mesh has zero extent")
    if plain and stamp is not None and len(vertices) == len(read[0]) and len(faces) == faces_in \
            and not any(record in read[3] for record in EXPORT_ONLY_RECORDS):
        _remember_as_read(str(p), stamp, vertices, faces)  # nothing merged, dropped or kept besides
    return LoadedMesh(str(p), sha, vertices, faces, faces_in, stamp)
