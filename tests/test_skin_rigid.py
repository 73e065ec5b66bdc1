"""Rigid parts with the default ATTACH: a body made of separate pieces (a robot of parts) has
each piece that lies on one bone follow that bone alone, every vertex the same weights, while
a piece spanning a joint (a sleeve over the elbow) keeps smooth weights (`lazyrig.skin.rigid`)."""
from types import SimpleNamespace

import numpy as np

from lazyrig.model.prepared import CHAIN_ROLES
from lazyrig.skin.bound import bind_loose_input
from lazyrig.skin.gaussian import skin_vertices
from lazyrig.skin.loose import shells
from lazyrig.skin.rigid import free_pieces, on_trunk, pooled_shares, rigid_shells, shell_joint_shares, touching_pairs
from lazyrig.skin.smoothing import smooth_weights
from lazyrig.skin.weights import SkinWeights

# a vertical chain (a leg standing on the floor): hip 0.9, knee 0.5, ankle 0.1, toe tip 0.0 (body heights)
JOINTS = np.array([[0.0, 0.9, 0.0], [0.0, 0.5, 0.0], [0.0, 0.1, 0.0], [0.0, 0.02, 0.08]])
PARENTS = np.array([-1, 0, 1, 2])


def box(lo: np.ndarray, hi: np.ndarray, n: int = 6) -> tuple[np.ndarray, np.ndarray]:
    """A closed box from lo to hi, its sides split into an n x n grid (vertices, triangles)."""
    verts, faces = [], []
    t = np.linspace(0.0, 1.0, n)
    for axis in range(3):
        for side in (0.0, 1.0):
            u, v = [a for a in range(3) if a != axis]
            base = len(verts)
            for i in range(n):
                for j in range(n):
                    p = np.empty(3)
                    p[axis], p[u], p[v] = side, t[i], t[j]
                    verts.append(lo + p * (hi - lo))
            for i in range(n - 1):
                for j in range(n - 1):
                    a, b, c, d = base + i * n + j, base + (i + 1) * n + j, base + i * n + j + 1, base + (i + 1) * n + j + 1
                    faces += [(a, b, c), (b, d, c)]
    return np.asarray(verts), np.asarray(faces)


def pieces(spans: list[tuple[float, float]]) -> tuple[np.ndarray, np.ndarray]:
    """Separate boxes around the chain, one per (bottom, top) height span, 0.02 apart at least."""
    verts, faces = [], []
    for bottom, top in spans:
        v, f = box(np.array([-0.04, bottom, -0.04]), np.array([0.04, top, 0.04]))
        faces.append(f + sum(len(x) for x in verts))
        verts.append(v)
    return np.concatenate(verts), np.concatenate(faces)


def default_skin(verts: np.ndarray, faces: np.ndarray) -> SkinWeights:
    """The default ATTACH's steps on a procedural mesh: Gaussians of distance (width 0.05),
    smoothed over the surface, then the loose shells (`bind_loose_input`)."""
    labels = np.full(len(verts), CHAIN_ROLES.index("other"))
    roles = np.zeros(len(PARENTS), dtype=np.int64)
    joints, weights = skin_vertices(verts, labels, np.full(len(verts), 0.05), JOINTS, PARENTS, roles)
    joints, weights = smooth_weights(joints, weights, faces, len(PARENTS))
    prepared = SimpleNamespace(input_vertices=verts, input_faces=faces, frame=SimpleNamespace(to_working=lambda p: p))
    return bind_loose_input(prepared, SkinWeights(joints=joints, weights=weights, labels=labels), JOINTS, PARENTS)


def test_each_box_on_one_bone_moves_rigidly_with_it():
    # a thigh box and a shin box, each well inside its bone's span (the Gaussians alone blend
    # each box's ends towards the knee)
    verts, faces = pieces([(0.56, 0.86), (0.14, 0.44)])
    skin = default_skin(verts, faces)
    shell = shells(verts, faces)
    for k, bone in ((0, 0), (1, 1)):
        rows = shell == k
        assert np.all(skin.joints[rows, 0] == bone) and np.all(skin.weights[rows, 0] == 1.0)
        assert np.all(skin.weights[rows, 1:] == 0.0)  # identical rows: the box moves as one


