"""ATTACH (seed section 2.6): skin weights from the cross-section contours.

The seed ties every face crossed by a contour to that contour's candidate joint and weights
its vertices with normalised one-dimensional Gaussians of distance. Here the contour decides
*which part of the body* a vertex belongs to (the role of its candidate's chain: a leg
contour's vertices may only follow leg bones and the pelvis, never the other leg or a hanging
arm next to the torso), and the Gaussian of the vertex's distance to each allowed fitted bone,
with a width set by the contour's own radius, gives the weights:

    w_J(v) = exp(-(d_J(v) - d_min(v))^2 / (2 sigma_c^2)),   sigma_c = SIGMA_PER_RADIUS * r_c

normalised over the 4 largest. Bones are segments J -> child; their weight goes to J (the
joint whose rotation moves them). The input mesh is skinned, not just the decimated working
mesh: each input vertex takes the contour label of its nearest working vertex (cKDTree).
The weights are then averaged with the surface neighbours' a few times (sparse adjacency),
limited to the joints the vertex's label allows, so a contour boundary does not fold the
posed surface into a crease.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from .prepared import CHAIN_ROLES

MAX_INFLUENCES = 4
SMOOTHING_ITERATIONS = 4  # neighbour averaging of the weights over the surface
SMOOTHING_KEEP = 0.5  # share of a vertex's own weights kept in each iteration
SIGMA_PER_RADIUS = 0.5
MIN_SIGMA = 0.004  # body heights
MIN_WEIGHT = 1e-3
MISLABEL_RADII = 1.5
BONE_SAMPLING = 0.005  # body heights
CHUNK = 16384
ROLE_INDEX = {r: i for i, r in enumerate(CHAIN_ROLES)}
OTHER = ROLE_INDEX["other"]


@dataclass(frozen=True, eq=False)
class SkinWeights:
    """Per-vertex joint indices (V, 4) uint16 and weights (V, 4) float32 summing to 1."""

    joints: np.ndarray
    weights: np.ndarray
    labels: np.ndarray  # (V,) role index of each vertex's contour (CHAIN_ROLES order)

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


def skin_prepared(prepared, joint_positions_work: np.ndarray, parents: np.ndarray, joint_roles: np.ndarray) -> SkinWeights:
    """Weights for every INPUT vertex of `prepared` (labels transferred from the working mesh)."""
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
