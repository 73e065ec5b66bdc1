"""Studs (`bound.bind_studs`): a small loose shell sitting on or just off a larger one (a
robot's rivet half sunk in its head) takes the weights of the surface under it, not those of
the bone it happens to be nearer (the clavicle by the neck), so it never floats off in a pose."""
from types import SimpleNamespace

import numpy as np

from lazyrig.skin.bound import bind_loose_input, bind_studs
from lazyrig.skin.loose import shells
from lazyrig.skin.rigid import touching_pairs
from lazyrig.skin.thresholds import SKIN_THRESHOLDS
from lazyrig.skin.weights import SkinWeights
from test_skin_rigid import box


def scene(offset: float, size: float, at: float = 0.15):
    """A head box (joint 1) and a cube of side `size` centred over (at, at) whose lower face lies
    `offset` above the head's top, weighted wholly to joint 0 (its Gaussians' nearest bone)."""
    hv, hf = box(np.array([0.0, 0.0, 0.0]), np.array([0.3, 0.3, 0.3]))
    lo = np.array([at - size / 2, 0.3 + offset, at - size / 2])  # the head's grid vertices lie every 0.06
    sv, sf = box(lo, lo + size, n=2)
    verts = np.concatenate([hv, sv])
    faces = np.concatenate([hf, sf + len(hv)])
    joints = np.zeros((len(verts), 4), dtype=np.int64)
    weights = np.zeros((len(verts), 4))
    joints[: len(hv), 0], weights[:, 0] = 1, 1.0
    return verts, faces, joints, weights, slice(len(hv), None)


def main_joints(offset: float, size: float, at: float = 0.15) -> np.ndarray:
    verts, faces, joints, weights, stud = scene(offset, size, at)
    shell = shells(verts, faces)
    j, w = bind_studs(verts, shell, faces, joints, weights, 2, touching_pairs(verts, shell))
    assert np.allclose(w.sum(axis=1), 1.0)
    return j[stud, 0]


def test_a_rivet_on_the_head_follows_the_head():
    assert (main_joints(-0.005, 0.02) == 1).all()  # half sunk in it
    assert (main_joints(0.004, 0.01) == 1).all()  # just off it


def test_a_shell_farther_off_or_wider_keeps_its_weights():
    far = SKIN_THRESHOLDS.bind_far
    assert (main_joints(far + 0.005, 0.01) == 0).all()  # floats off the surface: not on it
    assert (main_joints(0.0, 2 * SKIN_THRESHOLDS.stud_size) == 0).all()  # a plate, not a stud


def test_a_small_piece_touching_the_head_is_left_to_the_weld():
    assert (main_joints(-0.005, 0.02) == 1).all()
    assert (main_joints(0.0, 0.02, at=0.13) == 0).all()  # its corner on a head vertex: `weld_touching` shares their weights


def test_the_default_binding_puts_a_rivet_that_went_rigid_on_the_head_back_on_it():
    """Through `bind_loose_input`: the rivet, wholly on joint 0 (its nearest bone), goes rigid on
    it (`rigid_shells`) and then takes the head's weights from the surface it sits on."""
    verts, faces, joints, weights, stud = scene(-0.005, 0.02)
    prepared = SimpleNamespace(input_vertices=verts, input_faces=faces, frame=SimpleNamespace(to_working=lambda v: v))
    skin = SkinWeights(joints=joints, weights=weights, labels=np.zeros(len(verts), dtype=np.int64), method="gaussian")
    out = bind_loose_input(prepared, skin, np.array([[0.15, -0.2, 0.15], [0.15, 0.05, 0.15]]), np.array([-1, 0]))
    assert (out.joints[stud, 0] == 1).all() and np.allclose(out.weights[stud, 0], 1.0)
