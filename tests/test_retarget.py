"""COMPUTE_TRANS: exact bind pose, bones follow the motion's world directions, root scaling."""
from __future__ import annotations

import numpy as np
import pytest

from lazyrig.animate.floor import skinned_world
from lazyrig.animate.retarget import (
    alignment_rotations,
    continuous_quaternions,
    motion_to_mesh_axes,
    retarget,
)
from lazyrig.rotations import axis_angle_to_matrix, quat_to_matrix
from lazyrig.model.skeleton import Motion, Skeleton

# a small humanoid-ish tree: root, spine, head, two arms, two legs
PARENTS = np.array([-1, 0, 1, 2, 2, 4, 2, 6, 0, 8, 0, 10])
MOTION_OFFSETS = np.array([
    [0, 0.9, 0], [0, 0.2, 0], [0, 0.3, 0], [0, 0.2, 0],
    [0.1, 0, 0], [0.3, 0, 0], [-0.1, 0, 0], [-0.3, 0, 0],
    [0.1, -0.45, 0], [0, -0.45, 0], [-0.1, -0.45, 0], [0, -0.45, 0],
], dtype=float)


def _mesh_positions(rng) -> np.ndarray:
    """Different proportions and an A-pose: arms 45 degrees down, in other units (x 10)."""
    rest = Skeleton(tuple(f"j{i}" for i in range(len(PARENTS))), PARENTS, MOTION_OFFSETS, np.zeros(len(PARENTS), bool)).rest_positions
    pos = rest * 10.0
    pos += rng.normal(scale=0.2, size=pos.shape)
    pos[5] = pos[4] + np.array([2.0, -2.0, 0.3])
    pos[7] = pos[6] + np.array([-2.0, -2.0, 0.3])
    return pos


def _random_motion(rng, frames: int = 7) -> Motion:
    skel = Skeleton(tuple(f"j{i}" for i in range(len(PARENTS))), PARENTS, MOTION_OFFSETS, np.zeros(len(PARENTS), bool))
    axes = rng.normal(size=(frames, len(PARENTS), 3))
    angles = rng.uniform(-1.2, 1.2, size=(frames, len(PARENTS)))
    rot = axis_angle_to_matrix(axes, angles)
    root = np.cumsum(rng.normal(scale=0.05, size=(frames, 3)), axis=0) + np.array([0, 0.9, 0])
    return Motion(skel, 1 / 30, root, rot)


def test_alignment_takes_each_single_child_bone_onto_the_motion_offset():
    rng = np.random.default_rng(1)
    pos = _mesh_positions(rng)
    q = alignment_rotations(pos, PARENTS, MOTION_OFFSETS)
    for c in range(1, len(PARENTS)):
        p = PARENTS[c]
        if (PARENTS == p).sum() != 1:
            continue
        mesh_dir = q[p] @ (pos[c] - pos[p])
        want = MOTION_OFFSETS[c]
        cos = mesh_dir @ want / np.linalg.norm(mesh_dir) / np.linalg.norm(want)
        assert cos == pytest.approx(1.0, abs=1e-9)


def test_identity_local_rotations_keep_bind_pose_exactly():
    """Animation with identity rotations and bind translations reproduces the bind pose."""
    rng = np.random.default_rng(2)
    pos = _mesh_positions(rng)
    local = pos.copy()
    local[1:] -= pos[PARENTS[1:]]
    quats = np.zeros((1, len(PARENTS), 4))
    quats[..., 3] = 1.0
    wr, wp = skinned_world(quats, local[None], PARENTS)
    assert np.allclose(wp[0], pos, atol=1e-12)
    assert np.allclose(wr[0], np.eye(3), atol=1e-12)


