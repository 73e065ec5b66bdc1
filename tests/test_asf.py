"""ASF/AMC reader: the shared CMU pair, an independent CMU-formula check, a generated walk read
both as ASF/AMC and as BVH, units, and malformed input."""
from __future__ import annotations

import json
import re

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from conftest import SHARED, shared_path
from lazyrig.errors import InputError, RefusedError
from lazyrig.formats.amc import parse_amc, read_asf, read_asf_amc
from lazyrig.formats.asf import parse_asf
from lazyrig.formats.bvh import format_bvh, parse_bvh
from lazyrig.model.skeleton import Motion, Skeleton

# ---------------------------------------------------------------- independent mini parsers


def hand_bones(asf_text: str) -> tuple[dict, dict]:
    """name -> (direction, length, axis, dof) and child -> parent, straight from the text."""
    bones = {}
    for block in re.findall(r"begin(.*?)end", asf_text.split(":bonedata")[1].split(":hierarchy")[0], re.S):
        name = re.search(r"^\s*name\s+(\S+)", block, re.M).group(1)
        direction = np.array([float(v) for v in re.search(r"^\s*direction\s+(.*)$", block, re.M).group(1).split()[:3]])
        length = float(re.search(r"^\s*length\s+(\S+)", block, re.M).group(1))
        axis = re.search(r"^\s*axis\s+(.*)$", block, re.M).group(1).split()
        dof = re.search(r"^\s*dof\s+(.*)$", block, re.M)
        bones[name] = (direction, length, [float(v) for v in axis[:3]], axis[3], dof.group(1).split() if dof else [])
    parent = {}
    hier = asf_text.split(":hierarchy")[1]
    for line in hier.splitlines():
        words = line.split()
        if len(words) >= 2 and words[0] != "begin":
            for child in words[1:]:
                parent[child] = words[0]
    return bones, parent


def hand_amc(amc_text: str) -> list[dict[str, list[float]]]:
    frames = []
    for line in amc_text.splitlines():
        words = line.split()
        if not words or words[0].startswith((":", "#")):
            continue
        if len(words) == 1 and words[0].isdigit():
            frames.append({})
        else:
            frames[-1][words[0]] = [float(v) for v in words[1:]]
    return frames


def cmu_formula_positions(bones, parent, frame, root_order=("TX", "TY", "TZ", "RX", "RY", "RZ")):
    """World positions of root, each bone's proximal end and each bone's tip, computed with the
    CMU/Acclaim recursion W_b = W_parent C M C^-1, tip = proximal + length W_b direction, using
    scipy rotations (extrinsic = first listed applied first)."""
    root_vals = dict(zip(root_order, frame["root"]))
    rot_axes = "".join(t[1].lower() for t in root_order if t.startswith("R"))
    world = {"root": Rotation.from_euler(rot_axes, [root_vals["R" + a.upper()] for a in rot_axes],
                                         degrees=True).as_matrix()}
    tip = {"root": np.array([root_vals["TX"], root_vals["TY"], root_vals["TZ"]])}
    prox = {}
    pending = list(bones)
    while pending:
        for name in list(pending):
            p = parent[name]
            if p not in world:
                continue
            direction, length, axis, order, dof = bones[name]
            c = Rotation.from_euler(order.lower(), axis, degrees=True).as_matrix()
            m = np.eye(3)
            if dof:
                m = Rotation.from_euler("".join(d[1] for d in dof), frame.get(name, [0.0] * len(dof)),
                                        degrees=True).as_matrix()
            world[name] = world[p] @ c @ m @ c.T
            prox[name] = tip[p]
            unit = direction / np.linalg.norm(direction)
            tip[name] = prox[name] + length * world[name] @ unit
            pending.remove(name)
    return tip["root"], prox, tip


# ---------------------------------------------------------------- shared CMU pair


