"""Write a layer dict as PLY: positions, colour, quality, custom attributes, faces AND edges.

pymeshlab's PLY exporter drops edges, so edge (skeleton) layers would open in MeshLab as bare
points; this writer adds an `edge` element (`vertex1`, `vertex2`), which MeshLab's PLY importer
reads back as edges. Custom attributes are extra `double` vertex properties, as MeshLab writes
them. Output is atomic.
"""
from __future__ import annotations

import os

import numpy as np

from lazyrig.atomic import atomic_open


def _header(layer: dict, binary: bool) -> tuple[str, list[tuple[str, np.ndarray, str]]]:
    v = np.asarray(layer["vertices"], dtype=np.float64).reshape(-1, 3)
    n = v.shape[0]
    cols: list[tuple[str, np.ndarray, str]] = [("x", v[:, 0], "f8"), ("y", v[:, 1], "f8"), ("z", v[:, 2], "f8")]
    colors = layer.get("vertex_colors")
    if colors is not None:
        c = np.clip(np.rint(np.asarray(colors, dtype=np.float64).reshape(-1, 4) * 255), 0, 255).astype(np.uint8)
        cols += [("red", c[:, 0], "u1"), ("green", c[:, 1], "u1"), ("blue", c[:, 2], "u1"), ("alpha", c[:, 3], "u1")]
    quality = layer.get("vertex_quality")
    if quality is not None:
        cols.append(("quality", np.asarray(quality, dtype=np.float64).reshape(-1), "f8"))
    for name, values in sorted((layer.get("vertex_attributes") or {}).items()):
        cols.append((name, np.asarray(values, dtype=np.float64).reshape(-1), "f8"))
    for name, values, _ in cols:
        if values.shape[0] != n:
            raise ValueError(f"vertex property {name} has {values.shape[0]} values for {n} vertices")
    ply_type = {"f8": "double", "u1": "uchar"}
    faces = np.asarray(layer.get("faces") if layer.get("faces") is not None else np.zeros((0, 3)), dtype=np.int32).reshape(-1, 3)
    edges = np.asarray(layer.get("edges") if layer.get("edges") is not None else np.zeros((0, 2)), dtype=np.int32).reshape(-1, 2)
    lines = ["ply", "format binary_little_endian 1.0" if binary else "format ascii 1.0", "comment lazyrig LMSA layer",
             f"element vertex {n}"]
    lines += [f"property {ply_type[t]} {name}" for name, _, t in cols]
    lines += [f"element face {len(faces)}", "property list uchar int vertex_indices"]
    if len(edges):
        lines += [f"element edge {len(edges)}", "property int vertex1", "property int vertex2"]
    lines.append("end_header")
    return "\n".join(lines) + "\n", cols


def layer_ply_bytes(layer: dict, binary: bool = True) -> bytes:
    """The PLY file of a layer as bytes."""
    header, cols = _header(layer, binary)
    faces = np.asarray(layer.get("faces") if layer.get("faces") is not None else np.zeros((0, 3)), dtype=np.int32).reshape(-1, 3)
    edges = np.asarray(layer.get("edges") if layer.get("edges") is not None else np.zeros((0, 2)), dtype=np.int32).reshape(-1, 2)
    n = cols[0][1].shape[0]
    if binary:
        vdt = np.dtype([(name, "<" + t if t != "u1" else t) for name, _, t in cols])
        vert = np.empty(n, dtype=vdt)
        for name, values, _ in cols:
            vert[name] = values
        fdt = np.dtype([("n", "u1"), ("i", "<i4", (3,))])
        face = np.empty(len(faces), dtype=fdt)
        face["n"] = 3
        face["i"] = faces
        body = vert.tobytes() + face.tobytes() + edges.astype("<i4").tobytes()
        return header.encode("ascii") + body
    out = [header]
    table = np.column_stack([values.astype(np.float64) for _, values, _ in cols]) if n else np.zeros((0, len(cols)))
    kinds = [t for _, _, t in cols]
    for row in table:
        out.append(" ".join(str(int(x)) if k == "u1" else repr(float(x)) for x, k in zip(row, kinds)) + "\n")
    out += [f"3 {a} {b} {c}\n" for a, b, c in faces]
    out += [f"{a} {b}\n" for a, b in edges]
    return "".join(out).encode("ascii")


def write_layer_ply(layer: dict, path: str | os.PathLike, binary: bool = True) -> None:
    """Write `layer` to `path` atomically as PLY (edges included)."""
    with atomic_open(path, "wb") as handle:
        handle.write(layer_ply_bytes(layer, binary))


def read_ply_header(path: str | os.PathLike) -> dict:
    """{"elements": {name: count}, "vertex_properties": [names]} of a PLY file's header."""
    elements: dict[str, int] = {}
    props: list[str] = []
    current = None
    with open(path, "rb") as handle:
        if handle.readline().strip() != b"ply":
            raise ValueError(f"{path}: not a PLY file")
        for raw in handle:
            line = raw.decode("ascii", "replace").strip()
            if line == "end_header":
                break
            parts = line.split()
            if parts[:1] == ["element"]:
                current = parts[1]
                elements[current] = int(parts[2])
            elif parts[:1] == ["property"] and current == "vertex":
                props.append(parts[-1])
    return {"elements": elements, "vertex_properties": props}