@pytest.mark.parametrize("seed", [3, 4, 5])
def test_every_bone_points_where_the_motion_bone_points(seed):
    rng = np.random.default_rng(seed)
    pos = _mesh_positions(rng)
    motion = _random_motion(rng)
    # the mesh is Z-up with the character facing -Y: a different frame from the motion's
    m = motion_to_mesh_axes([1, 0, 0], [0, 1, 0], [0, 0, 1], [-1, 0, 0], [0, 0, 1], [0, -1, 0])
    mesh = pos @ m.T
    quats, trans = retarget(mesh, PARENTS, motion, m, scale=10.0, motion_up=np.array([0.0, 1.0, 0.0]))
    assert quats.shape == (motion.n_frames, len(PARENTS), 4)
    assert np.allclose(np.linalg.norm(quats, axis=2), 1.0)
    _, world = skinned_world(quats, trans, PARENTS)
    motion_world = motion.world_positions()
    for c in range(1, len(PARENTS)):
        p = PARENTS[c]
        if (PARENTS == p).sum() != 1:
            continue  # branching joints align all their bones by least squares
        got = world[:, c] - world[:, p]
        want = (motion_world[:, c] - motion_world[:, p]) @ m.T
        cos = np.einsum("fk,fk->f", got, want) / np.linalg.norm(got, axis=1) / np.linalg.norm(want, axis=1)
        assert np.allclose(cos, 1.0, atol=1e-9)
        # bones keep the mesh's lengths
        assert np.allclose(np.linalg.norm(got, axis=1), np.linalg.norm(mesh[c] - mesh[p]), rtol=1e-9)


def test_root_displacement_is_scaled_to_the_body():
    rng = np.random.default_rng(6)
    pos = _mesh_positions(rng)
    motion = _random_motion(rng)
    m = np.eye(3)
    _, trans = retarget(pos, PARENTS, motion, m, scale=10.0, motion_up=np.array([0.0, 1.0, 0.0]))
    step_mesh = np.diff(trans[:, 0], axis=0)
    step_motion = np.diff(motion.root_translation, axis=0)
    assert np.allclose(step_mesh, 10.0 * step_motion)
    assert np.allclose(trans[0, 0, [0, 2]], pos[0, [0, 2]])  # frame 0 starts where the mesh stands


def test_rest_frames_align_mesh_to_the_motion_rest_pose():
    """A frame with all motion rotations identity turns the A-pose mesh into the motion's rest
    directions (the seed's rotation onto O'J'), and applying Q^-1 gives back identity."""
    rng = np.random.default_rng(7)
    pos = _mesh_positions(rng)
    skel = Skeleton(tuple(f"j{i}" for i in range(len(PARENTS))), PARENTS, MOTION_OFFSETS, np.zeros(len(PARENTS), bool))
    frames = 2
    motion = Motion(skel, 0.1, np.tile([0, 0.9, 0], (frames, 1)).astype(float), np.tile(np.eye(3), (frames, len(PARENTS), 1, 1)))
    quats, trans = retarget(pos, PARENTS, motion, np.eye(3), scale=10.0, motion_up=np.array([0.0, 1.0, 0.0]))
    wr, world = skinned_world(quats, trans, PARENTS)
    q = alignment_rotations(pos, PARENTS, MOTION_OFFSETS)
    assert np.allclose(wr[0], q, atol=1e-9)
    arm = world[0, 5] - world[0, 4]
    assert arm / np.linalg.norm(arm) == pytest.approx(np.array([1.0, 0.0, 0.0]), abs=1e-9)


def test_quaternion_signs_are_continuous():
    rng = np.random.default_rng(8)
    q = rng.normal(size=(50, 3, 4))
    q /= np.linalg.norm(q, axis=2, keepdims=True)
    flipped = q * rng.choice([-1.0, 1.0], size=(50, 3, 1))
    c = continuous_quaternions(flipped)
    assert np.all(np.einsum("fjk,fjk->fj", c[1:], c[:-1]) >= 0)
    assert np.allclose(np.abs(c), np.abs(flipped))
    assert np.allclose(quat_to_matrix(c), quat_to_matrix(flipped))
    # consecutive frames of the same rotation never flip
    steady = np.tile(q[:1], (10, 1, 1)) * np.array([1, -1] * 5)[:, None, None]
    assert np.all(np.einsum("fjk,fjk->fj", continuous_quaternions(steady)[1:], continuous_quaternions(steady)[:-1]) > 0)


@pytest.mark.parametrize("name", ["bandai_namco_walk_normal_001.bvh", "cmu_cgspeed_01_01.bvh", "cmu_pirouette.asf",
                                  "mixamo_rig_freebvh.bvh", "makehuman_default_tpose.bvh"])
