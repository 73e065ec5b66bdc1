"""Loose shells and weight transfer: clothes, eyes and hair follow the body they sit on
(`bind_loose_parts`), and working-mesh weights are carried to the input vertices (`carry_weights`)."""
from __future__ import annotations

import numpy as np

from lazyrig.memo import remembered
from lazyrig.mesh.edges import EdgeKeys, input_edges
from lazyrig.mesh.inside import inside_mesh
from lazyrig.mesh.nearest import kd_tree, work_tree
from lazyrig.mesh.vec import unique
from lazyrig.skin.thresholds import SKIN_THRESHOLDS
from lazyrig.skin.weights import SkinWeights, as_sparse, row_argmax, top_weights


def shell_components(vertices: np.ndarray, faces: np.ndarray, weld: float, tree: "cKDTree | None" = None) -> np.ndarray:
    """(V,) connected-component label of each vertex over the faces, vertices closer than
    `weld` joined (a shell split at a UV seam or a normal crease is one shell)."""
    from scipy.sparse import coo_matrix
    from lazyrig.sparse_graph import connected_components

    n = len(vertices)
    pairs = (kd_tree(vertices) if tree is None else tree).query_pairs(weld, output_type="ndarray")
    f = np.asarray(faces, dtype=np.int64)
    rows = np.concatenate([f[:, 0], f[:, 1], pairs[:, 0]])
    cols = np.concatenate([f[:, 1], f[:, 2], pairs[:, 1]])
    _, comp = connected_components(coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(n, n)), directed=False)
    return comp


def shells(vertices: np.ndarray, faces: np.ndarray, tree: "cKDTree | None" = None) -> np.ndarray:
    """(V,) shell index of each vertex: connected faces, coincident vertices welded; 0 = the largest
    (`tree`: kd_tree(vertices), when the caller has it)."""
    comp = shell_components(vertices, faces, SKIN_THRESHOLDS.shell_weld, tree)
    rank = np.argsort(np.argsort(-np.bincount(comp), kind="stable"), kind="stable")
    return rank[comp]


def input_shells(prepared) -> np.ndarray | None:
    """`shells` of the prepared mesh's input vertices (working frame), or None when its faces join
    them all into one piece (the common case: no shell lookup at all); made once per mesh."""
    faces = np.asarray(prepared.input_faces, dtype=np.int64)
    if remembered(prepared, "input_connected", lambda: _connected(len(prepared.input_vertices), faces, input_edges(prepared))):
        return None
    return remembered(prepared, "input_shells", lambda: _shells_of(prepared, prepared.frame.to_working(prepared.input_vertices), faces))


