"""COMPUTE_TRANS keeps the body's own anatomy: upper arms, forearms, thighs and shins point where
the motion's point, while the trunk, clavicles, hands, fingers, feet and toes keep the mesh's rest
angles and turn as the motion's turn from its rest, so a motion skeleton whose clavicles slope up
does not shrug the mesh."""
from __future__ import annotations

import numpy as np
import pytest

from lazyrig.animate.floor import skinned_world
from lazyrig.animate.retarget import alignment_rotations, retarget
from lazyrig.formats.bvh import write_bvh
from lazyrig.formats.motion_io import read_motion
from lazyrig.model.skeleton import Motion, Skeleton, subtree_mask
from lazyrig.pipeline.assemble import aligned_joints
from lazyrig.pipeline.rig import rig_mesh
from lazyrig.rotations import axis_angle_to_matrix, axis_rotation
from lazyrig.sample import write_sample
from lazyrig.sample.walk import walk_motion
from test_fbx import skinned_vertices

HEIGHT = 1.75
CLAVICLE_RAISE = np.radians(30.0)  # how far the altered walk's clavicles slope up more at rest
FLOOR_MAX = 0.002  # of height: the clip floor of the whole surface against the estimate's sampled points and frames
SHRUG_MAX = 0.002  # of height: the arm root's rise over the neck base that the clavicles' rest slope may add
ARMS, LEGS = ("LeftArm", "RightArm"), ("LeftUpLeg", "RightUpLeg")


def _walk_skeleton() -> Skeleton:
    return walk_motion(HEIGHT).skeleton


def _limb_mask(skel: Skeleton) -> np.ndarray:
    names = list(skel.names)
    pairs = (("l_shoulder", "LeftArm"), ("r_shoulder", "RightArm"), ("l_hip", "LeftUpLeg"), ("r_hip", "RightUpLeg"),
             ("l_wrist", "LeftHand"), ("r_wrist", "RightHand"), ("l_ankle", "LeftFoot"), ("r_ankle", "RightFoot"))
    keys = {k: names.index(n) for k, n in pairs}
    return aligned_joints(skel.parents, keys)


def _mesh_positions(skel: Skeleton) -> np.ndarray:
    """The walk's rest pose with the clavicles sloping down 20 degrees and the arms in an A-pose."""
    pos = skel.rest_positions.copy()
    names = list(skel.names)
    for side, s in (("Left", 1.0), ("Right", -1.0)):
        clav, arm = names.index(f"{side}Shoulder"), names.index(f"{side}Arm")
        length = np.linalg.norm(pos[arm] - pos[clav])
        new_arm = pos[clav] + length * np.array([s * np.cos(np.radians(20)), -np.sin(np.radians(20)), 0.0])
        below = np.flatnonzero(subtree_mask(skel.parents, [arm]))
        shift = new_arm - pos[arm]
        pos[below] += shift
        down = axis_rotation("Z", np.array([-s * np.pi / 4]))[0]  # arm 45 degrees down
        pos[below] = new_arm + (pos[below] - new_arm) @ down.T
    return pos


def _random_motion(skel: Skeleton, rng, frames: int = 6) -> Motion:
    n = skel.n_joints
    rot = axis_angle_to_matrix(rng.normal(size=(frames, n, 3)), rng.uniform(-1.0, 1.0, size=(frames, n)))
    rot[0] = np.eye(3)  # frame 0 is the rest pose
    return Motion(skel, 1 / 30, np.tile(skel.offsets[0], (frames, 1)), rot)


def test_aligned_joints_are_the_upper_arms_forearms_thighs_and_shins():
    skel = _walk_skeleton()
    mask = _limb_mask(skel)
    names = np.array(skel.names)
    assert set(names[mask]) == {"LeftArm", "LeftForeArm", "RightArm", "RightForeArm", "LeftUpLeg", "LeftLeg",
                                "RightUpLeg", "RightLeg"}
    assert aligned_joints(skel.parents, {"l_shoulder": 7}) is None  # a limb unknown: every bone turned


def test_limbs_follow_the_motion_and_the_rest_keeps_its_rest_angles():
    skel = _walk_skeleton()
    pos = _mesh_positions(skel)
    mask = _limb_mask(skel)
    motion = _random_motion(skel, np.random.default_rng(3))
    rot, trans = retarget(pos, skel.parents, motion, np.eye(3), 1.0, np.array([0.0, 1.0, 0.0]), aligned=mask)
    world_r, world_p = skinned_world(rot, trans, skel.parents)
    motion_r, motion_p = motion.world_transforms()
    q = alignment_rotations(pos, skel.parents, skel.offsets, mask)
    parents = skel.parents
    trunk = ~subtree_mask(parents, np.flatnonzero(mask))
    np.testing.assert_array_equal(q[trunk], np.tile(np.eye(3), (trunk.sum(), 1, 1)))  # the trunk is not turned
    for j in np.flatnonzero(~mask & ~trunk):  # hands, feet and below: their limb's alignment
        np.testing.assert_array_equal(q[j], q[parents[j]])
    for c in range(1, skel.n_joints):
        j = int(parents[c])
        ours = world_p[:, c] - world_p[:, j]
        if mask[j]:  # an upper arm, forearm, thigh or shin points where the motion's bone points
            theirs = motion_p[:, c] - motion_p[:, j]
            cos = np.einsum("fk,fk->f", ours, theirs) / np.linalg.norm(ours, axis=1) / np.linalg.norm(theirs, axis=1)
            np.testing.assert_allclose(cos, 1.0, atol=1e-9)
        else:  # any other bone: its rest direction, turned as the motion's joint turns from its rest
            want = np.einsum("fab,b->fa", motion_r[:, j] @ q[j], pos[c] - pos[j])
            np.testing.assert_allclose(ours, want, atol=1e-9)
    rest = world_p[0] - world_p[0, :1]
    np.testing.assert_allclose(rest[trunk], (pos - pos[:1])[trunk], atol=1e-9)  # the motion's rest: the body's