def test_shared_motions_drive_the_fitted_mesh_bones(name):
    """On a real body and real motions (floor-level roots, per-joint translation channels, Z-up
    files): every single-child arm and leg bone points where the motion's bone points, the trunk
    bones keep their bind lengths, and the body stays upright (head above hips) through the clip."""
    from conftest import shared_path
    from lazyrig.formats.motion_io import read_motion
    from lazyrig.fit.match import motion_to_working
    from lazyrig.mesh.prepare import prepare_cached
    from lazyrig.pipeline.assemble import build_rigged_mesh, fit_motion_skeleton, aligned_joints

    p = shared_path("motions", name)
    lm = read_motion(p, p.with_suffix(".amc") if p.suffix == ".asf" else None)
    prepared = prepare_cached(shared_path("meshes", "makehuman_zup_cm", "mesh.obj"))
    fit = fit_motion_skeleton(prepared, lm)
    rig = build_rigged_mesh(prepared, lm, fit)
    _, world = skinned_world(rig.anim_rotations, rig.anim_translations, rig.joint_parents)
    m = prepared.frame.rotation.T @ motion_to_working(fit.anatomy)
    motion_world = lm.motion.world_positions()
    parents = rig.joint_parents
    n_children = np.bincount(parents[1:], minlength=len(parents))
    limb = aligned_joints(parents, fit.anatomy.keys)
    assert limb is not None and 0 < limb.sum() < len(parents)
    checked = 0
    for c in range(1, len(parents)):
        p_ = parents[c]
        want = (motion_world[:, c] - motion_world[:, p_]) @ m.T
        got = world[:, c] - world[:, p_]
        np.testing.assert_allclose(np.linalg.norm(got, axis=1), np.linalg.norm(rig.joint_positions[c] - rig.joint_positions[p_]),
                                   rtol=1e-9, atol=1e-9 * prepared.height)
        ok = (np.linalg.norm(want, axis=1) > 1e-6) & (np.linalg.norm(got, axis=1) > 1e-9)
        if n_children[p_] != 1 or not ok.all() or not limb[p_]:
            continue
        cos = np.einsum("fk,fk->f", got, want) / np.linalg.norm(got, axis=1) / np.linalg.norm(want, axis=1)
        assert np.all(cos > 1 - 1e-6), (lm.motion.skeleton.names[c], cos.min())
        checked += 1
    assert checked >= 8
    up = prepared.frame.up
    keys = fit.anatomy.keys
    if name != "cmu_pirouette.asf":  # a pirouette may bend over; walks and poses stay upright
        assert np.all((world[:, keys["head_top"]] - world[:, keys["hips"]]) @ up > 0.2 * prepared.height)


def test_quaternions_numpy_same_bits_as_scipy():
    """The numpy conversion of proper rotations gives scipy's bits, in each of its four cases
    (largest m00, m11, m22 or trace), on ties (half turns about diagonal axes) and on identities."""
    from scipy.spatial.transform import Rotation

    from lazyrig.animate import retarget as rt

    rng = np.random.default_rng(3)
    axes = np.array([[1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 0], [0, 1, 1], [1, 0, 1], [1, 1, 1]], dtype=float)
    half_turns = Rotation.from_rotvec(np.pi * axes / np.linalg.norm(axes, axis=1, keepdims=True)).as_matrix()
    mats = np.concatenate([Rotation.from_rotvec(rng.normal(size=(4000, 3))).as_matrix(), half_turns,
                           np.tile(np.eye(3), (3, 1, 1))])
    assert rt._proper_rotations(mats)
    expected = Rotation.from_matrix(mats).as_quat()
    cases = np.argmax(np.stack([mats[:, 0, 0], mats[:, 1, 1], mats[:, 2, 2], np.trace(mats, axis1=1, axis2=2)]), axis=0)
    assert set(cases.tolist()) == {0, 1, 2, 3}
    got = rt._quats(mats.reshape(-1, 1, 3, 3))
    assert got.shape == (len(mats), 1, 4)
    assert np.array_equal(got[:, 0].view(np.uint64), expected.view(np.uint64))


def test_quaternions_same_bits_with_or_without_scipy_loaded(monkeypatch):
    """A process that has scipy.spatial uses its C conversion, one that has not numpy's: the same bits."""
    import sys

    from scipy.spatial.transform import Rotation

    from lazyrig.animate import retarget as rt

    mats = Rotation.random(3000, random_state=5).as_matrix().reshape(30, 100, 3, 3)
    with_scipy = rt._quats(mats)
    monkeypatch.delitem(sys.modules, "scipy.spatial.transform")
    without = rt._quats(mats)
    assert np.array_equal(with_scipy.view(np.uint64), without.view(np.uint64))


