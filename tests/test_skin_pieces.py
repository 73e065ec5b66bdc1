"""Pieces of a mannequin (`lazyrig.skin.rigid`): a palm piece lies on the hand with its fingers
(`extremity_shares`: the Gaussians spread it over the hand, its finger bases and the forearm,
so no one joint carried rigid_share, though nothing beyond the hand's own chains carries most
of it), and a chest piece never follows the upper arm (`trunk_shells`)."""
import numpy as np

from lazyrig.model.prepared import CHAIN_ROLES
from lazyrig.skin.loose import shells
from lazyrig.skin.rigid import chain_ends, extremity_shares, past_chains, rigid_shells, trunk_shells
from test_skin_rigid import box

# an arm along x: shoulder, elbow, wrist (the hand), two fingers of two joints each
POSITIONS = np.array([[0.0, 1.4, 0.0], [0.15, 1.4, 0.0], [0.3, 1.4, 0.0], [0.38, 1.4, 0.02], [0.42, 1.4, 0.02],
                      [0.38, 1.4, -0.02], [0.42, 1.4, -0.02]])
PARENTS = np.array([-1, 0, 1, 2, 3, 2, 5])
ROLES = np.array([CHAIN_ROLES.index("spine")] + [CHAIN_ROLES.index("left_arm")] * 6)


def test_chain_ends_are_the_last_branching_of_a_limb():
    """The hand (two finger chains below it) is a chain end; the elbow above it (its chain
    branches at the hand) and a finger (one child) are not; a knee over an unbranched ankle and
    toe is not either (a boot over the ankle is the shin's and the foot's, not the shin's), nor a
    chest whose arms and neck branch no more (a skeleton without fingers)."""
    assert chain_ends(PARENTS, ROLES).tolist() == [False, False, True, False, False, False, False]
    assert not chain_ends(np.array([-1, 0, 1, 2]), np.full(4, CHAIN_ROLES.index("left_leg"))).any()
    chest = np.array([-1, 0, 1, 2, 1, 4])  # hips, chest, an arm of two joints, the neck and head
    roles = np.array([CHAIN_ROLES.index(r) for r in ("spine", "spine", "left_arm", "left_arm", "head", "head")])
    assert not chain_ends(chest, roles).any()


def test_extremity_shares_add_the_fingers_to_the_hand_only():
    shares = np.array([[0.1, 0.15, 0.5, 0.1, 0.05, 0.1, 0.0]])
    out = extremity_shares(shares, PARENTS, ROLES)
    assert np.isclose(out[0, 2], 0.75) and np.array_equal(np.delete(out, 2, axis=1), np.delete(shares, 2, axis=1))


def _arm_pieces():
    """A forearm piece (x 0.16-0.29) and a palm piece (x 0.3-0.37), apart."""
    fore, f1 = box(np.array([0.16, 1.37, -0.03]), np.array([0.29, 1.43, 0.03]))
    palm, f2 = box(np.array([0.3, 1.37, -0.03]), np.array([0.37, 1.43, 0.03]))
    verts = np.concatenate([fore, palm])
    faces = np.concatenate([f1, f2 + len(fore)])
    return verts, faces, shells(verts, faces)


def _palm_on(palm_joints: list, palm_weights: list):
    """`_arm_pieces` with the forearm wholly on joint 1 and every palm vertex on `palm_joints`
    with `palm_weights`: (verts, shell, palm mask, joints, weights)."""
    verts, _, shell = _arm_pieces()
    palm = verts[:, 0] >= 0.3
    joints = np.zeros((len(verts), 4), dtype=np.uint16)
    weights = np.zeros((len(verts), 4), dtype=np.float32)
    joints[:, 0], weights[:, 0] = 1, 1.0
    joints[palm], weights[palm] = palm_joints, palm_weights
    return verts, shell, palm, joints, weights


def test_a_palm_spread_over_the_hand_and_its_fingers_follows_the_hand():
    """Hand 0.6, finger bases 0.25, forearm 0.15 (mannequiny's palm: 0.61, 0.2, 0.15): short of
    rigid_share on the hand alone, 0.85 with its fingers: the palm follows the hand alone."""
    verts, shell, palm, joints, weights = _palm_on([2, 3, 5, 1], [0.6, 0.125, 0.125, 0.15])
    j, w = rigid_shells(shell, joints, weights, len(PARENTS), verts, POSITIONS, PARENTS, joint_roles=ROLES)
    assert np.all(j[palm, 0] == 2) and np.all(w[palm, 0] == 1.0) and np.all(w[palm, 1:] == 0.0)


