"""Joint balls: a loose ball centred on a joint (a mannequin's elbow, wrist, knee or shoulder
ball, `ball_joints`) blends from the bone ending at the joint to the joint's own: pole to pole,
or given its faces by bone heat over the ball's own surface (`ball_heat`, as the mannequins'
artist paints them) about a pivot near its centre (`ball_pivots`); a hip ball follows the
thigh alone (`joint_balls`)."""
from __future__ import annotations

import numpy as np

from lazyrig.memo import remembered
from lazyrig.mesh.vec import unique
from lazyrig.model.prepared import ROLE_INDEX
from lazyrig.model.skeleton import topological_order
from lazyrig.skin.heat import PieceSurface, _bones as heat_bones, limit_weight, piece_surface
from lazyrig.skin.thresholds import SKIN_THRESHOLDS
from lazyrig.skin.weights import final_weights


def shell_centres(shell: np.ndarray, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(S,) each shell's vertex count (at least 1) and (S, 3) its vertices' mean."""
    n_shells = int(shell.max()) + 1
    count = np.maximum(np.bincount(shell, minlength=n_shells), 1)
    return count, np.stack([np.bincount(shell, points[:, k], minlength=n_shells) for k in range(3)], axis=1) / count[:, None]


def shell_shape(shell: np.ndarray, points: np.ndarray, memo=None) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(S,) each shell's vertex count (at least 1), (S, 3) centre (`shell_centres`), (S,) mean
    radius about it and (S,) elongation (`_elongation`): the mesh's alone, made once per `memo`
    (the prepared mesh these shells and points are of; None: made here)."""
    def make():
        count, centre = shell_centres(shell, points)
        radius = np.bincount(shell, np.linalg.norm(points - centre[shell], axis=1), minlength=len(count)) / count
        return count, centre, radius, _elongation(shell, points, centre, count)

    return remembered(memo, "shell_shape", make)


def turn_cos(positions: np.ndarray, parents: np.ndarray) -> np.ndarray:
    """(J,) cosine between each joint's link from its parent and its longest bone to a child (1
    for a root or a leaf): how straight a limb runs on through the joint."""
    out = np.ones(len(parents))
    has = np.flatnonzero(parents >= 0)
    if len(has) == 0:
        return out
    link = positions[has] - positions[parents[has]]
    length = np.linalg.norm(link, axis=1)
    best = np.full(len(parents), -1)
    longest = np.zeros(len(parents))
    for c in has[np.argsort(length, kind="stable")]:  # the longest child last
        best[parents[c]] = c
        longest[parents[c]] = np.linalg.norm(positions[c] - positions[parents[c]])
    ok = has[(best[has] >= 0) & (longest[has] > 0) & (length > 0)]
    into = positions[ok] - positions[parents[ok]]
    out_ = positions[best[ok]] - positions[ok]
    out[ok] = np.einsum("ij,ij->i", into, out_) / (np.linalg.norm(into, axis=1) * np.linalg.norm(out_, axis=1))
    return out


def inside_trunk(roles: np.ndarray, parents: np.ndarray, positions: np.ndarray) -> np.ndarray:
    """(J,) spine joints, and joints on a link shorter than min_bone_length from one (a motion
    capture skeleton's zero-length hip joint): a link from them to a limb runs inside the pelvis
    or chest, no bone of the surface (a clavicle is one: it has its own length)."""
    parents = np.asarray(parents, dtype=np.int64)
    out = np.asarray(roles, dtype=np.int64) == ROLE_INDEX["spine"]
    for c in topological_order(parents):
        p = parents[c]
        if p >= 0 and not out[c] and out[p] and np.linalg.norm(positions[c] - positions[p]) < SKIN_THRESHOLDS.min_bone_length:
            out[c] = True
    return out


def ball_joints(shell: np.ndarray, points: np.ndarray, positions: np.ndarray, parents: np.ndarray,
                memo=None) -> tuple[np.ndarray, np.ndarray]:
    """(S,) the joint each shell is a ball on (-1: none) and (V,) each point's place along the bone
    ending there (-1 at the shell's near pole, 0 at the joint, 1 at its far pole). A ball: a shell centred (within ball_centre of its radius) on a joint with a parent,
    round (ball_round: its principal spreads alike), no longer along the bone ending there than that
    bone or the joint's own (a mannequin's elbow, wrist, knee or shoulder ball, a sleeve no).
    `memo`: the prepared mesh these shells and points are of (`shell_shape`)."""
    th = SKIN_THRESHOLDS
    count, centre, radius, elongation = shell_shape(shell, points, memo)
    n_shells = len(count)
    has = np.flatnonzero(parents >= 0)
    if len(has) == 0:
        return np.full(n_shells, -1), np.zeros(len(shell))
    gap = np.linalg.norm(centre[:, None, :] - positions[None, has, :], axis=2)  # (S, J): a body has tens of shells
    at = has[gap.argmin(axis=1)]  # co-located joints: the first, parents first (a hand over its finger base)
    axis = positions[at] - positions[parents[at]]
    into = np.linalg.norm(axis, axis=1)
    axis = axis / np.maximum(into, 1e-300)[:, None]
    t = np.einsum("ij,ij->i", points - positions[at][shell], axis[shell])
    lo, hi = np.full(n_shells, np.inf), np.full(n_shells, -np.inf)
    np.minimum.at(lo, shell, t)
    np.maximum.at(hi, shell, t)
    half = 0.5 * (hi - lo)
    out_len = np.zeros(len(parents))
    np.maximum.at(out_len, parents[has], np.linalg.norm(positions[has] - positions[parents[has]], axis=1))
    ball = ((gap.min(axis=1) <= th.ball_centre * radius) & (elongation <= th.ball_round)
            & (half <= into) & (into >= th.min_bone_length) & (half <= np.where(out_len[at] > 0, out_len[at], np.inf)))
    ball[0] = False
    place = np.clip(np.where(t < 0.0, t / np.maximum(-lo, 1e-300)[shell], t / np.maximum(hi, 1e-300)[shell]), -1.0, 1.0)
    return np.where(ball, at, -1), place


def _elongation(shell: np.ndarray, points: np.ndarray, centre: np.ndarray, count: np.ndarray) -> np.ndarray:
    """(S,) each shell's spread along its longest principal axis over its shortest (1: a ball)."""
    rel = points - centre[shell]
    cov = np.empty((len(centre), 3, 3))
    for a in range(3):
        for b in range(a, 3):
            cov[:, a, b] = cov[:, b, a] = np.bincount(shell, rel[:, a] * rel[:, b], minlength=len(centre)) / count
    ev = np.linalg.eigvalsh(cov)
    return np.sqrt(ev[:, -1] / np.maximum(ev[:, 0], 1e-300))


def joint_balls(shell: np.ndarray, points: np.ndarray, joints: np.ndarray, weights: np.ndarray, positions: np.ndarray,
                parents: np.ndarray, joint_roles: np.ndarray, rigid: np.ndarray, faces: np.ndarray | None = None,
                balls: tuple[np.ndarray, np.ndarray] | None = None,
                roots: np.ndarray | None = None, memo=None) -> tuple[np.ndarray, np.ndarray]:
    """A loose ball on a joint (`ball_joints`) not already rigid blends from the bone ending at
    the joint to the joint's own, pole to pole along that bone, or given the faces by bone heat
    over its own surface (`ball_heat`) about a pivot (`ball_pivots`), as the mannequins' artist
    paints (and bone heat gives) them: a ball inside a limb (an elbow, knee, wrist, ankle) about
    its joint held within ball_trust of its centre; given `roots` (`skin.roots.limb_roots`), a
    ball where an arm's own segment starts (a shoulder after its clavicle) about its centre
    stepped root_ball_shift along the arm, whatever the joint. Without `roots` a ball whose bone
    starts at a limb's first joint keeps the ramp (a shoulder, and an artist's knee below a
    thigh on the pelvis). A ball at the end of a link inside the trunk (a hip ball: its parent
    pivots with the pelvis, `inside_trunk`) follows its joint alone. `balls`: `ball_joints`'
    answer when the caller has it already (None: found here). `memo`: the prepared mesh these
    shells, points and faces are of (`shell_shape`, `piece_surface`)."""
    positions = np.asarray(positions, dtype=np.float64)
    parents = np.asarray(parents, dtype=np.int64)
    at, place = ball_joints(shell, points, positions, parents, memo) if balls is None else balls
    at = np.where(rigid, -1, at)  # (a new array: the caller's `balls` is kept as it is)
    rows = np.flatnonzero(at[shell] >= 0)
    if len(rows) == 0:
        return joints, weights
    j = at[shell[rows]]
    up = parents[j]
    roles = np.asarray(joint_roles, dtype=np.int64)
    trunk = inside_trunk(roles, parents, positions)[up] & (roles[j] != ROLE_INDEX["spine"]) & (turn_cos(positions, parents)[j] < SKIN_THRESHOLDS.ball_turn)
    w = np.where(trunk, 1.0, 0.5 * (1.0 + place[rows]))
    limb = ~trunk & (roles[up] == roles[j])
    if roots is None:
        at_root = np.zeros(len(rows), dtype=bool)
        deep = limb & (parents[up] >= 0) & (roles[np.maximum(parents[up], 0)] == roles[j])
    else:
        at_root = limb & (np.asarray(roots)[j] > 0)
        deep = limb & ~at_root
    heat = deep | at_root
    if faces is not None and heat.any():
        pivot = ball_pivots(shell, points, positions[j], positions[up], shell[rows], at_root, memo)
        surface = piece_surface(shell, points, faces, unique(shell[rows[heat]]), memo)  # (`heat` is a shell's: its rows are rows[heat])
        w[heat] = ball_heat(surface, j[heat], pivot[heat], positions, parents)
    joints, weights = joints.copy(), weights.copy()
    joints[rows], weights[rows] = 0, 0.0
    first = w >= 0.5
    joints[rows, 0], weights[rows, 0] = np.where(first, j, up), np.where(first, w, 1.0 - w)
    joints[rows, 1], weights[rows, 1] = np.where(first, up, j), np.where(first, 1.0 - w, w)
    out_j, out_w = final_weights(joints[rows], weights[rows])
    joints[rows], weights[rows] = out_j, out_w
    return joints, weights


def ball_pivots(shell: np.ndarray, points: np.ndarray, joint: np.ndarray, up: np.ndarray, of: np.ndarray,
                at_root: np.ndarray, memo=None) -> np.ndarray:
    """(R, 3) where each row's ball (shell `of`, its joint at `joint`, the bone ending there from
    `up`) pivots: the joint held within ball_trust of the ball's mean radius from its centre (an
    artist's elbow, knee, wrist or ankle sits 0.07-0.21 radii off it and its blend follows that
    offset; a fitted elbow or knee read from the contours 0.4-0.5 radii off is pulled to the ball,
    where the pieces turn); at a limb's root (`at_root`) the centre stepped root_ball_shift
    radii along the bone: the shoulder joints given there lie anywhere from -0.25 to +0.43 radii
    (fitted) or +0.23 to +0.39 (the artists'), and the ball's own blend sits at +0.2 on each.
    `memo`: as `shell_shape`'."""
    _, centre, radius, _ = shell_shape(shell, points, memo)
    radius = radius[of]
    off = joint - centre[of]
    far = np.linalg.norm(off, axis=1)
    held = centre[of] + off * np.minimum(1.0, SKIN_THRESHOLDS.ball_trust * radius / np.maximum(far, 1e-300))[:, None]
    axis = joint - up
    axis = axis / np.maximum(np.linalg.norm(axis, axis=1), 1e-300)[:, None]
    stepped = centre[of] + SKIN_THRESHOLDS.root_ball_shift * radius[:, None] * axis
    return np.where(at_root[:, None], stepped, held)


def ball_heat(surface: PieceSurface, at: np.ndarray, pivot: np.ndarray, positions: np.ndarray,
              parents: np.ndarray) -> np.ndarray:
    """(R,) the share of joint `at` (each row's ball joint) at the rows of the balls' own welded
    surface (`heat.piece_surface` of their shells): bone heat (Baran and Popovic, Blender's rule)
    between two sources meeting at `pivot` (each row's), the bone ending at the joint and the
    joint's own bone (to its main child, as bone heat's armature), each point heated by the
    nearer (normal penalised), H = heat_c / d^2: near the poles, where the rods enter, a point
    keeps its bone; around the pivot the heat crosses steeply (the ramp crosses pole to pole)."""
    first = surface.first
    heat = _two_bone_heat(surface, at[first], pivot[first], positions, parents)
    mine, other = limit_weight(heat), limit_weight(1.0 - heat)
    return (mine / np.maximum(mine + other, 1e-300))[surface.rep]


def _two_bone_heat(surface: PieceSurface, at: np.ndarray, pivot: np.ndarray, positions: np.ndarray,
                   parents: np.ndarray) -> np.ndarray:
    """(P,) bone heat of joint `at`'s own bone against the bone ending at it, both meeting at
    `pivot`, on the welded surface: (L + M H) x = M H p, p = 1 where the own bone is the nearer."""
    from scipy import sparse
    from scipy.sparse.linalg import spsolve

    pts, normals, lap, mass = surface.points, surface.normals, surface.lap, surface.mass
    up_d = _facing_distance(pts, normals, positions[parents[at]], pivot)
    owner, _, _, b = heat_bones(parents, positions)
    own_d = np.full(len(pts), np.inf)
    for k in np.flatnonzero(np.isin(owner, at)):  # each ball's joint's bone (a leaf's tail)
        mine = at == owner[k]
        own_d[mine] = np.minimum(own_d[mine], _facing_distance(pts[mine], normals[mine], pivot[mine], b[k]))
    source = np.where(own_d < up_d, 1.0, np.where(own_d == up_d, 0.5, 0.0))
    mh = mass * SKIN_THRESHOLDS.heat_c / np.maximum(np.minimum(own_d, up_d), SKIN_THRESHOLDS.min_heat_distance) ** 2
    return spsolve((lap + sparse.diags(mh)).tocsc(), mh * source)


def _facing_distance(points: np.ndarray, normals: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(P,) each point's distance to the segment ab divided by 0.5 (cos + normal_slack), cos
    between its normal and the direction from the segment (bone heat's penalty: a bone the
    surface faces away from is far)."""
    a = np.broadcast_to(a, points.shape)
    b = np.broadcast_to(b, points.shape)
    ab = b - a
    ll = np.einsum("ij,ij->i", ab, ab)
    t = np.clip(np.einsum("ij,ij->i", points - a, ab) / np.where(ll > 0, ll, 1.0), 0.0, 1.0)
    off = points - (a + t[:, None] * ab)
    dist = np.linalg.norm(off, axis=1)
    cos = np.einsum("ij,ij->i", off, normals) / np.maximum(dist, 1e-12)
    return dist / (0.5 * (cos + SKIN_THRESHOLDS.normal_slack))