def test_skinned_world_of_some_joints_has_the_full_passes_bits():
    rng = np.random.default_rng(11)
    quats = rng.normal(size=(9, len(PARENTS), 4))
    trans = rng.normal(size=(9, len(PARENTS), 3))
    full_r, full_p = skinned_world(quats, trans, PARENTS)
    for only in ([5], [9, 11], [3, 7], [0]):
        r, p = skinned_world(quats, trans, PARENTS, only=np.array(only))
        assert r[:, only].tobytes() == full_r[:, only].tobytes() and p[:, only].tobytes() == full_p[:, only].tobytes()


def test_proper_entries_edge_cases():
    """_proper_entries: rotations pass; empty passes; a NaN, an inf, a 2e-13 perturbation, a zero
    matrix and a reflection fail (the residues tested by their max, the determinant by its min)."""
    from scipy.spatial.transform import Rotation

    from lazyrig.animate import retarget as rt

    e = rt._entries(Rotation.random(500, random_state=3).as_matrix())
    assert rt._proper_entries(e) and rt._proper_entries(e[:, :0])
    for change in (lambda x: x.__setitem__((3, 5), np.nan), lambda x: x.__setitem__((0, 7), x[0, 7] + 2e-13),
                   lambda x: x.__setitem__((slice(None), 9), 0.0), lambda x: x.__setitem__((slice(None), 9), np.inf),
                   lambda x: x.__imul__(-1.0)):
        bad = e.copy()
        change(bad)
        assert not rt._proper_entries(bad)


def test_floor_row_sums_are_numpys():
    """animate.floor._row_sums: the bits of x.sum(axis=1) (left to right over a few columns)."""
    from lazyrig.animate.floor import _row_sums

    rng = np.random.default_rng(5)
    for cols in (1, 2, 4, 7):
        x = rng.uniform(0, 1, size=(3000, cols)) * rng.choice([1.0, 1e-9, 1e9], size=(3000, cols))
        assert np.array_equal(_row_sums(x).view(np.uint64), (x.sum(axis=1) + 0.0).view(np.uint64))


def test_floor_used_joints_are_numpys_unique():
    """animate.floor._used_joints: np.unique(joints, return_inverse=True) (the joints used,
    ascending, and each entry's place among them), by a count over the joint ids."""
    from lazyrig.animate.floor import _used_joints

    rng = np.random.default_rng(6)
    for n_joints, rows in ((7, 1), (38, 920), (70, 300)):
        joints = rng.choice(rng.integers(0, n_joints, size=5), size=(rows, 4))  # a few of the joints, some twice a row
        used, slot = _used_joints(joints, n_joints)
        want, place = np.unique(joints, return_inverse=True)
        assert np.array_equal(used, want) and np.array_equal(slot.reshape(-1), place.reshape(-1))
        assert np.array_equal(used[slot], joints) and slot.dtype == np.int64


@pytest.mark.parametrize("chunk", [1, 7, 1024])
def test_local_quats_are_continuous_across_chunks_as_the_whole_clip(monkeypatch, chunk):
    """The flips made chunk by chunk (their parity carried on) are continuous_quaternions of the
    conversion of every frame at once: the same signs, each quaternion the conversion's own."""
    import lazyrig.animate.retarget as rt
    from lazyrig.animate.kinematics import local_entries

    rng = np.random.default_rng(16)
    frames, joints = 95, 5
    axis = rng.normal(size=(frames, joints, 3))
    angle = np.cumsum(rng.normal(scale=1.2, size=(frames, joints)), axis=0)  # steps past 90 degrees: flips
    rot = axis_angle_to_matrix(axis, angle)
    left = axis_angle_to_matrix(rng.normal(size=(joints, 3)), rng.normal(size=joints))
    right = axis_angle_to_matrix(rng.normal(size=(joints, 3)), rng.normal(size=joints))
    monkeypatch.setattr(rt, "CHUNK_MATRICES", chunk * joints)  # whole frames of every joint
    monkeypatch.setattr(rt, "CHUNK_ALIGN", 1)
    step = rt._chunk_frames(frames, joints)
    assert chunk <= step < 2 * chunk or step == frames  # 95 frames: in 95 chunks of 1, 12 of 8, one
    raw = np.concatenate([rt.entry_quats(local_entries(left, rot, right, slice(s, s + step)).reshape(9, -1))
                          .reshape(4, joints, -1).T for s in range(0, frames, step)])  # BLAS's bits per chunk
    expected = rt.continuous_quaternions(raw)
    got = rt._local_quats(left, rot, right)
    assert np.array_equal(got, expected)
    assert (np.einsum("fjk,fjk->fj", got[1:], got[:-1]) >= 0).all()
    assert (got != raw).any()  # some flipped