def _raised_clavicles(motion: Motion) -> Motion:
    """The walk on a skeleton whose clavicles slope CLAVICLE_RAISE more upward at rest."""
    skel = motion.skeleton
    offsets = skel.offsets.copy()
    for side, s in (("Left", 1.0), ("Right", -1.0)):
        arm = list(skel.names).index(f"{side}Arm")
        up = axis_rotation("Z", np.array([s * CLAVICLE_RAISE]))[0]
        offsets[arm] = up @ offsets[arm]
    raised = Skeleton(skel.names, skel.parents, offsets, skel.end_effector)
    return Motion(raised, motion.frame_time, motion.root_translation, motion.rotations, motion.translations)


def _shrug(run, names) -> np.ndarray:
    """Per frame and arm: how far the arm root rises over the neck base beyond its bind height."""
    r = run.rigged
    _, wp = skinned_world(r.anim_rotations, r.anim_translations, r.joint_parents)
    up = np.asarray(r.up_axis, dtype=np.float64)
    base = names.index("Spine2")
    out = []
    for arm in ARMS:
        a = names.index(arm)
        bind = (r.joint_positions[a] - r.joint_positions[base]) @ up
        out.append((wp[:, a] - wp[:, base]) @ up - bind)
    return np.array(out) / run.prepared.height


def test_a_motion_whose_clavicles_slope_up_does_not_shrug_the_mesh(tmp_path):
    """The same walk on two skeletons that differ only in their clavicles' rest slope poses the
    mesh's shoulders the same (turning every bone onto the motion's would lift them)."""
    paths = write_sample(tmp_path / "sample", pose="A")
    raised_path = tmp_path / "raised.bvh"
    write_bvh(raised_path, _raised_clavicles(read_motion(paths["motion"]).motion))
    shrugs = []
    for motion_path in (paths["motion"], raised_path):
        run = rig_mesh(str(paths["mesh"]), str(motion_path), outputs=[], cache_dir=str(tmp_path / "cache"))
        shrugs.append(_shrug(run, list(run.rigged.joint_names)))
    gap = np.abs(shrugs[1] - shrugs[0]).max()
    print(f"shrug of the walk up to {np.abs(shrugs[0]).max():.4f} of height; the raised clavicles add {gap:.4f}")
    assert gap <= SHRUG_MAX


def _lowered_hips(motion: Motion, drop: float) -> Motion:
    """The walk on a skeleton whose hip joints sit `drop` (of the skeleton's height) lower under
    its Hips, with legs as long: a pelvis the body does not have."""
    skel = motion.skeleton
    offsets = skel.offsets.copy()
    size = float(np.ptp(skel.rest_positions[:, 1]))
    for side in ("Left", "Right"):
        offsets[list(skel.names).index(f"{side}UpLeg"), 1] -= drop * size
    lowered = Skeleton(skel.names, skel.parents, offsets, skel.end_effector)
    return Motion(lowered, motion.frame_time, motion.root_translation, motion.rotations, motion.translations)


def _floor_offset(run) -> float:
    """The 5th percentile over the clip of the skinned surface's lowest point above its bind
    floor, in body heights (every vertex, every frame)."""
    r = run.rigged
    up = np.asarray(r.up_axis, dtype=np.float64)
    lowest = [float((skinned_vertices(r, f) @ up).min()) for f in range(r.n_frames)]
    return (np.percentile(lowest, 5.0) - float((r.vertices @ up).min())) / run.prepared.height


@pytest.mark.parametrize("drop", [0.0, 0.04])
def test_the_feet_stand_on_the_body_floor_whatever_the_motion_pelvis(tmp_path, drop):
    paths = write_sample(tmp_path / "sample", pose="A")
    motion_path = tmp_path / "walk.bvh"
    write_bvh(motion_path, _lowered_hips(read_motion(paths["motion"]).motion, drop))
    run = rig_mesh(str(paths["mesh"]), str(motion_path), outputs=[], cache_dir=str(tmp_path / "cache"))
    offset = _floor_offset(run)
    print(f"clip floor {offset:+.5f} of height off the body's floor")
    assert abs(offset) <= FLOOR_MAX


def test_a_clip_frame_as_reference_turns_the_feet_too():
    skel = _walk_skeleton()
    names = list(skel.names)
    keys = {k: names.index(n) for k, n in (("l_shoulder", "LeftArm"), ("r_shoulder", "RightArm"),
                                             ("l_hip", "LeftUpLeg"), ("r_hip", "RightUpLeg"), ("l_wrist", "LeftHand"),
                                             ("r_wrist", "RightHand"), ("l_ankle", "LeftFoot"), ("r_ankle", "RightFoot"))}
    plain, feet = aligned_joints(skel.parents, keys), aligned_joints(skel.parents, keys, feet=True)
    added = {skel.names[j] for j in np.flatnonzero(feet & ~plain)}
    assert added == {"LeftFoot", "LeftToeBase", "LeftToeBase_End", "RightFoot", "RightToeBase", "RightToeBase_End"}
