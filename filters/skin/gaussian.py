"""The Gaussian ATTACH (`skin_prepared_gaussian`, the default method): Gaussians of the distance
to each bone a vertex's body part may follow (of d^2 - d_min^2: a blend along the bone, `_falloff`),
with a width from its contour's radius, then smoothed over the surface (`lazyrig.skin.smoothing`)."""
from __future__ import annotations

import functools

import numpy as np

from lazyrig.memo import remembered
from lazyrig.model.prepared import ROLE_INDEX
from lazyrig.skin.limits import OTHER, TRUNK_OTHER, allowed_joints, bone_allowance, trunk_other, vertex_labels, with_trunk_other
from lazyrig.skin.loose import input_shells
from lazyrig.skin.smoothing import smooth_weights, smoothing_step
from lazyrig.skin.thresholds import SKIN_THRESHOLDS
from lazyrig.skin.weights import MAX_INFLUENCES, SkinWeights, final_weights, top_columns


def segment_distance(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(P, B) distance of each point to each segment a_b -> b_b. The closest points and their
    distances are taken one axis at a time ((P, B) planes, not (P, B, 3) stacks), summed in
    the order np.linalg.norm sums them; the projections' dot products too, in the order
    np.einsum("pbk,bk->pb") sums three terms, (x + z) + y: the same bits, no (P, B, 3) array."""
    ab = b - a
    ll = np.einsum("bk,bk->b", ab, ab)
    x, y, z = ((points[:, k, None] - a[None, :, k]) * ab[:, k] for k in range(3))
    t = ((x + z) + y) / np.where(ll > 0, ll, 1.0)
    del x, y, z
    t = np.clip(t, 0.0, 1.0)
    total = None
    for k in range(3):
        d = points[:, k, None] - (a[None, :, k] + t * ab[:, k])
        d *= d
        total = d if total is None else total + d
    return np.sqrt(total)


def skin_vertices(
    points: np.ndarray,
    labels: np.ndarray,
    sigma: np.ndarray,
    joint_positions: np.ndarray,
    parents: np.ndarray,
    joint_roles: np.ndarray,
    refit: bool = True,
) -> tuple[np.ndarray, np.ndarray]:
    """Joint indices (P, 4) uint16 and float32 weights (P, 4) for points (working frame);
    `refit`: points far from every bone their label allows fall back on every bone."""
    parents = np.asarray(parents, dtype=np.int64)
    child, bone_joint, a, b = body_bones(joint_positions, parents)
    allow = with_trunk_other(bone_allowance(parents, joint_roles, child, bone_joint))
    order = np.argsort(bone_joint, kind="stable")
    bone_joint_s = bone_joint[order]
    p = len(points)
    out_j = np.zeros((p, MAX_INFLUENCES), dtype=np.uint16)
    out_w = np.zeros((p, MAX_INFLUENCES), dtype=np.float32)
    a_s, b_s = a[order], b[order]
    allow_s = allow[:, order]
    bone_tree = functools.cache(lambda: _bone_tree(a_s, b_s))  # the same tree for every label: built once
    for label in np.unique(labels):  # each label only measures the bones it may follow
        rows = np.flatnonzero(labels == label)
        cols = np.flatnonzero(allow_s[label]) if allow_s[label].any() else np.arange(len(order))
        for s in range(0, len(rows), SKIN_THRESHOLDS.gaussian_chunk):
            r = rows[s : s + SKIN_THRESHOLDS.gaussian_chunk]
            jj, ww = _weights_for(points[r], sigma[r], a_s, b_s, bone_joint_s, cols, bone_tree, refit)
            out_j[r], out_w[r] = jj, ww
    return out_j, out_w


def body_bones(joint_positions: np.ndarray, parents: np.ndarray):
    """Role joint, owning joint, start and end of every bone: each joint's bone to each child,
    without those of a root on the floor (a rig handle under the feet, as bone heat drops it:
    its bone up to the hips runs through the legs), and with a bone of each leaf continuing
    its parent's bone by leaf_bone (as bone heat's tails: a leaf hand moves the hand)."""
    child = np.flatnonzero(parents >= 0)
    owner = parents[child]
    handle = (parents[owner] < 0) & (joint_positions[owner, 1] < SKIN_THRESHOLDS.floor_root)
    if handle.all():
        handle[:] = False
    leaves = np.setdiff1d(child[~handle], parents)  # an IK target on the handle stays without a bone
    child, owner = child[~handle], owner[~handle]
    tip = joint_positions[leaves] + SKIN_THRESHOLDS.leaf_bone * (joint_positions[leaves] - joint_positions[parents[leaves]])
    return (np.concatenate([child, leaves]), np.concatenate([owner, leaves]),
            np.concatenate([joint_positions[owner], joint_positions[leaves]]), np.concatenate([joint_positions[child], tip]))


def _bone_tree(a: np.ndarray, b: np.ndarray) -> "cKDTree":
    """KD-tree over points sampled every SKIN_THRESHOLDS.bone_sampling along all bones."""
    from scipy.spatial import cKDTree

    length = np.linalg.norm(b - a, axis=1)
    n = np.maximum(2, np.ceil(length / SKIN_THRESHOLDS.bone_sampling).astype(np.int64) + 1)
    t = np.concatenate([np.linspace(0.0, 1.0, k) for k in n])
    idx = np.repeat(np.arange(len(a)), n)
    return cKDTree(a[idx] + t[:, None] * (b - a)[idx])


def _weights_for(pts: np.ndarray, sigma: np.ndarray, a: np.ndarray, b: np.ndarray, owner_of_bone: np.ndarray,
                 cols: np.ndarray, bone_tree, refit: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Top-4 normalised Gaussian weights of points against the bones `cols` (sorted by owner);
    points far from all of them (mislabelled) fall back on every bone, if `refit`. `bone_tree()`:
    the `_bone_tree` of all bones a -> b."""
    d = segment_distance(pts, a[cols], b[cols])
    radius = sigma / SKIN_THRESHOLDS.sigma_per_radius
    far = np.zeros(len(pts), dtype=bool)
    if len(cols) < len(a) and refit:
        nearest_any = bone_tree().query(pts)[0] - SKIN_THRESHOLDS.bone_sampling  # lower bound on the distance to any bone
        far = d.min(axis=1) > SKIN_THRESHOLDS.mislabel_radii * radius + np.maximum(nearest_any, 0.0) + SKIN_THRESHOLDS.bone_sampling
    out_j = np.zeros((len(pts), MAX_INFLUENCES), dtype=np.uint16)
    out_w = np.zeros((len(pts), MAX_INFLUENCES), dtype=np.float32)
    for sel, bones in ((~far, cols), (far, np.arange(len(a)))):
        if not sel.any():
            continue
        dist = d[sel] if bones is cols else segment_distance(pts[sel], a, b)
        owners_b = owner_of_bone[bones]
        starts = np.flatnonzero(np.r_[True, owners_b[1:] != owners_b[:-1]])
        owners = owners_b[starts]
        dj = np.minimum.reduceat(dist, starts, axis=1)  # (P, owners): nearest bone of each joint
        nearest = dj.argmin(axis=1)  # each point's nearest joint (dj's minimum, the first on a tie)
        dmin = np.take_along_axis(dj, nearest[:, None], axis=1)
        length = np.maximum.reduceat(np.linalg.norm(b[bones] - a[bones], axis=1), starts)  # each joint's longest bone
        w = _falloff(dj, dmin, sigma[sel, None], length, nearest)
        top, tw = top_columns(w)
        k = top.shape[1]
        out_j[sel, :k], out_w[sel, :k] = final_weights(owners[top], tw)
    return out_j, out_w


