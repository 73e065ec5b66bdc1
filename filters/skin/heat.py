"""The bone-heat ATTACH (Baran and Popovic 2007, Blender's automatic weights).

Every vertex is heated by its nearest bone, the distance penalised where the surface faces
away from the bone, and the heat diffuses over the surface, (L + M H) w_J = M H p_J with
H = heat_c / d^2 (`skin_prepared_heat`), within the joints each body part may follow.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lazyrig.memo import remembered
from lazyrig.mesh.nearest import kd_tree
from lazyrig.mesh.normals import vertex_normals
from lazyrig.skin.limits import OTHER, allowed_joints, bone_allowance, joint_reach, vertex_labels, within_reach
from lazyrig.skin.loose import bind_loose_parts, carry_weights, shells
from lazyrig.skin.thresholds import SKIN_THRESHOLDS
from lazyrig.skin.weights import SkinWeights, top_dense


def cotan_laplacian(vertices: np.ndarray, faces: np.ndarray):
    """Cotangent stiffness matrix (V, V) csr with clamped non-negative edge weights and the lumped
    mass (V,) (a third of each incident triangle's area). Non-manifold edges simply sum."""
    from scipy import sparse

    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    n = len(v)
    rows, cols, vals = [], [], []
    cross = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    area2 = np.linalg.norm(cross, axis=1)
    for k in range(3):
        i, j, o = f[:, (k + 1) % 3], f[:, (k + 2) % 3], f[:, k]
        dot = np.einsum("ij,ij->i", v[i] - v[o], v[j] - v[o])
        cot = dot / np.maximum(area2, 1e-300)
        rows.append(i), cols.append(j), vals.append(0.5 * cot)
    rows, cols, vals = np.concatenate(rows), np.concatenate(cols), np.concatenate(vals)
    w = sparse.coo_matrix((vals, (rows, cols)), shape=(n, n)).tocsr()
    w = w + w.T
    w.data = np.clip(w.data, 0.0, SKIN_THRESHOLDS.cot_cap)
    w.setdiag(0.0)
    w.eliminate_zeros()
    lap = sparse.diags(np.asarray(w.sum(axis=1)).ravel()) - w
    mass = np.bincount(f.ravel(), weights=np.repeat(area2 / 2.0 / 3.0, 3), minlength=n)
    return lap.tocsr(), np.maximum(mass, SKIN_THRESHOLDS.mass_floor)


KEPT_SURFACES = 8  # piece surfaces kept per prepared mesh (`piece_surface`): a body of pieces has two (its trunk pieces, its joint balls), a few more if another skeleton picks other pieces


@dataclass(frozen=True)
class PieceSurface:
    """Some loose pieces' own surface with their UV seams welded, for bone heat over it: the
    mesh's alone (kept per prepared mesh, `piece_surface`); the skeleton only heats it."""
    rep: np.ndarray  # (R,) each row's welded point
    first: np.ndarray  # (W,) each welded point's first row (index into the rows)
    faces: np.ndarray  # (F, 3) the faces among the rows in welded points, degenerate ones dropped
    points: np.ndarray  # (W, 3) the welded points (their first rows')
    normals: np.ndarray  # (W, 3) their vertex normals
    lap: object  # (W, W) csr cotangent stiffness (`cotan_laplacian`)
    mass: np.ndarray  # (W,) lumped mass


def welded_surface(points: np.ndarray, faces: np.ndarray, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The surface of the points `rows` with coincident points (a UV seam) welded: (R,) each
    row's welded point, (W,) each welded point's first row (index into `rows`), (F, 3) the faces
    among them in welded points, degenerate ones dropped."""
    from scipy import sparse
    from lazyrig.sparse_graph import connected_components

    pts = points[rows]
    weld = kd_tree(pts).query_pairs(SKIN_THRESHOLDS.shell_weld, output_type="ndarray")
    _, rep = connected_components(sparse.coo_matrix((np.ones(len(weld)), (weld[:, 0], weld[:, 1])), shape=(len(pts),) * 2),
                                  directed=False)
    index = np.full(len(points), -1)
    index[rows] = rep
    f = np.asarray(faces, dtype=np.int64)
    f = index[f[(index[f] >= 0).all(axis=1)]]
    f = f[(f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 2] != f[:, 0])]
    first = np.zeros(rep.max() + 1, dtype=np.int64)
    first[rep[::-1]] = np.arange(len(rep))[::-1]
    return rep, first, f


def piece_surface(shell: np.ndarray, points: np.ndarray, faces: np.ndarray, pieces: np.ndarray, memo=None) -> PieceSurface:
    """The welded surface (`welded_surface`) of the shells `pieces` (sorted ids), its normals and
    Laplacian; made once per `memo` (the prepared mesh whose input shells, points and faces
    these are: a new skeleton on the same mesh reuses them; None: made here)."""
    def make() -> PieceSurface:
        rows = np.flatnonzero(np.isin(shell, pieces))
        rep, first, f = welded_surface(points, faces, rows)
        p = points[rows[first]]
        return PieceSurface(rep, first, f, p, vertex_normals(p, f), *cotan_laplacian(p, f))

    return remembered(memo, ("piece_surface", tuple(int(k) for k in pieces)), make, limit=KEPT_SURFACES)


def _bones(parents: np.ndarray, positions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Heat bones as an artist's armature has them: (owner joint, role joint, start, end).
    Each joint's bone goes to its main child, the one that best continues its parent's bone
    (the most upward one at a root; a real length first), so the chest's bone goes up the
    neck, not out to the shoulders, which their own bones cover; a leaf joint (a hand with no
    fingers, an end site) continues its parent's bone by SKIN_THRESHOLDS.leaf_bone of its length. The role
    joint is the child (the leaf itself for a leaf bone). Any joint may be a root; a root on
    the floor (a rig's placement handle) has no bone."""
    parents = np.asarray(parents, dtype=np.int64)
    child = np.flatnonzero(parents >= 0)
    empty = np.zeros((0, 3))
    if len(child) == 0:
        return child, child, empty, empty
    par = parents[child]
    d = positions[child] - positions[par]
    length = np.linalg.norm(d, axis=1)
    grand = parents[par]
    before = np.where((grand >= 0)[:, None], positions[par] - positions[np.maximum(grand, 0)], np.array([0.0, 1.0, 0.0]))
    before /= np.maximum(np.linalg.norm(before, axis=1, keepdims=True), 1e-12)
    score = np.einsum("ij,ij->i", d, before) / np.maximum(length, 1e-12) + 2.0 * (length > SKIN_THRESHOLDS.min_bone_length)
    order = np.lexsort((-score, par))
    first = np.r_[True, par[order][1:] != par[order][:-1]]
    keep = order[first]
    handle = (parents[par[keep]] < 0) & (positions[par[keep], 1] < SKIN_THRESHOLDS.floor_root)  # a rig handle, not a body part
    keep = keep[~handle]
    leaves = np.setdiff1d(child, parents)
    tip = positions[leaves] + SKIN_THRESHOLDS.leaf_bone * (positions[leaves] - positions[parents[leaves]])
    owner = np.concatenate([par[keep], leaves])
    role_joint = np.concatenate([child[keep], leaves])
    return owner, role_joint, positions[owner], np.concatenate([positions[child[keep]], tip])


def _penalised_distance(points: np.ndarray, normals: np.ndarray, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(P, B) distance of each point to each segment, and that distance divided by
    0.5 (cos + SKIN_THRESHOLDS.normal_slack), cos between the point's normal and the direction from the bone:
    a bone the surface faces away from (the arm's, seen from the flank under it) is far."""
    ab = b - a
    ll = np.einsum("bk,bk->b", ab, ab)
    ap = points[:, None, :] - a[None, :, :]
    t = np.clip(np.einsum("pbk,bk->pb", ap, ab) / np.where(ll > 0, ll, 1.0), 0.0, 1.0)
    d = ap - t[..., None] * ab[None]
    dist = np.linalg.norm(d, axis=2)
    cos = np.einsum("pbk,pk->pb", d, normals) / np.maximum(dist, 1e-12)
    return dist, dist / (0.5 * (cos + SKIN_THRESHOLDS.normal_slack))


def nearest_bones(points: np.ndarray, normals: np.ndarray, labels: np.ndarray, joint_positions: np.ndarray,
                  parents: np.ndarray, joint_roles: np.ndarray):
    """Heat sources of each point (Blender's rule): the bones, among those its label allows,
    at the smallest normal-penalised distance (ties share), as (P, J) csr source shares; the
    penalised distance; the label used ('other' where every allowed bone is much farther
    than the nearest bone: a fingertip that the contours gave to the torso); and the owner of
    the nearest source bone."""
    from scipy import sparse

    parents = np.asarray(parents, dtype=np.int64)
    owner, child, a, b = _bones(parents, joint_positions)
    allow = bone_allowance(parents, joint_roles, child, owner)
    n = len(points)
    out_d = np.zeros(n)
    out_o = np.zeros(n, dtype=np.int64)
    out_l = np.asarray(labels, dtype=np.int64).copy()
    src_r, src_c, src_v = [], [], []
    allow[~allow.any(axis=1)] = True
    for s in range(0, n, SKIN_THRESHOLDS.source_chunk):
        r = np.arange(s, min(n, s + SKIN_THRESHOLDS.source_chunk))
        _, pen = _penalised_distance(points[r], normals[r], a, b)
        pen_allowed = np.where(allow[out_l[r]], pen, np.inf)
        far = pen_allowed.min(axis=1) > SKIN_THRESHOLDS.mislabel_ratio * pen.min(axis=1) + SKIN_THRESHOLDS.mislabel_margin
        pen_allowed[far] = pen[far]
        out_l[r[far]] = OTHER
        dmin = pen_allowed.min(axis=1)
        tie = pen_allowed <= dmin[:, None] * (1.0 + SKIN_THRESHOLDS.tie_epsilon)
        pi, bi = np.nonzero(tie)
        share = 1.0 / tie.sum(axis=1)
        src_r.append(r[pi]), src_c.append(owner[bi]), src_v.append(share[pi])
        out_d[r] = dmin
        out_o[r] = owner[pen_allowed.argmin(axis=1)]
    src = sparse.csr_matrix((np.concatenate(src_v), (np.concatenate(src_r), np.concatenate(src_c))), shape=(n, len(parents)))
    return src, out_d, out_l, out_o


def heat_weights(vertices: np.ndarray, faces: np.ndarray, sources, distance: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Dense (V, U) bone-heat weights of the U joints that are some vertex's source, and those
    joints: (L + M H) w_J = M H p_J, H = heat_c / d^2, p_J the source shares
    (`nearest_bones`); one symmetric factorisation, one solve per source joint."""
    return heat_solve(*cotan_laplacian(vertices, faces), sources, distance)


def heat_solve(lap, mass: np.ndarray, sources, distance: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """`heat_weights` given the surface's `cotan_laplacian` (the mesh's alone: a caller that
    keeps it per prepared mesh makes it once, only H and the factorisation follow the skeleton)."""
    from scipy import sparse
    from scipy.sparse.linalg import splu

    # Blender also multiplies H by the number of tied sources; left out: on the fitted skeleton it
    # moved makehuman_base's segment L1 from 0.051 to 0.071 (bench_skinning (b))
    mh = mass * SKIN_THRESHOLDS.heat_c / np.maximum(distance, SKIN_THRESHOLDS.min_heat_distance) ** 2
    lu = splu((lap + sparse.diags(mh)).tocsc(), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
              options={"SymmetricMode": True})
    sources = sparse.csc_matrix(sources)
    used = np.flatnonzero(np.diff(sources.indptr) > 0)
    rhs = (sparse.diags(mh) @ sources[:, used]).toarray()
    x = lu.solve(rhs)
    return limit_weight(x), used


def limit_weight(x: np.ndarray) -> np.ndarray:
    """Blender's heat_limit_weight: heat below weight_end is dropped, between weight_end and
    weight_start it ramps from 0 to weight_start (no step where a bone's influence ends)."""
    lo, hi = SKIN_THRESHOLDS.weight_end, SKIN_THRESHOLDS.weight_start
    ramp = (x - lo) / max(hi - lo, 1e-12) * hi
    return np.where(x < lo, 0.0, np.where(x < hi, ramp, x))


def skin_prepared_heat(prepared, joint_positions_work: np.ndarray, parents: np.ndarray, joint_roles: np.ndarray) -> SkinWeights:
    """Weights for every INPUT vertex of `prepared`: bone heat on the working mesh within the
    joints each body part may follow, loose shells bound to the body, carried to the input."""
    parents = np.asarray(parents, dtype=np.int64)
    n_joints = len(parents)
    jp = np.asarray(joint_positions_work, dtype=np.float64)
    verts, faces = np.asarray(prepared.work_vertices, dtype=np.float64), np.asarray(prepared.work_faces, dtype=np.int64)
    labels_w, _ = vertex_labels(prepared)
    sources, dist, used_labels, owner = nearest_bones(verts, vertex_normals(verts, faces), labels_w, jp, parents, joint_roles)
    shell = shells(verts, faces)
    heat = heat_weights(verts, faces, sources, dist)
    reach = joint_reach(parents, jp)
    allowed = allowed_joints(parents, joint_roles)[used_labels]
    joints, weights = within_reach(*top_dense(*heat, allowed, owner), reach)
    joints, weights = bind_loose_parts(verts, faces, joints, weights, n_joints, shell, reach, dist)
    pts = prepared.frame.to_working(prepared.input_vertices)
    if len(pts) == len(verts) and np.allclose(pts, verts, atol=1e-9):
        return SkinWeights(joints=joints, weights=weights, labels=labels_w, method="heat")
    carried = carry_weights(pts, verts, joints, weights, labels_w, n_joints)
    joints, weights = within_reach(carried.joints, carried.weights, reach)
    return SkinWeights(joints=joints, weights=weights, labels=carried.labels, method="heat")

