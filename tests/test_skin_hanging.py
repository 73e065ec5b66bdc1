"""Pieces hanging from the head, with the default ATTACH: a loose shell whose weight lies mostly
on the head's joints (hair, ribbons, a hat) follows no arm or leg it merely hangs beside
(`lazyrig.skin.hips.head_pieces`): gdquest_sophia's hair ribbons hang beside her hands at
rest, and their tips took the forearms' weights and stretched into spikes when the arms moved."""
import json

import numpy as np

from lazyrig.fit.match import fit_skeleton
from lazyrig.formats.motion_io import read_motion
from lazyrig.mesh.prepare import prepare_cached
from lazyrig.model.prepared import ROLE_INDEX
from lazyrig.skin.attach import SKIN_VERSION, skeleton_key, skin_prepared
from lazyrig.skin.hips import head_pieces
from lazyrig.skin.loose import input_shells
from lazyrig.skin.thresholds import SKIN_THRESHOLDS

from conftest import shared_path

LIMBS = [ROLE_INDEX[r] for r in ("left_arm", "right_arm", "left_leg", "right_leg")]
HEAD, OTHER = ROLE_INDEX["head"], ROLE_INDEX["other"]


def test_head_pieces_are_the_loose_shells_weighted_mostly_to_the_head():
    """The unlabelled vertices of a loose shell with head_piece_share of its weight on the head;
    not the largest shell (the body), not a shell mostly on a limb, not labelled vertices."""
    roles = np.array([ROLE_INDEX["spine"], HEAD, ROLE_INDEX["left_arm"]])
    shell = np.array([0, 0, 1, 1, 1, 2, 2, 3, 3])
    joints = np.array([[1, 0], [1, 0], [1, 2], [1, 0], [2, 0], [2, 0], [1, 2], [1, 0], [1, 0]], dtype=np.uint16)
    weights = np.array([[1, 0], [1, 0], [0.5, 0.5], [1, 0], [1, 0], [1, 0], [0.4, 0.6], [1, 0], [1, 0]], dtype=np.float32)
    labels = np.array([OTHER] * 8 + [ROLE_INDEX["left_arm"]])
    got = head_pieces(shell, labels, joints, weights, roles)
    assert got.tolist() == [False, False, True, True, True, False, False, True, False]
    assert not head_pieces(np.zeros(3, dtype=np.int64), labels[:3], joints[:3], weights[:3], roles).any()


def test_sophias_hair_ribbons_follow_no_hand():
    """On lazyrig's fit for the CMU walk, no loose shell of gdquest_sophia weighted mostly to the
    head carries more than 0.001 of arm or leg weight (on the session-7 tree each ribbon put 0.36
    of its weight on a forearm and hand, the face shell 0.1), and such shells are there (the ribbons, the hair, the face)."""
    mesh = shared_path("meshes", "gdquest_sophia", "mesh.obj")
    motion = read_motion(shared_path("motions", "cmu_cgspeed_01_01.bvh"))
    prepared = prepare_cached(mesh)
    fit = fit_skeleton(prepared, motion.motion.skeleton, motion.motion, motion.path)
    skin = skin_prepared(prepared, fit.positions, fit.parents, fit.roles)
    shell = input_shells(prepared)
    role = np.asarray(fit.roles)[skin.joints.astype(np.int64)]
    n = int(shell.max()) + 1
    head = np.bincount(shell, (skin.weights * (role == HEAD)).sum(axis=1), minlength=n) / np.bincount(shell, minlength=n)
    limb = np.bincount(shell, (skin.weights * np.isin(role, LIMBS)).sum(axis=1), minlength=n) / np.bincount(shell, minlength=n)
    hanging = np.flatnonzero(head >= SKIN_THRESHOLDS.head_piece_share)
    hanging = hanging[hanging > 0]
    assert len(hanging) >= 4
    # the face shell keeps 0.0004 where its contour-labelled vertices meet a weld; was 0.1
    assert limb[hanging].max() < 0.001, {int(s): round(float(limb[s]), 4) for s in hanging if limb[s] > 0}


def test_weights_cached_before_the_rule_are_not_served():
    """The skin cache's key (`skeleton_key`, on disk and in memory) names the weights' version, so
    a cache filled by the tree before this rule does not hand back ribbons on the forearms."""
    key = skeleton_key(np.zeros((2, 3)), np.array([-1, 0]), np.array([0, 1]), "gaussian")
    assert SKIN_VERSION in key and SKIN_VERSION != "skin-1"