def _falloff(dj: np.ndarray, dmin: np.ndarray, sigma: np.ndarray, length: np.ndarray, nearest: np.ndarray) -> np.ndarray:
    """(P, U) Gaussian weight of each point's joints, exp(-(d_j^2 - d_min^2) / 2 s^2): past a
    joint by x along a bone that continues its parent's, d_parent^2 - d_child^2 = x^2 at any
    distance from the axis, so the blend is a Gaussian of width s along the bone (the plain
    difference d_j - d_min, ~ x^2 / 2r, blended thick parts over longer and stopped growing
    past a leaf's tip: a head's top kept half its weight on the neck). s: the vertex's width,
    at most blend_per_bone of the longer of the two joints' bones (`length`, per column), so
    where short bones meet (neck and head, fingers) the blend stays within them. `nearest`:
    each point's column of d_min."""
    near = length[nearest]
    cap = np.maximum(SKIN_THRESHOLDS.blend_per_bone * np.maximum(length[None, :], near[:, None]), SKIN_THRESHOLDS.min_sigma)
    s = np.minimum(sigma, cap)
    return np.exp(-0.5 * (dj * dj - dmin * dmin) / (s * s))


def _mesh_labels(prepared) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Input vertices in the working frame, each one's body-part label and Gaussian width (from
    its nearest working vertex): they depend on the mesh only, so a re-match reuses them."""
    labels_w, sigma_w = vertex_labels(prepared)
    skel = prepared.skeleton
    arm_tops = [skel.positions[c.candidate_ids[0], 1] for c in skel.chains if c.role in ("left_arm", "right_arm") and len(c.candidate_ids)]
    below = float(min(arm_tops)) - SKIN_THRESHOLDS.trunk_other_below_arms if arm_tops else -np.inf
    labels_w = trunk_other(labels_w, prepared.work_vertices, prepared.work_faces, below)
    from scipy.spatial import cKDTree

    pts = prepared.frame.to_working(prepared.input_vertices)
    _, near = cKDTree(prepared.work_vertices).query(pts)
    return pts, labels_w[near], sigma_w[near]


def skin_prepared_gaussian(prepared, joint_positions_work: np.ndarray, parents: np.ndarray, joint_roles: np.ndarray) -> SkinWeights:
    """The previous ATTACH: Gaussians of distance on every input vertex, smoothed over the surface."""
    pts, labels, sigma = remembered(prepared, "gaussian_labels", lambda: _mesh_labels(prepared))
    jp = np.asarray(joint_positions_work, dtype=np.float64)
    joints, weights = skin_vertices(pts, labels, sigma, jp, parents, joint_roles)
    shell = input_shells(prepared)
    rows = np.flatnonzero(head_pieces(shell, labels, joints, weights, joint_roles)) if shell is not None else ()
    if len(rows):  # hair, ribbons, a hat: weighted again as the head's, never an arm's they hang beside
        labels = labels.copy()
        labels[rows] = ROLE_INDEX["head"]
        joints[rows], weights[rows] = skin_vertices(pts[rows], labels[rows], sigma[rows], jp, parents, joint_roles, refit=False)
    allowed = with_trunk_other(allowed_joints(parents, joint_roles))[labels]
    n = len(prepared.input_vertices)
    step = remembered(prepared, "smoothing_step",
                      lambda: smoothing_step(prepared.input_faces, n, SKIN_THRESHOLDS.smoothing_keep, pts))
    joints, weights = smooth_weights(joints, weights, prepared.input_faces, len(parents), allowed, step=step)
    return SkinWeights(joints=joints, weights=weights, labels=np.where(labels == TRUNK_OTHER, OTHER, labels))


def head_pieces(shell: np.ndarray, labels: np.ndarray, joints: np.ndarray, weights: np.ndarray,
                joint_roles: np.ndarray) -> np.ndarray:
    """(V,) the unlabelled vertices (no chain's contour) of each loose shell, not the largest,
    with at least head_piece_share of its weight on the head's joints: a piece that hangs from
    the head (hair, a ribbon, a hat), whose tips the nearest bone gave to the hand beside them."""
    if len(shell) == 0 or shell.max() == 0:
        return np.zeros(len(shell), dtype=bool)
    n_shells = int(shell.max()) + 1
    on_head = np.asarray(joint_roles, dtype=np.int64)[joints.astype(np.int64)] == ROLE_INDEX["head"]
    head = np.bincount(shell, (weights * on_head).sum(axis=1), minlength=n_shells)
    total = np.bincount(shell, weights.sum(axis=1), minlength=n_shells)
    piece = head >= SKIN_THRESHOLDS.head_piece_share * total
    piece[0] = False
    return piece[shell] & np.isin(labels, (OTHER, TRUNK_OTHER))
