"""Body-part limits of ATTACH: which bones each part of the body may follow, and how far apart.

The cross-section contours label every working vertex with the role of its candidate's chain
(`vertex_labels`); a leg vertex may only follow leg bones and the pelvis (`allowed_bones`,
`allowed_joints`), and a vertex's influences stay within one long skeleton link of each other
(`joint_reach`, `within_reach`): no leak across body segments. Extra limbs (a tail, wings, a
further pair of arms: `PreparedMesh.extra_limbs`, not fitted) move rigidly with the torso bone
they attach to (`rigid_extra_limbs`).
"""
from __future__ import annotations

import numpy as np

from lazyrig.mesh.edges import EdgeKeys, edge_keys, face_edges
from lazyrig.mesh.nearest import kd_tree, kept_work_tree, nearest_member, same_bits, work_tree
from lazyrig.model.prepared import CHAIN_ROLES, ROLE_INDEX
from lazyrig.model.skeleton import topological_order
from lazyrig.skin.thresholds import SKIN_THRESHOLDS
from lazyrig.skin.weights import SkinWeights, final_weights

OTHER = ROLE_INDEX["other"]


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
    sigma_c = np.maximum(SKIN_THRESHOLDS.sigma_per_radius * np.asarray(cont.radius, dtype=np.float64),
                         SKIN_THRESHOLDS.min_sigma)
    labels = np.full(nv, OTHER, dtype=np.int64)
    sigma = np.full(nv, SKIN_THRESHOLDS.unlabelled_sigma)
    if cont.n == 0 or len(cont.face_ids) == 0:
        return labels, sigma
    runs = 3 * np.diff(cont.face_ptr)  # each contour's entries: its faces' corners, face after face
    tri = np.take(prepared.work_faces, cont.face_ids, axis=0)  # (K, 3) (np.take: rows gathered 7x faster than by [])
    vid = tri.reshape(-1)
    cid = np.repeat(np.arange(cont.n), runs)
    dist = _pair_lengths(verts, vid, cont.centroids, runs=runs)
    # a torso section cut level with a T-pose arm runs out along that arm: its far faces (the
    # arm, the hand) are not labelled torso, or the hand would follow the chest (a head's
    # sections are left alone: a chibi head is wider than any torso)
    far = dist > SKIN_THRESHOLDS.trunk_label_reach
    keep = ~far
    if far.any():  # (the roles of the far entries alone)
        keep[far] = np.take(roles_c, cid[far]) != ROLE_INDEX["spine"]
    if not keep.all():  # (most bodies keep every entry: no copies)
        vid, cid, dist = vid[keep], cid[keep], dist[keep]
    winner = _nearest_entry(vid, dist, nv)  # per vertex, its nearest contour's entry (the first of ties)
    touched = np.flatnonzero(winner < len(vid))
    labels[touched] = roles_c[cid[winner[touched]]]
    sigma[touched] = sigma_c[cid[winner[touched]]]
    rest = np.flatnonzero(winner == len(vid))
    if len(rest) and len(touched):
        near = _nearest_touched(prepared, verts, touched, rest)
        labels[rest] = labels[near]
        sigma[rest] = sigma[near]
    return labels, sigma


def _nearest_touched(prepared, verts: np.ndarray, touched: np.ndarray, rest: np.ndarray) -> np.ndarray:
    """(R,) the nearest touched vertex of each `rest` vertex, as a k-d tree of the touched ones
    answers: from prepare's tree of all working vertices where it is kept (`nearest_member`: the
    unique nearest touched one), that tree (2.5-3 ms) asked only for the rows it cannot tell."""
    tree = kept_work_tree(prepared)
    near = np.full(len(rest), -1, dtype=np.int64)
    if tree is not None and same_bits(tree.data, verts):
        member = np.zeros(len(verts), dtype=bool)
        member[touched] = True
        near = nearest_member(tree, np.take(verts, rest, axis=0), member)
    ask = np.flatnonzero(near < 0)
    if ask.size:
        _, sub = kd_tree(np.take(verts, touched, axis=0)).query(np.take(verts, rest[ask], axis=0))
        near[ask] = touched[sub]
    return near