@pytest.mark.shared
def test_cmu_pirouette_parses_with_its_own_joint_count():
    asf_path = shared_path("motions", "cmu_pirouette.asf")
    amc_path = shared_path("motions", "cmu_pirouette.amc")
    text = asf_path.read_text()
    bone_names = re.findall(r"^\s*name\s+(\S+)", text.split(":bonedata")[1], re.M)
    _, parent = hand_bones(text)
    leaves = [b for b in bone_names if b not in set(parent.values())]
    n_frames = len(re.findall(r"^\d+\s*$", amc_path.read_text(), re.M))
    motion = read_asf_amc(asf_path, amc_path)
    sk = motion.skeleton
    assert sk.n_joints == 1 + len(bone_names) + len(leaves) == 38
    assert int(sk.end_effector.sum()) == len(leaves) == 7
    assert sk.names[0] == "root"
    assert set(bone_names) <= set(sk.names)
    assert {f"{b}_end" for b in leaves} == {sk.names[j] for j in np.flatnonzero(sk.end_effector)}
    assert motion.n_frames == n_frames == 591
    assert motion.frame_time == pytest.approx(1 / 120)
    np.testing.assert_allclose(np.linalg.det(motion.rotations[::40]), 1.0, atol=1e-9)


@pytest.mark.shared
def test_cmu_rest_positions_match_hand_sum_of_bones():
    asf_path = shared_path("motions", "cmu_pirouette.asf")
    bones, parent = hand_bones(asf_path.read_text())
    sk = read_asf(asf_path).skeleton
    canon = json.loads((SHARED / "canon.json").read_text())["motions"]["cmu_pirouette"]

    def hand(name):  # proximal end = sum of length * direction over the ancestors
        pos, p = np.zeros(3), parent.get(name)
        while p and p != "root":
            direction, length = bones[p][0], bones[p][1]
            pos += length * direction / np.linalg.norm(direction)
            p = parent[p]
        return pos

    for name in canon.values():
        if name != "root":
            np.testing.assert_allclose(sk.rest_positions[sk.index(name)], hand(name), atol=1e-9, err_msg=name)
    for name in bones:
        np.testing.assert_allclose(sk.rest_positions[sk.index(name)], hand(name), atol=1e-9, err_msg=name)
    # e.g. lfemur (the hip) sits at lhipjoint's tip: 2.51848 * (0.653368, -0.678499, 0.335782)
    np.testing.assert_allclose(sk.rest_positions[sk.index("lfemur")],
                               2.51848 * np.array([0.653368, -0.678499, 0.335782]), atol=1e-5)


@pytest.mark.shared
def test_cmu_world_positions_match_independent_cmu_formula():
    asf_path = shared_path("motions", "cmu_pirouette.asf")
    amc_path = shared_path("motions", "cmu_pirouette.amc")
    bones, parent = hand_bones(asf_path.read_text())
    frames = hand_amc(amc_path.read_text())
    motion = read_asf_amc(asf_path, amc_path)
    sk = motion.skeleton
    picks = list(range(0, len(frames), 37)) + [len(frames) - 1]
    world = motion.world_positions(np.array(picks))
    for k, f in enumerate(picks):
        root, prox, tip = cmu_formula_positions(bones, parent, frames[f])
        np.testing.assert_allclose(world[k, 0], root, atol=1e-9)
        for name in bones:
            np.testing.assert_allclose(world[k, sk.index(name)], prox[name], atol=1e-8, err_msg=f"{name} frame {f}")
            if f"{name}_end" in sk.names:
                np.testing.assert_allclose(world[k, sk.index(f"{name}_end")], tip[name], atol=1e-8)


@pytest.mark.shared
def test_cmu_units_are_kept_as_in_the_file():
    asf_path = shared_path("motions", "cmu_pirouette.asf")
    asf = parse_asf(asf_path.read_text(), str(asf_path))
    assert asf.units["length"] == pytest.approx(0.45)
    assert asf.units["angle"] == "deg" and asf.angle_in_degrees
    sk = asf.skeleton
    femur = np.linalg.norm(sk.offsets[sk.index("ltibia")])
    assert femur == pytest.approx(6.57749, abs=1e-6)  # the file's length, unscaled
    # CMU's BVH conversions use the same unscaled units: the thigh of subject 01 is comparable
    # (a 0.45 or 1/0.45 factor would put the ratio near 0.45 or 2.2)
    bvh_path = SHARED / "motions" / "cmu_cgspeed_01_01.bvh"
    if bvh_path.exists():
        from lazyrig.formats.bvh import read_bvh

        bsk = read_bvh(bvh_path).skeleton
        bvh_femur = np.linalg.norm(bsk.offsets[bsk.index("LeftLeg")])
        assert 0.75 < femur / bvh_femur < 1.33
    # the root of the pirouette stands about a leg length above the feet
    rest = sk.rest_positions
    assert rest[0, 1] - rest[sk.index("ltoes_end"), 1] == pytest.approx(15.87, abs=0.05)


