"""Rigid parts: a loose shell that lies (almost) wholly on one bone of the skeleton (a robot's
forearm plate, a helmet, an eye) follows that bone alone, every vertex the same weights, as
the artists of bodies made of parts skin them; a shell that spans a joint (a sleeve over the
elbow, a knee cap between thigh and shin) keeps its smooth weights (`rigid_shells`), unless
the body is made of separate pieces (`free_pieces`: a robot's plates). A shell
on one side's limb (a shoe, a glove) never follows the other side's (`one_sided_shells`), and
a shell on the trunk (a chest piece) never follows the limbs past their first joint
(`trunk_shells`)."""
from __future__ import annotations

import numpy as np

from lazyrig.mesh.nearest import kd_tree
from lazyrig.mesh.vec import unique
from lazyrig.model.prepared import ROLE_INDEX
from lazyrig.model.skeleton import subtree_mask, topological_order
from lazyrig.skin.balls import ball_joints, joint_balls, shell_centres
from lazyrig.skin.gaussian import body_bones, segment_distance
from lazyrig.skin.heat import _bones as heat_bones, _penalised_distance, heat_solve, piece_surface
from lazyrig.skin.thresholds import SKIN_THRESHOLDS
from lazyrig.skin.weights import as_sparse, final_weights, top_weights

SIDE_PAIRS = (("left_leg", "right_leg"), ("left_arm", "right_arm"))  # limbs of the two sides
LIMB_ROLES = tuple(ROLE_INDEX[r] for pair in SIDE_PAIRS for r in pair)


def shell_joint_totals(shell: np.ndarray, joints: np.ndarray, weights: np.ndarray, n_joints: int) -> np.ndarray:
    """(S, J) sum of each joint's weight over each shell's vertices."""
    j = np.asarray(joints, dtype=np.int64)
    n_shells = int(shell.max()) + 1
    total = np.bincount((shell[:, None] * n_joints + j).ravel(), np.asarray(weights, dtype=np.float64).ravel(),
                        minlength=n_shells * n_joints)
    return total.reshape(n_shells, n_joints)


def shell_joint_shares(shell: np.ndarray, joints: np.ndarray, weights: np.ndarray, n_joints: int) -> np.ndarray:
    """(S, J) mean weight of each joint over each shell's vertices (rows sum to 1)."""
    total = shell_joint_totals(shell, joints, weights, n_joints)
    return total / np.maximum(total.sum(axis=1, keepdims=True), 1e-300)


def spanning_shells(shell: np.ndarray, points: np.ndarray, main: np.ndarray, joint_positions: np.ndarray,
                    parents: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(S,) whether at least span_share of each shell's vertices lie beyond an end of its main
    joint's bone (the one nearest the shell's centre): before the joint, or past a child joint
    (not past a leaf's tip: a hand beyond its wrist's short bone lies on it); and (S,) the upper
    of the two joints it spans: the main joint's parent when more of its vertices lie before the
    joint than past a child (a hip plate over the thigh's top: the body), else the main joint."""
    parents = np.asarray(parents, dtype=np.int64)
    child, owner, a, b = body_bones(np.asarray(joint_positions, dtype=np.float64), parents)
    count, centre = shell_centres(shell, points)
    n_shells = len(count)
    if len(a) == 0:
        return np.zeros(n_shells, dtype=bool), np.asarray(main)
    d = np.where(owner[None, :] == main[:, None], segment_distance(centre, a, b), np.inf)
    bone = d.argmin(axis=1)
    has = np.isfinite(d[np.arange(n_shells), bone])
    ab = (b - a)[bone][shell]
    t = np.einsum("ij,ij->i", points - a[bone][shell], ab) / np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-300)
    before = np.bincount(shell, t < 0.0, minlength=n_shells)
    past = np.bincount(shell, (t > 1.0) & (child[bone] != owner[bone])[shell], minlength=n_shells)
    spans = has & ((before + past) / count >= SKIN_THRESHOLDS.span_share)
    up = parents[main]
    return spans, np.where((before > past) & (up >= 0), up, main)


