"""The batched passes of COMPUTE_TRANS (`animate.kinematics`) equal the per-joint, per-frame products."""
from __future__ import annotations

import numpy as np

from lazyrig.animate.kinematics import fork_floor, local_entries, tree_levels, world_positions
from random_motion import random_motion

PARENTS = np.array([-1, 0, 1, 2, 2, 4, 2, 6, 0, 8, 0, 10, 11])


def test_levels_hold_every_non_root_joint_once_after_its_parent():
    levels = tree_levels(PARENTS)
    seen = {0}
    for joints in levels:
        assert all(int(PARENTS[j]) in seen for j in joints)
        seen |= set(joints.tolist())
    assert sorted(seen) == list(range(len(PARENTS)))


def test_world_positions_by_levels_equal_the_per_joint_pass():
    rng = np.random.default_rng(4)
    for frames, animated in ((1, False), (1500, False), (1100, True)):
        motion = random_motion(rng, PARENTS, frames, animated)
        got = world_positions(motion)
        np.testing.assert_allclose(got, motion.world_positions(), rtol=0, atol=1e-12)


def test_local_entries_equal_the_per_frame_products():
    rng = np.random.default_rng(5)
    rot, left, right = rng.normal(size=(300, 7, 3, 3)), rng.normal(size=(7, 3, 3)), rng.normal(size=(7, 3, 3))
    expected = left[None] @ rot @ right[None]
    got = local_entries(left, rot, right, slice(20, 250))
    assert got.shape == (9, 7, 230)
    np.testing.assert_allclose(got.reshape(3, 3, 7, -1).transpose(3, 2, 0, 1), expected[20:250], rtol=0, atol=1e-13)


def test_fork_floor_is_the_forks_track_and_the_lowest_height_of_the_world_positions():
    rng = np.random.default_rng(16)
    up = np.array([0.2, 0.95, -0.1])
    for frames, animated in ((1, False), (1500, False), (1100, True)):
        motion = random_motion(rng, PARENTS, frames, animated)
        world = world_positions(motion)
        for fork in (0, 2, 7, 12):
            track, lowest = fork_floor(motion, fork, up)
            assert np.array_equal(track, world[:, fork])  # the chain's own forward kinematics: the same bits
            np.testing.assert_allclose(lowest, (world @ up).min(axis=1), rtol=0, atol=1e-12)
