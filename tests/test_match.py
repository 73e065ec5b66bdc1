"""MATCH: the motion's own skeleton fitted inside the mesh, name-free, landmark-settled."""
from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

from lazyrig.fit.motion_anatomy import analyse_motion
from lazyrig.errors import RefusedError
from lazyrig.formats.motion_io import read_motion
from lazyrig.mesh.inside import inside_mesh
from lazyrig.fit.match import fit_skeleton
from lazyrig.mesh.prepare import prepare_cached
from lazyrig.sample import write_sample
from lazyrig.model.skeleton import Motion, Skeleton

from conftest import REPO, SHARED, shared_motions, shared_path

sys.path.insert(0, str(REPO / "bench"))
from bench_accuracy import SCORED, bodies_with_gt, body_dir, score_fit  # noqa: E402

# the sample walk's joints for the canonical landmarks (names only here, for scoring)
SAMPLE_NAMES = {"hips": "Hips", "l_hip": "LeftUpLeg", "r_hip": "RightUpLeg", "l_knee": "LeftLeg", "r_knee": "RightLeg",
                "l_ankle": "LeftFoot", "r_ankle": "RightFoot", "l_shoulder": "LeftArm", "r_shoulder": "RightArm",
                "l_elbow": "LeftForeArm", "r_elbow": "RightForeArm", "l_wrist": "LeftHand", "r_wrist": "RightHand",
                "neck": "Neck"}
SAMPLE_GT = {"hips": "pelvis"}
ACCURACY_TARGET = 0.03

@pytest.fixture(scope="module", params=["A", "T", "V"])
def sample(request, tmp_path_factory):
    d = tmp_path_factory.mktemp(f"sample_{request.param}")
    paths = write_sample(d, pose=request.param)
    prepared = prepare_cached(paths["mesh"], d / "cache")
    lm = read_motion(paths["motion"])
    gt = json.loads(Path(paths["joints"]).read_text())
    return prepared, lm, gt


def _load(name: str):
    p = shared_path("motions", name)
    amc = p.with_suffix(".amc") if p.suffix == ".asf" else None
    return read_motion(p, amc)


@pytest.mark.parametrize("name", shared_motions())
def test_landmarks_are_found_name_free_on_every_shared_motion(name):
    lm = _load(name)
    canon = json.loads(shared_path("canon.json").read_text())["motions"][Path(name).stem]
    anatomy = analyse_motion(lm.motion.skeleton, lm.motion, lm.path)
    names = lm.motion.skeleton.names
    wrong = {k: (canon[k], names[anatomy.keys[k]]) for k in SCORED if names[anatomy.keys[k]] != canon[k]}
    assert not wrong, wrong


def _renamed_and_permuted(motion: Motion, rng) -> tuple[Motion, np.ndarray]:
    """Same skeleton with random names and reversed sibling order; returns the index map."""
    skel = motion.skeleton
    order, stack = [], [0]
    while stack:
        j = stack.pop()
        order.append(j)
        stack.extend(skel.children[j])  # popped in reverse: siblings visited last-first
    order = np.array(order)
    new_of_old = np.empty_like(order)
    new_of_old[order] = np.arange(len(order))
    parents = np.array([-1 if skel.parents[o] < 0 else new_of_old[skel.parents[o]] for o in order])
    names = tuple(f"n{rng.integers(1e9)}_{i}" for i in range(len(order)))
    new = Skeleton(names, parents, skel.offsets[order], skel.end_effector[order])
    return Motion(new, motion.frame_time, motion.root_translation, motion.rotations[:, order]), order


def test_fit_does_not_depend_on_names_or_sibling_order(sample):
    prepared, lm, _ = sample
    fit = fit_skeleton(prepared, lm.motion.skeleton, lm.motion, lm.path)
    other, order = _renamed_and_permuted(lm.motion, np.random.default_rng(0))
    fit2 = fit_skeleton(prepared, other.skeleton, other, "renamed.bvh")
    assert np.allclose(fit2.positions, fit.positions[order], atol=1e-9)
    assert np.array_equal(fit2.matched, fit.matched[order])


