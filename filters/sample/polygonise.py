"""The mannequin's surface: the implicit body polygonised by vectorized marching tetrahedra
on a grid symmetric about the sagittal plane, then decimated to the sample's face budget by
quadric edge collapse (fast-simplification; pymeshlab with topology preserved if that result
were not one closed genus-0 shell)."""
from __future__ import annotations

import numpy as np

from lazyrig.mesh.decimate import decimate
from lazyrig.sample.body import body_field_grid

TARGET_FACES = 20000
GRID_CELLS_PER_HEIGHT = 170
BLEND = 0.02  # smooth-union width, fraction of height


# Freudenthal split of the unit cube into 6 tetrahedra (consistent across neighbouring cubes).
_CUBE = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0], [0, 0, 1], [1, 0, 1], [0, 1, 1], [1, 1, 1]])
_TETS = np.array([[0, 1, 3, 7], [0, 1, 5, 7], [0, 2, 3, 7], [0, 2, 6, 7], [0, 4, 5, 7], [0, 4, 6, 7]])
# Corner pairs (of a tet's corners sorted inside first) whose edges the surface crosses.
_ONE_INSIDE = np.array([[0, 1], [0, 2], [0, 3]])  # 1 inside (corner 0): triangle on edges 0-1, 0-2, 0-3
_THREE_INSIDE = np.array([[0, 3], [1, 3], [2, 3]])  # 3 inside (0, 1, 2): edges 3-0, 3-1, 3-2
_QUAD = np.array([[0, 2], [0, 3], [1, 3], [1, 2]])  # 2 inside (0, 1): the quad around, two triangles


def _crossing_tets(f: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Tetrahedra (grid point ids, T x 4) of the cells the surface crosses that have 1 to 3
    corners inside, corners sorted inside first (stable), and their count of inside corners."""
    nx, ny, nz = f.shape
    inside = f < 0
    # Cells with a sign change among their 8 corners.
    corner = lambda dx, dy, dz: inside[dx : nx - 1 + dx, dy : ny - 1 + dy, dz : nz - 1 + dz]  # noqa: E731
    any_in = np.zeros((nx - 1, ny - 1, nz - 1), bool)
    all_in = np.ones_like(any_in)
    for dx, dy, dz in _CUBE:
        c = corner(dx, dy, dz)
        any_in |= c
        all_in &= c
    cells = np.argwhere(any_in & ~all_in)
    flat = lambda ijk: (ijk[..., 0] * ny + ijk[..., 1]) * nz + ijk[..., 2]  # noqa: E731
    cube_ids = flat(cells[:, None, :] + _CUBE[None, :, :])  # (C, 8) grid point ids
    tet_ids = cube_ids[:, _TETS].reshape(-1, 4)  # (C*6, 4)
    vals = f.reshape(-1)[tet_ids]
    ins = vals < 0
    count = ins.sum(axis=1)
    keep = (count > 0) & (count < 4)
    tet_ids, ins, count = tet_ids[keep], ins[keep], count[keep]
    # Sort each tet's corners: inside ones first (stable), so the cases reduce to 1 / 2 / 3 in.
    order = np.argsort(~ins, axis=1, kind="stable")
    return np.take_along_axis(tet_ids, order, axis=1), count


def _tet_triangles(count: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per output triangle: its tet (row) and the (3, 2) corner pairs of its three edges."""
    tri_rows, tri_pairs = [], []
    for mask, pairs in ((count == 1, _ONE_INSIDE), (count == 3, _THREE_INSIDE)):
        rows = np.flatnonzero(mask)
        tri_rows.append(rows)
        tri_pairs.append(np.broadcast_to(pairs, (len(rows), 3, 2)))
    rows = np.flatnonzero(count == 2)
    for tri in ((0, 1, 2), (0, 2, 3)):
        tri_rows.append(rows)
        tri_pairs.append(np.broadcast_to(_QUAD[list(tri)], (len(rows), 3, 2)))
    return np.concatenate(tri_rows), np.concatenate(tri_pairs)


def _grid_coords(ids: np.ndarray, shape: tuple, origin: np.ndarray, spacing: float) -> np.ndarray:
    """Positions of grid point ids (flat, C order) on the grid at `origin` with `spacing`."""
    _, ny, nz = shape
    i, rem = np.divmod(ids, ny * nz)
    jj, kk = np.divmod(rem, nz)
    return origin + spacing * np.stack([i, jj, kk], axis=-1).astype(np.float64)


def marching_tetrahedra(field: np.ndarray, origin: np.ndarray, spacing: float) -> tuple[np.ndarray, np.ndarray]:
    """Zero level set of a grid scalar field (negative inside) as a closed, welded, outward
    triangle mesh. Vertices are shared through the grid edge they lie on."""
    f = np.where(field == 0.0, 1e-12, field)  # no vertex exactly on the surface
    tid, count = _crossing_tets(f)
    rows, pairs = _tet_triangles(count)  # pairs: (T, 3, 2) indices into the tet's sorted corners
    a_ids = np.take_along_axis(tid[rows][:, None, :].repeat(3, 1), pairs[..., :1], axis=2)[..., 0]
    b_ids = np.take_along_axis(tid[rows][:, None, :].repeat(3, 1), pairs[..., 1:], axis=2)[..., 0]
    n_points = np.int64(f.size)
    keys = (np.minimum(a_ids, b_ids).astype(np.int64) * n_points + np.maximum(a_ids, b_ids)).reshape(-1)
    uniq_keys, inverse = np.unique(keys, return_inverse=True)
    uniq = np.stack(np.divmod(uniq_keys, n_points), axis=1)
    faces = inverse.reshape(-1, 3).astype(np.int64)
    fv = f.reshape(-1)
    f0, f1 = fv[uniq[:, 0]], fv[uniq[:, 1]]
    t = np.clip(f0 / (f0 - f1), 0.0, 1.0)
    p0, p1 = _grid_coords(uniq[:, 0], f.shape, origin, spacing), _grid_coords(uniq[:, 1], f.shape, origin, spacing)
    verts = p0 + t[:, None] * (p1 - p0)
    tpos = _grid_coords(tid[rows], f.shape, origin, spacing)  # (T, 4, 3)
    return verts, _outward(verts, faces, tpos, count[rows])


def _outward(verts: np.ndarray, faces: np.ndarray, tpos: np.ndarray, n_in: np.ndarray) -> np.ndarray:
    """Faces flipped where needed so each normal points from its tet's inside corners (the
    first `n_in` of `tpos`) to its outside ones."""
    tri = verts[faces]
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    in_mask = np.arange(4)[None, :] < n_in[:, None]
    c_in = (tpos * in_mask[..., None]).sum(1) / n_in[:, None]
    c_out = (tpos * ~in_mask[..., None]).sum(1) / (4 - n_in)[:, None]
    flip = np.einsum("ij,ij->i", normal, c_out - c_in) < 0
    faces[flip] = faces[flip][:, [0, 2, 1]]
    return faces


def _topology(verts: np.ndarray, faces: np.ndarray) -> dict:
    """pymeshlab's topological measures of a mesh (boundary edges, components, genus, ...)."""
    import pymeshlab

    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(vertex_matrix=verts, face_matrix=faces.astype(np.int32)))
    return ms.get_topological_measures()


