"""ATTACH (seed section 2.6): skin weights, by bone heat within the body-part limits.

The cross-section contours say *which part of the body* a vertex belongs to (the role of its
candidate's chain: a leg contour's vertices may only follow leg bones and the pelvis, never the
other leg or a hanging arm next to the torso). Within those limits the weights are Blender's
automatic weights (bone heat, Baran and Popovic 2007): every vertex is heated by its nearest
bone, the distance penalised where the surface faces away from the bone, and the heat diffuses
over the surface, (L + M H) w_J = M H p_J with H = HEAT_C / d^2 (`skin_prepared_heat`). Influences
stay within one long skeleton link of each other (no leak across body segments), at most 4,
summing to 1; loose shells (clothes, eyes, hair) take the weights of the body they sit on
(`bind_loose_parts`). The working mesh is skinned and the weights carried to the input.

The previous method (Gaussians of the distance to each allowed bone with a width from the
contour's radius, smoothed over the surface) is `skin_prepared_gaussian`, and still the default
of `skin_prepared` (`DEFAULT_SKIN_METHOD`; `lazyrig rig --skin heat` picks bone heat): bone heat
deforms far closer to the artists' rigs in bend poses, but on the fitted skeleton it agrees less
often with the artist's dominant segment on some bodies and takes 1.5 times as long on a
27k-face body, and a default does not trade one number for another (`bench/bench_skinning.py`).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from lazyrig.model.prepared import CHAIN_ROLES
from lazyrig.model.skeleton import topological_order

MAX_INFLUENCES = 4
SMOOTHING_ITERATIONS = 4  # neighbour averaging of the weights over the surface
SMOOTHING_KEEP = 0.5  # share of a vertex's own weights kept in each iteration
SIGMA_PER_RADIUS = 0.5
MIN_SIGMA = 0.004  # body heights
MIN_WEIGHT = 1e-3
MISLABEL_RADII = 1.5
BONE_SAMPLING = 0.005  # body heights
CHUNK = 16384
SKIN_METHODS = ("gaussian", "heat")  # `skin_prepared` methods
DEFAULT_SKIN_METHOD = "gaussian"  # kept until bone heat is no worse on every number (see module docstring)
ROLE_INDEX = {r: i for i, r in enumerate(CHAIN_ROLES)}
OTHER = ROLE_INDEX["other"]


@dataclass(frozen=True, eq=False)
class SkinWeights:
    """Per-vertex joint indices (V, 4) uint16 and weights (V, 4) float32 summing to 1."""

    joints: np.ndarray
    weights: np.ndarray
    labels: np.ndarray  # (V,) role index of each vertex's contour (CHAIN_ROLES order)
    method: str = "gaussian"  # which ATTACH made them (SKIN_METHODS)

    @property
    def max_influences(self) -> int:
        return int((self.weights > 0).sum(axis=1).max()) if len(self.weights) else 0

    @property
    def unweighted(self) -> int:
        return int((self.weights.sum(axis=1) <= 0).sum())


def contour_roles(prepared) -> np.ndarray:
    """Role index (CHAIN_ROLES order) of each contour: the chain of its candidate, or 'other'."""
    skel = prepared.skeleton
    roles = np.full(prepared.contours.n, OTHER, dtype=np.int64)
    for chain in sorted(skel.chains, key=lambda ch: ch.role == "spine"):  # spine last: wins the root
        ids = np.asarray(chain.candidate_ids, dtype=np.int64)
        cids = skel.contour_ids[ids]
        ok = cids >= 0
        roles[cids[ok]] = ROLE_INDEX.get(chain.role, OTHER)
    return roles


def vertex_labels(prepared) -> tuple[np.ndarray, np.ndarray]:
    """Role index and Gaussian width (working units) for each working vertex, from the nearest
    contour among those whose faces it touches; untouched vertices copy their nearest touched one."""
    verts = prepared.work_vertices
    cont = prepared.contours
    nv = len(verts)
    roles_c = contour_roles(prepared)
    sigma_c = np.maximum(SIGMA_PER_RADIUS * np.asarray(cont.radius, dtype=np.float64), MIN_SIGMA)
    labels = np.full(nv, OTHER, dtype=np.int64)
    sigma = np.full(nv, 0.03)
    if cont.n == 0 or len(cont.face_ids) == 0:
        return labels, sigma
    counts = np.diff(cont.face_ptr)
    contour_of_face = np.repeat(np.arange(cont.n), counts)
    tri = prepared.work_faces[cont.face_ids]  # (K, 3)
    vid = tri.reshape(-1)
    cid = np.repeat(contour_of_face, 3)
    dist = np.linalg.norm(verts[vid] - cont.centroids[cid], axis=1)
    order = np.lexsort((dist, vid))
    vid_s, cid_s = vid[order], cid[order]
    first = np.ones(len(vid_s), dtype=bool)
    first[1:] = vid_s[1:] != vid_s[:-1]
    touched = vid_s[first]
    labels[touched] = roles_c[cid_s[first]]
    sigma[touched] = sigma_c[cid_s[first]]
    rest = np.setdiff1d(np.arange(nv), touched)
    if len(rest) and len(touched):
        _, near = cKDTree(verts[touched]).query(verts[rest])
        labels[rest] = labels[touched[near]]
        sigma[rest] = sigma[touched[near]]
    return labels, sigma


def allowed_bones(bone_roles: np.ndarray, bone_joint_roles: np.ndarray, bone_joint_parent_roles: np.ndarray) -> np.ndarray:
    """(R, B) bool: which bones a vertex labelled with each role may follow.

    Limbs and head: their own bones plus torso (spine) bones. Torso: torso and head bones plus
    limb bones moved by a torso joint or by a limb's first joint (clavicle, pelvis side).
    'other' (or unlabelled) follows everything."""
    n_roles = len(CHAIN_ROLES)
    spine, head = ROLE_INDEX["spine"], ROLE_INDEX["head"]
    central = np.isin(bone_joint_roles, (spine, head))
    allowed = np.zeros((n_roles, len(bone_roles)), dtype=bool)
    for r in range(n_roles):
        if r == OTHER:
            allowed[r] = True
        elif r == spine:
            allowed[r] = np.isin(bone_roles, (spine, head)) | central | np.isin(bone_joint_parent_roles, (spine, head))
        else:
            allowed[r] = (bone_roles == r) | (bone_joint_roles == spine)
    return allowed


def allowed_joints(parents: np.ndarray, joint_roles: np.ndarray) -> np.ndarray:
    """(R, J) bool: joints whose bones a vertex labelled with each role may follow
    (`allowed_bones` per owning joint; a role allowed nothing is allowed everything)."""
    parents = np.asarray(parents, dtype=np.int64)
    roles = np.asarray(joint_roles, dtype=np.int64)
    n = len(parents)
    child = np.arange(1, n)
    bone_joint = parents[child]
    parent_roles = np.where(parents >= 0, roles[np.maximum(parents, 0)], roles)
    allow = allowed_bones(roles[child], roles[bone_joint], parent_roles[bone_joint])
    mask = np.zeros((allow.shape[0], n), dtype=bool)
    rows, bones = np.nonzero(allow)
    mask[rows, bone_joint[bones]] = True
    leaf = ~np.isin(child[bones], parents)  # a leaf's own bone (see _bones) is allowed with the bone into it
    mask[rows[leaf], child[bones[leaf]]] = True
    mask[~mask.any(axis=1)] = True
    return mask


def _segment_distance(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(P, B) distance of each point to each segment a_b -> b_b."""
    ab = b - a
    ll = np.einsum("bk,bk->b", ab, ab)
    ap = points[:, None, :] - a[None, :, :]
    t = np.einsum("pbk,bk->pb", ap, ab) / np.where(ll > 0, ll, 1.0)
    t = np.clip(t, 0.0, 1.0)
    closest = a[None] + t[..., None] * ab[None]
    return np.linalg.norm(points[:, None, :] - closest, axis=2)