def test_a_piece_spanning_a_joint_stays_smooth():
    # a knee sleeve from mid-thigh to mid-shin: half on each bone, so blended, not rigid
    verts, faces = pieces([(0.3, 0.7)])
    skin = default_skin(verts, faces)
    w_thigh = np.where(skin.joints == 0, skin.weights, 0.0).sum(axis=1)
    assert w_thigh[verts[:, 1] > 0.65].min() > 0.7 and w_thigh[verts[:, 1] < 0.35].max() < 0.3
    assert np.any((w_thigh > 0.2) & (w_thigh < 0.8))  # a blend across the knee


def test_rigid_shells_picks_the_main_joint_of_each_shell():
    shell = np.array([0, 0, 0, 1, 1, 1])
    joints = np.array([[0, 1], [0, 1], [1, 0], [1, 2], [2, 1], [1, 2]], dtype=np.uint16)
    weights = np.array([[0.9, 0.1], [0.8, 0.2], [0.6, 0.4], [0.5, 0.5], [0.5, 0.5], [0.5, 0.5]], dtype=np.float32)
    shares = shell_joint_shares(shell, joints, weights, 3)
    assert np.allclose(shares.sum(axis=1), 1.0) and np.isclose(shares[0, 0], (0.9 + 0.8 + 0.4) / 3)
    j, w = rigid_shells(shell, joints, weights, 3)
    assert np.all(j[:3, 0] == 0) and np.all(w[:3, 0] == 1.0) and np.all(w[:3, 1] == 0.0)  # 70 % on joint 0: rigid
    assert np.array_equal(j[3:], joints[3:]) and np.array_equal(w[3:], weights[3:])  # split between 1 and 2: kept


def test_a_mesh_in_one_piece_is_left_alone():
    shell = np.zeros(3, dtype=np.int64)
    joints = np.array([[0, 1], [0, 1], [0, 1]], dtype=np.uint16)
    weights = np.array([[0.9, 0.1], [0.9, 0.1], [0.9, 0.1]], dtype=np.float32)
    j, w = rigid_shells(shell, joints, weights, 2)
    assert j is joints and w is weights


def test_a_shoe_never_follows_the_other_foot():
    """Two legs and a right shoe whose inner side reaches nearer the left foot's bone than the
    right's (feet close together, the shoe unlabelled): the plain Gaussians put that side on the
    left foot, the loose shells' step takes every left-leg joint off the shoe."""
    legs = np.array([[0.0, 0.9, 0.0], [0.05, 0.85, 0.0], [0.05, 0.5, 0.0], [0.05, 0.1, 0.0], [0.05, 0.02, 0.08]])
    joints = np.concatenate([legs, legs[1:] * [-1.0, 1.0, 1.0]])
    parents = np.array([-1, 0, 1, 2, 3, 0, 5, 6, 7])
    roles = np.array([CHAIN_ROLES.index(r) for r in ["spine"] + ["left_leg"] * 4 + ["right_leg"] * 4])
    verts, faces = box(np.array([-0.09, 0.0, -0.04]), np.array([0.015, 0.12, 0.1]))
    body_v, body_f = box(np.array([-0.1, 0.3, -0.05]), np.array([0.1, 0.95, 0.05]))  # the largest shell, apart
    verts, faces = np.concatenate([body_v, verts]), np.concatenate([body_f, faces + len(body_v)])
    labels = np.full(len(verts), CHAIN_ROLES.index("other"))
    j, w = skin_vertices(verts, labels, np.full(len(verts), 0.02), joints, parents, roles)
    shoe = np.arange(len(verts)) >= len(body_v)
    left = (j >= 1) & (j <= 4) & (w > 0)
    assert left[shoe].any(axis=1).sum() > 10  # the inner side follows the left foot on its own
    prepared = SimpleNamespace(input_vertices=verts, input_faces=faces, frame=SimpleNamespace(to_working=lambda p: p))
    skin = bind_loose_input(prepared, SkinWeights(joints=j, weights=w, labels=labels), joints, parents, roles)
    left = (skin.joints >= 1) & (skin.joints <= 4) & (skin.weights > 0)
    assert not left[shoe].any()
    assert np.allclose(skin.weights.sum(axis=1), 1.0, atol=1e-6)


def test_a_piece_mostly_on_one_bone_but_over_the_joint_stays_smooth():
    """A knee piece two thirds on the thigh and a third below the knee carries about 0.7 of its
    weight on the thigh, past rigid_share, yet spans the joint: it keeps smooth weights rather
    than following the thigh alone (a fitted knee a little off puts a 50/50 piece there)."""
    verts, faces = pieces([(0.38, 0.88), (0.14, 0.3)])  # and a shin piece: a mesh in pieces
    skin = default_skin(verts, faces)
    shares = shell_joint_shares(shells(verts, faces), skin.joints, skin.weights, len(PARENTS))
    knee_piece = shells(verts, faces) == 0
    w_thigh = np.where(skin.joints == 0, skin.weights, 0.0).sum(axis=1)[knee_piece]
    assert shares[0, 0] >= 0.65  # the piece's mean share alone would make it rigid
    assert w_thigh.min() < 0.3 and w_thigh.max() > 0.9  # smooth: the bottom follows the shin, the top the thigh