def test_output_skeleton_is_exactly_the_motions(sample):
    prepared, lm, _ = sample
    fit = fit_skeleton(prepared, lm.motion.skeleton, lm.motion, lm.path)
    assert fit.names == lm.motion.skeleton.names
    assert np.array_equal(fit.parents, lm.motion.skeleton.parents)
    assert fit.positions.shape == (lm.motion.skeleton.n_joints, 3)
    assert np.all((fit.confidence >= 0) & (fit.confidence <= 1))
    for j in np.flatnonzero(~fit.matched):
        assert fit.reasons[j]
    assert inside_mesh(prepared.work_vertices, prepared.work_faces, fit.positions).all()


def test_sample_accuracy_against_its_known_joints(sample):
    """On the procedural T-, A- and V-pose samples (known joints) the mean canonical-joint error
    is within 3% of height, every joint within 4.5% (A, V) or 6% (T, the bound of the procedural
    set below): a level arm's first free contour starts at the torso's side wall, and the
    sample's broad shoulder joint lies 0.026 of height beyond it (T shoulder ~0.05)."""
    prepared, lm, gt = sample
    fit = fit_skeleton(prepared, lm.motion.skeleton, lm.motion, lm.path)
    height = float(gt["height"])
    gpos = {j["name"]: np.asarray(j["position"]) for j in gt["joints"]}
    fitted = prepared.frame.to_input(fit.positions)
    errs = {}
    for key, motion_name in SAMPLE_NAMES.items():
        g = gpos[SAMPLE_GT.get(key, key)]
        errs[key] = float(np.linalg.norm(fitted[fit.names.index(motion_name)] - g) / height)
    print("sample", prepared.pose, {k: round(v, 4) for k, v in errs.items()})
    assert max(errs.values()) < (0.06 if prepared.pose == "T" else 0.045), errs
    assert np.mean(list(errs.values())) < 0.03, errs


def test_hand_is_the_widest_distal_contour_past_the_leading_descent():
    """A forearm tapering into the distal window (widest at its start) then a wrist bump: the
    hand is the bump, not the window's first contour; a window that only descends keeps its
    widest (first) contour."""
    from lazyrig.fit.arm_landmarks import hand_contour

    rad = np.array([0.0, 0.03, 0.029, 0.027, 0.024, 0.021, 0.023, 0.025, 0.022, 0.018])
    tail = np.arange(2, 10)
    assert hand_contour(tail, rad) == 7
    falling = np.array([0.03, 0.028, 0.026, 0.02])
    assert hand_contour(np.arange(4), falling) == 0


def test_single_chain_motion_is_refused():
    n = 10
    skel = Skeleton(tuple(f"j{i}" for i in range(n)), np.arange(-1, n - 1), np.tile([0.0, 0.1, 0.0], (n, 1)), np.zeros(n, bool))
    motion = Motion(skel, 0.1, np.zeros((2, 3)), np.tile(np.eye(3), (2, n, 1, 1)))
    with pytest.raises(RefusedError, match="not humanoid"):
        analyse_motion(skel, motion, "chain.bvh")


def test_many_joint_skeleton_with_face_bones_stays_inside():
    lm = _load("makehuman_default_tpose.bvh")
    prepared = prepare_cached(shared_path("meshes", "makehuman_base", "mesh.obj"))
    fit = fit_skeleton(prepared, lm.motion.skeleton, lm.motion, lm.path)
    assert len(fit.names) == lm.motion.skeleton.n_joints > 170
    # this mesh is open (eyes, mouth): inside = ray parity, or well within a contour's section
    from lazyrig.fit.match import _near_contour
    inside = inside_mesh(prepared.work_vertices, prepared.work_faces, fit.positions) | _near_contour(fit.landmarks, fit.positions)[1]
    assert inside.all()
    assert (~fit.matched).sum() > 20  # fingers and face bones: unmatched, with reasons
    assert all(fit.reasons[j] for j in np.flatnonzero(~fit.matched))


@pytest.mark.parametrize("body", bodies_with_gt())
def test_shared_body_accuracy(body):
    """Mean canonical-joint error / height <= 0.03 and no left/right swap, for every motion, on
    every shared body with ground truth (meshes/ and meshes_to_fit/): no body is exempt."""
    canon = json.loads(shared_path("canon.json").read_text())
    prepared = prepare_cached(body_dir(body) / "mesh.obj")
    rows = {}
    for name in shared_motions():
        lm = _load(name)
        fit = fit_skeleton(prepared, lm.motion.skeleton, lm.motion, lm.path)
        errs, swaps = score_fit(fit, prepared, body, Path(name).stem, canon)
        rows[name] = (float(np.mean(list(errs.values()))), swaps)
    print(body, {k: (round(v[0], 4), v[1]) for k, v in rows.items()})
    assert all(v[1] == 0 for v in rows.values()), rows
    assert max(v[0] for v in rows.values()) <= ACCURACY_TARGET, rows