def skin_vertices(
    points: np.ndarray,
    labels: np.ndarray,
    sigma: np.ndarray,
    joint_positions: np.ndarray,
    parents: np.ndarray,
    joint_roles: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Joint indices (P, 4) uint16 and float32 weights (P, 4) for points (working frame)."""
    parents = np.asarray(parents, dtype=np.int64)
    n = len(parents)
    child = np.arange(1, n)
    bone_joint = parents[child]
    a = joint_positions[bone_joint]
    b = joint_positions[child]
    roles = np.asarray(joint_roles, dtype=np.int64)
    parent_roles = np.where(parents >= 0, roles[np.maximum(parents, 0)], roles)
    allow = allowed_bones(roles[child], roles[bone_joint], parent_roles[bone_joint])
    order = np.argsort(bone_joint, kind="stable")
    bone_joint_s = bone_joint[order]
    starts = np.flatnonzero(np.r_[True, bone_joint_s[1:] != bone_joint_s[:-1]])
    owners = bone_joint_s[starts]
    p = len(points)
    out_j = np.zeros((p, MAX_INFLUENCES), dtype=np.uint16)
    out_w = np.zeros((p, MAX_INFLUENCES), dtype=np.float32)
    a_s, b_s = a[order], b[order]
    allow_s = allow[:, order]
    for label in np.unique(labels):  # each label only measures the bones it may follow
        rows = np.flatnonzero(labels == label)
        cols = np.flatnonzero(allow_s[label]) if allow_s[label].any() else np.arange(len(order))
        for s in range(0, len(rows), CHUNK):
            r = rows[s : s + CHUNK]
            jj, ww = _weights_for(points[r], sigma[r], a_s, b_s, bone_joint_s, cols)
            out_j[r], out_w[r] = jj, ww
    return out_j, out_w


def _bone_tree(a: np.ndarray, b: np.ndarray) -> cKDTree:
    """KD-tree over points sampled every BONE_SAMPLING along all bones."""
    length = np.linalg.norm(b - a, axis=1)
    n = np.maximum(2, np.ceil(length / BONE_SAMPLING).astype(np.int64) + 1)
    t = np.concatenate([np.linspace(0.0, 1.0, k) for k in n])
    idx = np.repeat(np.arange(len(a)), n)
    return cKDTree(a[idx] + t[:, None] * (b - a)[idx])


def _weights_for(pts: np.ndarray, sigma: np.ndarray, a: np.ndarray, b: np.ndarray, owner_of_bone: np.ndarray,
                 cols: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Top-4 normalised Gaussian weights of points against the bones `cols` (sorted by owner);
    points far from all of them (mislabelled) fall back on every bone."""
    d = _segment_distance(pts, a[cols], b[cols])
    radius = sigma / SIGMA_PER_RADIUS
    far = np.zeros(len(pts), dtype=bool)
    if len(cols) < len(a):
        nearest_any = _bone_tree(a, b).query(pts)[0] - BONE_SAMPLING  # lower bound on the distance to any bone
        far = d.min(axis=1) > MISLABEL_RADII * radius + np.maximum(nearest_any, 0.0) + BONE_SAMPLING
    out_j = np.zeros((len(pts), MAX_INFLUENCES), dtype=np.uint16)
    out_w = np.zeros((len(pts), MAX_INFLUENCES), dtype=np.float32)
    for sel, bones in ((~far, cols), (far, np.arange(len(a)))):
        if not sel.any():
            continue
        dist = d[sel] if bones is cols else _segment_distance(pts[sel], a, b)
        owners_b = owner_of_bone[bones]
        starts = np.flatnonzero(np.r_[True, owners_b[1:] != owners_b[:-1]])
        owners = owners_b[starts]
        dj = np.minimum.reduceat(dist, starts, axis=1)  # (P, owners): nearest bone of each joint
        dmin = dj.min(axis=1, keepdims=True)
        w = np.exp(-0.5 * ((dj - dmin) / sigma[sel, None]) ** 2)
        k = min(MAX_INFLUENCES, w.shape[1])
        top = np.argpartition(-w, k - 1, axis=1)[:, :k] if w.shape[1] > k else np.tile(np.arange(w.shape[1]), (len(w), 1))
        tw = np.take_along_axis(w, top, axis=1)
        srt = np.argsort(-tw, axis=1, kind="stable")
        top = np.take_along_axis(top, srt, axis=1)
        tw = np.take_along_axis(tw, srt, axis=1)
        out_j[sel, :k], out_w[sel, :k] = _final_weights(owners[top], tw)
    return out_j, out_w


def skin_prepared(prepared, joint_positions_work: np.ndarray, parents: np.ndarray, joint_roles: np.ndarray,
                  method: str = DEFAULT_SKIN_METHOD) -> SkinWeights:
    """ATTACH: weights for every input vertex of `prepared` by `method` ("gaussian" or "heat")."""
    if method == "heat":
        return skin_prepared_heat(prepared, joint_positions_work, parents, joint_roles)
    if method == "gaussian":
        return skin_prepared_gaussian(prepared, joint_positions_work, parents, joint_roles)
    raise ValueError(f"unknown skinning method {method!r}: use one of {', '.join(SKIN_METHODS)}")


def skin_prepared_heat(prepared, joint_positions_work: np.ndarray, parents: np.ndarray, joint_roles: np.ndarray) -> SkinWeights:
    """Weights for every INPUT vertex of `prepared`: bone heat on the working mesh within the
    joints each body part may follow, loose shells bound to the body, carried to the input."""
    parents = np.asarray(parents, dtype=np.int64)
    n_joints = len(parents)
    jp = np.asarray(joint_positions_work, dtype=np.float64)
    verts, faces = np.asarray(prepared.work_vertices, dtype=np.float64), np.asarray(prepared.work_faces, dtype=np.int64)
    labels_w, _ = vertex_labels(prepared)
    from lazyrig.formats.gltf_write import vertex_normals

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


CARRY_NEIGHBOURS = 4  # working vertices blended (inverse distance) for each input vertex


def carry_weights(points: np.ndarray, verts: np.ndarray, joints: np.ndarray, weights: np.ndarray, labels: np.ndarray,
                  n_joints: int) -> SkinWeights:
    """Working-mesh weights carried to other points (the input vertices of a decimated scan):
    inverse-distance blend of the nearest working vertices, then the 4 largest."""
    from scipy import sparse

    d, near = cKDTree(verts).query(points, k=min(CARRY_NEIGHBOURS, len(verts)))
    d, near = d.reshape(len(points), -1), near.reshape(len(points), -1)
    inv = 1.0 / np.maximum(d, 1e-9)
    inv /= inv.sum(axis=1, keepdims=True)
    pick = sparse.csr_matrix((inv.ravel(), (np.repeat(np.arange(len(points)), near.shape[1]), near.ravel())),
                             shape=(len(points), len(verts)))
    j, w = _top_weights(pick @ _as_sparse(joints, weights, n_joints), None, joints[near[:, 0], 0])
    return SkinWeights(joints=j, weights=w, labels=labels[near[:, 0]])


def skin_prepared_gaussian(prepared, joint_positions_work: np.ndarray, parents: np.ndarray, joint_roles: np.ndarray) -> SkinWeights:
    """The previous ATTACH: Gaussians of distance on every input vertex, smoothed over the surface."""
    labels_w, sigma_w = vertex_labels(prepared)
    pts = prepared.frame.to_working(prepared.input_vertices)
    _, near = cKDTree(prepared.work_vertices).query(pts)
    labels = labels_w[near]
    sigma = sigma_w[near]
    joints, weights = skin_vertices(pts, labels, sigma, np.asarray(joint_positions_work, dtype=np.float64), parents, joint_roles)
    allowed = allowed_joints(parents, joint_roles)[labels]
    joints, weights = smooth_weights(joints, weights, prepared.input_faces, len(parents), allowed)
    return SkinWeights(joints=joints, weights=weights, labels=labels)


def smooth_weights(joints: np.ndarray, weights: np.ndarray, faces: np.ndarray, n_joints: int,
                   allowed: np.ndarray | None = None, iterations: int = SMOOTHING_ITERATIONS,
                   keep: float = SMOOTHING_KEEP) -> tuple[np.ndarray, np.ndarray]:
    """Average each vertex's weights with its surface neighbours' a few times, then keep the 4
    largest again: neighbouring vertices that picked different bones (a contour boundary, a
    Gaussian tie) would otherwise fold the surface into creases and spikes when posed.
    `allowed` (V, J) bool limits what a vertex may pick up from its neighbours (a left-leg
    vertex never takes the right leg's joints across the crotch); its own joints stay allowed."""
    from scipy import sparse

    n = len(joints)
    if iterations <= 0 or n == 0 or len(faces) == 0:
        return joints, weights
    f = np.asarray(faces, dtype=np.int64)
    rows = np.concatenate([f[:, 0], f[:, 1], f[:, 2], f[:, 1], f[:, 2], f[:, 0]])
    cols = np.concatenate([f[:, 1], f[:, 2], f[:, 0], f[:, 0], f[:, 1], f[:, 2]])
    adj = sparse.csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(n, n))
    adj.data[:] = 1.0
    degree = np.asarray(adj.sum(axis=1)).ravel()
    lonely = degree == 0
    step = sparse.diags(np.where(lonely, 0.0, (1.0 - keep) / np.maximum(degree, 1))) @ adj
    step = step + sparse.diags(np.where(lonely, 1.0, keep))
    w = sparse.csr_matrix((weights.astype(np.float64).ravel(), (np.repeat(np.arange(n), joints.shape[1]), joints.astype(np.int64).ravel())),
                          shape=(n, n_joints))
    w.eliminate_zeros()
    own_keys = np.sort(w.tocoo().row.astype(np.int64) * n_joints + w.tocoo().col)
    for _ in range(iterations):
        w = (step @ w).tocsr()
    w = w.tocoo()
    rows, cols, vals = w.row, w.col, w.data
    if allowed is not None:
        keys = rows.astype(np.int64) * n_joints + cols
        pos = np.minimum(np.searchsorted(own_keys, keys), len(own_keys) - 1)
        ok = allowed[rows, cols] | (own_keys[pos] == keys)
        rows, cols, vals = rows[ok], cols[ok], vals[ok]
    order = np.lexsort((cols, -vals, rows))  # per row: largest first, ties by joint index
    rows, cols, vals = rows[order], cols[order], vals[order]
    starts = np.searchsorted(rows, np.arange(n))
    rank = np.arange(len(rows)) - starts[rows]
    keep_top = rank < MAX_INFLUENCES
    rows, cols, vals, rank = rows[keep_top], cols[keep_top], vals[keep_top], rank[keep_top]
    tw = np.zeros((n, MAX_INFLUENCES))
    top = np.zeros((n, MAX_INFLUENCES), dtype=np.int64)
    tw[rows, rank] = vals
    top[rows, rank] = cols
    return _final_weights(top, tw)


