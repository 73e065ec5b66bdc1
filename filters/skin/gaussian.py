"""The Gaussian ATTACH (`skin_prepared_gaussian`, the default method): Gaussians of the distance
to each bone a vertex's body part may follow (of d^2 - d_min^2: a blend along the bone, `_falloff_exponent`),
with a width from its contour's radius, then smoothed over the surface (`lazyrig.skin.smoothing`).
On the largest shell of a mesh fine enough to show it, the blend inside a limb narrows to an
artist's (blend_share, blend_edge_floor) and a point's distance past a bone's joined end counts
more (past_end: a heel goes to the foot; on a coarser mesh only a tie there, `lazyrig.skin.ties`); at a shoulder (`lazyrig.skin.roots`) trunk and arm blend
at the arm's own width, not narrowed nor capped by a rig's short clavicle and twist bones; there a point whose
surface faces the arm (the flank under the armpit) counts the arm's bones farther (`face_limbs`), and a
torso-labelled vertex may follow the arm's root bones (`root_chain`); a head-labelled one near the arm's root
is the torso's (`head_near_roots`)."""
from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from lazyrig.memo import remembered
from lazyrig.mesh.edges import input_edges
from lazyrig.mesh.nearest import work_tree
from lazyrig.mesh.normals import vertex_normals
from lazyrig.mesh.vec import mean_edge, setdiff, unique
from lazyrig.model.prepared import ROLE_INDEX
from lazyrig.row_hash import row_hash
from lazyrig.skin.blocks import Blocks, label_set
from lazyrig.skin.bone_samples import bone_samples
from lazyrig.skin.hips import head_pieces, leg_roots, loose_trunk_rows
from lazyrig.skin.limits import OTHER, TRUNK_OTHER, allowed_joints, bone_allowance, trunk_other, vertex_labels, with_trunk_other
from lazyrig.skin.loose import input_shells
from lazyrig.skin.prune import label_blocks, spatial_order
from lazyrig.skin.roots import face_limbs, head_near_roots, limb_of_joint, limb_roots, root_chain, root_pairs
from lazyrig.skin.smoothing import smooth_weights, smoothing_step
from lazyrig.skin.squares import bone_distances, segment_distance  # (segment_distance: this module's name for it, as its callers import it)
from lazyrig.skin.thresholds import SKIN_THRESHOLDS
from lazyrig.skin.ties import bent_ends, lean_ties
from lazyrig.skin.weights import MAX_INFLUENCES, SkinWeights, final_weights, first_smallest, top_of_exponent_columns
from lazyrig.ufunc_buffer import in_small_buffers

LIMB_ROLES = [ROLE_INDEX[r] for r in ("left_arm", "right_arm", "left_leg", "right_leg")]