# ---------------------------------------------------------------- generated walk


GEN_BONES = [  # name, parent, rest vector (tip - proximal), axis angles, axis order, dof
    ("lhip", "root", (1.0, -0.5, 0.2), (10, -20, 35), "ZXY", ("rz", "rx", "ry")),
    ("lknee", "lhip", (0.2, -4.0, 0.1), (0, 0, 20), "XYZ", ("rx",)),
    ("lfoot", "lknee", (0.0, -4.0, 0.5), (-90, 5, 20), "YZX", ("rx", "rz")),
    ("rhip", "root", (-1.0, -0.5, 0.2), (-15, 25, 5), "ZYX", ("ry", "rz", "rx")),
    ("rknee", "rhip", (-0.2, -4.0, 0.1), (0, 0, -20), "XZY", ("rx",)),
    ("spine", "root", (0.0, 2.0, -0.1), (0, 0, 0), "XYZ", ("rx", "ry", "rz")),
    ("chest", "spine", (0.1, 2.0, 0.0), (30, 40, 50), "YXZ", ("rz", "ry", "rx")),
    ("neck", "chest", (0.0, 1.0, 0.1), (0, 0, 0), "XYZ", ()),
    ("larm", "chest", (2.0, 0.3, 0.0), (180, -30, -90), "XYZ", ("rx", "ry", "rz")),
    ("lfore", "larm", (2.5, 0.0, 0.2), (180, -30, -90), "XYZ", ("rx",)),
    ("rarm", "chest", (-2.0, 0.3, 0.0), (45, 30, 90), "ZXY", ("ry", "rz")),
]
GEN_ROOT_ORDER = ("RY", "TX", "RX", "TZ", "RZ", "TY")  # interleaved, non-standard


def num(x) -> str:
    return format(float(x), ".17g")


def generated_pair(n_frames=6, seed=11, radians=False, length_unit=1.0):
    """ASF + AMC text of a small walk with non-trivial axes and dof orders, plus its values."""
    rng = np.random.default_rng(seed)
    conv = np.pi / 180 if radians else 1.0
    lines = [":version 1.10", ":name generated", ":units", "  mass 1.0", f"  length {length_unit}",
             f"  angle {'rad' if radians else 'deg'}", ":documentation", "  generated for tests",
             ":root", f"   order {' '.join(GEN_ROOT_ORDER)}", "   axis XYZ", "   position 0 0 0",
             "   orientation 0 0 0", ":bonedata"]
    for i, (name, _, vec, axis, order, dof) in enumerate(GEN_BONES, start=1):
        v = np.array(vec, dtype=float)
        lines += ["  begin", f"     id {i}", f"     name {name}",
                  "     direction " + " ".join(num(x) for x in v / np.linalg.norm(v)),
                  f"     length {num(np.linalg.norm(v))}",
                  "     axis " + " ".join(num(a * conv) for a in axis) + f"  {order}"]
        if dof:
            lines.append("    dof " + " ".join(dof))
            lines.append("    limits " + "\n           ".join("(-180.0 180.0)" for _ in dof))
        lines.append("  end")
    lines += [":hierarchy", "  begin"]
    kids: dict[str, list[str]] = {}
    for name, parent, *_ in GEN_BONES:
        kids.setdefault(parent, []).append(name)
    lines += [f"    {p} {' '.join(c)}" for p, c in kids.items()]
    lines += ["  end"]
    asf_text = "\n".join(lines) + "\n"
    frames = []
    amc = [":FULLY-SPECIFIED", ":RADIANS" if radians else ":DEGREES"]
    for f in range(n_frames):
        frame = {"root": [float(rng.uniform(-5, 5)) if t.startswith("T") else float(rng.uniform(-170, 170))
                          for t in GEN_ROOT_ORDER]}
        for name, _, _, _, _, dof in GEN_BONES:
            if dof:
                frame[name] = [float(v) for v in rng.uniform(-80, 80, size=len(dof))]
        frames.append(frame)
        amc.append(str(f + 1))
        for name, vals in frame.items():
            shown = [v * conv if not (name == "root" and t.startswith("T")) else v
                     for v, t in zip(vals, GEN_ROOT_ORDER if name == "root" else ["R"] * len(vals))]
            amc.append(name + " " + " ".join(num(v) for v in shown))
    return asf_text, "\n".join(amc) + "\n", frames