def pooled_shares(shares: np.ndarray, positions: np.ndarray, parents: np.ndarray) -> np.ndarray:
    """(S, J) shell shares with each joint that ends a long link and sits on its only child
    (within min_bone_length: gdbot's IK control at the end of its leg, the ankle under it)
    passing its share down to that child: the two are one pivot, the upper only ends the link
    and the lower carries the foot, so a piece on them follows the lower (the Gaussians split
    gdbot's feet 50/50 between the two, so neither reached rigid_share). A joint reached by a
    short link (a hand's co-located finger base, CMU's zero-length hip joints) passes nothing."""
    out = shares.copy()
    has = parents >= 0
    children = np.bincount(parents[has], minlength=len(parents))
    link = np.zeros(len(parents))
    link[has] = np.linalg.norm(positions[has] - positions[parents[has]], axis=1)
    for c in topological_order(parents):
        j = parents[c]
        if j >= 0 and children[j] == 1 and link[c] < SKIN_THRESHOLDS.min_bone_length and link[j] >= SKIN_THRESHOLDS.long_bone:
            out[:, c] += out[:, j]
            out[:, j] = 0.0
    return out


def chain_ends(parents: np.ndarray, joint_roles: np.ndarray) -> np.ndarray:
    """(J,) limb and head joints with two children or more, each heading one unbranched chain: a
    hand over its fingers, a head over its eyes and jaw (a limb's last branching: what moves with
    them is theirs). A knee over an unbranched ankle and toe is not one (sintel's boot on the shin
    and foot went wholly to the shin), nor a chest whose arms and neck branch no more (a skeleton
    without fingers: gdbot's shoulder pieces went to the chest)."""
    parents = np.asarray(parents, dtype=np.int64)
    has = parents >= 0
    children = np.bincount(parents[has], minlength=len(parents))
    branched = children > 1  # some joint from here down has two children or more
    for c in reversed(topological_order(parents)):
        if parents[c] >= 0:
            branched[parents[c]] |= branched[c]
    below = np.zeros(len(parents), dtype=bool)  # some child's chain branches
    below[parents[has]] |= branched[has]
    return (children > 1) & ~below & (np.asarray(joint_roles, dtype=np.int64) != ROLE_INDEX["spine"])


def extremity_shares(shares: np.ndarray, parents: np.ndarray, joint_roles: np.ndarray) -> np.ndarray:
    """(S, J) shell shares with each chain end's (`chain_ends`) chains added to it: a palm piece
    blended over the hand and its finger bases lies on the hand (mannequiny's: the hand 0.61,
    its fingers 0.2, so short of rigid_share though nothing beyond the hand carries it)."""
    parents = np.asarray(parents, dtype=np.int64)
    total = shares.copy()
    for c in reversed(topological_order(parents)):
        if parents[c] >= 0:
            total[:, parents[c]] += total[:, c]
    return np.where(chain_ends(parents, joint_roles)[None, :], total, shares)


def past_chains(shell: np.ndarray, points: np.ndarray, main: np.ndarray, positions: np.ndarray, parents: np.ndarray,
                which: np.ndarray) -> np.ndarray:
    """(S,) whether at least span_share of each shell of `which` lies nearer its main joint's
    chains' bones than its own (a finger past the knuckle, not a palm before it: the chains'
    weight counts for the main joint only on a piece that stops where they begin)."""
    out = np.zeros(len(which), dtype=bool)
    _, owner, a, b = body_bones(np.asarray(positions, dtype=np.float64), np.asarray(parents, dtype=np.int64))
    for s in np.flatnonzero(which):
        below = subtree_mask(parents, [main[s]])[owner] & (owner != main[s])
        mine = owner == main[s]
        if not below.any() or not mine.any():
            continue
        d = segment_distance(points[shell == s], a[below | mine], b[below | mine])
        past = d[:, below[below | mine]].min(axis=1) < d[:, mine[below | mine]].min(axis=1)
        out[s] = past.mean() >= SKIN_THRESHOLDS.span_share
    return out


def on_trunk(roles: np.ndarray, parents: np.ndarray, positions: np.ndarray) -> np.ndarray:
    """(J,) joints that pivot with the trunk: spine joints, and a limb joint that sits (within
    long_bone) on its spine parent, its bone running inside the pelvis or chest to the limb (a
    motion capture skeleton's hip joint or clavicle from the spine: in an artist's rig, the trunk)."""
    parents = np.asarray(parents, dtype=np.int64)
    spine = roles == ROLE_INDEX["spine"]
    up = np.maximum(parents, 0)
    at_trunk = (parents >= 0) & spine[up] & (np.linalg.norm(positions - positions[up], axis=1) < SKIN_THRESHOLDS.long_bone)
    return spine | at_trunk