def pieces_skin(verts: np.ndarray, faces: np.ndarray, joints: np.ndarray, parents: np.ndarray, roles: np.ndarray) -> SkinWeights:
    """`default_skin` on another skeleton, with its joints' roles given (as ATTACH gives them)."""
    labels = np.full(len(verts), CHAIN_ROLES.index("other"))
    j, w = skin_vertices(verts, labels, np.full(len(verts), 0.05), joints, parents, roles)
    j, w = smooth_weights(j, w, faces, len(parents))
    prepared = SimpleNamespace(input_vertices=verts, input_faces=faces, frame=SimpleNamespace(to_working=lambda p: p))
    return bind_loose_input(prepared, SkinWeights(joints=j, weights=w, labels=labels), joints, parents, roles)


LEG_ROLES = np.array([CHAIN_ROLES.index("left_leg")] * len(PARENTS))


def test_on_a_body_of_separate_pieces_a_piece_over_the_knee_moves_rigidly():
    """Separate plates with gaps between them (a robot): the knee piece, two thirds on the thigh,
    spans the knee yet follows its main joint alone (its artist's way; a bent plate would fold
    like rubber). The smooth weights before had its bottom on the shin."""
    verts, faces = pieces([(0.38, 0.88), (0.14, 0.3), (0.32, 0.36), (0.02, 0.12), (0.9, 0.95)])  # none holds 0.2
    skin = pieces_skin(verts, faces, JOINTS, PARENTS, LEG_ROLES)
    knee_piece = shells(verts, faces) == 0
    assert np.all(skin.joints[knee_piece, 0] == 0) and np.all(skin.weights[knee_piece, 0] == 1.0)


def test_on_a_body_of_separate_pieces_a_hip_plate_goes_with_the_trunk():
    """A plate over the top of the thigh, 0.4 of it above the hip joint, most of its weight on
    the thigh: on a body of separate pieces it moves with the pelvis, the trunk joint it spans
    (a robot's hip plates go with its body), not with the thigh."""
    joints = np.array([[0.0, 0.95, 0.0], [0.0, 0.85, 0.0], [0.0, 0.5, 0.0], [0.0, 0.1, 0.0], [0.0, 0.02, 0.08]])
    parents = np.array([-1, 0, 1, 2, 3])
    roles = np.array([CHAIN_ROLES.index("spine")] + [CHAIN_ROLES.index("left_leg")] * 4)
    verts, faces = pieces([(0.7, 0.95), (0.14, 0.45), (0.5, 0.66), (0.02, 0.1), (0.97, 1.0)])  # none holds 0.2
    plate = shells(verts, faces) == 0
    labels = np.full(len(verts), CHAIN_ROLES.index("other"))
    j, w = skin_vertices(verts, labels, np.full(len(verts), 0.05), joints, parents, roles)
    assert shell_joint_shares(shells(verts, faces), j, w, len(parents))[0].argmax() == 1  # mostly the thigh's
    skin = pieces_skin(verts, faces, joints, parents, roles)
    assert np.all(skin.joints[plate, 0] == 0) and np.all(skin.weights[plate, 0] == 1.0)


def test_pieces_that_touch_keep_their_smooth_weights_over_a_joint():
    """A mannequin's pieces meet at seams: the knee piece touches the shin piece, so the body is
    not one of separate pieces and the piece over the knee keeps its blend."""
    verts, faces = pieces([(0.3, 0.7), (0.1, 0.299)])  # 0.001 apart: touching, two shells
    assert shells(verts, faces).max() == 1
    skin = pieces_skin(verts, faces, JOINTS, PARENTS, LEG_ROLES)
    knee_piece = shells(verts, faces) == 0
    w_thigh = np.where(skin.joints == 0, skin.weights, 0.0).sum(axis=1)[knee_piece]
    assert w_thigh.min() < 0.3 and w_thigh.max() > 0.7


