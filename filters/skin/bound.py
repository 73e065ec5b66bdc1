"""Loose shells held to the body for weights made on the input mesh (the default Gaussians):
where clothes, eyes and face parts touch another shell, both share their weights (`bind_loose_input`)."""
from __future__ import annotations

import numpy as np

from lazyrig.skin.limits import joint_reach, reach_rows, within_reach
from lazyrig.skin.loose import input_shells
from lazyrig.skin.rigid import one_sided_shells, rigid_shells, touching_pairs, trunk_shells
from lazyrig.skin.thresholds import SKIN_THRESHOLDS
from lazyrig.skin.weights import SkinWeights, as_sparse, top_weights


def bind_loose_input(prepared, skin: SkinWeights, joint_positions_work: np.ndarray, parents: np.ndarray,
                     joint_roles: np.ndarray | None = None) -> SkinWeights:
    """The default's loose shells: points of different shells that touch at rest share their
    weights (`weld_touching`), within reach; a mesh in one piece is returned as it is. Unlike
    bone heat's `bind_loose_parts` nothing farther away is pulled: on the Gaussians that fade
    pulled a mannequin's pieces and a figure's fingers off their artist's segments (bench (b))."""
    shell = input_shells(prepared)  # mesh only: once
    if shell is None or len(shell) == 0 or shell.max() == 0:
        return skin
    pts = prepared.frame.to_working(prepared.input_vertices)
    parents = np.asarray(parents, dtype=np.int64)
    reach = joint_reach(parents, np.asarray(joint_positions_work, dtype=np.float64))
    joints, weights = skin.joints, skin.weights
    if joint_roles is not None:
        joints, weights = one_sided_shells(shell, joints, weights, joint_roles)  # a shoe never follows the other foot
        joints, weights = trunk_shells(shell, joints, weights, parents, joint_roles)  # a chest piece never follows the arms
    pairs = touching_pairs(pts, shell)
    joints, weights = rigid_shells(shell, joints, weights, len(parents), pts, joint_positions_work, parents, pairs,
                                   joint_roles, prepared.input_faces)  # a piece on one bone (or, on a body of pieces, any loose piece) moves rigidly
    joints, weights = weld_touching(pts, shell, joints, weights, len(parents), pairs)
    joints, weights = within_reach(joints, weights, reach, reach_rows(shell, pairs))  # (a body shell's own rows keep theirs)
    return SkinWeights(joints=joints, weights=weights, labels=skin.labels, method=skin.method)


def weld_touching(points: np.ndarray, shell: np.ndarray, joints: np.ndarray, weights: np.ndarray, n_joints: int,
                  pairs: np.ndarray | None = None):
    """Points of different shells closer than `touch` average their weights with each other
    (weld_iterations Jacobi steps over those pairs), so what touches at rest moves together.
    `pairs`: `touching_pairs(points, shell)` when the caller already has them."""
    from scipy import sparse

    if pairs is None:
        pairs = touching_pairs(points, shell)
    if len(pairs) == 0:
        return joints, weights
    n = len(points)
    adj = sparse.coo_matrix((np.ones(2 * len(pairs)), (pairs.ravel(), pairs[:, ::-1].ravel())), shape=(n, n)).tocsr()
    step = sparse.diags(1.0 / (1.0 + np.asarray(adj.sum(axis=1)).ravel())) @ (adj + sparse.identity(n, format="csr"))
    w = as_sparse(joints, weights, n_joints)
    for _ in range(SKIN_THRESHOLDS.weld_iterations):
        w = step @ w
    return top_weights(w, None, joints[:, 0])
