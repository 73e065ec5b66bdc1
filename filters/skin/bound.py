"""Loose shells held to the body for weights made on the input mesh (the default Gaussians):
where clothes, eyes and face parts touch another shell, both share their weights (`bind_loose_input`)."""
from __future__ import annotations

import numpy as np

from lazyrig.skin.balls import ball_joints
from lazyrig.mesh.nearest import work_tree
from lazyrig.skin.limits import joint_reach, reach_rows, within_reach
from lazyrig.skin.loose import input_shells, shell_boxes, surface_blend
from lazyrig.skin.roots import limb_roots
from lazyrig.skin.rigid import one_sided_shells, rigid_shells, smooth_garments, touching_pairs, trunk_piece_heat, trunk_shells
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
        joints, weights, across = one_sided_shells(shell, joints, weights, joint_roles, pts, joint_positions_work, parents, True)  # a shoe never follows the other foot
        joints, weights = smooth_garments(shell, across, prepared.input_faces, joints, weights, len(parents))  # ... and bends in one piece
        joints, weights = trunk_shells(shell, joints, weights, parents, joint_roles)  # a chest piece never follows the arms
    pairs = touching_pairs(pts, shell, work_tree(prepared, pts))
    roots = (None if joint_roles is None or getattr(prepared, "skeleton", None) is None  # (no contours: no arm roots)
             else limb_roots(prepared, np.asarray(joint_positions_work, dtype=np.float64), joint_roles))
    jp = np.asarray(joint_positions_work, dtype=np.float64)
    balls = None if joint_roles is None else ball_joints(shell, pts, jp, parents, prepared)  # for both rules below: once
    joints, weights = rigid_shells(shell, joints, weights, len(parents), pts, joint_positions_work, parents, pairs,
                                   joint_roles, prepared.input_faces, roots, prepared, balls)  # a piece on one bone (or, on a body of pieces, any loose piece) moves rigidly
    if joint_roles is not None:  # a mannequin's pelvis piece blends by heat over its own surface
        joints, weights = trunk_piece_heat(shell, pts, prepared.input_faces, joints, weights, jp, parents, joint_roles,
                                           prepared, balls)
    joints, weights = bind_studs(pts, shell, prepared.input_faces, joints, weights, len(parents), pairs)  # a rivet moves with the plate it sits on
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


def bind_studs(points: np.ndarray, shell: np.ndarray, faces: np.ndarray, joints: np.ndarray, weights: np.ndarray,
               n_joints: int, pairs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each stud (a shell no wider than stud_size that touches no other, `pairs` from
    `touching_pairs`, every point within bind_far of a wider shell's surface: a rivet, a stray
    bit) takes the weights of that surface under each point (barycentric), so it moves with
    what it sits on: on its own its Gaussians follow the nearest bone, and a rivet on a robot's head by the neck went rigid with the clavicle it was nearer."""
    from scipy import sparse

    th = SKIN_THRESHOLDS
    n_shells = int(shell.max()) + 1
    lo, hi = shell_boxes(shell, points, n_shells)
    touching = np.zeros(n_shells, dtype=bool)
    touching[shell[pairs.ravel()]] = True  # welded to what it touches already (`weld_touching`): a finger piece, a joint ball
    wide = np.linalg.norm(hi - lo, axis=1) > th.stud_size
    small = ~wide & ~touching
    f = np.asarray(faces, dtype=np.int64)
    if not small.any() or not wide.any():
        return joints, weights
    own = np.flatnonzero(small[shell])
    tri, bary, dist = surface_blend(points[own], points, f[wide[shell[f[:, 0]]]], np.flatnonzero(wide[shell]))
    far = np.bincount(shell[own], dist > th.bind_far, minlength=n_shells) > 0
    take = ~far[shell[own]]
    if not take.any():
        return joints, weights
    own, tri, bary = own[take], tri[take], bary[take]
    pick = sparse.csr_matrix((bary.ravel(), (np.repeat(np.arange(len(own)), 3), tri.ravel())), shape=(len(own), len(points)))
    j, w = top_weights((pick @ as_sparse(joints, weights, n_joints)).tocsr(), None, joints[tri[:, 0], 0])
    joints, weights = joints.copy(), weights.copy()
    joints[own], weights[own] = j, w
    return joints, weights
