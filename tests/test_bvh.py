"""BVH reader/writer: shared files, hand-checked rest positions, rotation orders, round trips,
whitespace variants, non-root position channels and malformed input."""
from __future__ import annotations

import json
import re

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from conftest import SHARED, shared_motions, shared_path
from lazyrig.errors import InputError, OutputError
from lazyrig.formats.bvh import format_bvh, parse_bvh, read_bvh, write_bvh
from lazyrig.rotations import EULER_ORDERS
from lazyrig.model.skeleton import Motion, Skeleton

SHARED_BVH = [m for m in shared_motions() if m.lower().endswith(".bvh")]


def hand_rest_positions(text: str) -> dict[str, np.ndarray]:
    """Independent check: walk the HIERARCHY lines, summing OFFSETs along each path."""
    positions: dict[str, np.ndarray] = {}
    stack: list[tuple[str | None, np.ndarray]] = []  # (joint name or None for End Site, position)
    pending = None
    for line in text.splitlines():
        words = line.split()
        if not words:
            continue
        if words[0] in ("ROOT", "JOINT"):
            pending = words[1]
        elif words[0] == "End":
            pending = None
        elif words[0] == "{":
            stack.append((pending, stack[-1][1].copy() if stack else np.zeros(3)))
        elif words[0] == "OFFSET":
            name, base = stack[-1]
            stack[-1] = (name, base + np.array([float(w) for w in words[1:4]]))
            if name is not None:
                positions[name] = stack[-1][1]
        elif words[0] == "}":
            stack.pop()
        elif words[0] == "MOTION":
            break
    return positions


def canon_joints(stem: str) -> list[str]:
    canon = json.loads((SHARED / "canon.json").read_text())
    return list(canon["motions"].get(stem, {}).values())


