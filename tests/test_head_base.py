"""The head joint sits at the skull's base, where the neck's contours widen into the head, not
where the motion's neck-to-head proportion puts it: a big stylised head then turns as one piece
instead of bending in the middle (issue 11, what a user sees). The motion's head joint is found
name-free (the first fork above the neck, else the head end's parent)."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from conftest import SHARED
from lazyrig.fit.match import fit_skeleton
from lazyrig.fit.motion_anatomy import analyse_motion
from lazyrig.formats.motion_io import read_motion
from lazyrig.mesh.prepare import prepare_cached
from lazyrig.sample import HEAD_RADII, Proportions, obj_text, varied_mesh
from lazyrig.sample.walk import walk_motion
from lazyrig.skin.attach import skin_prepared

HEAD_SHARE_MIN = 0.92  # mean weight of the head's own bones over the head (0.85-0.87 with proportions)
HEAD_ERROR_MAX = 0.07  # any body's fitted head joint from its artist's, / height (proportions: up to 0.26)
HEAD_ERROR_MEAN = 0.035  # mean over the bodies (proportions: 0.13 with the CMU walk)
DISTINCT_BODIES = ("cesium_man", "gdquest_gdbot", "gdquest_mannequiny", "gdquest_sophia", "kenney_zombie",
                   "makehuman_base", "quaternius_female", "quaternius_male", "riggedfigure", "robot_expressive", "sintel")


def _head_of_sample(head: float, tmp_path: Path):
    v, f, _ = varied_mesh("T", Proportions(head=head))
    path = tmp_path / f"head_{head}.obj"
    path.write_text(obj_text(v, f, f"sample, head x{head}"))
    prepared = prepare_cached(path, tmp_path / "cache")
    motion = walk_motion(1.75)
    fit = fit_skeleton(prepared, motion.skeleton, motion, None)
    return prepared, fit


@pytest.mark.parametrize("head", [1.6, 2.2])
def test_big_head_moves_on_its_own_bones(head, tmp_path):
    """On the sample with a head 1.6 and 2.2 times its own, the head joint is at the head's base
    (between the neck and a quarter of the head's radius above the chin) and the head's surface is
    weighted to the head's bones (Head and its end) at least HEAD_SHARE_MIN on average."""
    prepared, fit = _head_of_sample(head, tmp_path)
    names = list(fit.names)
    pos = prepared.frame.to_input(fit.positions)
    r = np.array(HEAD_RADII) * head
    chin = 0.935 - HEAD_RADII[1]  # as `varied_mesh` grows the head from the chin
    assert pos[names.index("Neck")][1] < pos[names.index("Head")][1] <= chin + 0.25 * r[1]
    skin = skin_prepared(prepared, fit.positions, fit.parents, fit.roles)
    v = prepared.frame.to_input(prepared.work_vertices)
    centre = np.array([0.0, chin + 0.95 * r[1], 0.012])
    on_head = ((((v - centre) / r) ** 2).sum(axis=1) <= 1.1 ** 2) & (v[:, 1] >= chin + 0.3 * r[1])
    own = [names.index("Head"), names.index("Head_End")]
    share = np.where(np.isin(skin.joints, own), skin.weights, 0.0).sum(axis=1)[on_head]
    assert on_head.sum() > 100
    assert share.mean() >= HEAD_SHARE_MIN, share.mean()


def _motion_files():
    folder = SHARED / "motions"
    return sorted(p for p in folder.glob("*") if p.suffix.lower() in (".bvh", ".asf")) if folder.exists() else []


@pytest.mark.skipif(not (SHARED / "canon.json").exists(), reason="shared data absent")
def test_motion_head_joint_is_the_canonical_head():
    """Every shared motion's head joint, found without names, is the one canon.json names."""
    canon = json.loads((SHARED / "canon.json").read_text())
    for path in _motion_files():
        amc = path.with_suffix(".amc") if path.suffix.lower() == ".asf" else None
        loaded = read_motion(path, amc)
        skeleton = loaded.motion.skeleton
        anatomy = analyse_motion(skeleton, loaded.motion, loaded.path)
        assert skeleton.names[anatomy.keys["head"]] == canon["motions"][path.stem]["head"], path.name


@pytest.mark.skipif(not (SHARED / "canon.json").exists(), reason="shared data absent")
def test_fitted_head_near_the_artists(tmp_path):
    """With the CMU walk, every distinct shared body's fitted head joint is within HEAD_ERROR_MAX of
    its artist's (mean within HEAD_ERROR_MEAN), whatever the head's size."""
    canon = json.loads((SHARED / "canon.json").read_text())
    walk = read_motion(SHARED / "motions" / "cmu_cgspeed_01_01.bvh")
    head_name = canon["motions"]["cmu_cgspeed_01_01"]["head"]
    errors = {}
    for body in DISTINCT_BODIES:
        folder = next((SHARED / d / body for d in ("meshes", "meshes_to_fit") if (SHARED / d / body).exists()), None)
        if folder is None:
            continue
        gt = json.loads((folder / "skeleton_gt.json").read_text())
        gt_head = next(np.asarray(j["position"]) for j in gt["joints"] if j["name"] == canon["bodies"][body]["head"])
        prepared = prepare_cached(folder / "mesh.obj", tmp_path / "cache")
        fit = fit_skeleton(prepared, walk.motion.skeleton, walk.motion, walk.path)
        fitted = prepared.frame.to_input(fit.positions)[list(fit.names).index(head_name)]
        errors[body] = float(np.linalg.norm(fitted - gt_head) / float(gt["sanity"]["height"]))
    assert errors
    assert max(errors.values()) <= HEAD_ERROR_MAX, errors
    assert np.mean(list(errors.values())) <= HEAD_ERROR_MEAN, errors
