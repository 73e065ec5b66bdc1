"""ATTACH by bone heat: smooth weights along a limb, body-part limits, loose shells that move
with the body they sit on, and the report's skinning section."""
import json
import sys

import numpy as np
import pytest
from scipy.spatial import cKDTree

from lazyrig.formats.motion_io import read_motion
from lazyrig.fit.match import fit_skeleton
from lazyrig.mesh.prepare import prepare_cached
from lazyrig.pipeline.rig import rig_mesh
from lazyrig.sample import write_sample
from lazyrig.skin.metrics import joint_roles, pair_gaps, shell_gap, shell_pairs
from lazyrig.skin.thresholds import SKIN_THRESHOLDS
from lazyrig.skin.heat import heat_weights, skin_prepared_heat
from lazyrig.skin.loose import bind_loose_parts, shells
from lazyrig.skin.weights import MAX_INFLUENCES

from conftest import REPO, SHARED, shared_path

sys.path.insert(0, str(REPO / "bench"))
from bench_skinning import load_gt, main_tree, read_obj, sub_skeleton  # noqa: E402  (the bench's readers of the artist's files)

LOOSE_BODIES = ("gdquest_sophia", "makehuman_parts", "gdquest_gdbot", "gdquest_mannequiny", "quaternius_female",
                "quaternius_male", "sintel")


def tube(n_rings: int = 41, n_around: int = 16, length: float = 2.0, radius: float = 0.2):
    """An open cylinder along y (vertices ring by ring) and its triangles."""
    y = np.linspace(0.0, length, n_rings)
    t = np.linspace(0.0, 2 * np.pi, n_around, endpoint=False)
    verts = np.array([(radius * np.cos(a), yy, radius * np.sin(a)) for yy in y for a in t])
    faces = []
    for i in range(n_rings - 1):
        for k in range(n_around):
            a, b = i * n_around + k, i * n_around + (k + 1) % n_around
            c, d = a + n_around, b + n_around
            faces += [(a, c, b), (b, c, d)]
    return verts, np.array(faces)


def test_heat_blends_two_bones_smoothly_across_the_joint():
    verts, faces = tube()
    owner = (verts[:, 1] > 1.0).astype(np.int64)  # nearest bone: joint 0 below y=1, joint 1 above
    from scipy import sparse

    src = sparse.csr_matrix((np.ones(len(verts)), (np.arange(len(verts)), owner)), shape=(len(verts), 3))
    x, used = heat_weights(verts, faces, src, np.full(len(verts), 0.2))
    assert used.tolist() == [0, 1]  # joint 2 heats nothing
    w = np.zeros((len(verts), 3))
    w[:, used] = x
    ring = w.reshape(41, 16, 3).mean(axis=1)
    w1 = ring[:, 1] / ring.sum(axis=1)
    assert np.all(np.diff(w1) >= -1e-9)  # monotone from the lower bone to the upper one
    assert w1[0] < 0.01 and w1[-1] > 0.99 and 0.3 < w1[20] < 0.7
    assert 0.05 < w1[17] < 0.45  # blended over a band, not a step
    assert np.allclose(w.reshape(41, 16, 3).std(axis=1), 0.0, atol=1e-6)  # the same all round a ring


def test_a_shell_inside_takes_the_weights_of_the_body_around_it():
    body_v, body_f = tube()
    inner_v, inner_f = tube(radius=0.19)
    inner_v[:, 1] = inner_v[:, 1] * 0.5 + 0.5  # a sleeve from y=0.5 to 1.5 just inside the tube
    verts = np.vstack([body_v, inner_v])
    faces = np.vstack([body_f, inner_f + len(body_v)])
    assert np.bincount(shells(verts, faces)).tolist() == [len(body_v), len(inner_v)]
    joints = np.zeros((len(verts), MAX_INFLUENCES), dtype=np.uint16)
    weights = np.zeros((len(verts), MAX_INFLUENCES), dtype=np.float32)
    t = np.clip(body_v[:, 1] - 0.5, 0.0, 1.0)  # the body ramps from joint 0 to joint 1 over y 0.5..1.5
    joints[: len(body_v), 0], joints[: len(body_v), 1] = 0, 1
    weights[: len(body_v), 0], weights[: len(body_v), 1] = 1 - t, t
    joints[len(body_v):, 0], weights[len(body_v):, 0] = 2, 1.0  # the sleeve on its own joint
    j, w = bind_loose_parts(verts, faces, joints, weights, 3)
    dense = np.zeros((len(verts), 3))
    np.add.at(dense, (np.repeat(np.arange(len(verts)), MAX_INFLUENCES), j.ravel().astype(int)), w.ravel())
    sleeve = dense[len(body_v):]
    assert sleeve[:, 2].max() < 1e-6
    assert np.allclose(sleeve[:, 1], np.clip(inner_v[:, 1] - 0.5, 0, 1), atol=0.02)
    assert np.array_equal(j[: len(body_v)], joints[: len(body_v)])  # the body keeps its own