def test_every_body_with_ground_truth_is_scored():
    """The accuracy test reads both shared body folders; none is left out."""
    root = shared_path("meshes_to_fit")
    names = {p.name for p in root.iterdir() if (p / "skeleton_gt.json").exists()}
    names |= {p.name for p in shared_path("meshes").iterdir() if (p / "skeleton_gt.json").exists()}
    assert names and names == set(bodies_with_gt())


PAIR_TOL = 0.002  # body heights: mirror-pair joints of a mirror-symmetric body


def test_mirror_symmetric_body_gives_mirror_symmetric_joints(sample):
    """The procedural sample is mirror-symmetric: every Left*/Right* joint pair is a mirror
    pair across the mesh's plane, and the spine/neck/head joints lie on it (0.002 of height)."""
    prepared, lm, _ = sample
    from lazyrig.mesh.symmetry import MirrorPlane

    fit = fit_skeleton(prepared, lm.motion.skeleton, lm.motion, lm.path)
    plane = MirrorPlane.from_params(prepared.params["symmetry"])
    assert plane.symmetric and sorted(fit.landmarks.symmetry["mirrored"]) == ["arms", "legs"]
    names = fit.names
    pairs = [(i, names.index(n.replace("Left", "Right"))) for i, n in enumerate(names) if "Left" in n]
    assert len(pairs) >= 10
    gap = {names[i]: float(np.linalg.norm(fit.positions[i] - plane.reflect(fit.positions[j]))) for i, j in pairs}
    assert max(gap.values()) <= PAIR_TOL, gap
    axial = [i for i, n in enumerate(names) if "Left" not in n and "Right" not in n]
    off = {names[i]: abs(float(fit.positions[i] @ plane.normal - plane.offset)) for i in axial}
    assert max(off.values()) <= PAIR_TOL, off


def test_asymmetric_arm_keeps_per_side_fits(tmp_path):
    """One forearm of the T-pose sample turned 30 degrees up: the arms no longer mirror (fitted
    per side, said in the report's symmetry), the legs still do."""
    from lazyrig.sample import build_sample
    from lazyrig.report.build import _symmetry

    s = build_sample("T")
    v = s.vertices.copy()
    elbow = s.joints[list(s.joint_names).index("l_elbow")]
    fore = v[:, 0] > elbow[0]
    a = np.radians(30.0)
    rot = np.array([[np.cos(a), -np.sin(a), 0.0], [np.sin(a), np.cos(a), 0.0], [0.0, 0.0, 1.0]])
    v[fore] = (v[fore] - elbow) @ rot.T + elbow
    mesh = tmp_path / "bent.obj"
    mesh.write_text("\n".join([f"v {x:.7g} {y:.7g} {z:.7g}" for x, y, z in v] + [f"f {i+1} {j+1} {k+1}" for i, j, k in s.faces]) + "\n")
    prepared = prepare_cached(mesh, tmp_path / "cache")
    lm = read_motion(write_sample(tmp_path / "walk", pose="T")["motion"])
    fit = fit_skeleton(prepared, lm.motion.skeleton, lm.motion, lm.path)
    sym = _symmetry(fit)
    assert "arms" not in sym["mirrored"] and "legs" in sym["mirrored"], sym
    assert sym["limbs_unmirrored_share"]["arms"] > 0.02


def _with_thumbs(skel: Skeleton, reach: dict) -> Skeleton:
    """The skeleton plus a thumb (joint and end site) on each hand; reach[side] scales the
    thumb's end so it ends a little beyond or short of the hand's own end site."""
    names, parents, offsets, ends = list(skel.names), list(skel.parents), list(skel.offsets), list(skel.end_effector)
    for side, s in (("Left", 1.0), ("Right", -1.0)):
        hand = names.index(f"{side}Hand")
        hand_end = offsets[names.index(f"{side}Hand_End")]
        length = float(np.linalg.norm(hand_end))
        names.append(f"{side}Thumb1")
        parents.append(hand)
        offsets.append(np.array([s * 0.6, -0.1, 0.4]) / np.linalg.norm([0.6, 0.1, 0.4]) * 0.7 * length)
        ends.append(False)
        names.append(f"{side}Thumb1_End")
        parents.append(len(names) - 2)
        offsets.append(np.array([s * 1.0, 0.0, 0.0]) * reach[side] * 0.3 * length)
        ends.append(True)
    return Skeleton(tuple(names), np.array(parents), np.array(offsets), np.array(ends))


