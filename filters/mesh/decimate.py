"""Reduce a mesh to a working face budget: fast-simplification, pymeshlab quadric edge collapse
as the fallback. Cross-sections only need the shape to about 0.5 % of body height, and the
cost of every later stage is linear in faces, so a fixed budget bounds the prepare time."""
from __future__ import annotations

import numpy as np

from lazyrig.mesh import DEFAULT_FACE_BUDGET
from lazyrig.mesh.io import clean_arrays


def _with_fast_simplification(vertices: np.ndarray, faces: np.ndarray, budget: int):
    """Quadric decimation by fast-simplification (float32 in, float64 out)."""
    import fast_simplification

    reduction = 1.0 - budget / len(faces)
    v, f = fast_simplification.simplify(
        vertices.astype(np.float32), faces.astype(np.int32), target_reduction=float(reduction)
    )
    return np.asarray(v, dtype=np.float64), np.asarray(f, dtype=np.int64)


def _with_pymeshlab(vertices: np.ndarray, faces: np.ndarray, budget: int):
    """Quadric edge collapse by pymeshlab (the fallback)."""
    import pymeshlab

    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(vertex_matrix=vertices, face_matrix=faces.astype(np.int32)))
    ms.meshing_decimation_quadric_edge_collapse(targetfacenum=int(budget), preservetopology=False)
    m = ms.current_mesh()
    return np.array(m.vertex_matrix(), dtype=np.float64), np.array(m.face_matrix(), dtype=np.int64)


def decimate(
    vertices: np.ndarray, faces: np.ndarray, budget: int = DEFAULT_FACE_BUDGET, *, method: str = "auto"
) -> tuple[np.ndarray, np.ndarray, str]:
    """Return (vertices, faces, method_used) with at most about `budget` faces.

    A mesh already within budget is returned unchanged (method "none"). `method` may force
    "fast_simplification" or "pymeshlab"; "auto" tries the first and falls back to the second."""
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    if budget <= 0 or len(faces) <= budget:
        return vertices, faces, "none"
    if method in ("auto", "fast_simplification"):
        try:
            v, f = _with_fast_simplification(vertices, faces, budget)
            if len(f) > 0:
                return clean_arrays(v, f) + ("fast_simplification",)
        except Exception:
            if method == "fast_simplification":
                raise
    v, f = _with_pymeshlab(vertices, faces, budget)
    return clean_arrays(v, f) + ("pymeshlab",)