ARM_ROLES = (ROLE_INDEX["left_arm"], ROLE_INDEX["right_arm"])
TRUNK_OTHER = len(CHAIN_ROLES)  # not a chain role: an 'other' vertex of the trunk (see trunk_other)


def trunk_other(labels: np.ndarray, verts: np.ndarray, faces: np.ndarray, below: float,
                edges: EdgeKeys | None = None) -> np.ndarray:
    """Labels with TRUNK_OTHER for the 'other' vertices (no chain's contour: the pelvis between
    the thighs, the chest under the shoulders) whose nearest labelled vertex over the surface is
    not an arm's: they may follow every bone but the arms' (`with_trunk_other`), so a hand
    hanging beside the hips no longer pulls the hips' surface with it. Others stay 'other'.
    `edges`: `edge_keys(faces, len(verts))` when the caller has them."""
    from lazyrig.sparse_graph import dijkstra

    free = labels == OTHER
    if not free.any() or free.all():
        return labels
    faces = np.asarray(faces, dtype=np.int64)
    graph, symmetric = _edge_graph(verts, faces, edges)
    _, _, source = dijkstra(graph, directed=symmetric, indices=np.flatnonzero(~free), min_only=True,
                            return_predecessors=True)
    out = labels.copy()
    trunk = free & (source >= 0)
    trunk[trunk] = ~np.isin(labels[source[trunk]], ARM_ROLES) & (verts[trunk, 1] < below)
    out[trunk] = TRUNK_OTHER
    return out


def _edge_graph(verts: np.ndarray, faces: np.ndarray, edges: EdgeKeys | None = None):
    """(V, V) csr graph of the faces' edges (0, 1), (1, 2), (2, 0), each its length + label_edge_floor
    (a directed edge named twice: the sum), and whether it is symmetric. Where no edge is named twice,
    the sorted keys (`edges`) are scipy's canonical csr order (its coo conversion, 4x slower) and
    each length is taken of its sorted entry (a function of the pair alone: the same bits); where also
    every edge's reverse is named (a closed, consistently turned surface: each length the same bits
    both ways), an undirected search is a directed one (the transpose's scan of a row: the same
    entries again, never strictly nearer). `edges`: `edge_keys(faces, len(verts))` where made already."""
    from scipy.sparse import coo_matrix, csr_matrix

    n = len(verts)
    edges = edge_keys(faces, n) if edges is None else edges
    if edges.repeated:  # a directed edge named twice: scipy sums its lengths
        rows, cols = face_edges(faces, n)
        w = _pair_lengths(verts, rows, verts, cols) + SKIN_THRESHOLDS.label_edge_floor
        return coo_matrix((w, (rows.astype(np.int64), cols.astype(np.int64))), shape=(n, n)).tocsr(), False
    r, c = edges.rows, edges.cols
    w = _pair_lengths(verts, r, verts, c)
    w += SKIN_THRESHOLDS.label_edge_floor
    indptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(np.bincount(r, minlength=n), out=indptr[1:])
    graph = csr_matrix((w, c.astype(np.int64), indptr), shape=(n, n))
    return graph, edges.symmetric


def with_trunk_other(allowed: np.ndarray) -> np.ndarray:
    """(R, X) per-role allowance with a TRUNK_OTHER row appended: what any role but an arm's
    may follow."""
    rows = [r for r in range(len(CHAIN_ROLES)) if r not in ARM_ROLES and r != OTHER]
    return np.vstack([allowed, allowed[rows].any(axis=0, keepdims=True)])