def test_both_sides_of_one_motion_read_the_same_hand():
    """A thumb whose end reaches a hair beyond the hand's end site on the left and a hair
    short of it on the right: both sides take the same end effector as the hand."""
    from lazyrig.sample import walk_motion

    walk = walk_motion(1.75)
    skel = _with_thumbs(walk.skeleton, {"Left": 1.08, "Right": 0.92})
    n = skel.n_joints
    motion = Motion(skel, walk.frame_time, walk.root_translation[:2], np.tile(np.eye(3), (2, n, 1, 1)))
    anatomy = analyse_motion(skel, motion, "thumbs.bvh")
    l_name, r_name = skel.names[anatomy.keys["l_hand"]], skel.names[anatomy.keys["r_hand"]]
    assert l_name.replace("Left", "Right") == r_name, (l_name, r_name)
    assert skel.names[anatomy.keys["l_wrist"]] == "LeftHand" and skel.names[anatomy.keys["r_wrist"]] == "RightHand"


def _polyline(points, step=0.01):
    """Densely resampled polyline through `points` (chain candidates about `step` apart)."""
    out = []
    for a, b in zip(points[:-1], points[1:]):
        a, b = np.asarray(a, float), np.asarray(b, float)
        n = max(int(np.ceil(np.linalg.norm(b - a) / step)), 1)
        out.extend(a + (b - a) * t for t in np.arange(n) / n)
    out.append(np.asarray(points[-1], float))
    return np.array(out)


def test_foot_turn_is_where_the_leg_chain_leaves_the_shin():
    """A leg running straight down to the ankle (height 0.07), then along a foot sloping 45
    degrees to the toe: the turn is at the ankle, not at the toe nor higher up the shin."""
    from lazyrig.fit.leg_landmarks import foot_turn
    from lazyrig.fit.polyline import arc_lengths

    leg = _polyline([(0.08, 0.45, 0.0), (0.08, 0.07, 0.0), (0.08, 0.06, 0.03), (0.08, 0.02, 0.07), (0.08, 0.02, 0.15)])
    arc = arc_lengths(leg)
    s = foot_turn(leg, arc)
    corner = float(arc[np.argmin(np.linalg.norm(leg - [0.08, 0.07, 0.0], axis=1))])
    assert abs(s - corner) < 0.02, (s, corner)
    straight = _polyline([(0.08, 0.45, 0.0), (0.08, 0.03, 0.0)])
    assert foot_turn(straight, arc_lengths(straight)) == pytest.approx(arc_lengths(straight)[-1])


def test_forearm_piece_finds_an_elbow_connector_but_not_an_anatomical_taper():
    """Robot arm: no contours in the shoulder piece, a thin connector (radius 0.03) at 0.21-0.26,
    then a rigid forearm piece (radius 0.076) up to the hand at 0.395 -> the connector's middle
    and the piece's end. A human arm tapering
    from 0.027 to a 0.012 wrist and widening into the hand -> no connector."""
    from lazyrig.fit.arm_landmarks import forearm_piece
    from lazyrig.fit.polyline import arc_lengths, bend_angles

    arm = _polyline([(0.0, 0.5, 0.0), (0.5, 0.5, 0.0)])
    arc = arc_lengths(arm)
    bends = bend_angles(arm, arc, 0.035)
    robot = np.where(arc < 0.205, 0.0, np.where(arc < 0.265, 0.03, np.where(arc < 0.395, 0.076, 0.05)))
    got = forearm_piece(robot, arc, bends, 0.1, 0.45)
    assert got is not None, got
    elbow, piece_end = got
    assert abs(elbow - 0.235) < 0.01 and abs(piece_end - 0.39) < 0.011, got
    human = np.where(arc < 0.14, 0.0, np.interp(arc, [0.14, 0.37, 0.42, 0.5], [0.027, 0.012, 0.02, 0.017]))
    assert forearm_piece(human, arc, bends, 0.1, 0.45) is None