def _gen_hand():
    bones = {name: (np.array(vec, float), float(np.linalg.norm(vec)), list(axis), order, list(dof))
             for name, _, vec, axis, order, dof in GEN_BONES}
    parent = {name: p for name, p, *_ in GEN_BONES}
    return bones, parent


def test_generated_asf_amc_matches_independent_formula(tmp_path):
    asf_text, amc_text, frames = generated_pair()
    (tmp_path / "g.asf").write_text(asf_text)
    (tmp_path / "g.amc").write_text(amc_text)
    motion = read_asf_amc(tmp_path / "g.asf", tmp_path / "g.amc", frame_time=0.05)
    sk = motion.skeleton
    assert motion.frame_time == 0.05
    assert sk.names == ("root", "lhip", "lknee", "lfoot", "lfoot_end", "rhip", "rknee", "rknee_end", "spine",
                        "chest", "neck", "neck_end", "larm", "lfore", "lfore_end", "rarm", "rarm_end")
    bones, parent = _gen_hand()
    world = motion.world_positions()
    for f, frame in enumerate(frames):
        root, prox, tip = cmu_formula_positions(bones, parent, frame, GEN_ROOT_ORDER)
        np.testing.assert_allclose(world[f, 0], root, atol=1e-9)
        for name in bones:
            np.testing.assert_allclose(world[f, sk.index(name)], prox[name], atol=1e-9, err_msg=name)
            if f"{name}_end" in sk.names:
                np.testing.assert_allclose(world[f, sk.index(f"{name}_end")], tip[name], atol=1e-9)


def test_same_walk_from_asf_amc_and_from_bvh_gives_same_world_positions(tmp_path):
    asf_text, amc_text, frames = generated_pair(n_frames=8, seed=5)
    asf = parse_asf(asf_text, "g.asf")
    from lazyrig.formats.amc import asf_motion

    from_asf = asf_motion(asf, parse_amc(amc_text, asf, "g.amc"))
    # The same walk as a BVH, built independently from the CMU recursion: local rotation of a
    # bone = W_parent^T W_bone, offsets = parent bone vectors, end sites at leaf tips.
    bones, parent = _gen_hand()
    names = list(from_asf.skeleton.names)
    n = len(names)
    rot = np.broadcast_to(np.eye(3), (len(frames), n, 3, 3)).copy()
    root_t = np.zeros((len(frames), 3))
    for f, frame in enumerate(frames):
        vals = dict(zip(GEN_ROOT_ORDER, frame["root"]))
        axes = "".join(t[1].lower() for t in GEN_ROOT_ORDER if t.startswith("R"))
        world = {"root": Rotation.from_euler(axes, [vals["R" + a.upper()] for a in axes], degrees=True).as_matrix()}
        root_t[f] = [vals["TX"], vals["TY"], vals["TZ"]]
        rot[f, 0] = world["root"]
        for name, (_, _, axis, order, dof) in bones.items():
            c = Rotation.from_euler(order.lower(), axis, degrees=True).as_matrix()
            m = Rotation.from_euler("".join(d[1] for d in dof), frame[name], degrees=True).as_matrix() if dof else np.eye(3)
            world[name] = world[parent[name]] @ c @ m @ c.T
            rot[f, names.index(name)] = world[parent[name]].T @ world[name]
    offsets = np.zeros((n, 3))
    for j, name in enumerate(names):
        if name.endswith("_end"):
            offsets[j] = bones[name[:-4]][0]
        elif name != "root" and parent[name] != "root":
            offsets[j] = bones[parent[name]][0]
    parents = np.array([-1] + [names.index(parent[nm]) if not nm.endswith("_end") else names.index(nm[:-4])
                               for nm in names[1:]])
    ends = np.array([nm.endswith("_end") for nm in names])
    bvh_motion = Motion(Skeleton(names, parents, offsets, ends), 1 / 120, root_t, rot)
    bvh = parse_bvh(format_bvh(bvh_motion, order="YXZ", precision=9), "g.bvh")
    asf_world = from_asf.world_positions()
    bvh_world = bvh.world_positions()
    keep = [j for j, nm in enumerate(names) if not nm.endswith("_end")]
    np.testing.assert_allclose(bvh_world[:, keep], asf_world[:, keep], atol=1e-6)
    # end effectors are named differently (EndSite_<parent> vs <bone>_end) but sit at the same tips
    bvh_ends = [bvh.skeleton.index("EndSite_" + nm[:-4]) for nm in names if nm.endswith("_end")]
    np.testing.assert_allclose(bvh_world[:, bvh_ends], asf_world[:, ends], atol=1e-6)
    np.testing.assert_allclose(bvh.skeleton.rest_positions[keep], from_asf.skeleton.rest_positions[keep], atol=1e-8)