def _pair_lengths(x: np.ndarray, i: np.ndarray, y: np.ndarray, j: np.ndarray | None = None,
                  runs: np.ndarray | None = None) -> np.ndarray:
    """(E,) |x[i] - y[j]|: the bits of `mesh.vec.norm_rows(x[i] - y[j])` (each axis's difference squared,
    summed in axis order), an axis at a time, without the two (E, 3) gathers. Given `runs` ((len(y),)
    counts summing to E) instead of j: y's row r for the entries of its run (j = np.repeat(arange,
    runs)), each y column repeated, not gathered."""
    x, y = np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)
    total = None
    for k in range(x.shape[1]):
        d = np.take(np.ascontiguousarray(x[:, k]), i)
        d -= np.repeat(y[:, k], runs) if runs is not None else np.take(np.ascontiguousarray(y[:, k]), j)
        d *= d
        total = d if total is None else np.add(total, d, out=total)
    return np.sqrt(total, out=total)


def _nearest_entry(vid: np.ndarray, dist: np.ndarray, nv: int) -> np.ndarray:
    """(nv,) index of each vertex's entry of least `dist` among the entries naming it (the first
    such entry on a tie, as a stable sort by vertex then distance picks it); len(vid) where none."""
    best = np.full(nv, np.inf)
    np.minimum.at(best, vid, dist)
    ties = np.flatnonzero(dist == np.take(best, vid))
    winner = np.full(nv, len(vid), dtype=np.int64)
    np.minimum.at(winner, vid[ties], ties)
    return winner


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


def bone_allowance(parents: np.ndarray, joint_roles, child: np.ndarray, owner: np.ndarray) -> np.ndarray:
    """`allowed_bones` of the bones owner -> child, from each joint's role and its parent's
    (a root counts as its own parent)."""
    roles = np.asarray(joint_roles, dtype=np.int64)
    parent_roles = np.where(parents >= 0, roles[np.maximum(parents, 0)], roles)
    return allowed_bones(roles[child], roles[owner], parent_roles[owner])


def allowed_joints(parents: np.ndarray, joint_roles: np.ndarray) -> np.ndarray:
    """(R, J) bool: joints whose bones a vertex labelled with each role may follow
    (`allowed_bones` per owning joint; a role allowed nothing is allowed everything)."""
    parents = np.asarray(parents, dtype=np.int64)
    n = len(parents)
    child = np.arange(1, n)
    bone_joint = parents[child]
    allow = bone_allowance(parents, joint_roles, child, bone_joint)
    mask = np.zeros((allow.shape[0], n), dtype=bool)
    rows, bones = np.nonzero(allow)
    mask[rows, bone_joint[bones]] = True
    leaf = ~np.isin(child[bones], parents)  # a leaf's own bone (see _bones) is allowed with the bone into it
    mask[rows[leaf], child[bones[leaf]]] = True
    mask[~mask.any(axis=1)] = True
    return mask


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
            count[j] = count[p] + int(link[j] >= SKIN_THRESHOLDS.long_bone)
            anc[:, j] |= anc[:, p]
    lca_count = np.zeros((n, n), dtype=np.int64)
    for i in np.argsort(count, kind="stable"):  # deeper common ancestors overwrite shallower ones
        both = np.outer(anc[i], anc[i])
        lca_count[both] = count[i]
    return count[:, None] + count[None, :] - 2 * lca_count <= 1


