"""Rigid parts: a loose shell that lies (almost) wholly on one bone of the skeleton (a robot's
forearm plate, a helmet, an eye) follows that bone alone, every vertex the same weights, as
the artists of bodies made of parts skin them; a shell that spans a joint (a sleeve over the
elbow, a knee cap between thigh and shin) keeps its smooth weights (`rigid_shells`)."""
from __future__ import annotations

import numpy as np

from lazyrig.skin.thresholds import SKIN_THRESHOLDS
from lazyrig.skin.weights import as_sparse


def shell_joint_shares(shell: np.ndarray, joints: np.ndarray, weights: np.ndarray, n_joints: int) -> np.ndarray:
    """(S, J) mean weight of each joint over each shell's vertices (rows sum to 1)."""
    from scipy import sparse

    n = len(shell)
    member = sparse.csr_matrix((np.ones(n), (shell, np.arange(n))), shape=(int(shell.max()) + 1, n))
    total = np.asarray((member @ as_sparse(joints, weights, n_joints)).todense())
    return total / np.maximum(total.sum(axis=1, keepdims=True), 1e-300)


def rigid_shells(shell: np.ndarray, joints: np.ndarray, weights: np.ndarray, n_joints: int) -> tuple[np.ndarray, np.ndarray]:
    """Each shell of a mesh in several pieces whose main joint carries at least rigid_share of
    its weight moves with that joint alone; other shells and a mesh in one piece are unchanged."""
    if len(shell) == 0 or shell.max() == 0:
        return joints, weights
    shares = shell_joint_shares(shell, joints, weights, n_joints)
    main = shares.argmax(axis=1)
    rigid = shares[np.arange(len(shares)), main] >= SKIN_THRESHOLDS.rigid_share
    rows = np.flatnonzero(rigid[shell])
    if len(rows) == 0:
        return joints, weights
    joints, weights = joints.copy(), weights.copy()
    joints[rows], weights[rows] = 0, 0.0
    joints[rows, 0], weights[rows, 0] = main[shell[rows]], 1.0
    return joints, weights