@pytest.mark.parametrize("frames,joints", [(0, 38), (1, 38), (591, 38), (2752, 38), (100, 3), (7, 4000), (3001, 1), (100000, 1), (40000, 7)])
def test_local_quats_chunks_are_equal_and_start_on_aligned_frames(frames, joints):
    """_chunk_frames: every chunk starts on a multiple of CHUNK_ALIGN frames and holds at least
    about CHUNK_MATRICES matrices (the whole clip when it has fewer) and under twice that (or
    one aligned block)."""
    import lazyrig.animate.retarget as rt

    step = rt._chunk_frames(frames, joints)
    chunks = -(-frames // step)
    assert step % rt.CHUNK_ALIGN == 0 and step > 0
    if frames * joints < 2 * rt.CHUNK_MATRICES:
        assert chunks == (frames > 0)
    else:  # the most chunks of at least CHUNK_MATRICES: each under twice that (before the alignment)
        assert step * joints >= rt.CHUNK_MATRICES and chunks <= frames * joints // rt.CHUNK_MATRICES
        assert (step - rt.CHUNK_ALIGN) * joints <= 2 * rt.CHUNK_MATRICES + joints


def test_floor_gap_is_the_skinned_points_lowest_height_frame_by_frame():
    """floor_gap (each point's joints blended by its weights, then one dot) is the floor of the
    linear-blend skinned points posed frame by frame, within rounding."""
    from lazyrig.animate.floor import floor_gap
    from lazyrig.mesh.vec import percentile

    rng = np.random.default_rng(16)
    parents = np.array([-1, 0, 1, 2, 0, 4, 5])
    bind = np.cumsum(rng.normal(scale=0.3, size=(7, 3)), axis=0)
    frames, points = 40, 300  # all frames and every point are posed (below floor_frames, floor_vertices / 2)
    quats = rng.normal(size=(frames, 7, 4))
    quats /= np.linalg.norm(quats, axis=2, keepdims=True)
    trans = np.broadcast_to(np.concatenate([bind[:1], bind[1:] - bind[parents[1:]]]), (frames, 7, 3)).copy()
    trans[:, 0] += rng.normal(scale=0.1, size=(frames, 3))
    verts = rng.normal(size=(points, 3))
    joints = rng.integers(1, 7, size=(points, 4))
    joints[:, 3] = joints[:, 2]  # a joint listed twice
    weights = rng.dirichlet(np.ones(4), size=points)
    standing = np.ones(7, dtype=bool)
    up = np.array([0.0, 0.6, 0.8])
    got = floor_gap((verts, joints, weights, standing), bind, quats, trans, parents, up)
    wr, wp = skinned_world(quats, trans, parents)
    posed = np.einsum("fpiab,pib->fpia", wr[:, joints], verts[:, None, :] - bind[joints]) + wp[:, joints]
    lowest = np.einsum("fpia,pi,a->fp", posed, weights, up).min(axis=1)
    from lazyrig.animate.thresholds import ANIMATE_THRESHOLDS

    assert abs(got - ((verts @ up).min() - percentile(lowest, ANIMATE_THRESHOLDS.floor_percentile))) < 1e-12


def test_local_quats_of_a_clip_without_frames_are_empty():
    """A clip of zero frames gives (0, J, 4) quaternions (no chunk of zero frames)."""
    import lazyrig.animate.retarget as rt

    eye = np.tile(np.eye(3), (3, 1, 1))
    assert rt._local_quats(eye, np.zeros((0, 3, 3, 3)), eye).shape == (0, 3, 4)