def within_reach(joints: np.ndarray, weights: np.ndarray, reach: np.ndarray,
                 rows: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Drop, largest first, each influence not within `reach` of every larger one kept (a hip
    vertex may follow the pelvis and the thigh, or the thigh and the shin, never all three);
    given `rows` (bool (V,)), only in those rows, the others returned as they are."""
    if rows is not None:
        out_j, out_w = joints.copy(), weights.copy()
        out_j[rows], out_w[rows] = within_reach(joints[rows], weights[rows], reach)
        return out_j, out_w
    w = weights.astype(np.float64).copy()
    j = joints.astype(np.int64)
    for k in range(1, w.shape[1]):
        for m in range(k):
            w[:, k] = np.where((w[:, m] > 0) & ~reach[j[:, k], j[:, m]], 0.0, w[:, k])
    order = np.argsort(-w, axis=1, kind="stable")  # kept ones first again, largest first
    return final_weights(np.take_along_axis(j, order, axis=1), np.take_along_axis(w, order, axis=1))


def attach_joint(point: np.ndarray, joint_positions: np.ndarray, parents: np.ndarray, joint_roles: np.ndarray) -> int:
    """The torso joint whose bone (to a torso child) passes nearest `point`; without torso bones,
    the nearest torso joint (or the root)."""
    parents = np.asarray(parents, dtype=np.int64)
    roles = np.asarray(joint_roles, dtype=np.int64)
    spine = ROLE_INDEX["spine"]
    child = np.flatnonzero(parents >= 0)
    child = child[(roles[child] == spine) & (roles[parents[child]] == spine)]
    if child.size:
        a, b = joint_positions[parents[child]], joint_positions[child]
        ab = b - a
        t = np.clip(np.einsum("ij,ij->i", point - a, ab) / np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-300), 0.0, 1.0)
        return int(parents[child][np.argmin(np.linalg.norm(a + t[:, None] * ab - point, axis=1))])
    torso = np.flatnonzero(roles == spine)
    if torso.size == 0:
        return int(np.flatnonzero(parents < 0)[0])
    return int(torso[np.argmin(np.linalg.norm(joint_positions[torso] - point, axis=1))])


def rigid_extra_limbs(prepared, skin: SkinWeights, joint_positions_work: np.ndarray, parents: np.ndarray,
                      joint_roles: np.ndarray) -> SkinWeights:
    """Each input vertex of an extra limb (its nearest working vertex is one) follows only the
    torso joint its limb attaches to (`attach_joint`): the limb moves rigidly with the body, no
    new joints. Weights of every other vertex, and of a body without extra limbs, are unchanged."""
    limbs = getattr(prepared, "extra_limbs", ())
    if not limbs:
        return skin
    owner = np.full(len(prepared.work_vertices), -1, dtype=np.int64)
    for limb in limbs:
        owner[limb.vertex_ids] = attach_joint(np.asarray(limb.attach, dtype=np.float64), joint_positions_work, parents, joint_roles)
    _, near = work_tree(prepared, prepared.work_vertices).query(prepared.frame.to_working(prepared.input_vertices))
    rows = np.flatnonzero(owner[near] >= 0)
    joints, weights = skin.joints.copy(), skin.weights.copy()
    joints[rows], weights[rows] = 0, 0.0
    joints[rows, 0], weights[rows, 0] = owner[near[rows]], 1.0
    return SkinWeights(joints=joints, weights=weights, labels=skin.labels, method=skin.method)


def reach_rows(shell: np.ndarray, pairs: np.ndarray) -> np.ndarray | None:
    """(V,) the rows whose weights `within_reach` limits after loose shells are bound
    (`bound.bind_loose_input`), None for all: on a body shell that holds at least body_shell_share
    of the vertices (a body in one piece with a few parts modelled apart: eyes, hands, a head),
    every vertex but the body's own that touch no other shell, which keep their Gaussians as the
    same body in one piece keeps them (the reach cut makehuman_parts' neck and pelvis blends that
    makehuman_base keeps: setting (a) deformation 0.000196 against 0.000162)."""
    shell = np.asarray(shell)
    if np.count_nonzero(shell == 0) < SKIN_THRESHOLDS.body_shell_share * len(shell):
        return None  # a body of pieces (robots, mannequins, clothed bodies): their Gaussians need the reach
    rows = shell > 0
    rows[np.asarray(pairs, dtype=np.int64).ravel()] = True
    return rows