def _final_weights(joints: np.ndarray, weights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per row, weights sorted largest first -> normalised, tiny ones dropped, float32 summing
    to 1 (the largest absorbs rounding); an unused slot is joint 0 with weight 0 (glTF)."""
    w = weights / weights.sum(axis=1, keepdims=True)
    w[w < MIN_WEIGHT] = 0.0
    w = w / w.sum(axis=1, keepdims=True)
    out_j = np.where(w > 0, joints, 0).astype(np.uint16)
    out_w = w.astype(np.float32)
    out_w[:, 0] += np.float32(1.0) - out_w.sum(axis=1, dtype=np.float32)
    return out_j, out_w


# --- bone heat (Baran and Popovic 2007) -------------------------------------------------------
HEAT_C = 3.0  # Blender's C_WEIGHT 1 on its area-normalised Laplacian (a third of the ring area here)
NORMAL_SLACK = 1.001  # Blender's: a bone right behind the surface is 2000 times farther
TIE_EPSILON = 1e-4  # bones this nearly as near (shared joint ends) share a vertex's heat
MIN_BONE_LENGTH = 1e-3  # body heights: a shorter bone (a zero-length hip joint) is a main bone only if none is longer
FLOOR_ROOT = 0.05  # body heights: a root joint this low (on the floor, under the body) owns no heat bone
LEAF_BONE = 0.5  # a leaf joint's bone continues its parent's bone for this share of its length (Blender's tail)
SOURCE_CHUNK = 4096  # points per block of the (P, B, 3) bone-distance arrays
MISLABEL_RATIO = 2.0  # a vertex whose allowed bones are this much farther (penalised) than the nearest is mislabelled
MISLABEL_MARGIN = 0.02  # body heights added to that bound, so near ties never count as mislabels
MIN_HEAT_DISTANCE = 0.005  # body heights: vertices nearer their bone than this are pulled as if this far
COT_CAP = 20.0  # cotangent weights clamped to [0, COT_CAP]: degenerate and obtuse triangles stay harmless
MASS_FLOOR = 1e-12  # mass of a vertex in no triangle, so the system stays definite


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
    w.data = np.clip(w.data, 0.0, COT_CAP)
    w.setdiag(0.0)
    w.eliminate_zeros()
    lap = sparse.diags(np.asarray(w.sum(axis=1)).ravel()) - w
    mass = np.bincount(f.ravel(), weights=np.repeat(area2 / 6.0, 3), minlength=n)
    return lap.tocsr(), np.maximum(mass, MASS_FLOOR)


def _bones(parents: np.ndarray, positions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Heat bones as an artist's armature has them: (owner joint, role joint, start, end).
    Each joint's bone goes to its main child, the one that best continues its parent's bone
    (the most upward one at a root; a real length first), so the chest's bone goes up the
    neck, not out to the shoulders, which their own bones cover; a leaf joint (a hand with no
    fingers, an end site) continues its parent's bone by LEAF_BONE of its length. The role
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
    score = np.einsum("ij,ij->i", d, before) / np.maximum(length, 1e-12) + 2.0 * (length > MIN_BONE_LENGTH)
    order = np.lexsort((-score, par))
    first = np.r_[True, par[order][1:] != par[order][:-1]]
    keep = order[first]
    handle = (parents[par[keep]] < 0) & (positions[par[keep], 1] < FLOOR_ROOT)  # a rig handle, not a body part
    keep = keep[~handle]
    leaves = np.setdiff1d(child, parents)
    tip = positions[leaves] + LEAF_BONE * (positions[leaves] - positions[parents[leaves]])
    owner = np.concatenate([par[keep], leaves])
    role_joint = np.concatenate([child[keep], leaves])
    return owner, role_joint, positions[owner], np.concatenate([positions[child[keep]], tip])


def _penalised_distance(points: np.ndarray, normals: np.ndarray, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(P, B) distance of each point to each segment, and that distance divided by
    0.5 (cos + NORMAL_SLACK), cos between the point's normal and the direction from the bone:
    a bone the surface faces away from (the arm's, seen from the flank under it) is far."""
    ab = b - a
    ll = np.einsum("bk,bk->b", ab, ab)
    ap = points[:, None, :] - a[None, :, :]
    t = np.clip(np.einsum("pbk,bk->pb", ap, ab) / np.where(ll > 0, ll, 1.0), 0.0, 1.0)
    d = ap - t[..., None] * ab[None]
    dist = np.linalg.norm(d, axis=2)
    cos = np.einsum("pbk,pk->pb", d, normals) / np.maximum(dist, 1e-12)
    return dist, dist / (0.5 * (cos + NORMAL_SLACK))


def nearest_bones(points: np.ndarray, normals: np.ndarray, labels: np.ndarray, joint_positions: np.ndarray,
                  parents: np.ndarray, joint_roles: np.ndarray):
    """Heat sources of each point (Blender's rule): the bones, among those its label allows,
    at the smallest normal-penalised distance (ties share), as (P, J) csr source shares; the
    penalised distance; the label used ('other' where every allowed bone is much farther
    than the nearest bone: a fingertip that the contours gave to the torso); and the owner of
    the nearest source bone."""
    from scipy import sparse

    parents = np.asarray(parents, dtype=np.int64)
    roles = np.asarray(joint_roles, dtype=np.int64)
    owner, child, a, b = _bones(parents, joint_positions)
    parent_roles = np.where(parents >= 0, roles[np.maximum(parents, 0)], roles)
    allow = allowed_bones(roles[child], roles[owner], parent_roles[owner])
    n = len(points)
    out_d = np.zeros(n)
    out_o = np.zeros(n, dtype=np.int64)
    out_l = np.asarray(labels, dtype=np.int64).copy()
    src_r, src_c, src_v = [], [], []
    allow[~allow.any(axis=1)] = True
    for s in range(0, n, SOURCE_CHUNK):
        r = np.arange(s, min(n, s + SOURCE_CHUNK))
        _, pen = _penalised_distance(points[r], normals[r], a, b)
        pen_allowed = np.where(allow[out_l[r]], pen, np.inf)
        far = pen_allowed.min(axis=1) > MISLABEL_RATIO * pen.min(axis=1) + MISLABEL_MARGIN
        pen_allowed[far] = pen[far]
        out_l[r[far]] = OTHER
        dmin = pen_allowed.min(axis=1)
        tie = pen_allowed <= dmin[:, None] * (1.0 + TIE_EPSILON)
        pi, bi = np.nonzero(tie)
        share = 1.0 / tie.sum(axis=1)
        src_r.append(r[pi]), src_c.append(owner[bi]), src_v.append(share[pi])
        out_d[r] = dmin
        out_o[r] = owner[pen_allowed.argmin(axis=1)]
    src = sparse.csr_matrix((np.concatenate(src_v), (np.concatenate(src_r), np.concatenate(src_c))), shape=(n, len(parents)))
    return src, out_d, out_l, out_o


def heat_weights(vertices: np.ndarray, faces: np.ndarray, sources, distance: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Dense (V, U) bone-heat weights of the U joints that are some vertex's source, and those
    joints: (L + M H) w_J = M H p_J, H = HEAT_C / d^2, p_J the source shares (`nearest_bones`);
    one symmetric factorisation, one solve per source joint."""
    from scipy import sparse
    from scipy.sparse.linalg import splu

    lap, mass = cotan_laplacian(vertices, faces)
    mh = mass * HEAT_C / np.maximum(distance, MIN_HEAT_DISTANCE) ** 2
    lu = splu((lap + sparse.diags(mh)).tocsc(), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
              options={"SymmetricMode": True})
    sources = sparse.csc_matrix(sources)
    used = np.flatnonzero(np.diff(sources.indptr) > 0)
    rhs = (sparse.diags(mh) @ sources[:, used]).toarray()
    x = lu.solve(rhs)
    x[x < MIN_WEIGHT] = 0.0
    return x, used


def top_dense(x: np.ndarray, columns: np.ndarray, allowed: np.ndarray | None, fallback: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """`_top_weights` for dense (V, U) weights of the joints `columns`: allowed only, the 4
    largest (argpartition), normalised; a row left with nothing follows its `fallback` joint."""
    w = np.where(allowed[:, columns], x, 0.0) if allowed is not None else x.copy()
    k = min(MAX_INFLUENCES, w.shape[1])
    top = np.argpartition(-w, k - 1, axis=1)[:, :k] if w.shape[1] > k else np.tile(np.arange(w.shape[1]), (len(w), 1))
    tw = np.take_along_axis(w, top, axis=1)
    order = np.argsort(-tw, axis=1, kind="stable")
    top, tw = np.take_along_axis(top, order, axis=1), np.take_along_axis(tw, order, axis=1)
    joints = np.zeros((len(w), MAX_INFLUENCES), dtype=np.int64)
    weights = np.zeros((len(w), MAX_INFLUENCES))
    joints[:, :k], weights[:, :k] = columns[top], tw
    empty = weights[:, 0] <= 0
    joints[empty, 0], weights[empty, 0] = fallback[empty], 1.0
    return _final_weights(joints, weights)


LONG_BONE = 0.02  # body heights: a link at least this long separates body parts (a clavicle, an upper arm)


def joint_reach(parents: np.ndarray, positions: np.ndarray) -> np.ndarray:
    """(J, J) bool: joints at most one long link apart along the skeleton. A vertex's influences
    are kept pairwise within reach (`within_reach`): a forearm vertex may follow the elbow with
    the shoulder or the hand, never the torso two bones up (no leak across body segments)."""
    parents = np.asarray(parents, dtype=np.int64)
    n = len(parents)
    link = np.zeros(n)
    has = parents >= 0
    link[has] = np.linalg.norm(positions[has] - positions[parents[has]], axis=1)
    count = np.zeros(n, dtype=np.int64)  # long links from the root down to each joint
    anc = np.eye(n, dtype=bool)  # anc[i, j]: i is j or an ancestor of j
    for j in topological_order(parents):
        p = parents[j]
        if p >= 0:
            count[j] = count[p] + int(link[j] >= LONG_BONE)
            anc[:, j] |= anc[:, p]
    lca_count = np.zeros((n, n), dtype=np.int64)
    for i in np.argsort(count, kind="stable"):  # deeper common ancestors overwrite shallower ones
        both = np.outer(anc[i], anc[i])
        lca_count[both] = count[i]
    return count[:, None] + count[None, :] - 2 * lca_count <= 1


def within_reach(joints: np.ndarray, weights: np.ndarray, reach: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Drop, largest first, each influence not within `reach` of every larger one kept (a hip
    vertex may follow the pelvis and the thigh, or the thigh and the shin, never all three)."""
    w = weights.astype(np.float64).copy()
    j = joints.astype(np.int64)
    for k in range(1, w.shape[1]):
        for m in range(k):
            w[:, k] = np.where((w[:, m] > 0) & ~reach[j[:, k], j[:, m]], 0.0, w[:, k])
    order = np.argsort(-w, axis=1, kind="stable")  # kept ones first again, largest first
    return _final_weights(np.take_along_axis(j, order, axis=1), np.take_along_axis(w, order, axis=1))


def _top_weights(w, allowed: np.ndarray | None, fallback: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per row of the (V, J) sparse weights: only the allowed joints, the 4 largest, normalised
    (`_final_weights`); a row left with nothing follows its `fallback` joint alone."""
    w = w.tocoo()
    n, n_joints = w.shape
    rows, cols, vals = w.row.astype(np.int64), w.col.astype(np.int64), w.data
    ok = vals > 0
    if allowed is not None:
        ok &= allowed[rows, cols]
    rows, cols, vals = rows[ok], cols[ok], vals[ok]
    empty = np.setdiff1d(np.arange(n), rows)
    rows = np.concatenate([rows, empty])
    cols = np.concatenate([cols, np.asarray(fallback, dtype=np.int64)[empty]])
    vals = np.concatenate([vals, np.ones(len(empty))])
    order = np.lexsort((cols, -vals, rows))  # per row: largest first, ties by joint index
    rows, cols, vals = rows[order], cols[order], vals[order]
    starts = np.searchsorted(rows, np.arange(n))
    rank = np.arange(len(rows)) - starts[rows]
    keep = rank < MAX_INFLUENCES
    tw = np.zeros((n, MAX_INFLUENCES))
    top = np.zeros((n, MAX_INFLUENCES), dtype=np.int64)
    tw[rows[keep], rank[keep]] = vals[keep]
    top[rows[keep], rank[keep]] = cols[keep]
    return _final_weights(top, tw)


def _row_argmax(m) -> np.ndarray:
    """Column of each row's largest entry in a sparse matrix (0 for an empty row), vectorised."""
    c = m.tocoo()
    order = np.lexsort((-c.data, c.row))
    first = np.r_[True, c.row[order][1:] != c.row[order][:-1]] if len(order) else np.zeros(0, dtype=bool)
    out = np.zeros(m.shape[0], dtype=np.int64)
    out[c.row[order][first]] = c.col[order][first]
    return out


def _as_sparse(joints: np.ndarray, weights: np.ndarray, n_joints: int):
    from scipy import sparse

    n = len(joints)
    return sparse.csr_matrix((weights.astype(np.float64).ravel(), (np.repeat(np.arange(n), joints.shape[1]),
                                                                    joints.astype(np.int64).ravel())), shape=(n, n_joints))


BIND_NEAR = 0.01  # body heights: a loose shell's point this near the body (or inside it) moves with the body
BIND_FAR = 0.03  # body heights: beyond this a loose shell keeps its own weights (fading in between)
BIND_INSIDE = 0.05  # body heights: inside the largest shell and this near a larger shell's surface: bound (eyes, teeth)
OWN_BONE = 0.06  # body heights: a loose point this near its own bone belongs to it (a hand, not a ponytail)
SNAP = 0.002  # body heights: a loose point this near a body vertex takes exactly that vertex's weights
BIND_CANDIDATES = 6  # nearest body vertices whose triangles are tried for a point's nearest surface point
WELD = 1e-7  # body heights: vertices this close are one point when finding shells


def shells(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(V,) shell index of each vertex: connected faces, coincident vertices welded; 0 = the largest."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    n = len(vertices)
    weld = cKDTree(vertices).query_pairs(WELD, output_type="ndarray")
    f = np.asarray(faces, dtype=np.int64)
    rows = np.concatenate([f[:, 0], f[:, 1], weld[:, 0]])
    cols = np.concatenate([f[:, 1], f[:, 2], weld[:, 1]])
    _, comp = connected_components(coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(n, n)), directed=False)
    rank = np.argsort(np.argsort(-np.bincount(comp), kind="stable"), kind="stable")
    return rank[comp]


def surface_blend(points: np.ndarray, vertices: np.ndarray, faces: np.ndarray, vertex_ids: np.ndarray):
    """Each point's nearest point on the surface (faces among `vertex_ids`' triangles): the three
    vertex indices, barycentric weights (P, 3) and the distance."""
    sub = np.isin(faces, vertex_ids).all(axis=1)
    f = np.asarray(faces, dtype=np.int64)[sub]
    tree = cKDTree(vertices[vertex_ids])
    _, near = tree.query(points, k=min(BIND_CANDIDATES, len(vertex_ids)))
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
    snap = np.linalg.norm(points - vertices[near[:, 0]], axis=1) <= SNAP  # touching a vertex: take it whole
    best_t[snap], best_b[snap] = near[snap, :1], np.array([1.0, 0.0, 0.0])
    best_t[snap, 1:] = near[snap, :1]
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


def bind_loose_parts(vertices: np.ndarray, faces: np.ndarray, joints: np.ndarray, weights: np.ndarray, n_joints: int,
                     shell: np.ndarray | None = None, reach: np.ndarray | None = None,
                     bone_distance: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Shells in order of size, each after the larger ones: a point of a smaller shell (a jacket,
    an eye, a belt, a hand modelled apart) takes the weights of the larger shells' surface it lies
    on (nearest point, barycentric) or inside (of the largest), fading to its own weights between
    BIND_NEAR and BIND_FAR from it, so touching shells move together. With `reach` (J, J) and
    each point's `bone_distance` to its own nearest bone: a point nearer than OWN_BONE to its
    bone binds only onto a surface whose main joint is within reach of its own (a hand
    modelled apart that rests on the thigh stays with the arm; a ponytail binds to the head)."""
    from scipy import sparse

    from lazyrig.mesh.inside import inside_mesh

    shell = shells(vertices, faces) if shell is None else shell
    n_shells = int(shell.max()) + 1 if len(shell) else 0
    if n_shells < 2:
        return joints, weights
    faces = np.asarray(faces, dtype=np.int64)
    face_shell = shell[faces[:, 0]]
    lo = np.full((n_shells, 3), np.inf)
    hi = np.full((n_shells, 3), -np.inf)
    np.minimum.at(lo, shell, vertices)
    np.maximum.at(hi, shell, vertices)
    inside_body = np.zeros(len(vertices), dtype=bool)
    rest = np.flatnonzero(shell > 0)
    body_faces = faces[face_shell == 0]
    if len(body_faces):
        inside_body[rest] = inside_mesh(vertices, body_faces, vertices[rest])
    joints, weights = joints.copy(), weights.copy()
    for k in range(1, n_shells):
        own = np.flatnonzero(shell == k)
        near = np.flatnonzero(np.all((lo[:k] <= hi[k] + BIND_FAR) & (hi[:k] >= lo[k] - BIND_FAR), axis=1))
        if len(near) == 0:
            continue
        targets = np.flatnonzero(np.isin(shell, near))
        t_faces = faces[np.isin(face_shell, near)]
        if len(t_faces) == 0:
            continue
        tri, bary, dist = surface_blend(vertices[own], vertices, t_faces, targets)
        alpha = np.clip((BIND_FAR - dist) / (BIND_FAR - BIND_NEAR), 0.0, 1.0)
        alpha[inside_body[own] & (dist <= BIND_INSIDE)] = 1.0
        if not alpha.any():
            continue
        src = _as_sparse(joints, weights, n_joints)
        pick = sparse.csr_matrix((bary.ravel(), (np.repeat(np.arange(len(own)), 3), tri.ravel())), shape=(len(own), len(vertices)))
        target = (pick @ src).tocsr()
        if reach is not None:
            main = _row_argmax(target)
            sure = np.ones(len(own), dtype=bool) if bone_distance is None else bone_distance[own] < OWN_BONE
            alpha[sure & ~reach[main, joints[own, 0].astype(np.int64)]] = 0.0
        blended = sparse.diags(alpha) @ target + sparse.diags(1.0 - alpha) @ _as_sparse(joints[own], weights[own], n_joints)
        joints[own], weights[own] = _top_weights(blended, None, joints[own, 0])
    return joints, weights
