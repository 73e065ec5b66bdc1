"""A motion whose rest pose stands along no coordinate axis is refused by name, not rigged lying down.

`skeleton_up` looks for up among the coordinate axes; a skeleton tilted off them reads as a
humanoid only along an axis it lies along, which used to be rigged without a word (the Mixamo
walk rolled 20 degrees came out with its shoulders and feet 0.06-0.09 of the height off).
"""
from __future__ import annotations

import json

import numpy as np
import pytest

from lazyrig.errors import RefusedError
from lazyrig.fit.motion_anatomy import analyse_motion
from lazyrig.formats.bvh import read_bvh, write_bvh
from lazyrig.model.skeleton import Motion, Skeleton
from lazyrig.sample.walk import walk_motion

from conftest import shared_path

REFUSAL = "tilted"


def _roll(degrees: float) -> np.ndarray:
    """Rotation about Z (the viewing axis of a Y-up, +Z-facing body) by `degrees`."""
    a = np.radians(degrees)
    return np.array([[np.cos(a), -np.sin(a), 0.0], [np.sin(a), np.cos(a), 0.0], [0.0, 0.0, 1.0]])


def tilted(motion: Motion, degrees: float) -> Motion:
    """The same motion with its whole world (rest pose and every frame) rolled by `degrees`."""
    r = _roll(degrees)
    sk = motion.skeleton
    offsets = sk.offsets @ r.T
    rotations = r[None, None] @ motion.rotations @ r.T[None, None]  # each turn, seen in the rolled world
    return Motion(Skeleton(sk.names, sk.parents, offsets, sk.end_effector), motion.frame_time,
                  motion.root_translation @ r.T, rotations, None)


def test_rolled_copy_is_the_same_motion_rolled():
    """The helper's own check: world positions of the copy are the original's, rolled."""
    walk = walk_motion(1.75)
    roll = tilted(walk, 20.0)
    np.testing.assert_allclose(roll.world_positions(slice(0, 5)), walk.world_positions(slice(0, 5)) @ _roll(20.0).T,
                               atol=1e-9)


def test_upright_and_slightly_rolled_walks_read():
    """The axis-aligned walk and one rolled by 5 degrees (a sloppy export) read with +Y up."""
    for degrees in (0.0, 5.0):
        anatomy = analyse_motion(tilted(walk_motion(1.75), degrees).skeleton, None, "walk.bvh")
        np.testing.assert_array_equal(anatomy.semantics.up, [0.0, 1.0, 0.0])
        assert anatomy.pose_source == "rest"


@pytest.mark.parametrize("degrees", [20.0, 30.0, -25.0])
def test_rolled_walk_is_refused_with_the_file_named(degrees):
    walk = tilted(walk_motion(1.75), degrees)
    with pytest.raises(RefusedError) as info:
        analyse_motion(walk.skeleton, walk, "rolled_walk.bvh")
    assert REFUSAL in str(info.value) and "rolled_walk.bvh" in str(info.value)


def test_rig_refuses_a_rolled_bvh_and_writes_nothing(tmp_path, capsys):
    from lazyrig.cli.main import main

    bvh = tmp_path / "rolled.bvh"
    write_bvh(bvh, tilted(walk_motion(1.75), 20.0))
    before = bvh.read_bytes()
    assert main(["sample", "-o", str(tmp_path / "sample")]) == 0
    body = tmp_path / "sample" / "mannequin.obj"
    out = tmp_path / "out.glb"
    code = main(["rig", str(body), str(bvh), "-o", str(out), "--no-cache"])
    err = capsys.readouterr().err
    assert code == 3
    assert REFUSAL in err and "rolled.bvh" in err
    assert not out.exists() and bvh.read_bytes() == before


@pytest.mark.parametrize("name", ["mixamo_rig_freebvh.bvh", "cmu_cgspeed_01_01.bvh", "makehuman_legacy_zombieWalk1.bvh"])
def test_shared_motions_read_and_their_rolled_copies_are_refused(name, tmp_path):
    """Each shared file reads as before; rolled 20 degrees about its viewing axis it is refused
    (the CMU copy was refused before too, as not humanoid; the Mixamo copy was rigged lying)."""
    motion = read_bvh(shared_path("motions", name))
    up = analyse_motion(motion.skeleton, motion, name).semantics.up
    assert np.count_nonzero(up) == 1
    # roll about the file's own viewing axis: the axis that is neither up nor the body's width
    r = _roll(20.0) if up[1] else np.array([[np.cos(0.35), 0, np.sin(0.35)], [0, 1, 0], [-np.sin(0.35), 0, np.cos(0.35)]])
    sk = motion.skeleton
    rot = r[None, None] @ motion.rotations @ r.T[None, None]
    roll = Motion(Skeleton(sk.names, sk.parents, sk.offsets @ r.T, sk.end_effector), motion.frame_time,
                  motion.root_translation @ r.T, rot, None)
    with pytest.raises(RefusedError):
        analyse_motion(roll.skeleton, roll, name)


def test_inspect_motion_warns_of_the_tilt(tmp_path, capsys):
    """`inspect-motion` still prints the table (it is a diagnosis) but says the rig would refuse it."""
    from lazyrig.cli.main import main

    for degrees, warned in ((0.0, False), (20.0, True)):
        bvh = tmp_path / f"walk_{degrees:.0f}.bvh"
        write_bvh(bvh, tilted(walk_motion(1.75), degrees))
        assert main(["inspect-motion", str(bvh), "--json"]) == 0
        warnings = json.loads(capsys.readouterr().out)["warnings"]
        assert any("tilted 20 degrees" in w and "refuses" in w for w in warnings) == warned


def test_a_chain_of_thousands_of_joints_has_no_twins_and_no_tilt():
    """The twins are found without recursion: a 3000-joint chain (a rope, a tail) is read, not a
    RecursionError's traceback (inspect-motion asks its tilt of every file)."""
    from lazyrig.fit.upright import mirror_pairs, tilt_degrees

    n = 3000
    parents = np.arange(-1, n - 1)
    positions = np.zeros((n, 3))
    positions[:, 1] = np.arange(n)
    assert mirror_pairs(parents).shape == (0, 2)
    assert tilt_degrees(positions, parents) is None
    forked = np.concatenate([parents, [n - 1, n - 1]])  # two twin leaves at its end
    assert mirror_pairs(forked).tolist() == [[n, n + 1]]