def touching_pairs(points: np.ndarray, shell: np.ndarray, tree: "cKDTree | None" = None) -> np.ndarray:
    """(P, 2) point pairs of different shells closer than `touch` (where pieces meet; `tree`: kd_tree(points))."""
    pairs = (kd_tree(points) if tree is None else tree).query_pairs(SKIN_THRESHOLDS.touch, output_type="ndarray")
    return pairs[shell[pairs[:, 0]] != shell[pairs[:, 1]]] if len(pairs) else pairs.reshape(0, 2)


def free_pieces(shell: np.ndarray, pairs: np.ndarray) -> np.ndarray:
    """(S,) the shells that touch no other, or only graze one (at most graze_share of their
    vertices touching: a robot's knee plate whose corner brushes the shin's), when at least
    pieces_share of the vertices lie on shells that touch no other and no shell holds more than
    pieces_largest of them (a body of separate pieces: a robot's plates with gaps between them);
    else none (a mannequin's pieces meet at seams, clothes lie on the body; a body with clothes
    a little apart from it has a dominant shell)."""
    n_shells = int(shell.max()) + 1
    touched = np.zeros(len(shell), dtype=bool)
    touched[pairs.ravel()] = True
    count = np.bincount(shell, minlength=n_shells)
    touching = np.bincount(shell, touched, minlength=n_shells)  # each shell's vertices touching another
    pieces = (touching == 0)[shell].mean() >= SKIN_THRESHOLDS.pieces_share and count.max() <= SKIN_THRESHOLDS.pieces_largest * len(shell)
    if not pieces:
        return np.zeros(n_shells, dtype=bool)
    return touching <= SKIN_THRESHOLDS.graze_share * count


def rigid_shells(shell: np.ndarray, joints: np.ndarray, weights: np.ndarray, n_joints: int, points=None,
                 joint_positions=None, parents=None, pairs=None, joint_roles=None, faces=None,
                 roots=None, memo=None, balls=None) -> tuple[np.ndarray, np.ndarray]:
    """Each shell of a mesh in several pieces whose main joint carries at least rigid_share of
    its weight (a chain end with its chains: a hand with its fingers, `extremity_shares`) moves
    with that joint alone, unless (given the points, in the skeleton's frame)
    it spans a joint (`spanning_shells`: sharp blends put 0.65 of an elbow piece on one side of
    a fitted elbow that sits a little off); other shells and a mesh in one piece are unchanged.
    Given the touching `pairs` (`touching_pairs`) and the roles, on a body of separate pieces
    (`free_pieces`) every other piece that touches nothing (or only grazes a neighbour) moves
    rigidly too, spanning a joint or short of rigid_share on one bone (bent smoothly, a hard
    plate folds like rubber, and nothing beside it needs the blend): with the trunk joint
    above it where a limb leaves the trunk (a robot's hip plates go with the body; a hip joint
    or clavicle on the spine counts as trunk, `on_trunk`), else with its main joint (a knee or
    elbow piece); a free piece that is a ball on a joint (`ball_joints`: a robot's elbow or ankle
    socket, half on each bone) with the bone ending at that joint, as the robot's artist rigs it.
    `roots`: `skin.roots.limb_roots` (where an arm's own segment starts), for `joint_balls`.
    `memo`: the prepared mesh these shells, points and faces are of (`ball_joints`, `joint_balls`);
    `balls`: their `ball_joints`, if the caller has them."""
    if len(shell) == 0 or shell.max() == 0:
        return joints, weights
    shares = shell_joint_shares(shell, joints, weights, n_joints)
    if points is not None:
        shares = pooled_shares(shares, np.asarray(joint_positions, dtype=np.float64), np.asarray(parents, dtype=np.int64))
    main = shares.argmax(axis=1)
    own = shares[np.arange(len(shares)), main]
    rigid = own >= SKIN_THRESHOLDS.rigid_share
    if points is not None and joint_roles is not None:  # a hand's fingers are its own, short of them
        pooled = ~rigid & (extremity_shares(shares, parents, joint_roles)[np.arange(len(shares)), main] >= SKIN_THRESHOLDS.rigid_share)
        rigid |= pooled & ~past_chains(shell, points, main, joint_positions, parents, pooled)
    balls = balls if balls is not None or points is None or joint_roles is None else ball_joints(  # the free pieces' and joint_balls' own
        shell, points, np.asarray(joint_positions, dtype=np.float64), np.asarray(parents, dtype=np.int64), memo)
    if points is not None:
        spans, upper = spanning_shells(shell, points, main, joint_positions, parents)
        rigid &= ~spans
        if pairs is not None and joint_roles is not None:
            free = ~rigid & free_pieces(shell, pairs)  # spanning, or on no one bone: rigid all the same
            trunk = on_trunk(np.asarray(joint_roles, dtype=np.int64), parents, np.asarray(joint_positions, dtype=np.float64))[upper]
            main, rigid = np.where(free & trunk, upper, main), rigid | free
            at = balls[0]
            main = np.where(free & (at >= 0), np.asarray(parents, dtype=np.int64)[np.maximum(at, 0)], main)  # a free joint ball rides on the bone above
    rows = np.flatnonzero(rigid[shell])
    if len(rows):
        joints, weights = joints.copy(), weights.copy()
        joints[rows], weights[rows] = 0, 0.0
        joints[rows, 0], weights[rows, 0] = main[shell[rows]], 1.0
    if points is not None and joint_roles is not None:
        joints, weights = joint_balls(shell, points, joints, weights, joint_positions, parents, joint_roles, rigid, faces, balls,
                                       roots, memo)
    return joints, weights