@pytest.mark.parametrize("body", LOOSE_BODIES)
def test_touching_shells_stay_together_in_every_bend(body):
    """On the artist's own skeleton (the weighting alone, not the fit): the touching points of
    different shells that the artist's rig keeps together stay together in every bend pose."""
    folder = SHARED / "meshes" / body
    if not folder.exists():
        folder = SHARED / "meshes_to_fit" / body
    mesh = shared_path(folder.relative_to(SHARED), "mesh.obj")
    canon = json.loads(shared_path("canon.json").read_text())
    prepared = prepare_cached(mesh)
    gt, gt_skin, height = load_gt(folder, canon)
    tree = main_tree(gt.parents)
    skin = skin_prepared_heat(prepared, prepared.frame.to_working(gt.positions[tree]), sub_skeleton(gt.parents, tree),
                         joint_roles(gt.parents, gt.keys)[tree])
    obj_v, obj_f = read_obj(mesh)
    rows = cKDTree(prepared.input_vertices).query(obj_v)[1]
    touching = shell_pairs(obj_v, obj_f, height)
    pairs = touching[pair_gaps(obj_v, touching, height, gt, gt_skin) <= SKIN_THRESHOLDS.gap_limit]  # the artist keeps these together
    assert len(pairs) > 0, "expected touching shells"
    ours = (tree[skin.joints[rows].astype(np.int64)], skin.weights[rows].astype(np.float64))
    gap = shell_gap(obj_v, pairs, height, gt, ours)
    assert gap <= SKIN_THRESHOLDS.gap_limit, f"{body}: touching shells open to {gap:.4f} of height"


def test_report_has_a_skinning_section_without_leaks(tmp_path):
    paths = write_sample(tmp_path / "sample", pose="A")
    run = rig_mesh(str(paths["mesh"]), str(paths["motion"]), cache_dir=str(tmp_path / "cache"), skin_method="heat")
    sec = run.report["skinning"]
    assert sec["method"] == "bone_heat"
    assert sec["leaking_vertices"] == 0
    assert sum(sec["influences"].values()) == len(run.rigged.vertices)
    assert sec["influences"]["1"] < len(run.rigged.vertices)  # weights blend somewhere
    assert "skin" in run.report["timings_s"]
    default = rig_mesh(str(paths["mesh"]), str(paths["motion"]), cache_dir=str(tmp_path / "cache"))
    assert default.report["skinning"]["method"] == "gaussian"
    assert sum(default.report["skinning"]["influences"].values()) == len(default.rigged.vertices)


@pytest.mark.parametrize("body", ("makehuman_dense", "makehuman_noisy", "makehuman_parts"))
def test_scans_are_skinned_without_leaks(body):
    """A dense scan (skinned on its working mesh, carried to every input vertex), one with holes
    and noise, one with loose parts: valid weights on every input vertex, nothing leaking."""
    from lazyrig.skin.metrics import skin_summary

    prepared = prepare_cached(shared_path("meshes", body, "mesh.obj"))
    lm = read_motion(shared_path("motions", "cmu_cgspeed_01_01.bvh"))
    fit = fit_skeleton(prepared, lm.motion.skeleton, lm.motion, lm.path)
    skin = skin_prepared_heat(prepared, fit.positions, fit.parents, fit.roles)
    assert len(skin.weights) == len(prepared.input_vertices)
    assert np.allclose(skin.weights.sum(axis=1, dtype=np.float32), 1.0, atol=2e-7)
    assert skin.max_influences <= MAX_INFLUENCES and skin.unweighted == 0
    summary = skin_summary(skin.joints, skin.weights, fit.parents, fit.anatomy.keys)
    assert summary["leaking_vertices"] == 0