@in_small_buffers
def skin_vertices(
    points: np.ndarray,
    labels: np.ndarray,
    sigma: np.ndarray,
    joint_positions: np.ndarray,
    parents: np.ndarray,
    joint_roles: np.ndarray,
    refit: bool = True,
    floor: np.ndarray | None = None,
    roots: np.ndarray | None = None,
    normals: np.ndarray | None = None,
    hips: bool = True,
    space_order: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Joint indices (P, 4) uint16 and float32 weights (P, 4) for points (working frame);
    `refit`: points far from every bone their label allows fall back on every bone; `floor`
    (P,): the narrowest blend of each point (`_falloff_exponent`; None: the full widths); `roots`
    (J,): the limb's radius at each limb root joint, 0 elsewhere (`lazyrig.skin.roots`; None: none);
    `normals` (P, 3): the points' normals, where a limb's bones count farther (`face_limbs`; None: nowhere);
    `hips`: torso labels follow the hip joints under a pelvis link (`skin.hips.leg_roots`); `space_order` (P,):
    the points in spatial order (`prune.spatial_order`; None: made here if a label is pruned)."""
    parents = np.asarray(parents, dtype=np.int64)
    child, bone_joint, a, b = body_bones(joint_positions, parents)
    allow = with_trunk_other(bone_allowance(parents, joint_roles, child, bone_joint))
    allow[ROLE_INDEX["spine"]] |= (root_chain(parents, roots, joint_roles) | (leg_roots(joint_positions, parents, joint_roles) & hips))[bone_joint]  # the torso blends into a limb's root
    order = np.argsort(bone_joint, kind="stable")
    a_s, b_s = a[order], b[order]
    allow_s = allow[:, order]
    inner, ends = _inner_joints(parents, joint_roles), _joined_ends(child, bone_joint, roots)[order]
    ties = bent_ends(child, bone_joint, a, b, parents, inner & np.isin(joint_roles, LIMB_ROLES[2:]))[order]  # the legs': the ankle
    pairs, limb = root_pairs(parents, roots), limb_of_joint(parents, roots)
    every = BoneSet.of(a_s, b_s, bone_joint[order], np.arange(len(order)), inner, ends, pairs, limb, ties)
    bone_tree = functools.cache(lambda: bone_samples(a_s, b_s))  # the same samples for every label: made once
    sets = functools.cache(lambda cols: label_set(every, np.frombuffer(cols, dtype=bool), lambda: BoneSet.of(
        a_s, b_s, bone_joint[order], np.frombuffer(cols, dtype=bool).nonzero()[0], inner, ends, pairs, limb, ties)))
    spatial = functools.cache(lambda: spatial_order(points) if space_order is None else space_order)
    past = None if floor is None else np.where(floor < sigma * SKIN_THRESHOLDS.blend_share, SKIN_THRESHOLDS.past_end, 0.0)  # past_end where the blend narrows
    found_rows = Blocks(len(points))  # each point's largest Gaussians, normalised once at the end (row by row: the bits of a call per block)
    for label in unique(labels):  # each label only measures the bones it may follow
        rows = np.flatnonzero(labels == label)
        mine = allow_s[label]  # none or all of them: every bone (the same set)
        bones = sets(mine.tobytes()) if mine.any() and not mine.all() else every
        refits, tied = refit and bones is not every, []
        for r, kept, uniform, collect in label_blocks(rows, spatial, points, sigma, past, bones, normals is not None, tied):
            found = [] if collect else None  # a pruned block's fourth-place tie rows, weighed again against every owner (argpartition's pick)
            j, w = _weights_for(points.take(r, axis=0), sigma[r], kept, every, bone_tree, refits, None if floor is None else floor[r],
                                None if normals is None else normals.take(r, axis=0), uniform, found, None if past is None else past[r])
            found_rows.add(r, j, w, again=not collect and bool(tied))  # (a tie row's second weighing: after its first)
            tied.extend(r[t] for t in found or ())
    return final_weights(*found_rows.tables())


@dataclass(frozen=True)
class BoneSet:
    """Bones `cols` (sorted by owning joint) of one skeleton, as `_weights_for` reads them: the
    ends, each column's owner run (`starts`), the owners, each owner's longest bone among them."""

    cols: np.ndarray
    a: np.ndarray
    b: np.ndarray
    starts: np.ndarray
    owners: np.ndarray
    length: np.ndarray
    cap: np.ndarray  # (owners, owners) widest blend of owner u next to nearest owner v (see `_falloff_exponent`)
    share: np.ndarray  # (owners, owners) share of the width kept between owner u and nearest owner v (blend_share)
    ends: np.ndarray  # (B, 2) each bone's projections beyond which a point is past a joined end (-inf / inf: a free end)
    limb: np.ndarray  # (owners,) the limb root whose subtree holds each owner, -1 elsewhere (`limb_of_joint`; all -1 without roots)
    ties: np.ndarray  # (B, 2) the ends past which a point of a coarse mesh counts tie_past_end farther (`ties.bent_ends`; all free by default)

    @classmethod
    def of(cls, a: np.ndarray, b: np.ndarray, owner_of_bone: np.ndarray, cols: np.ndarray, inner: np.ndarray | None = None,
           ends: np.ndarray | None = None, pairs: np.ndarray | None = None, limb: np.ndarray | None = None,
           ties: np.ndarray | None = None) -> "BoneSet":
        """The set of bones `cols`; `inner` (J,): joints inside a limb (`_inner_joints`, default all),
        `ends` (B, 2): each bone's joined ends (`_joined_ends`, default both); `pairs` (J, J): the
        limb's radius between the joints on either side of a limb root (`root_pairs`, 0 elsewhere):
        blended at the full width, at least sigma_per_radius x that radius, whatever their bones' lengths;
        `limb` (J,): the limb root over each joint (`limb_of_joint`, default none); `ties` (B, 2): the
        ends a coarse mesh's ties are broken past (`ties.bent_ends`, default none)."""
        ends = np.tile([0.0, 1.0], (len(a), 1)) if ends is None else ends
        owners_b = owner_of_bone[cols]
        starts = np.concatenate(([True], owners_b[1:] != owners_b[:-1])).nonzero()[0]
        length = np.maximum.reduceat(np.linalg.norm(b[cols] - a[cols], axis=1), starts)
        cap = np.maximum(np.maximum(length[:, None], length[None, :]) * SKIN_THRESHOLDS.blend_per_bone, SKIN_THRESHOLDS.min_sigma)
        own = owners_b[starts]
        within = np.asarray(inner, dtype=bool)[own] if inner is not None else np.ones(len(own), dtype=bool)
        inside = within[:, None] & within[None, :]
        if pairs is not None:  # a shoulder: as wide as the arm's own contour, whatever a rig's clavicle and twist bones there
            wide = SKIN_THRESHOLDS.sigma_per_radius * pairs[own[:, None], own]
            inside &= wide == 0
            cap = np.maximum(cap, wide)
        share = np.where(inside, SKIN_THRESHOLDS.blend_share, 1.0)
        ties = np.tile([-np.inf, np.inf], (len(a), 1)) if ties is None else ties
        return cls(cols, a[cols], b[cols], starts, own, length, cap, share, ends[cols],
                   np.full(len(own), -1, dtype=np.int64) if limb is None else limb[own], ties[cols])

    def of_owners(self, keep: np.ndarray) -> "BoneSet":
        """The set of the owners `keep` (owners,) bool, each with all its bones here: the tables' rows and
        columns taken (each entry is a function of its own owners' bones: `of`'s bits, without its calls)."""
        rows = np.repeat(keep, self.widths)
        widths = self.widths[keep]
        own = keep.nonzero()[0]
        sub = own[:, None], own
        out = BoneSet(self.cols[rows], self.a[rows], self.b[rows], np.cumsum(widths) - widths, self.owners[own],
                      self.length[own], self.cap[sub], self.share[sub], self.ends[rows], self.limb[own], self.ties[rows])
        out.__dict__["widths"] = widths  # (its cached widths, known here)
        return out

    def nearest_of_owner(self, dist: np.ndarray) -> np.ndarray:
        """(owners, P) each owner's nearest bone of the (B, P) distances: a
        `np.minimum.reduceat` over its rows (the same values: a minimum is exact in any order),
        a pass per extra bone of an owner."""
        dj = dist.take(self.starts, axis=0)
        for g, rows in self._extra_rows:
            dj[g] = np.minimum(dj[g], dist.take(rows, axis=0))
        return dj

    @functools.cached_property
    def widths(self) -> np.ndarray:
        """(owners,) how many of the columns each owner has (its run from `starts`)."""
        return np.diff(np.append(self.starts, len(self.cols)))

    @functools.cached_property
    def _extra_rows(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """Per extra bone m = 1, 2, ... of an owner: the owners with more than m bones and their m-th bone's row."""
        count = self.widths
        return [(g, self.starts[g] + m) for m in range(1, int(count.max(initial=1))) for g in [(count > m).nonzero()[0]]]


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
    leaves = setdiff(child[~handle], parents)  # an IK target on the handle stays without a bone
    child, owner = child[~handle], owner[~handle]
    tip = joint_positions[leaves] + SKIN_THRESHOLDS.leaf_bone * (joint_positions[leaves] - joint_positions[parents[leaves]])
    return (np.concatenate([child, leaves]), np.concatenate([owner, leaves]),
            np.concatenate([joint_positions[owner], joint_positions[leaves]]), np.concatenate([joint_positions[child], tip]))


def _weights_for(pts: np.ndarray, sigma: np.ndarray, bones: BoneSet, every: BoneSet, bone_tree,
                 refit: bool = True, floor: np.ndarray | None = None, normals: np.ndarray | None = None,
                 uniform: bool | None = None, ties: list | None = None, past: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Top-4 Gaussian weights (`_gaussian_top`, not normalised) of points against `bones`; points far from all of them
    (mislabelled) fall back on `every` bone (at the full widths), if `refit` (a label's set short of every bone). `bone_tree()`: the
    `bone_samples` of all bones; `floor`: see `_falloff_exponent`; `normals`: see `face_limbs`; `uniform`: `bone_distances`';
    `ties`: given, the rows with a tie (`top_of_exponents`) are appended there, their weights not made; `past` (given
    with a `floor`): each point's past_end factor (`skin_vertices`')."""
    d = bone_distances(pts, bones.a, bones.b, past, bones.ends, squared=True, uniform=uniform)  # squares: roots only of the minima kept
    lean_ties(d, pts, bones, floor, past)  # where the blend keeps its width, a tie past a bent joint's parent bone goes to the child
    radius = sigma / SKIN_THRESHOLDS.sigma_per_radius
    far = np.zeros(len(pts), dtype=bool)
    if refit:
        least = np.sqrt(d.min(axis=0))
        bound = SKIN_THRESHOLDS.mislabel_radii * radius
        ask = (least > bound + SKIN_THRESHOLDS.bone_sampling).nonzero()[0]  # the others are near enough whatever the tree says
        if len(ask):
            nearest_any = bone_tree().nearest_distance(pts.take(ask, axis=0)) - SKIN_THRESHOLDS.bone_sampling  # lower bound on the distance to any bone
            far[ask] = least[ask] > bound[ask] + np.maximum(nearest_any, 0.0) + SKIN_THRESHOLDS.bone_sampling
    if not far.any():
        return _gaussian_top(d, sigma, bones, floor, pts, normals, ties)
    out_j = np.zeros((len(pts), MAX_INFLUENCES), dtype=np.int64)
    out_w = np.zeros((len(pts), MAX_INFLUENCES))
    near, sub = ~far, None if ties is None else []
    out_j[near], out_w[near] = _gaussian_top(d[:, near], sigma[near], bones, None if floor is None else floor[near],
                                             pts[near], None if normals is None else normals[near], sub)
    if sub:
        ties.extend(np.flatnonzero(near)[t] for t in sub)
    out_j[far], out_w[far] = _gaussian_top(bone_distances(pts[far], every.a, every.b, squared=True), sigma[far], every)
    return out_j, out_w


def _gaussian_top(dist: np.ndarray, sigma: np.ndarray, bones: BoneSet, floor: np.ndarray | None = None,
                  pts: np.ndarray | None = None, normals: np.ndarray | None = None, ties: list | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Joints (P, 4) int64 and weights float64 of the 4 largest Gaussians of each point's
    (bones, P) squared distances (`bone_distances(squared=True)`), largest first, not normalised (`final_weights` takes them; an unused slot
    is joint 0 with weight 0, which it leaves so); given the points' `normals`, an arm counts farther
    where they face it (`face_limbs`); `ties`: see `top_of_exponents`."""
    dj = np.sqrt(bones.nearest_of_owner(dist))  # (owners, P): nearest bone of each joint (the root of the least square)
    if normals is not None:
        face_limbs(dj, dist, pts, normals, bones)
    nearest, dmin = first_smallest(dj)  # each point's nearest joint (the first on a tie) and that minimum
    top, tw = top_of_exponent_columns(_falloff_exponent(dj, dmin, sigma, bones.cap, bones.share, nearest, floor), first=nearest, ties=ties,
                                      whole=dj.size >= SKIN_THRESHOLDS.column_pass_entries)
    k = top.shape[1]
    if k == MAX_INFLUENCES:
        return bones.owners[top], tw
    out_j = np.zeros((len(sigma), MAX_INFLUENCES), dtype=np.int64)
    out_w = np.zeros((len(sigma), MAX_INFLUENCES))
    out_j[:, :k], out_w[:, :k] = bones.owners[top], tw
    return out_j, out_w


def _falloff_exponent(dj: np.ndarray, dmin: np.ndarray, sigma: np.ndarray, cap: np.ndarray, share: np.ndarray,
                      nearest: np.ndarray, floor: np.ndarray | None = None) -> np.ndarray:
    """(U, P) exponent of the Gaussian weight of each joint at each point, -(d_j^2 - d_min^2) / 2 s^2: past a
    joint by x along a bone that continues its parent's, d_parent^2 - d_child^2 = x^2 at any
    distance from the axis, so the blend is a Gaussian of width s along the bone (the plain
    difference d_j - d_min, ~ x^2 / 2r, blended thick parts over longer and stopped growing
    past a leaf's tip: a head's top kept half its weight on the neck). s: the vertex's width,
    at most blend_per_bone of the longer of the two joints' bones (`cap` (U, U): of each row's
    joint next to each nearest one, at least min_sigma), so where short bones meet (neck and
    head, fingers) the blend stays within them; given a `floor` (P,), inside a limb
    blend_share of it, never below min(s, floor) (artists blend over about 1.2 contour radii there).
    `nearest`: each point's row of d_min. The weight is its exp, taken only for the largest
    (`top_of_exponents`)."""
    s = np.take(cap, nearest, axis=1)
    np.minimum(sigma[None, :], s, out=s)
    if floor is not None:  # share x s, never below min(s, floor)
        binds = floor > SKIN_THRESHOLDS.blend_share * np.minimum(sigma, cap.min(initial=np.inf))  # else share x s >= floor
        low = np.minimum(s, floor[None, :]) if binds.any() else None
        if (share != 1.0).any():
            s *= np.take(share, nearest, axis=1)
        if low is not None:
            np.maximum(s, low, out=s)
    s *= s
    q = dj * dj
    q -= dmin * dmin
    q *= -0.5
    q /= s
    return q


def _mesh_labels(prepared) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Input vertices in the working frame, each one's body-part label and Gaussian width (from
    its nearest working vertex): they depend on the mesh only, so a re-match reuses them."""
    labels_w, sigma_w = vertex_labels(prepared)
    skel = prepared.skeleton
    arm_tops = [skel.positions[c.candidate_ids[0], 1] for c in skel.chains if c.role in ("left_arm", "right_arm") and len(c.candidate_ids)]
    below = float(min(arm_tops)) - SKIN_THRESHOLDS.trunk_other_below_arms if arm_tops else -np.inf
    labels_w = trunk_other(labels_w, prepared.work_vertices, prepared.work_faces, below, input_edges(prepared))  # (kept for the smoothing step where the faces are the input's)
    pts = prepared.frame.to_working(prepared.input_vertices)
    near = nearest_working(pts, prepared.work_vertices, prepared)
    return pts, labels_w[near], sigma_w[near]


def _inner_joints(parents: np.ndarray, joint_roles: np.ndarray) -> np.ndarray:
    """(J,) limb joints whose parent is of the same limb: the elbow, knee, wrist, ankle (and a
    shoulder or hip below a clavicle or pelvis joint), not where a limb leaves the trunk."""
    roles = np.asarray(joint_roles, dtype=np.int64)
    return np.isin(roles, LIMB_ROLES) & (parents >= 0) & (roles[np.maximum(parents, 0)] == roles)


def _joined_ends(child: np.ndarray, owner: np.ndarray, roots: np.ndarray | None = None) -> np.ndarray:
    """(B, 2) of each bone owner -> child (`body_bones`), the projections past which a point is
    beyond a joined end: 0 at a start that another bone ends at, 1 at an end another bone starts
    from; -inf / inf at a free end (the root's start, a leaf's tail), where nothing else is, and
    at the end of a bone into a limb root (`roots` > 0: a clavicle's at the shoulder, which past_end
    pushed the armpit's side off to the arm)."""
    joint_bone = child != owner  # not a leaf's tail
    start_joined = np.isin(owner, child[joint_bone])
    end_joined = joint_bone & np.isin(child, owner)
    if roots is not None:  # the trunk side's end at a limb root is free: the blend does not narrow there, nor its past_end
        end_joined &= ~(np.asarray(roots) > 0)[child]
    return np.stack([np.where(start_joined, 0.0, -np.inf), np.where(end_joined, 1.0, np.inf)], axis=1)


def _blend_floor(prepared, pts: np.ndarray, shell: np.ndarray | None) -> np.ndarray:
    """(P,) the narrowest blend of each point (`_falloff_exponent`): blend_edge_floor of its mean edge
    length on the largest shell, infinite (the full width) on loose shells."""
    floor = SKIN_THRESHOLDS.blend_edge_floor * remembered(prepared, "edge_lengths", lambda: mean_edge(pts, prepared.input_faces))
    return floor if shell is None else np.where(shell == 0, floor, np.inf)


def nearest_working(points: np.ndarray, work: np.ndarray, prepared=None) -> np.ndarray:
    """(P,) each point's nearest working vertex (a k-d tree query); the identity, without the
    tree, when the points are the working vertices and no two of those coincide (a body used as
    it came: each point's only vertex at distance 0 is its own). The tree: `prepared`'s own where kept."""
    if points.shape == work.shape and np.array_equal(points, work):
        hashes = np.sort(row_hash(np.ascontiguousarray(work, dtype=np.float64) + 0.0))
        if not np.any(hashes[1:] == hashes[:-1]):  # equal rows hash alike: none, so no two coincide
            return np.arange(len(work))
    return work_tree(prepared, work).query(points)[1]


def skin_prepared_gaussian(prepared, joint_positions_work: np.ndarray, parents: np.ndarray, joint_roles: np.ndarray) -> SkinWeights:
    """The previous ATTACH: Gaussians of distance on every input vertex, smoothed over the surface."""
    pts, labels, sigma = remembered(prepared, "gaussian_labels", lambda: _mesh_labels(prepared))
    jp = np.asarray(joint_positions_work, dtype=np.float64)
    shell = input_shells(prepared)
    normals = remembered(prepared, "input_normals", lambda: vertex_normals(pts, prepared.input_faces))
    roots = limb_roots(prepared, jp, joint_roles)
    labels = head_near_roots(labels, pts, jp, roots)  # a neck contour spilling over the shoulder is the torso's
    floor = _blend_floor(prepared, pts, shell)
    joints, weights = skin_vertices(pts, labels, sigma, jp, parents, joint_roles, floor=floor, roots=roots, normals=normals,
                                    space_order=remembered(prepared, "spatial_order", lambda: spatial_order(pts)))
    loose = loose_trunk_rows(shell, labels, jp, parents, joint_roles)
    if len(loose):  # a belt, a skirt: hangs from the trunk, never follows a thigh by its own label (bound to the body it sits on instead)
        joints[loose], weights[loose] = skin_vertices(pts[loose], labels[loose], sigma[loose], jp, parents, joint_roles, hips=False,
                                                      floor=floor[loose], roots=roots, normals=normals[loose])
    rows = np.flatnonzero(head_pieces(shell, labels, joints, weights, joint_roles)) if shell is not None else ()
    if len(rows):  # hair, ribbons, a hat: weighted again as the head's, never an arm's they hang beside
        labels = labels.copy()
        labels[rows] = ROLE_INDEX["head"]
        joints[rows], weights[rows] = skin_vertices(pts[rows], labels[rows], sigma[rows], jp, parents, joint_roles, refit=False)
    allowed = with_trunk_other(allowed_joints(parents, joint_roles))  # (roles, J): of each label
    allowed[ROLE_INDEX["spine"]] |= root_chain(parents, roots, joint_roles) | leg_roots(jp, parents, joint_roles)
    n = len(prepared.input_vertices)
    step = remembered(prepared, "smoothing_step",
                      lambda: smoothing_step(prepared.input_faces, n, SKIN_THRESHOLDS.smoothing_keep, pts, input_edges(prepared, last=True)))
    joints, weights = smooth_weights(joints, weights, prepared.input_faces, len(parents), step=step, allowed_by=(allowed, labels))
    return SkinWeights(joints=joints, weights=weights, labels=np.where(labels == TRUNK_OTHER, OTHER, labels))