def side_reach(shell: np.ndarray, points: np.ndarray, joint_positions: np.ndarray, parents: np.ndarray,
               shells: np.ndarray) -> np.ndarray:
    """(len(shells),) how far (of height) each of `shells` reaches past the body's mid-plane (the
    working frame's x through the root joint) on its lesser side, at its side_quantile-th lowest
    and highest x (a stray vertex aside): negative for a shell wholly on one side (a shoe),
    about half its width for shorts or a skirt across the body."""
    root = np.flatnonzero(np.asarray(parents) < 0)
    mid = float(np.asarray(joint_positions, dtype=np.float64)[root[0] if len(root) else 0, 0])
    rows = np.flatnonzero(np.isin(shell, shells))
    x, s = np.asarray(points, dtype=np.float64)[rows, 0] - mid, np.searchsorted(shells, shell[rows])
    order = np.lexsort((x, s))
    count = np.bincount(s, minlength=len(shells))
    start = np.concatenate([[0], np.cumsum(count)[:-1]])
    q = SKIN_THRESHOLDS.side_quantile * np.maximum(count - 1, 0)
    lo = x[order[start + np.floor(q).astype(np.int64)]]
    hi = x[order[start + np.ceil(count - 1 - q).astype(np.int64)]]
    return np.minimum(-lo, hi)


def one_sided_shells(shell: np.ndarray, joints: np.ndarray, weights: np.ndarray, joint_roles: np.ndarray,
                     points: np.ndarray | None = None, joint_positions: np.ndarray | None = None,
                     parents: np.ndarray | None = None, spared: bool = False):
    """A shell of a mesh in pieces whose weight on one side's limb is at least one_side of its
    weight on both sides' (a right shoe whose inner edge, unlabelled, reaches past the middle to
    the left foot's bone) drops the other side's joints; a vertex left with none follows the
    shell's main joint. Shells spanning both sides (trousers, a skirt) are unchanged: by weight,
    and, given `points` and the skeleton, by geometry (`side_reach`: past the mid-plane by
    both_sides on each side), whatever their weights lean to (sintel's shorts, 0.78 left).
    `spared`: also return (K,) those shells (for `smooth_garments`)."""
    roles = np.asarray(joint_roles, dtype=np.int64)
    none = across = np.zeros(0, dtype=np.int64)
    n_joints = len(roles)
    if len(shell) == 0 or shell.max() == 0:
        return (joints, weights, none) if spared else (joints, weights)
    shares = shell_joint_shares(shell, joints, weights, n_joints)
    drop = np.zeros((len(shares), n_joints), dtype=bool)  # (S, J): joints a shell may not follow
    for a, b in SIDE_PAIRS:
        on_a, on_b = roles == ROLE_INDEX[a], roles == ROLE_INDEX[b]
        sa, sb = shares[:, on_a].sum(axis=1), shares[:, on_b].sum(axis=1)
        drop |= np.outer(sa >= SKIN_THRESHOLDS.one_side * (sa + sb) + 1e-12, on_b)
        drop |= np.outer(sb >= SKIN_THRESHOLDS.one_side * (sa + sb) + 1e-12, on_a)
    hit = (drop[shell[:, None], joints.astype(np.int64)] & (weights > 0)).any(axis=1)
    if not hit.any():
        return (joints, weights, none) if spared else (joints, weights)
    if points is not None and joint_positions is not None and parents is not None:
        some = unique(shell[hit])  # only the shells that would lose a joint
        across = some[side_reach(shell, points, joint_positions, parents, some) >= SKIN_THRESHOLDS.both_sides]
        if len(across):
            drop[across] = False  # a garment across the body is never one side's piece
            if not (hit & ~np.isin(shell, across)).any():
                return (joints, weights, across) if spared else (joints, weights)
    main = np.where(drop, -1.0, shares).argmax(axis=1)
    j, w = top_weights(as_sparse(joints, weights, n_joints), ~drop[shell], main[shell])
    return (j, w, across) if spared else (j, w)