def is_watertight(verts: np.ndarray, faces: np.ndarray) -> bool:
    """One closed two-manifold shell of genus 0 (pymeshlab's topological measures)."""
    t = _topology(verts, faces)
    return (t["boundary_edges"] == 0 and t["connected_components_number"] == 1 and t["is_mesh_two_manifold"]
            and t["non_two_manifold_edges"] == 0 and t["genus"] == 0)


def _decimate(verts: np.ndarray, faces: np.ndarray, target: int) -> tuple[np.ndarray, np.ndarray]:
    """Quadric decimation to `target` faces: fast-simplification (`lazyrig.mesh.decimate`), or
    pymeshlab's edge collapse with topology preserved when the fast result is not one closed
    genus-0 shell."""
    v, f, _ = decimate(verts, faces, target, method="fast_simplification")
    if is_watertight(v, f):
        return v, f
    import pymeshlab

    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(vertex_matrix=verts, face_matrix=faces.astype(np.int32)))
    ms.meshing_remove_duplicate_vertices()
    ms.meshing_remove_null_faces()
    ms.meshing_decimation_quadric_edge_collapse(
        targetfacenum=int(target), preservetopology=True, preservenormal=True, qualitythr=0.5, autoclean=True
    )
    m = ms.current_mesh()
    return np.asarray(m.vertex_matrix(), dtype=np.float64), np.asarray(m.face_matrix(), dtype=np.int64)


def polygonise(caps, ells, lo: np.ndarray, hi: np.ndarray, spacing: float) -> tuple[np.ndarray, np.ndarray]:
    """The body's smooth union polygonised on a grid over [lo, hi] (symmetric about x = 0), then
    decimated to the sample's face budget."""
    n = np.ceil((hi - lo) / spacing).astype(int) + 1
    n[0] += (n[0] + 1) % 2  # odd count: the grid is symmetric about x = 0 with a node on it
    origin = np.array([-(n[0] - 1) / 2 * spacing, lo[1], lo[2]])
    axes = [origin[i] + spacing * np.arange(n[i]) for i in range(3)]
    field = body_field_grid(axes, caps, ells, BLEND)
    verts, faces = marching_tetrahedra(field, origin, spacing)
    return _decimate(verts, faces, TARGET_FACES)