def test_clothes_a_little_apart_from_the_body_keep_their_blend():
    """A body and a sleeve over its knee 0.01 apart (more than `touch`): no shell touches another,
    yet the body is one dominant shell, not a body of separate pieces, so the sleeve spanning the
    knee keeps its blend (made rigid it would follow the thigh alone)."""
    body_v, body_f = box(np.array([-0.03, 0.05, -0.03]), np.array([0.03, 0.9, 0.03]), n=12)
    sleeve_v, sleeve_f = box(np.array([-0.04, 0.3, -0.04]), np.array([0.04, 0.7, 0.04]))
    verts, faces = np.concatenate([body_v, sleeve_v]), np.concatenate([body_f, sleeve_f + len(body_v)])
    assert shells(verts, faces).max() == 1
    skin = pieces_skin(verts, faces, JOINTS, PARENTS, LEG_ROLES)
    w_thigh = np.where(skin.joints == 0, skin.weights, 0.0).sum(axis=1)[len(body_v):]
    assert w_thigh.min() < 0.3 and w_thigh.max() > 0.7


def test_a_hip_plate_goes_with_a_hip_joint_that_sits_on_the_pelvis():
    """A motion capture leg starts with a hip joint on the pelvis itself (CMU's LHipJoint: a leg
    joint whose bone runs inside the pelvis to the thigh's top): a plate over the top of the
    thigh moves with that joint, part of the trunk (`on_trunk`), not with the thigh (robot_expressive
    on a fitted skeleton: (b) L1 0.148 -> 0.134)."""
    joints = np.array([[0.0, 0.95, 0.0], [0.0, 0.95, 0.0], [0.0, 0.85, 0.0], [0.0, 0.5, 0.0], [0.0, 0.1, 0.0],
                       [0.0, 0.02, 0.08]])
    parents = np.array([-1, 0, 1, 2, 3, 4])
    roles = np.array([CHAIN_ROLES.index("spine")] + [CHAIN_ROLES.index("left_leg")] * 5)
    verts, faces = pieces([(0.7, 0.95), (0.14, 0.45), (0.5, 0.66), (0.02, 0.1), (0.97, 1.0)])  # none holds 0.2
    plate = shells(verts, faces) == 0
    skin = pieces_skin(verts, faces, joints, parents, roles)
    assert np.all(skin.joints[plate, 0] == 1) and np.all(skin.weights[plate, 0] == 1.0)


def test_a_limb_joint_away_from_its_spine_parent_is_not_trunk():
    """An upper arm hanging straight from the chest (no clavicle: gdquest_gdbot's artist rig) is
    the limb, not the trunk: only a limb joint within long_bone of its spine parent counts."""
    roles = np.array([CHAIN_ROLES.index(r) for r in ("spine", "spine", "left_arm", "left_arm", "left_leg")])
    parents = np.array([-1, 0, 1, 2, 0])
    positions = np.array([[0.0, 0.5, 0.0], [0.0, 0.8, 0.0], [0.15, 0.8, 0.0], [0.3, 0.8, 0.0], [0.0, 0.5, 0.0]])
    assert on_trunk(roles, parents, positions).tolist() == [True, True, False, False, True]


def test_a_piece_that_only_grazes_another_still_moves_rigidly():
    """On a body of separate pieces, a knee plate whose corner brushes a small neighbouring piece
    (one corner point within `touch`, as robot_expressive's knee plate brushes its shin) is still a
    free plate: it spans the knee yet follows its main joint alone, like a plate that touches nothing."""
    verts, faces = pieces([(0.38, 0.88), (0.14, 0.3), (0.32, 0.36), (0.02, 0.12), (0.9, 0.95)])  # none holds 0.2
    nub_v, nub_f = box(np.array([0.0405, 0.4805, 0.0405]), np.array([0.06, 0.5, 0.06]))  # its corner at the plate's
    verts, faces = np.concatenate([verts, nub_v]), np.concatenate([faces, nub_f + len(verts)])
    shell = shells(verts, faces)
    assert shell.max() == 5 and len(touching_pairs(verts, shell)) > 0  # the plate touches the nub
    skin = pieces_skin(verts, faces, JOINTS, PARENTS, LEG_ROLES)
    plate = (shell == 0) & (np.linalg.norm(verts - [0.04, 0.48, 0.04], axis=1) > 0.01)  # but the brushed corner
    assert np.all(skin.joints[plate, 0] == 0) and np.all(skin.weights[plate, 0] == 1.0)  # its bottom too