def test_radians_give_the_same_motion_as_degrees():
    a_text, a_amc, _ = generated_pair(seed=2)
    r_text, r_amc, _ = generated_pair(seed=2, radians=True)
    from lazyrig.formats.amc import asf_motion

    a = parse_asf(a_text, "a.asf")
    r = parse_asf(r_text, "r.asf")
    assert not r.angle_in_degrees
    np.testing.assert_allclose(asf_motion(r, parse_amc(r_amc, r, "r.amc")).world_positions(),
                               asf_motion(a, parse_amc(a_amc, a, "a.amc")).world_positions(), atol=1e-9)


def test_no_amc_gives_one_rest_frame(tmp_path):
    asf_text, _, _ = generated_pair()
    (tmp_path / "g.asf").write_text(asf_text)
    motion = read_asf(tmp_path / "g.asf")
    assert motion.n_frames == 1
    np.testing.assert_allclose(motion.world_positions()[0], motion.skeleton.rest_positions, atol=1e-12)
    same = read_asf_amc(tmp_path / "g.asf")
    np.testing.assert_allclose(same.world_positions(), motion.world_positions())


def test_missing_bone_in_a_frame_keeps_zero_rotation():
    asf_text, amc_text, _ = generated_pair(n_frames=1)
    asf = parse_asf(asf_text, "g.asf")
    amc = parse_amc("\n".join(l for l in amc_text.splitlines() if not l.startswith("lknee")), asf, "g.amc")
    np.testing.assert_allclose(amc.values["lknee"], 0.0)


def test_translation_dof_is_refused():
    asf_text, _, _ = generated_pair()
    with pytest.raises(RefusedError):
        parse_asf(asf_text.replace("dof rx\n", "dof rx tx\n", 1), "t.asf")


# ---------------------------------------------------------------- malformed input


def _line_of(text: str, needle: str, start: int = 0) -> int:
    for i, line in enumerate(text.splitlines(), start=1):
        if i > start and needle in line:
            return i
    raise AssertionError(needle)


def _asf_error(text: str) -> InputError:
    with pytest.raises(InputError) as info:
        parse_asf(text, "bad.asf")
    assert info.value.path == "bad.asf" and str(info.value).startswith("bad.asf:")
    return info.value


def _amc_error(asf_text: str, amc_text: str) -> InputError:
    asf = parse_asf(asf_text, "ok.asf")
    with pytest.raises(InputError) as info:
        parse_amc(amc_text, asf, "bad.amc")
    assert info.value.path == "bad.amc" and str(info.value).startswith("bad.amc:")
    return info.value


def test_hierarchy_cycle():
    asf_text, _, _ = generated_pair()
    text = asf_text.replace("    lknee lfoot\n", "    lknee lfoot\n    lfoot lhip\n")
    err = _asf_error(text)
    assert "cycle" in err.message and err.line == _line_of(text, "lfoot lhip")
    # a cycle that does not reach root
    text = asf_text.replace("    lhip lknee\n", "").replace("    lknee lfoot\n", "    lknee lfoot\n    lfoot lknee\n")
    err = _asf_error(text)
    assert "cycle" in err.message and err.line == _line_of(text, "lfoot lknee")
    err = _asf_error(asf_text.replace("    spine chest\n", "    spine chest root\n"))
    assert "cycle" in err.message