def smooth_garments(shell: np.ndarray, across: np.ndarray, faces: np.ndarray, joints: np.ndarray, weights: np.ndarray,
                    n_joints: int) -> tuple[np.ndarray, np.ndarray]:
    """The weights of the shells `across` (garments across the body, `one_sided_shells`; not the
    largest, the body) averaged over their own faces garment_smoothing steps: they bend over the
    body's folds in one piece instead of creasing with each (sintel's shorts in the pirouette)."""
    from lazyrig.skin.smoothing import smooth_weights

    if len(across) == 0:
        return joints, weights
    rows = np.flatnonzero(np.isin(shell, across[across != np.bincount(shell).argmax()]))
    if len(rows) == 0:
        return joints, weights
    f = np.asarray(faces, dtype=np.int64)
    at = np.full(len(shell), -1)
    at[rows] = np.arange(len(rows))
    j, w = smooth_weights(joints[rows], weights[rows], at[f[(at[f] >= 0).all(axis=1)]], n_joints,
                          iterations=SKIN_THRESHOLDS.garment_smoothing)
    joints, weights = joints.copy(), weights.copy()
    joints[rows], weights[rows] = j, w
    return joints, weights


def trunk_joints(parents: np.ndarray, roles: np.ndarray) -> np.ndarray:
    """(J,) the trunk's joints (spine and head) and each limb's first joint (a clavicle, a hip):
    what a trunk piece carries (`trunk_shells`, `trunk_pieces`)."""
    limb = np.isin(roles, LIMB_ROLES)
    return ~limb | ((parents >= 0) & ~limb[np.maximum(parents, 0)])


