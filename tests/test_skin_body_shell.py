"""A body shell with parts modelled apart keeps its own Gaussians (`limits.reach_rows`): binding the
loose parts limits influences to one long link only where it mixes weights (the loose shells, the
body's points touching them), not over the whole body, so makehuman_parts (makehuman_base with its
head and hands modelled apart) deforms as makehuman_base does. Bodies of pieces keep the limit."""
import json
import sys

import numpy as np
from scipy.spatial import cKDTree

from lazyrig.mesh.prepare import prepare_cached
from lazyrig.skin.attach import skin_prepared
from lazyrig.skin.gaussian import skin_prepared_gaussian
from lazyrig.skin.limits import joint_reach, reach_rows, within_reach
from lazyrig.skin.loose import input_shells
from lazyrig.skin.metrics import deformation_error, joint_roles
from lazyrig.skin.rigid import touching_pairs
from lazyrig.skin.thresholds import SKIN_THRESHOLDS

from conftest import REPO, shared_path

sys.path.insert(0, str(REPO / "bench"))
from bench_skinning import deforming_tree, load_gt, main_tree, read_obj, sub_skeleton  # noqa: E402


def test_reach_rows_spare_only_a_body_shell_holding_most_vertices():
    body = np.array([0] * 6 + [1, 1, 2, 2])  # the body holds 0.6 of the vertices, two parts beside it
    rows = reach_rows(body, np.array([[5, 6]]))
    assert rows.tolist() == [False] * 5 + [True] * 5  # the parts and the body point touching one
    pieces = np.array([0] * 4 + [1] * 3 + [2] * 3)  # the largest piece holds 0.4: a body of pieces
    assert 0.4 < SKIN_THRESHOLDS.body_shell_share and reach_rows(pieces, np.zeros((0, 2), dtype=np.int64)) is None


def test_within_reach_leaves_the_other_rows_as_they_are():
    parents = np.array([-1, 0, 1, 2])  # a chain of three long links
    positions = np.array([[0.0, 0, 0], [0, 0.1, 0], [0, 0.2, 0], [0, 0.3, 0]])
    reach = joint_reach(parents, positions)
    joints = np.array([[0, 3, 0, 0], [0, 3, 0, 0]], dtype=np.uint16)  # the root and a joint three links away
    weights = np.array([[0.6, 0.4, 0, 0], [0.6, 0.4, 0, 0]], dtype=np.float32)
    out_j, out_w = within_reach(joints, weights, reach, np.array([True, False]))
    assert out_w[0].tolist() == [1.0, 0, 0, 0]  # cut where asked
    assert out_j[1].tolist() == joints[1].tolist() and out_w[1].tolist() == weights[1].tolist()


def _artist_setting(body: str):
    """The bench's setting (a) on a shared body: OBJ rows, height, the artist's skeleton and skin,
    and lazyrig's default weights on the artist's deforming joints."""
    folder = shared_path("meshes", body)
    canon = json.loads(shared_path("canon.json").read_text())
    gt, gt_skin, height = load_gt(folder, canon)
    verts, _ = read_obj(folder / "mesh.obj")
    prepared = prepare_cached(folder / "mesh.obj")
    used = np.zeros(len(gt.parents), dtype=bool)
    used[gt_skin[0][gt_skin[1] > 0]] = True
    tree = deforming_tree(gt.parents, main_tree(gt.parents), used)
    args = (prepared.frame.to_working(gt.positions[tree]), sub_skeleton(gt.parents, tree), joint_roles(gt.parents, gt.keys)[tree])
    return verts, height, gt, gt_skin, prepared, tree, args


def test_the_body_shell_keeps_its_gaussians():
    """makehuman_parts' body vertices that touch no part weigh as the Gaussians made them (the
    reach limit cut thousands of their neck, pelvis and shoulder blends)."""
    _, _, _, _, prepared, _, args = _artist_setting("makehuman_parts")
    shell = input_shells(prepared)
    mine = (shell == 0).copy()
    mine[touching_pairs(prepared.frame.to_working(prepared.input_vertices), shell).ravel()] = False
    gauss = skin_prepared_gaussian(prepared, *args)
    skin = skin_prepared(prepared, *args)
    assert mine.sum() > 0.7 * len(shell)
    assert np.abs(skin.weights[mine].astype(np.float64) - gauss.weights[mine]).max() < 1e-6


def test_parts_modelled_apart_deform_as_the_body_in_one_piece():
    """Setting (a) deformation error of makehuman_parts within 5 % of makehuman_base's (the same
    body and artist weights; the limit over the whole body made it 21 % higher)."""
    errors = []
    for body in ("makehuman_base", "makehuman_parts"):
        verts, height, gt, gt_skin, prepared, tree, args = _artist_setting(body)
        skin = skin_prepared(prepared, *args)
        rows = cKDTree(prepared.input_vertices).query(verts)[1]
        ours = (tree[skin.joints[rows].astype(np.int64)], skin.weights[rows].astype(np.float64))
        errors.append(deformation_error(verts, height, gt, gt_skin, gt, ours))
    assert errors[1] < 1.05 * errors[0], errors