def test_cuff_ends_where_the_hand_begins_but_a_round_hand_or_a_tapering_arm_is_no_cuff():
    """A forearm of radius 0.033 flaring into a cuff of 0.07 that tapers to 0.059 at 0.59, then a
    hand of steady width up to 0.76 -> the wrist at the taper's end, the elbow search ending
    before the cuff. A big round hand tapering to its tip, or an anatomical arm (taper to the
    wrist, widening into the hand), is no cuff."""
    from lazyrig.fit.arm_landmarks import cuff, wrist_on_profile
    from lazyrig.fit.polyline import arc_lengths
    from lazyrig.fit.thresholds import FIT_THRESHOLDS

    arm = _polyline([(0.0, 0.5, 0.0), (0.85, 0.5, 0.0)])
    arc = arc_lengths(arm)
    robot = np.where(arc < 0.15, 0.0, np.interp(arc, [0.15, 0.27, 0.3, 0.38, 0.48, 0.59, 0.75, 0.85],
                                                 [0.009, 0.009, 0.033, 0.035, 0.07, 0.059, 0.06, 0.01]))
    got = cuff(robot, arc, 0.3)
    assert got is not None and abs(got[0] - 0.3) < 0.02 and abs(got[1] - 0.59) < 0.03, got
    s_w, conf, s_hand, evidence, s_fore = wrist_on_profile(robot, arc, FIT_THRESHOLDS)
    assert 0.59 < s_w < 0.66 and "cuff" in evidence and conf < 0.95 and s_fore < 0.4, (s_w, evidence, s_fore)
    round_hand = np.where(arc < 0.15, 0.0, np.interp(arc, [0.15, 0.6, 0.7, 0.8, 0.85], [0.03, 0.025, 0.07, 0.05, 0.01]))
    assert cuff(round_hand, arc, 0.3) is None
    human = np.where(arc < 0.14, 0.0, np.interp(arc, [0.14, 0.37, 0.42, 0.5], [0.027, 0.012, 0.02, 0.017]))
    assert cuff(human, arc, 0.2) is None


VARIED = [("T", 6.0, 1.2, False), ("A", 4.0, 0.8, True), ("V", 6.0, 1.0, False), ("V", 1.0, 1.2, True),
          ("T", 3.0, 0.8, True), ("A", 2.0, 1.2, False), ("A", 1.0, 1.0, True)]


@pytest.mark.parametrize("pose,head,arm,skirt", VARIED)
def test_procedural_bodies_of_other_proportions(tmp_path, pose, head, arm, skirt):
    """The project's sample generator with other proportions (head 1/8 to 1/2 of the height,
    shorter and longer arms, a skirt hiding the crotch; T, A and V): rigged without refusal,
    mean canonical-joint error within 0.03 of the height, no joint beyond 0.06."""
    from lazyrig.sample import Proportions, varied_mesh

    v, f, joints = varied_mesh(pose, Proportions(head, arm, skirt))
    errs = _varied_errors(tmp_path, v, f, joints)
    head_share = 2 * 0.065 * head / float(v[:, 1].max() - v[:, 1].min())
    print(pose, head, arm, skirt, f"head {head_share:.2f} of height", {k: round(e, 3) for k, e in errs.items()})
    assert np.mean(list(errs.values())) <= ACCURACY_TARGET, errs
    assert max(errs.values()) <= 0.06, errs


def _varied_errors(tmp_path, v, f, joints) -> dict:
    """Canonical-joint errors / height of the sample walk fitted in a procedural body."""
    from lazyrig.sample import GT_NAMES, walk_motion

    height = float(v[:, 1].max() - v[:, 1].min())
    mesh = tmp_path / "varied.obj"
    mesh.write_text("\n".join([f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in v] + [f"f {a+1} {b+1} {c+1}" for a, b, c in f]) + "\n")
    prepared = prepare_cached(mesh, tmp_path / "cache")
    walk = walk_motion(1.75)
    fit = fit_skeleton(prepared, walk.skeleton, walk, "walk.bvh")
    fitted = prepared.frame.to_input(fit.positions)
    gpos = dict(zip(GT_NAMES, joints))
    return {k: float(np.linalg.norm(fitted[fit.names.index(n)] - gpos[SAMPLE_GT.get(k, k)]) / height) for k, n in SAMPLE_NAMES.items()}