@pytest.mark.shared
@pytest.mark.parametrize("name", SHARED_BVH)
def test_shared_bvh_parses_with_its_own_joint_count(name):
    path = shared_path("motions", name)
    text = path.read_text(encoding="utf-8", errors="replace")
    n_joint_lines = len(re.findall(r"^\s*(?:ROOT|JOINT)\s+\S", text, flags=re.MULTILINE))
    n_end_sites = len(re.findall(r"^\s*End\s+Site\b", text, flags=re.MULTILINE))
    n_frames = int(re.search(r"Frames:\s*(\d+)", text).group(1))
    motion = read_bvh(path)
    sk = motion.skeleton
    assert sk.n_joints == n_joint_lines + n_end_sites
    assert int(sk.end_effector.sum()) == n_end_sites
    assert motion.n_frames == n_frames
    assert motion.rotations.shape == (n_frames, sk.n_joints, 3, 3)
    assert len(set(sk.names)) == sk.n_joints
    # end effectors are exactly the End Site leaves and carry identity rotations
    assert set(np.flatnonzero(sk.end_effector)) <= set(sk.leaves.tolist())
    np.testing.assert_allclose(motion.rotations[:, sk.end_effector], np.eye(3)[None, None].repeat(
        n_frames, 0).repeat(n_end_sites, 1))
    dets = np.linalg.det(motion.rotations[:: max(1, n_frames // 50)])
    np.testing.assert_allclose(dets, 1.0, atol=1e-9)
    assert np.all(np.isfinite(motion.world_positions(slice(0, 5))))


@pytest.mark.shared
@pytest.mark.parametrize("name", SHARED_BVH)
def test_shared_bvh_rest_positions_match_hand_sum_of_offsets(name):
    path = shared_path("motions", name)
    text = path.read_text(encoding="utf-8", errors="replace")
    hand = hand_rest_positions(text)
    sk = read_bvh(path).skeleton
    named = canon_joints(path.stem) or list(hand)[:10]
    assert named, "no joints to check"
    for joint in named:
        np.testing.assert_allclose(sk.rest_positions[sk.index(joint)], hand[joint], atol=1e-9, err_msg=joint)
    # and every other non-end joint too
    for joint, pos in hand.items():
        np.testing.assert_allclose(sk.rest_positions[sk.index(joint)], pos, atol=1e-9, err_msg=joint)


@pytest.mark.shared
def test_cmu_root_channels_are_absolute_positions():
    path = shared_path("motions", "cmu_cgspeed_01_01.bvh")
    text = path.read_text()
    first = text.split("Frame Time:")[1].splitlines()[1].split()
    motion = read_bvh(path)
    np.testing.assert_allclose(motion.root_translation[0], [float(v) for v in first[:3]])
    np.testing.assert_allclose(motion.world_positions(slice(0, 1))[0, 0], [float(v) for v in first[:3]])
    # Hips CHANNELS: Zrotation Yrotation Xrotation
    rz, ry, rx = (float(v) for v in first[3:6])
    ref = Rotation.from_euler("ZYX", [rz, ry, rx], degrees=True).as_matrix()
    np.testing.assert_allclose(motion.rotations[0, 0], ref, atol=1e-12)
    assert motion.translations is None


@pytest.mark.shared
def test_makehuman_zero_position_channels_are_displacements():
    # MakeHuman writes 6 channels with ~0 translations on 144 joints: they must not collapse
    motion = read_bvh(shared_path("motions", "makehuman_default_tpose.bvh"))
    sk = motion.skeleton
    assert motion.translations is not None
    np.testing.assert_allclose(motion.translations[0, 1:], sk.offsets[1:], atol=1e-3)
    bone = np.linalg.norm(motion.world_positions()[0, sk.index("lowerleg01.L")]
                          - motion.world_positions()[0, sk.index("upperleg02.L")])
    assert bone == pytest.approx(np.linalg.norm(sk.offsets[sk.index("lowerleg01.L")]), rel=1e-3)


@pytest.mark.shared
def test_bandai_non_root_position_channels_replace_offsets():
    path = shared_path("motions", "bandai_namco_walk_normal_001.bvh")
    motion = read_bvh(path)
    sk = motion.skeleton
    first = path.read_text().split("Frame Time:")[1].splitlines()[1].split()
    hips = sk.index("Hips")  # second joint: columns 6..8 are its positions
    np.testing.assert_allclose(motion.translations[0, hips], [float(v) for v in first[6:9]])


@pytest.mark.shared
@pytest.mark.parametrize("name", SHARED_BVH)
def test_shared_bvh_round_trip(name, tmp_path):
    motion = read_bvh(shared_path("motions", name))
    out = tmp_path / "rt.bvh"
    write_bvh(out, motion, order="ZXY", precision=6)
    again = read_bvh(out)
    a, b = motion.skeleton, again.skeleton
    assert a.names == b.names
    np.testing.assert_array_equal(a.parents, b.parents)
    np.testing.assert_array_equal(a.end_effector, b.end_effector)
    np.testing.assert_allclose(a.offsets, b.offsets, atol=1e-6)
    assert again.n_frames == motion.n_frames
    assert again.frame_time == pytest.approx(motion.frame_time, rel=1e-9)
    np.testing.assert_allclose(again.rotations, motion.rotations, atol=1e-6)
    np.testing.assert_allclose(again.local_translations(), motion.local_translations(), atol=1e-6)
    scale = float(np.abs(a.rest_positions).max()) or 1.0
    np.testing.assert_allclose(again.world_positions(), motion.world_positions(), atol=1e-6 * scale * 10)


# ---------------------------------------------------------------- synthetic files


def synthetic_bvh(orders: list[str], n_frames: int = 4, seed: int = 0) -> tuple[str, np.ndarray]:
    """A chain root -> j1 -> ... each joint with its own rotation order; returns text, values."""
    rng = np.random.default_rng(seed)
    lines = ["HIERARCHY"]
    depth = 0
    for k, order in enumerate(orders):
        pad = "  " * depth
        kind = "ROOT" if k == 0 else "JOINT"
        lines.append(f"{pad}{kind} J{k}")
        lines.append(f"{pad}{{")
        lines.append(f"{pad}  OFFSET {k * 0.5:.3f} {1.0 + k:.3f} {-0.25 * k:.3f}")
        rot = " ".join(f"{a}rotation" for a in order)
        if k == 0:
            lines.append(f"{pad}  CHANNELS 6 Xposition Yposition Zposition {rot}")
        else:
            lines.append(f"{pad}  CHANNELS 3 {rot}")
        depth += 1
    pad = "  " * depth
    lines += [f"{pad}End Site", f"{pad}{{", f"{pad}  OFFSET 0 2 0", f"{pad}}}"]
    for d in reversed(range(depth)):
        lines.append("  " * d + "}")
    n_ch = 3 + 3 * len(orders)
    values = rng.uniform(-170, 170, size=(n_frames, n_ch))
    lines += ["MOTION", f"Frames: {n_frames}", "Frame Time: 0.04"]
    lines += [" ".join(f"{v:.6f}" for v in row) for row in values]
    return "\n".join(lines) + "\n", np.round(values, 6)


def test_all_six_rotation_orders_match_scipy():
    text, values = synthetic_bvh(list(EULER_ORDERS), n_frames=6)
    motion = parse_bvh(text, "six.bvh")
    for k, order in enumerate(EULER_ORDERS):
        angles = values[:, 3 + 3 * k: 6 + 3 * k]
        ref = Rotation.from_euler(order, angles, degrees=True).as_matrix()
        np.testing.assert_allclose(motion.rotations[:, k], ref, atol=1e-12, err_msg=order)
    # world position of the end site by independent composition with scipy
    world_r = np.broadcast_to(np.eye(3), (6, 3, 3)).copy()
    pos = values[:, :3].copy()
    for k, order in enumerate(EULER_ORDERS):
        if k > 0:
            pos = pos + np.einsum("fab,b->fa", world_r, [k * 0.5, 1.0 + k, -0.25 * k])
        world_r = world_r @ Rotation.from_euler(order, values[:, 3 + 3 * k: 6 + 3 * k], degrees=True).as_matrix()
    end = pos + np.einsum("fab,b->fa", world_r, [0, 2, 0])
    np.testing.assert_allclose(motion.world_positions()[:, -1], end, atol=1e-9)
    assert motion.skeleton.names[-1] == "EndSite_J5"


@pytest.mark.parametrize("order", EULER_ORDERS)
def test_writer_orders_round_trip(order, tmp_path):
    text, _ = synthetic_bvh(["ZXY", "XYZ", "YZX"], n_frames=5, seed=3)
    motion = parse_bvh(text, "in.bvh")
    write_bvh(tmp_path / "o.bvh", motion, order=order)
    written = (tmp_path / "o.bvh").read_text()
    assert f"CHANNELS 3 {' '.join(a + 'rotation' for a in order)}" in written
    again = read_bvh(tmp_path / "o.bvh")
    np.testing.assert_allclose(again.rotations, motion.rotations, atol=1e-6)
    np.testing.assert_allclose(again.world_positions(), motion.world_positions(), atol=1e-5)


def test_crlf_tabs_blank_lines_and_bom_give_the_same_motion():
    text, _ = synthetic_bvh(["ZXY", "ZYX", "XZY"], n_frames=3)
    base = parse_bvh(text, "a.bvh")
    messy = "\ufeff" + "\r\n\r\n".join(ln.replace("  ", "\t") for ln in text.splitlines())
    messy = messy.replace("Frames: 3", "Frames:\t3").replace("Frame Time: 0.04", "Frame Time:\t0.04")
    other = parse_bvh(messy, "b.bvh")
    assert other.skeleton.names == base.skeleton.names
    np.testing.assert_allclose(other.rotations, base.rotations)
    np.testing.assert_allclose(other.world_positions(), base.world_positions())
    cr = parse_bvh(text.replace("\n", "\r"), "c.bvh")
    np.testing.assert_allclose(cr.world_positions(), base.world_positions())


SIX_CHANNEL_CHILD = """HIERARCHY
ROOT Hips
{
  OFFSET 0 1 0
  CHANNELS 3 Zrotation Xrotation Yrotation
  JOINT Spine
  {
    OFFSET 0 2 0
    CHANNELS 6 Xrotation Zposition Yrotation Xposition Yposition Zrotation
    End Site
    {
      OFFSET 0 1 0
    }
  }
  JOINT Arm
  {
    OFFSET 1 0 0
    CHANNELS 2 Zrotation Xrotation
    End Site
    {
      OFFSET 1 0 0
    }
    End Site
    {
      OFFSET 0 0 1
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.1
0 0 0   0 3 0 1 2 0   0 0
90 0 0  30 3 0 1 2 0  90 90
"""


def test_six_channels_on_non_root_joint_and_partial_rotations():
    motion = parse_bvh(SIX_CHANNEL_CHILD, "six.bvh")
    sk = motion.skeleton
    assert sk.names == ("Hips", "Spine", "EndSite_Spine", "Arm", "EndSite_Arm", "EndSite_Arm_2")
    # root without position channels stays at its OFFSET
    np.testing.assert_allclose(motion.root_translation, [[0, 1, 0], [0, 1, 0]])
    # Spine's position channels replace its offset: (x, y, z) = (1, 2, 3)
    np.testing.assert_allclose(motion.translations[:, 1], [[1, 2, 3], [1, 2, 3]])
    np.testing.assert_allclose(motion.translations[:, 3], [[1, 0, 0], [1, 0, 0]])
    ref = Rotation.from_euler("XYZ", [30, 0, 0], degrees=True).as_matrix()
    np.testing.assert_allclose(motion.rotations[1, 1], ref, atol=1e-12)
    arm = Rotation.from_euler("ZX", [90, 90], degrees=True).as_matrix()
    np.testing.assert_allclose(motion.rotations[1, 3], arm, atol=1e-12)
    world = motion.world_positions()
    np.testing.assert_allclose(world[0, 1], [1, 3, 3])  # (0,1,0) + (1,2,3)
    np.testing.assert_allclose(world[1, 1], [-2, 2, 3], atol=1e-12)  # Rz(90) maps (1,2,3) -> (-2,1,3)
    # round trip keeps the non-root translations
    again = parse_bvh(format_bvh(motion), "rt.bvh")
    np.testing.assert_allclose(again.world_positions(), world, atol=1e-6)
    assert again.skeleton.names == sk.names


def test_end_site_names_avoid_existing_joint_names():
    text = SIX_CHANNEL_CHILD.replace("JOINT Arm", "JOINT EndSite_Spine").replace("0 0   0 3 0 1 2 0", "0 0   0 3 0 1 2 0")
    sk = parse_bvh(text, "x.bvh").skeleton
    assert sk.names == ("Hips", "Spine", "EndSite_Spine_2", "EndSite_Spine", "EndSite_EndSite_Spine",
                        "EndSite_EndSite_Spine_2")


def test_writer_refuses_names_with_spaces(tmp_path):
    sk = Skeleton(names=("root", "left arm"), parents=np.array([-1, 0]), offsets=np.zeros((2, 3)),
                  end_effector=np.array([False, False]))
    motion = Motion(sk, 0.1, np.zeros((1, 3)), np.broadcast_to(np.eye(3), (1, 2, 3, 3)).copy())
    with pytest.raises(OutputError):
        write_bvh(tmp_path / "bad.bvh", motion)
    assert not any(tmp_path.iterdir())  # nothing half-written


def test_zero_frames_is_valid():
    text, _ = synthetic_bvh(["ZXY"], n_frames=1)
    head = text.split("Frames:")[0]
    motion = parse_bvh(head + "Frames: 0\nFrame Time: 0.04\n", "z.bvh")
    assert motion.n_frames == 0
    assert motion.rotations.shape == (0, 2, 3, 3)


# ---------------------------------------------------------------- malformed input


def _line_of(text: str, needle: str) -> int:
    for i, line in enumerate(text.splitlines(), start=1):
        if needle in line:
            return i
    raise AssertionError(needle)


def _error(text: str) -> InputError:
    with pytest.raises(InputError) as info:
        parse_bvh(text, "bad.bvh")
    err = info.value
    assert err.path == "bad.bvh"
    assert str(err).startswith("bad.bvh:")
    assert "\n" not in str(err)
    return err


def test_truncated_hierarchy():
    text = SIX_CHANNEL_CHILD.split("JOINT Arm")[0]
    err = _error(text)
    assert err.line == len(text.splitlines())
    assert "truncated" in err.message




def test_truncated_mid_line_is_a_wrong_value_count():
    text = SIX_CHANNEL_CHILD.rstrip("\n")[:-6] + "\n"
    err = _error(text)
    assert err.line == len(text.splitlines())
    assert "expected 11" in err.message


def test_wrong_channel_count_on_a_frame_line():
    text = SIX_CHANNEL_CHILD.replace("90 0 0  30 3 0 1 2 0  90 90", "90 0 0  30 3 0 1 2 0  90 90 5")
    err = _error(text)
    assert err.line == _line_of(text, "90 90 5")
    assert "12 values" in err.message


def test_non_numeric_value():
    text = SIX_CHANNEL_CHILD.replace("90 0 0  30", "90 0 abc  30")
    err = _error(text)
    assert err.line == _line_of(text, "abc") and "'abc'" in err.message


@pytest.mark.parametrize("bad", ["nan", "NaN", "inf", "-inf"])
def test_nan_and_inf_values(bad):
    text = SIX_CHANNEL_CHILD.replace("90 0 0  30", f"90 0 {bad}  30")
    err = _error(text)
    assert err.line == _line_of(text, bad) and "finite" in err.message


def test_nan_offset():
    text = SIX_CHANNEL_CHILD.replace("OFFSET 0 2 0", "OFFSET 0 nan 0")
    err = _error(text)
    assert err.line == _line_of(text, "OFFSET 0 nan 0")


def test_missing_motion_section():
    text = SIX_CHANNEL_CHILD.split("MOTION")[0]
    err = _error(text)
    assert "MOTION" in err.message


def test_wrong_keyword_instead_of_motion():
    text = SIX_CHANNEL_CHILD.replace("MOTION", "MOTON")
    err = _error(text)
    assert err.line == _line_of(text, "MOTON")


def test_channel_count_and_names_mismatch():
    text = SIX_CHANNEL_CHILD.replace("CHANNELS 2 Zrotation Xrotation", "CHANNELS 3 Zrotation Xrotation")
    err = _error(text)
    assert "unknown channel 'End'" in err.message
    assert err.line == _line_of(text, "JOINT Arm") + 4  # the End Site line after CHANNELS


def test_bad_frame_time_and_frames_count():
    err = _error(SIX_CHANNEL_CHILD.replace("Frame Time: 0.1", "Frame Time: -1"))
    assert err.line == _line_of(SIX_CHANNEL_CHILD, "Frame Time")
    err = _error(SIX_CHANNEL_CHILD.replace("Frames: 2", "Frames: two"))
    assert err.line == _line_of(SIX_CHANNEL_CHILD, "Frames:")


def test_duplicate_joint_and_unbalanced_braces():
    err = _error(SIX_CHANNEL_CHILD.replace("JOINT Arm", "JOINT Spine"))
    assert "duplicate" in err.message
    err = _error(SIX_CHANNEL_CHILD.replace("  JOINT Arm\n  {", "  JOINT Arm\n  {\n  {", 1))
    assert err.line == _line_of(SIX_CHANNEL_CHILD, "JOINT Arm") + 2


def test_empty_and_missing_files(tmp_path):
    empty = tmp_path / "e.bvh"
    empty.write_text("  \n")
    with pytest.raises(InputError, match="empty"):
        read_bvh(empty)
    with pytest.raises(InputError, match="no such file"):
        read_bvh(tmp_path / "missing.bvh")


# ---------------------------------------------------------------- lenient reading (Blender-readable files)


def _read_with_warnings(tmp_path, name: str, text: str, encoding: str = "utf-8"):
    path = tmp_path / name
    path.write_bytes(text.encode(encoding))
    warnings: list[str] = []
    motion = read_bvh(path, warnings)
    return motion, warnings, str(path)


def test_stale_frame_count_on_a_single_pose_reads_the_line_present(tmp_path):
    text = SIX_CHANNEL_CHILD.replace("Frames: 2", "Frames: 40").rsplit("90 0 0", 1)[0]
    motion, warnings, path = _read_with_warnings(tmp_path, "pose.bvh", text)
    assert motion.n_frames == 1
    np.testing.assert_allclose(motion.translations[0, 1], [1, 2, 3])
    assert warnings == [f"{path}:{_line_of(text, 'Frames:')}: 'Frames: 40' but the file has 1 frame line; "
                        "read the 1 present"]


def test_one_frame_line_more_than_declared_is_read_with_a_warning(tmp_path):
    text = SIX_CHANNEL_CHILD.replace("Frames: 2", "Frames: 1")
    motion, warnings, path = _read_with_warnings(tmp_path, "extra.bvh", text)
    assert motion.n_frames == 2
    np.testing.assert_allclose(motion.world_positions(), parse_bvh(SIX_CHANNEL_CHILD).world_positions())
    assert len(warnings) == 1 and warnings[0].startswith(f"{path}:{_line_of(text, '90 0 0  30')}: 'Frames: 1'")


def test_channels_zero_on_a_static_root_is_read_silently(tmp_path):
    text = SIX_CHANNEL_CHILD.replace("CHANNELS 3 Zrotation Xrotation Yrotation", "CHANNELS 0")
    text = text.replace("0 0 0   0 3 0", "0 3 0").replace("90 0 0  30 3 0", "30 3 0")
    motion, warnings, _ = _read_with_warnings(tmp_path, "static_root.bvh", text)
    assert warnings == []
    np.testing.assert_allclose(motion.rotations[:, 0], np.broadcast_to(np.eye(3), (2, 3, 3)))
    np.testing.assert_allclose(motion.root_translation, [[0, 1, 0], [0, 1, 0]])
    np.testing.assert_allclose(motion.rotations[1, 3], Rotation.from_euler("ZX", [90, 90], degrees=True).as_matrix(),
                               atol=1e-12)


@pytest.mark.parametrize("count", ["3", "999999999999"])  # the huge count crashed numpy (bench/fuzz_bvh.py)
def test_file_without_channels_is_its_rest_pose_once(tmp_path, count):
    text = "HIERARCHY\nROOT Hips\n{\n  OFFSET 0 1 0\n  CHANNELS 0\n  End Site\n  {\n    OFFSET 0 1 0\n  }\n}\n" \
           f"MOTION\nFrames: {count}\nFrame Time: 0.1\n\n\n\n"
    motion, warnings, _ = _read_with_warnings(tmp_path, "static.bvh", text)
    assert warnings == [] and motion.n_frames == 1
    np.testing.assert_allclose(motion.world_positions()[:, 1], [[0, 2, 0]])


def test_name_after_end_site_is_ignored_with_a_warning(tmp_path):
    text = SIX_CHANNEL_CHILD.replace("    End Site\n    {\n      OFFSET 0 1 0", "    End Site Head_end\n    {\n      OFFSET 0 1 0")
    motion, warnings, path = _read_with_warnings(tmp_path, "end_name.bvh", text)
    assert motion.skeleton.names == parse_bvh(SIX_CHANNEL_CHILD).skeleton.names
    assert warnings == [f"{path}:{_line_of(text, 'Head_end')}: name 'Head_end' after 'End Site' ignored "
                        "(end sites are named EndSite_<parent>)"]


def test_joint_names_with_spaces_are_joined_with_underscores(tmp_path):
    text = SIX_CHANNEL_CHILD.replace("ROOT Hips", "ROOT Bip01").replace("JOINT Spine", "JOINT Bip01 Spine1")
    text = text.replace("JOINT Arm\n  {", "JOINT Bip01 L Arm {")
    motion, warnings, path = _read_with_warnings(tmp_path, "biped.bvh", text)
    assert motion.skeleton.names[:2] == ("Bip01", "Bip01_Spine1")
    assert motion.skeleton.names[3] == "Bip01_L_Arm"
    assert warnings == [f"{path}:{_line_of(text, 'Spine1')}: joint name 'Bip01 Spine1' has spaces; read as 'Bip01_Spine1'",
                        f"{path}:{_line_of(text, 'L Arm')}: joint name 'Bip01 L Arm' has spaces; read as 'Bip01_L_Arm'"]
    np.testing.assert_allclose(motion.world_positions(), parse_bvh(SIX_CHANNEL_CHILD).world_positions())


def test_lower_case_keywords_and_bom_are_read_silently(tmp_path):
    text = SIX_CHANNEL_CHILD
    for word in ("HIERARCHY", "ROOT", "JOINT", "OFFSET", "CHANNELS", "End Site", "MOTION", "Frames", "Frame Time"):
        text = text.replace(word, word.lower())
    text = re.sub(r"([XYZ])(rotation|position)", lambda m: m.group(1).lower() + m.group(2), text)
    motion, warnings, _ = _read_with_warnings(tmp_path, "lower.bvh", "\ufeff" + text, encoding="utf-8")
    assert warnings == []
    np.testing.assert_allclose(motion.world_positions(), parse_bvh(SIX_CHANNEL_CHILD).world_positions())


def test_line_with_one_value_missing_names_the_line_and_both_counts(tmp_path):
    text = SIX_CHANNEL_CHILD.replace("Frames: 2", "Frames: 3") + "0 0 0   0 3 0 1 2 0   0 0\n"
    text = text.replace("90 0 0  30 3 0 1 2 0  90 90", "90 0 0  30 3 0 1 2 0  90")
    path = tmp_path / "short_line.bvh"
    path.write_text(text)
    with pytest.raises(InputError) as info:
        read_bvh(path)
    assert info.value.line == _line_of(text, "90 0 0  30")
    assert "frame line has 10 values, expected 11" in info.value.message
    assert "truncated" not in info.value.message  # a line inside the data, not the end of a cut file


def test_two_files_glued_together_are_named_as_such(tmp_path):
    text = SIX_CHANNEL_CHILD + SIX_CHANNEL_CHILD
    path = tmp_path / "glued.bvh"
    path.write_text(text)
    with pytest.raises(InputError) as info:
        read_bvh(path)
    assert info.value.line == len(SIX_CHANNEL_CHILD.splitlines()) + 1
    assert "glued" in info.value.message and "'HIERARCHY'" in info.value.message


def test_misaligned_columns_name_the_run_together_numbers(tmp_path):
    text = SIX_CHANNEL_CHILD.replace("90 0 0  30 3 0 1 2 0  90 90", "90 0 0  30 3 0 1 2 0  90.5-90.25")
    path = tmp_path / "columns.bvh"
    path.write_text(text)
    with pytest.raises(InputError) as info:
        read_bvh(path)
    assert info.value.line == _line_of(text, "90.5-90.25")
    assert "'90.5-90.25' is two numbers run together" in info.value.message and "expected 11" in info.value.message


# ---------------------------------------------------------------- property: write/read round trip

from hypothesis import given, settings, strategies as st  # noqa: E402


@st.composite
def random_motions(draw):
    """Random depth-first skeletons (some leaves end sites), random offsets, rotations, frames."""
    n = draw(st.integers(min_value=1, max_value=9))
    parents = [-1]
    path = [0]
    for j in range(1, n):
        depth = draw(st.integers(min_value=0, max_value=len(path) - 1))
        path = path[: depth + 1]
        parents.append(path[-1])
        path.append(j)
    parents = np.array(parents)
    has_child = np.zeros(n, dtype=bool)
    has_child[parents[1:]] = True
    ends = np.array([j > 0 and not has_child[j] and draw(st.booleans()) for j in range(n)])
    names = [f"EE{j}" if ends[j] else f"J{j}" for j in range(n)]
    seed = draw(st.integers(min_value=0, max_value=2**31 - 1))
    rng = np.random.default_rng(seed)
    frames = draw(st.integers(min_value=1, max_value=4))
    offsets = rng.uniform(-10, 10, size=(n, 3))
    rot = Rotation.random(frames * n, random_state=seed).as_matrix().reshape(frames, n, 3, 3)
    rot[:, ends] = np.eye(3)
    translations = None
    if draw(st.booleans()):
        translations = offsets + rng.uniform(-1, 1, size=(frames, n, 3))
        translations[:, ends] = offsets[ends]  # End Sites have no channels in BVH
    root = rng.uniform(-50, 50, size=(frames, 3))
    if translations is not None:
        translations[:, 0] = root
    sk = Skeleton(names, parents, offsets, ends)
    return Motion(sk, float(rng.uniform(0.001, 0.1)), root, rot, translations), draw(st.sampled_from(EULER_ORDERS))


@settings(max_examples=40, deadline=None)
@given(random_motions())
def test_property_write_read_round_trip(case):
    motion, order = case
    again = parse_bvh(format_bvh(motion, order=order, precision=9), "rt.bvh")
    a, b = motion.skeleton, again.skeleton
    np.testing.assert_array_equal(a.parents, b.parents)
    np.testing.assert_array_equal(a.end_effector, b.end_effector)
    keep = ~a.end_effector
    assert [n for n, k in zip(a.names, keep) if k] == [n for n, k in zip(b.names, keep) if k]
    np.testing.assert_allclose(b.offsets, a.offsets, atol=1e-8)
    np.testing.assert_allclose(again.rotations, motion.rotations, atol=1e-7)
    np.testing.assert_allclose(again.world_positions(), motion.world_positions(), atol=1e-6)
    assert again.frame_time == pytest.approx(motion.frame_time, rel=1e-9)


# ---------------------------------------------------------------- regressions found by bench/fuzz_bvh.py


@pytest.mark.parametrize("count", ["\u00b90", "\u0660"])  # superscript one, Arabic-Indic zero: isdigit() but not int()
def test_fuzz_non_ascii_digit_counts_are_input_errors(count):
    text = SIX_CHANNEL_CHILD.replace("CHANNELS 2 Zrotation", f"CHANNELS {count} Zrotation")
    assert "must be an integer" in _error(text).message
    err = _error(SIX_CHANNEL_CHILD.replace("Frames: 2", f"Frames: {count}"))
    assert err.line == _line_of(SIX_CHANNEL_CHILD, "Frames:")


def test_joints_whose_angles_never_change_are_turned_as_the_moving_ones():
    """A joint whose three angles are the same in every frame (a finger, an unused joint) is
    turned once and copied: the bits of euler_to_matrix frame by frame; 0.0 and -0.0 in one
    column are not the same angle (their sines differ), nor are two joints' constants."""
    from lazyrig.rotations import euler_to_matrix

    orders = ["ZXY", "ZXY", "XYZ", "ZXY", "YZX", "ZXY"]
    text, values = synthetic_bvh(orders, n_frames=7, seed=3)
    head, rows = text.split("Frame Time: 0.04\n")
    table = np.array([[float(v) for v in row.split()] for row in rows.splitlines()])
    table[:, 6:9] = [12.5, -0.0, 33.25]  # J1 fixed (a -0.0 angle)
    table[:, 9:12] = 0.0  # J2 fixed at zero
    table[:, 12:15] = [[0.0, 4.0, -7.5] if f % 2 else [-0.0, 4.0, -7.5] for f in range(7)]  # J3: 0.0 then -0.0
    table[:, 15:18] = [90.0, 0.0, 0.0]  # J4 fixed, another order
    body = "\n".join(" ".join(repr(float(v)) for v in row) for row in table)
    motion = parse_bvh(head + "Frame Time: 0.04\n" + body + "\n", "fixed.bvh")
    for k, order in enumerate(orders):
        want = euler_to_matrix(table[:, 3 + 3 * k : 6 + 3 * k], order)
        assert motion.rotations[:, k].tobytes() == want.tobytes(), (k, order)
    assert np.signbit(motion.rotations[1::2, 3]).tolist() != np.signbit(motion.rotations[0::2, 3][:3]).tolist()


@pytest.mark.parametrize("edit", ["clean", "crlf", "cr", "blank lines", "stale count", "exponent", "end site name",
                                  "short line", "frame time twice", "tabs"])
def test_frames_read_as_one_text_or_line_by_line_agree(edit, monkeypatch):
    """parse_bvh reads a clean file's frames as one text (`_split_frames`); whatever it reads so,
    or leaves to the line-by-line reading, the Motion, warnings and errors are the line-by-line
    reading's."""
    from lazyrig.formats import bvh

    text, _ = synthetic_bvh(["ZXY", "XYZ", "YZX"], n_frames=9, seed=2)
    head, rows = text.split("Frame Time: 0.04\n")
    rows = rows.splitlines()
    if edit == "crlf":
        text = text.replace("\n", "\r\n")
    elif edit == "cr":
        text = text.replace("\n", "\r")
    elif edit == "blank lines":
        text = head + "Frame Time: 0.04\n\n" + "\n  \n".join(rows) + "\n\n"
    elif edit == "stale count":
        text = text.replace("Frames: 9", "Frames: 11")
    elif edit == "exponent":
        text = head + "Frame Time: 0.04\n" + "\n".join(rows[:-1] + [rows[-1].replace(" ", "e-3 ", 1)]) + "\n"
    elif edit == "end site name":
        text = text.replace("End Site", "End Site tip")
    elif edit == "short line":
        text = head + "Frame Time: 0.04\n" + "\n".join(rows[:4] + [rows[4].rsplit(" ", 1)[0]] + rows[5:]) + "\n"
    elif edit == "frame time twice":
        text = text.replace("HIERARCHY", "HIERARCHY\nFrame Time: 0.5", 1)
    elif edit == "tabs":
        text = text.replace(" ", "\t")

    def read(split: bool):
        warnings: list[str] = []
        with monkeypatch.context() as m:
            if not split:
                m.setattr(bvh, "_split_frames", lambda *a: None)
            try:
                motion = parse_bvh(text, "e.bvh", warnings)
            except InputError as err:
                return str(err), warnings
        return (motion.rotations.tobytes(), motion.root_translation.tobytes(), motion.skeleton.names), warnings

    taken = bvh._split_frames(text.removeprefix("\ufeff"), "e.bvh", [])
    assert (taken is not None) == (edit in ("clean", "crlf", "blank lines", "exponent", "end site name", "tabs")), edit
    assert read(True) == read(False)