def trunk_shells(shell: np.ndarray, joints: np.ndarray, weights: np.ndarray, parents: np.ndarray,
                 joint_roles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A loose shell with at least trunk_piece_share of its weight on the trunk (spine and head
    joints, and each limb's first joint: a clavicle, a hip) drops the limbs' further joints (a
    chest piece whose edge by the shoulder followed the upper arm: mannequiny's, 0.94 on the
    trunk, kept 0.06 on the upper arms); a vertex left with none follows the shell's main trunk
    joint. The largest shell (the body) and shells with more on the limbs are unchanged."""
    parents = np.asarray(parents, dtype=np.int64)
    roles = np.asarray(joint_roles, dtype=np.int64)
    if len(shell) == 0 or shell.max() == 0:
        return joints, weights
    central = trunk_joints(parents, roles)
    j = joints.astype(np.int64)
    w = np.asarray(weights, dtype=np.float64)
    by_joint = shell_joint_totals(shell, j, w, len(roles))
    on = by_joint[:, central].sum(axis=1) >= SKIN_THRESHOLDS.trunk_piece_share * np.maximum(by_joint.sum(axis=1), 1e-300)
    on[0] = False
    rows = np.flatnonzero(on[shell] & (~central[j] & (w > 0)).any(axis=1))
    if len(rows) == 0:
        return joints, weights
    kept_j, kept_w = j[rows], np.where(central[j[rows]], w[rows], 0.0)
    empty = kept_w.sum(axis=1) <= 0  # followed the limbs alone: the shell's main trunk joint
    kept_j[empty, 0] = np.where(central, by_joint, -1.0).argmax(axis=1)[shell[rows[empty]]]
    kept_w[empty, 0] = 1.0
    order = np.argsort(-kept_w, axis=1, kind="stable")  # largest first
    out_j, out_w = final_weights(np.take_along_axis(kept_j, order, axis=1), np.take_along_axis(kept_w, order, axis=1))
    joints, weights = joints.copy(), weights.copy()
    joints[rows], weights[rows] = out_j, out_w  # only the rows that followed a limb: the rest keep their bits
    return joints, weights


def trunk_pieces(shell: np.ndarray, points: np.ndarray, joints: np.ndarray, weights: np.ndarray, positions: np.ndarray,
                 parents: np.ndarray, joint_roles: np.ndarray, memo=None, balls=None) -> tuple[np.ndarray, np.ndarray]:
    """(S,) the loose trunk pieces of a body of pieces (no shell over pieces_largest of the
    vertices): trunk_piece_share of the weight on the trunk and the limbs' first joints (as
    `trunk_shells`), not the largest shell, not on one bone alone, not a joint ball; and (S, J)
    each shell's joint shares. `memo`: as `ball_joints`'; `balls`: the shells' `ball_joints`, if the caller has them."""
    th = SKIN_THRESHOLDS
    count = np.bincount(shell)
    share = shell_joint_shares(shell, joints, weights, len(parents))
    if count.max() > th.pieces_largest * len(shell):
        return np.zeros(len(count), dtype=bool), share
    roles = np.asarray(joint_roles, dtype=np.int64)
    central = trunk_joints(parents, roles)
    single = (weights[:, 1:] <= 0).all(axis=1)
    lo = np.full(len(count), np.iinfo(np.int64).max)
    np.minimum.at(lo, shell, joints[:, 0].astype(np.int64))
    hi = np.full(len(count), -1)
    np.maximum.at(hi, shell, joints[:, 0].astype(np.int64))
    one_bone = (np.bincount(shell, ~single, minlength=len(count)) == 0) & (lo == hi)
    on = (share[:, central].sum(axis=1) >= th.trunk_piece_share) & ~one_bone
    on[count.argmax()] = False
    if not on.any():
        return on, share
    return on & ((ball_joints(shell, points, positions, parents, memo) if balls is None else balls)[0] < 0), share


def trunk_piece_heat(shell: np.ndarray, points: np.ndarray, faces: np.ndarray, joints: np.ndarray, weights: np.ndarray,
                     positions: np.ndarray, parents: np.ndarray, joint_roles: np.ndarray,
                     memo=None, balls=None) -> tuple[np.ndarray, np.ndarray]:
    """Each trunk piece of a body of pieces (`trunk_pieces`: a mannequin's pelvis or chest
    piece, not a body under clothes) is weighted again by bone heat over its own surface, each
    point's source the nearest bone (normal penalised) of the joints the piece carries weight
    on: the mannequins' pelvis piece, whose artist's thigh weight rises toward each hip up to the
    waist's rim (0.1-0.23) where the Gaussians gave the rim to the spine alone. Other shells and
    bodies are returned as they are. `memo`: the prepared mesh these shells, points and faces are
    of, which keeps the pieces' welded surface and Laplacian (`piece_surface`) for the next skeleton; `balls`: as `trunk_pieces`'."""
    from scipy import sparse

    if len(shell) == 0 or shell.max() == 0:
        return joints, weights
    parents = np.asarray(parents, dtype=np.int64)
    on, share = trunk_pieces(shell, points, joints, weights, positions, parents, joint_roles, memo, balls)
    if not on.any():
        return joints, weights
    rows = np.flatnonzero(on[shell])
    surface = piece_surface(shell, points, faces, np.flatnonzero(on), memo)
    p, of = surface.points, shell[rows[surface.first]]
    owner, _, a, b = heat_bones(parents, positions)
    mine = share[of][:, owner] > SKIN_THRESHOLDS.min_weight  # the piece's own joints' bones
    some = mine.any(axis=0)
    _, pen = _penalised_distance(p, surface.normals, a[some], b[some])
    owner, pen = owner[some], np.where(mine[:, some], pen, np.inf)
    near = pen.argmin(axis=1)
    source = sparse.csr_matrix((np.ones(len(p)), (np.arange(len(p)), owner[near])), shape=(len(p), len(parents)))
    heat, used = heat_solve(surface.lap, surface.mass, source, pen[np.arange(len(p)), near])
    order = np.argsort(-heat, axis=1, kind="stable")[:, :joints.shape[1]]
    top_j = np.zeros((len(p), joints.shape[1]), dtype=np.int64)
    top_w = np.zeros((len(p), joints.shape[1]))
    top_j[:, :order.shape[1]], top_w[:, :order.shape[1]] = used[order], np.take_along_axis(heat, order, axis=1)
    out_j, out_w = final_weights(top_j, top_w)
    joints, weights = joints.copy(), weights.copy()
    joints[rows], weights[rows] = out_j[surface.rep], out_w[surface.rep]
    return joints, weights