def test_a_piece_along_a_seam_is_not_free():
    """A piece touching another along a whole edge (over graze_share of its vertices: a seam, not
    a brush) is not free on a body of pieces."""
    shell = np.repeat(np.arange(6), 10)
    pairs = np.stack([np.arange(0, 3), np.arange(10, 13)], axis=1)  # 3 of 10 vertices of shells 0 and 1 touch
    assert free_pieces(shell, pairs).tolist() == [False, False, True, True, True, True]
    assert free_pieces(shell, pairs[:1]).tolist() == [True] * 6  # one of ten: grazing


def test_a_foot_split_between_an_ik_control_and_its_ankle_follows_the_ankle():
    """gdquest_gdbot's artist rig ends each leg in an IK control with the ankle on it (the same
    point, the ankle a leaf): the Gaussians split a foot piece 50/50 between the two, so neither
    reached rigid_share and the foot kept half its weight on the control (the trunk, by the
    metric). The two are one pivot: the foot follows the ankle alone (gdbot (a) L1 0.160 -> 0.102)."""
    positions = np.array([[0.0, 0.0, 0.0], [0.0, 0.5, 0.0], [0.08, 0.07, 0.0], [0.08, 0.07, 0.0]])
    parents = np.array([-1, 0, 0, 2])  # root; hips; the IK control; the ankle on it
    verts, _ = box(np.array([0.05, 0.0, -0.02]), np.array([0.11, 0.06, 0.1]))
    body, _ = box(np.array([-0.05, 0.3, -0.05]), np.array([0.05, 0.7, 0.05]))
    points = np.concatenate([body, verts])
    shell = np.repeat([0, 1], [len(body), len(verts)])
    joints = np.zeros((len(points), 2), dtype=np.uint16)
    weights = np.zeros((len(points), 2), dtype=np.float32)
    joints[:, 0], weights[:, 0] = 1, 1.0
    foot = shell == 1
    joints[foot], weights[foot] = [2, 3], [0.5, 0.5]
    j, w = rigid_shells(shell, joints, weights, 4, points, positions, parents)
    assert np.all(j[foot, 0] == 3) and np.all(w[foot, 0] == 1.0) and np.all(w[foot, 1] == 0.0)
    assert pooled_shares(np.array([[0.5, 0.0, 0.5, 0.0]]), positions, parents).tolist() == [[0.5, 0.0, 0.0, 0.5]]


def test_a_joint_reached_by_a_short_link_passes_nothing():
    """CMU's hand: LeftHand with LeftFingerBase and LThumb on it, LFingers on the finger base, all
    one point. The hand has two children and the finger base is reached by a zero-length link:
    no share moves, so a hand piece keeps the hand's pivot (mannequiny_vpose's hand, pooled into
    the fingers, opened its (b) shell gap 0.0023 -> 0.0026)."""
    positions = np.array([[0.0, 0.0, 0.0], [0.3, 0.0, 0.0], [0.3, 0.0, 0.0], [0.3, 0.0, 0.0], [0.31, 0.0, 0.0],
                          [0.3, 0.0, 0.0]])
    parents = np.array([-1, 0, 1, 2, 3, 1])  # forearm, hand, finger base, fingers, their end, thumb
    shares = np.array([[0.0, 0.4, 0.2, 0.2, 0.0, 0.2]])
    assert np.array_equal(pooled_shares(shares, positions, parents), shares)


def test_on_a_body_of_separate_pieces_a_piece_short_of_rigid_share_still_moves_rigidly():
    """A thigh plate within its bone's span whose smooth weights put only 0.55 on the thigh (the
    rest on the shin: robot_expressive's hip balls on its artist's skeleton carry 0.58) is neither
    rigid nor spanning: it was left smooth and bent like rubber. On a body of separate pieces it
    follows its main joint alone."""
    verts, faces = pieces([(0.55, 0.8), (0.14, 0.3), (0.32, 0.36), (0.02, 0.12), (0.9, 0.95)])  # none holds 0.2
    shell = shells(verts, faces)
    joints = np.zeros((len(verts), 2), dtype=np.uint16)
    weights = np.zeros((len(verts), 2), dtype=np.float32)
    joints[:, 0], weights[:, 0] = 1, 1.0
    plate = shell == 0
    joints[plate], weights[plate] = [0, 1], [0.55, 0.45]
    pairs = touching_pairs(verts, shell)
    j, w = rigid_shells(shell, joints, weights, len(PARENTS), verts, JOINTS, PARENTS, pairs, LEG_ROLES)
    assert np.all(j[plate, 0] == 0) and np.all(w[plate, 0] == 1.0) and np.all(w[plate, 1] == 0.0)
