"""Loose shells bound to the body for weights made on the input mesh (the default Gaussians):
clothes, eyes and face parts take the weights of the body they touch (`bind_loose_input`)."""
from __future__ import annotations

import numpy as np

from lazyrig.skin.heat import bone_distance
from lazyrig.skin.limits import joint_reach, within_reach
from lazyrig.skin.loose import bind_loose_parts, shells
from lazyrig.skin.thresholds import SKIN_THRESHOLDS
from lazyrig.skin.weights import SkinWeights, as_sparse, top_weights


def bind_loose_input(prepared, skin: SkinWeights, joint_positions_work: np.ndarray, parents: np.ndarray) -> SkinWeights:
    """`bind_loose_parts` on the input mesh: every shell after the largest takes the weights of
    the larger shells' surface it touches or sits in, so touching shells move together."""
    pts = prepared.frame.to_working(prepared.input_vertices)
    faces = np.asarray(prepared.input_faces, dtype=np.int64)
    shell = shells(pts, faces)
    if len(shell) == 0 or shell.max() == 0:
        return skin
    parents = np.asarray(parents, dtype=np.int64)
    jp = np.asarray(joint_positions_work, dtype=np.float64)
    reach = joint_reach(parents, jp)
    joints, weights = bind_loose_parts(pts, faces, skin.joints, skin.weights, len(parents), shell, reach,
                                       bone_distance(pts, parents, jp))
    joints, weights = weld_touching(pts, shell, joints, weights, len(parents))
    joints, weights = within_reach(joints, weights, reach)
    return SkinWeights(joints=joints, weights=weights, labels=skin.labels, method=skin.method)


def weld_touching(points: np.ndarray, shell: np.ndarray, joints: np.ndarray, weights: np.ndarray, n_joints: int):
    """Points of different shells closer than `touch` average their weights with each other
    (weld_iterations Jacobi steps over those pairs), so what touches at rest moves together."""
    from scipy import sparse
    from scipy.spatial import cKDTree

    pairs = cKDTree(points).query_pairs(SKIN_THRESHOLDS.touch, output_type="ndarray")
    pairs = pairs[shell[pairs[:, 0]] != shell[pairs[:, 1]]] if len(pairs) else pairs
    if len(pairs) == 0:
        return joints, weights
    n = len(points)
    adj = sparse.coo_matrix((np.ones(2 * len(pairs)), (pairs.ravel(), pairs[:, ::-1].ravel())), shape=(n, n)).tocsr()
    step = sparse.diags(1.0 / (1.0 + np.asarray(adj.sum(axis=1)).ravel())) @ (adj + sparse.identity(n, format="csr"))
    w = as_sparse(joints, weights, n_joints)
    for _ in range(SKIN_THRESHOLDS.weld_iterations):
        w = step @ w
    return top_weights(w, None, joints[:, 0])