# (left, right) upper arm angles from straight down, degrees: one arm hanging, the other level
# or raised above it (a wave, a scan), as a user brings them
ASYMMETRIC_ARMS = [(45.0, 90.0), (20.0, 90.0), (90.0, 20.0), (30.0, 80.0), (45.0, 110.0), (45.0, 120.0),
                   (45.0, 130.0), (18.0, 125.0), (90.0, 125.0)]
RAISED_SHOULDER_TOL = 0.075  # a raised arm's shoulder is fitted 0.06-0.07 of the height off (the others within 0.06)


@pytest.mark.parametrize("left,right", ASYMMETRIC_ARMS)
def test_arms_posed_differently_are_rigged_per_side(tmp_path, monkeypatch, left, right):
    """Two arms at different angles (a level arm merges with its shoulder in the cuts across
    up, which once led the torso path and the neck into that arm; a raised arm was re-cut only
    from its middle, as an arm never goes down towards the shoulder; both were refused): rigged,
    within the procedural set's tolerance."""
    import lazyrig.sample as sample_pkg
    import lazyrig.sample.body as body

    def arm_direction(pose: str, side: int) -> np.ndarray:
        a = np.radians(left if side > 0 else right)
        return np.array([side * np.sin(a), -np.cos(a), 0.0])

    monkeypatch.setattr(body, "arm_direction", arm_direction)
    monkeypatch.setattr(sample_pkg, "arm_direction", arm_direction)
    v, f, joints = sample_pkg.varied_mesh("A", sample_pkg.Proportions())
    errs = _varied_errors(tmp_path, v, f, joints)
    print(left, right, {k: round(e, 3) for k, e in errs.items()})
    assert np.mean(list(errs.values())) <= ACCURACY_TARGET, errs
    assert max(errs.values()) <= (RAISED_SHOULDER_TOL if max(left, right) > 90.0 else 0.06), errs


def test_seed_match_puts_every_candidate_joint_on_its_candidate(sample):
    """--match seed (the paper's own match): every joint with a candidate of its role sits at
    that candidate (no landmark snapping), unless the inside test had to pull it in."""
    prepared, lm, _ = sample
    seed = fit_skeleton(prepared, lm.motion.skeleton, lm.motion, lm.path, match="seed")
    default = fit_skeleton(prepared, lm.motion.skeleton, lm.motion, lm.path)
    on = (seed.candidate >= 0) & ~seed.pulled_inside
    assert on.sum() >= 10
    assert np.allclose(seed.positions[on], prepared.skeleton.positions[seed.candidate[on]])
    assert not np.allclose(seed.positions, default.positions)
    with pytest.raises(ValueError, match="match"):
        fit_skeleton(prepared, lm.motion.skeleton, lm.motion, lm.path, match="nearest")


@pytest.mark.parametrize("face_budget", (6000, 50000))
def test_coarse_working_mesh_keeps_the_head_on_the_neck(tmp_path, face_budget):
    """A coarse working mesh (a batch run with a small --face-budget) once cut the sample's
    shoulder tops into the right shoulder and one loop of neck + left shoulder: the torso path
    followed that loop, so neck and head were fitted on the left shoulder and the right arm hung
    from the chest. Head and neck stay on the mid-plane and the shoulders on their sides."""
    from lazyrig.mesh.prepare import prepare_mesh

    paths = write_sample(tmp_path, pose="A", height=1.7)
    prepared = prepare_mesh(paths["mesh"], face_budget=face_budget)
    lm = read_motion(paths["motion"])
    fit = fit_skeleton(prepared, lm.motion.skeleton, lm.motion, lm.path)
    gt = json.loads(Path(paths["joints"]).read_text())
    height = float(gt["height"])
    gpos = {j["name"]: np.asarray(j["position"]) for j in gt["joints"]}
    fitted = prepared.frame.to_input(fit.positions)
    errs = {key: float(np.linalg.norm(fitted[fit.names.index(SAMPLE_NAMES[key])] - gpos[key]) / height)
            for key in ("neck", "l_shoulder", "r_shoulder")}
    assert max(errs.values()) < 0.045, (face_budget, errs)  # the sample accuracy test's per-joint bound
    off_plane = abs(float(fitted[fit.names.index("Head")][0] - gpos["pelvis"][0])) / height
    assert off_plane < 0.01, (face_budget, off_plane)  # the sample is mirror-symmetric about x = pelvis x