def test_a_finger_lies_past_its_chain_a_palm_does_not():
    """`past_chains`: a finger piece (x 0.385-0.44, past its base at 0.38) lies nearer the
    finger's bones than the hand's, a palm piece (x 0.3-0.37) nearer the hand's: the chains'
    weight counts for the hand on the palm only, so a finger stays blended and bends with its
    joints (quaternius' fingers on a Mixamo skeleton, where the hand's own bone to the thumb
    keeps some of them from spanning a joint)."""
    finger, faces = box(np.array([0.385, 1.39, 0.01]), np.array([0.44, 1.41, 0.03]))
    verts, palm_faces, _ = _arm_pieces()
    verts = np.concatenate([verts, finger])
    shell = shells(verts, np.concatenate([palm_faces, faces + len(verts) - len(finger)]))
    main = np.full(int(shell.max()) + 1, 2)
    past = past_chains(shell, verts, main, POSITIONS, PARENTS, np.ones(len(main), dtype=bool))
    assert past[shell[-1]] and not past[shell[np.flatnonzero(verts[:, 0] >= 0.3)[0]]]


def test_a_palm_mostly_on_the_forearm_keeps_its_blend():
    """The same palm with the forearm carrying 0.45: the hand and its fingers hold 0.55, short
    of rigid_share: its weights are unchanged."""
    verts, shell, palm, joints, weights = _palm_on([1, 2, 3, 5], [0.45, 0.35, 0.1, 0.1])
    j, w = rigid_shells(shell, joints, weights, len(PARENTS), verts, POSITIONS, PARENTS, joint_roles=ROLES)
    assert np.array_equal(j[palm], joints[palm]) and np.array_equal(w[palm], weights[palm])


# a trunk (hips, chest), a clavicle on the chest and the upper arm and forearm below it
TRUNK_JOINTS = np.array([[0.0, 1.0, 0.0], [0.0, 1.3, 0.0], [0.05, 1.4, 0.0], [0.15, 1.4, 0.0], [0.4, 1.4, 0.0]])
TRUNK_PARENTS = np.array([-1, 0, 1, 2, 3])
TRUNK_ROLES = np.array([CHAIN_ROLES.index(r) for r in ("spine", "spine", "left_arm", "left_arm", "left_arm")])


def _chest_piece(on_arm: float):
    """The body (shell 0) and a chest piece whose weights put `on_arm` on the upper arm, the rest
    on the chest and the clavicle."""
    body, _ = box(np.array([-0.1, 0.8, -0.05]), np.array([0.1, 1.2, 0.05]))
    chest, _ = box(np.array([-0.1, 1.25, 0.06]), np.array([0.1, 1.4, 0.08]))
    verts = np.concatenate([body, chest])
    shell = np.repeat([0, 1], [len(body), len(chest)])
    joints = np.zeros((len(verts), 4), dtype=np.uint16)
    weights = np.zeros((len(verts), 4), dtype=np.float32)
    joints[:, 0], weights[:, 0] = 0, 1.0
    piece = shell == 1
    joints[piece], weights[piece] = [1, 2, 3, 0], [0.8 - on_arm, 0.2, on_arm, 0.0]
    return shell, joints, weights, piece


def test_a_chest_piece_never_follows_the_upper_arm():
    """A chest piece with 0.06 of its weight on the upper arm (mannequiny's, by the shoulder)
    drops it: the chest and the clavicle (the arm's first joint) keep the rest, summing to 1."""
    shell, joints, weights, piece = _chest_piece(0.06)
    j, w = trunk_shells(shell, joints, weights, TRUNK_PARENTS, TRUNK_ROLES)
    assert not ((j[piece] == 3) & (w[piece] > 0)).any()
    assert np.allclose(w[piece, :2], [0.74 / 0.94, 0.2 / 0.94], atol=1e-6) and np.allclose(w.sum(axis=1), 1.0)
    assert np.array_equal(j[~piece], joints[~piece]) and np.array_equal(w[~piece], weights[~piece])


def test_a_piece_half_on_the_arm_keeps_it():
    """A shoulder piece with 0.3 on the upper arm (0.7 on the trunk, short of trunk_piece_share)
    keeps its weights; so does the body itself, whatever its shares."""
    shell, joints, weights, piece = _chest_piece(0.3)
    j, w = trunk_shells(shell, joints, weights, TRUNK_PARENTS, TRUNK_ROLES)
    assert np.array_equal(j, joints) and np.array_equal(w, weights)
    body = np.zeros(len(shell), dtype=np.int64)
    j, w = trunk_shells(body, joints, weights, TRUNK_PARENTS, TRUNK_ROLES)
    assert np.array_equal(j, joints) and np.array_equal(w, weights)