def test_unknown_bone_in_hierarchy_and_unconnected_bone():
    asf_text, _, _ = generated_pair()
    text = asf_text.replace("    lhip lknee", "    lhip lknee ghost")
    err = _asf_error(text)
    assert "'ghost'" in err.message and err.line == _line_of(text, "lhip lknee ghost")
    text = asf_text.replace("    rhip rknee\n", "")
    err = _asf_error(text)
    assert "'rknee'" in err.message and "not connected" in err.message
    assert err.line == _line_of(text, "name rknee") - 2  # the bone's 'begin' line


def test_bad_numbers_in_asf():
    asf_text, _, _ = generated_pair()
    text = asf_text.replace("     length", "     length nan #", 1)
    err = _asf_error(text)
    assert "NaN" in err.message and err.line == _line_of(text, "length nan")
    text = asf_text.replace("direction", "direction x", 1)
    err = _asf_error(text)
    assert "'x'" in err.message and err.line == _line_of(text, "direction x")


def test_truncated_asf():
    asf_text, _, _ = generated_pair()
    text = asf_text.split(":hierarchy")[0]
    err = _asf_error(text)
    assert ":hierarchy" in err.message and err.line == len(text.splitlines())
    text = asf_text.split("  end")[0]
    err = _asf_error(text)
    assert "truncated" in err.message and err.line == len(text.splitlines())


def test_amc_unknown_bone_wrong_count_nan_non_numeric():
    asf_text, amc_text, _ = generated_pair(n_frames=2)
    text = amc_text.replace("lknee ", "lshin ", 1)
    err = _amc_error(asf_text, text)
    assert "'lshin'" in err.message and err.line == _line_of(text, "lshin")
    line = next(l for l in amc_text.splitlines() if l.startswith("lfoot "))
    text = amc_text.replace(line, line + " 1.0", 1)
    err = _amc_error(asf_text, text)
    assert "3 values" in err.message and "2 dof" in err.message and err.line == _line_of(text, line + " 1.0")
    start = _line_of(amc_text, "lfoot ")  # second frame's lfoot line
    line2 = amc_text.splitlines()[_line_of(amc_text, "lfoot ", start) - 1]
    for bad, word in (("nan", "finite"), ("abc", "'abc'")):
        text = amc_text.replace(line2, "lfoot 1.0 " + bad)
        err = _amc_error(asf_text, text)
        assert word in err.message and err.line == _line_of(text, "lfoot 1.0 " + bad)


def test_amc_bone_before_first_frame_and_duplicates():
    asf_text, amc_text, _ = generated_pair(n_frames=1)
    err = _amc_error(asf_text, amc_text.replace("\n1\n", "\n", 1))
    assert "before the first frame" in err.message
    line = next(l for l in amc_text.splitlines() if l.startswith("lknee "))
    err = _amc_error(asf_text, amc_text + line + "\n")
    assert "twice" in err.message


def test_missing_and_empty_files(tmp_path):
    with pytest.raises(InputError, match="no such file"):
        read_asf(tmp_path / "none.asf")
    (tmp_path / "e.asf").write_text("\n\n")
    with pytest.raises(InputError, match="empty"):
        read_asf(tmp_path / "e.asf")


@pytest.mark.shared
def test_cmu_asf_amc_written_as_bvh_keeps_world_positions(tmp_path):
    from lazyrig.formats.bvh import read_bvh, write_bvh

    motion = read_asf_amc(shared_path("motions", "cmu_pirouette.asf"), shared_path("motions", "cmu_pirouette.amc"))
    write_bvh(tmp_path / "pirouette.bvh", motion, order="ZYX")
    again = read_bvh(tmp_path / "pirouette.bvh")
    assert again.skeleton.n_joints == motion.skeleton.n_joints
    assert again.n_frames == motion.n_frames
    np.testing.assert_allclose(again.world_positions(), motion.world_positions(), atol=1e-4)