def _shells_of(prepared, points: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """`shells` of the points, through the prepared mesh's tree of its working vertices where they are those."""
    return shells(points, faces, work_tree(prepared, points))


def _connected(n: int, faces: np.ndarray, edges: EdgeKeys | None = None) -> bool:
    """Whether the faces join all n vertices into one piece (the common case: nothing to bind).
    The edges laid out as csr arrays by a stable sort of their rows (a radix sort of 16-bit rows
    on a mesh of at most 65536 vertices), not a coo matrix converted inside scipy: whether the
    graph is connected does not depend on the entries' order within a row. `edges`:
    `edge_keys(faces, n)` where made already (its rows sorted: no sort here)."""
    from scipy.sparse import csr_matrix
    from lazyrig.sparse_graph import connected_components

    if edges is not None:
        rows, cols = edges.rows, edges.cols.astype(np.int64)
    else:
        rows, cols = np.concatenate([faces[:, 0], faces[:, 1]]), np.concatenate([faces[:, 1], faces[:, 2]])
        keys = rows.astype(np.uint16) if n <= np.iinfo(np.uint16).max + 1 else rows
        cols = np.take(cols, np.argsort(keys, kind="stable"))
    indptr = np.concatenate([[0], np.cumsum(np.bincount(rows, minlength=n))])
    graph = csr_matrix((np.ones(len(rows)), cols, indptr), shape=(n, n))
    return connected_components(graph, directed=False)[0] == 1


def shell_boxes(shell: np.ndarray, points: np.ndarray, n_shells: int) -> tuple[np.ndarray, np.ndarray]:
    """(S, 3) each shell's bounding box, its lowest and highest corner (inf / -inf for an empty shell)."""
    lo = np.full((n_shells, 3), np.inf)
    hi = np.full((n_shells, 3), -np.inf)
    np.minimum.at(lo, shell, points)
    np.maximum.at(hi, shell, points)
    return lo, hi


def surface_blend(points: np.ndarray, vertices: np.ndarray, faces: np.ndarray, vertex_ids: np.ndarray):
    """Each point's nearest point on the surface (faces among `vertex_ids`' triangles): the three
    vertex indices, barycentric weights (P, 3) and the distance."""
    sub = np.isin(faces, vertex_ids).all(axis=1)
    f = np.asarray(faces, dtype=np.int64)[sub]
    tree = kd_tree(vertices[vertex_ids])
    dn, near = tree.query(points, k=min(SKIN_THRESHOLDS.bind_candidates, len(vertex_ids)))
    dn = np.atleast_2d(dn).reshape(len(points), -1)
    near = vertex_ids[np.atleast_2d(near).reshape(len(points), -1)]
    # triangles incident to each candidate vertex (CSR by vertex)
    inc_v = f.ravel()
    inc_f = np.repeat(np.arange(len(f)), 3)
    order = np.argsort(inc_v, kind="stable")
    inc_v, inc_f = inc_v[order], inc_f[order]
    ptr = np.searchsorted(inc_v, np.arange(len(vertices) + 1))
    best_d = np.full(len(points), np.inf)
    best_t = np.zeros((len(points), 3), dtype=np.int64)
    best_b = np.zeros((len(points), 3))
    best_t[:, 0] = near[:, 0]
    best_b[:, 0] = 1.0
    best_d[:] = np.linalg.norm(points - vertices[near[:, 0]], axis=1)
    counts = ptr[near + 1] - ptr[near]  # (P, K)
    pid = np.repeat(np.arange(len(points)), counts.sum(axis=1))
    starts = np.repeat(ptr[near].ravel(), counts.ravel())
    offs = np.arange(counts.sum()) - np.repeat(np.cumsum(counts.ravel()) - counts.ravel(), counts.ravel())
    tris = f[inc_f[starts + offs]]
    bary, d = _closest_on_triangles(points[pid], vertices[tris[:, 0]], vertices[tris[:, 1]], vertices[tris[:, 2]])
    order = np.lexsort((d, pid))
    first = np.r_[True, pid[order][1:] != pid[order][:-1]]
    sel = order[first]
    better = d[sel] < best_d[pid[sel]]
    p = pid[sel][better]
    best_d[p], best_t[p], best_b[p] = d[sel][better], tris[sel][better], bary[sel][better]
    # touching vertices: the mean of the nearest few within snap, so each touching pair stays close
    k = min(SKIN_THRESHOLDS.snap_vertices, near.shape[1])
    touch = dn[:, :k] <= SKIN_THRESHOLDS.snap
    snap = touch[:, 0]
    best_t[snap] = near[snap, :1]
    best_t[snap, :k] = np.where(touch[snap], near[snap, :k], near[snap, :1])
    best_b[snap] = 0.0
    best_b[snap, :k] = touch[snap] / touch[snap].sum(axis=1, keepdims=True)
    return best_t, best_b, best_d


def _closest_on_triangles(p, a, b, c) -> tuple[np.ndarray, np.ndarray]:
    """Barycentric coordinates (N, 3) of the closest point of each triangle abc to p, and the distance
    (projection on the plane, clamped to the triangle by its nearest edge when outside)."""
    ab, ac, ap = b - a, c - a, p - a
    d00 = np.einsum("ij,ij->i", ab, ab)
    d01 = np.einsum("ij,ij->i", ab, ac)
    d11 = np.einsum("ij,ij->i", ac, ac)
    d20 = np.einsum("ij,ij->i", ap, ab)
    d21 = np.einsum("ij,ij->i", ap, ac)
    den = np.where(np.abs(d00 * d11 - d01 * d01) > 1e-300, d00 * d11 - d01 * d01, 1e-300)
    v = (d11 * d20 - d01 * d21) / den
    w = (d00 * d21 - d01 * d20) / den
    bary = np.stack([1 - v - w, v, w], axis=1)
    inside = (bary >= 0).all(axis=1)
    best = np.where(inside[:, None], bary, 0.0)
    best_d = np.where(inside, np.linalg.norm(p - (bary[:, :1] * a + bary[:, 1:2] * b + bary[:, 2:] * c), axis=1), np.inf)
    for i, j in ((0, 1), (1, 2), (2, 0)):  # outside: the nearest point on an edge
        q0, q1 = (a, b, c)[i], (a, b, c)[j]
        e = q1 - q0
        t = np.clip(np.einsum("ij,ij->i", p - q0, e) / np.maximum(np.einsum("ij,ij->i", e, e), 1e-300), 0.0, 1.0)
        d = np.linalg.norm(p - (q0 + t[:, None] * e), axis=1)
        take = ~inside & (d < best_d)
        cand = np.zeros_like(bary)
        cand[:, i], cand[:, j] = 1 - t, t
        best[take], best_d[take] = cand[take], d[take]
    return best, best_d


def _inside_body(vertices: np.ndarray, faces: np.ndarray, shell: np.ndarray, face_shell: np.ndarray) -> np.ndarray:
    """(V,) bool: vertices of the smaller shells that lie inside the largest one (eyes, teeth)."""
    inside_body = np.zeros(len(vertices), dtype=bool)
    rest = np.flatnonzero(shell > 0)
    body_faces = faces[face_shell == 0]
    if len(body_faces):
        inside_body[rest] = inside_mesh(vertices, body_faces, vertices[rest])
    return inside_body


def _blend_onto(own: np.ndarray, vertices: np.ndarray, t_faces: np.ndarray, targets: np.ndarray, inside: np.ndarray,
                joints: np.ndarray, weights: np.ndarray, n_joints: int, reach: np.ndarray | None,
                bone_distance: np.ndarray | None):
    """The weights of one shell's points `own` blended towards those of the surface `t_faces`
    (see `bind_loose_parts`) and which points follow it, or None when none is near enough."""
    from scipy import sparse

    th = SKIN_THRESHOLDS
    tri, bary, dist = surface_blend(vertices[own], vertices, t_faces, targets)
    alpha = np.clip((th.bind_far - dist) / (th.bind_far - th.bind_near), 0.0, 1.0)
    alpha[inside & (dist <= th.bind_inside)] = 1.0
    if not alpha.any():
        return None
    src = as_sparse(joints, weights, n_joints)
    pick = sparse.csr_matrix((bary.ravel(), (np.repeat(np.arange(len(own)), 3), tri.ravel())), shape=(len(own), len(vertices)))
    target = (pick @ src).tocsr()
    if reach is not None:
        main = row_argmax(target)
        sure = np.ones(len(own), dtype=bool) if bone_distance is None else bone_distance[own] < th.own_bone
        alpha[sure & ~reach[main, joints[own, 0].astype(np.int64)]] = 0.0
    blended = sparse.diags(alpha) @ target + sparse.diags(1.0 - alpha) @ as_sparse(joints[own], weights[own], n_joints)
    return top_weights(blended, None, joints[own, 0]), alpha > 0


def bind_loose_parts(vertices: np.ndarray, faces: np.ndarray, joints: np.ndarray, weights: np.ndarray, n_joints: int,
                     shell: np.ndarray | None = None, reach: np.ndarray | None = None,
                     bone_distance: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Shells in order of size, each after the larger ones: a point of a smaller shell (a jacket,
    an eye, a belt, a hand modelled apart) takes the weights of the larger shells' surface it lies
    on (nearest point, barycentric) or inside (of the largest), fading to its own weights between
    bind_near and bind_far from it, so touching shells move together. With `reach` (J, J) and
    each point's `bone_distance` to its own nearest bone: a point nearer than own_bone to its
    bone binds only onto a surface whose main joint is within reach of its own (a hand
    modelled apart that rests on the thigh stays with the arm; a ponytail binds to the head)."""
    shell = shells(vertices, faces) if shell is None else shell
    n_shells = int(shell.max()) + 1 if len(shell) else 0
    if n_shells < 2:
        return joints, weights
    faces = np.asarray(faces, dtype=np.int64)
    face_shell = shell[faces[:, 0]]
    lo, hi = shell_boxes(shell, vertices, n_shells)
    inside_body = _inside_body(vertices, faces, shell, face_shell)
    joints, weights = joints.copy(), weights.copy()
    follows = np.zeros(len(vertices), dtype=bool)  # points that follow a larger shell
    far = SKIN_THRESHOLDS.bind_far
    for k in range(1, n_shells):
        own = np.flatnonzero(shell == k)
        near = np.flatnonzero(np.all((lo[:k] <= hi[k] + far) & (hi[:k] >= lo[k] - far), axis=1))
        if len(near) == 0:
            continue
        targets = np.flatnonzero(np.isin(shell, near))
        t_faces = faces[np.isin(face_shell, near)]
        if len(t_faces) == 0:
            continue
        bound = _blend_onto(own, vertices, t_faces, targets, inside_body[own], joints, weights, n_joints, reach,
                            bone_distance)
        if bound is not None:
            (joints[own], weights[own]), follows[own] = bound
    return _bridge(vertices, faces, shell, face_shell, follows, joints, weights, n_joints, reach, bone_distance)


def _bridge(vertices: np.ndarray, faces: np.ndarray, shell: np.ndarray, face_shell: np.ndarray, follows: np.ndarray,
            joints: np.ndarray, weights: np.ndarray, n_joints: int, reach, bone_distance) -> tuple[np.ndarray, np.ndarray]:
    """Second pass: points of a loose shell that follow no larger shell take the weights of any
    other shell they touch, as bound in the first pass (a skirt held by a belt on the hips)."""
    free = np.flatnonzero((shell > 0) & ~follows)
    for k in unique(shell[free]):
        own = free[shell[free] == k]
        t_faces = faces[face_shell != k]
        if len(t_faces) == 0:
            continue
        targets = np.flatnonzero(shell != k)
        bound = _blend_onto(own, vertices, t_faces, targets, np.zeros(len(own), dtype=bool), joints, weights, n_joints,
                            reach, bone_distance)
        if bound is not None:
            joints[own], weights[own] = bound[0]
    return joints, weights


def carry_weights(points: np.ndarray, verts: np.ndarray, joints: np.ndarray, weights: np.ndarray, labels: np.ndarray,
                  n_joints: int) -> SkinWeights:
    """Working-mesh weights carried to other points (the input vertices of a decimated scan):
    inverse-distance blend of the nearest working vertices, then the 4 largest."""
    from scipy import sparse

    d, near = kd_tree(verts).query(points, k=min(SKIN_THRESHOLDS.carry_neighbours, len(verts)))
    d, near = d.reshape(len(points), -1), near.reshape(len(points), -1)
    inv = 1.0 / np.maximum(d, 1e-9)
    inv /= inv.sum(axis=1, keepdims=True)
    pick = sparse.csr_matrix((inv.ravel(), (np.repeat(np.arange(len(points)), near.shape[1]), near.ravel())),
                             shape=(len(points), len(verts)))
    j, w = top_weights(pick @ as_sparse(joints, weights, n_joints), None, joints[near[:, 0], 0])
    return SkinWeights(joints=j, weights=w, labels=labels[near[:, 0]])
