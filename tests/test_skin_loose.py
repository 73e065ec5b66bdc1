"""Loose parts move with the body, with the default ATTACH: on every shared body made of several
shells (clothes, face parts, a mannequin's pieces), the points of different shells that touch at
rest (closer than SKIN_THRESHOLDS.touch of height) and that the artist's own rig keeps together
stay within SKIN_THRESHOLDS.gap_limit of height in every bend pose of the bench, on lazyrig's
fitted skeleton (the pipeline's path: `lazyrig rig BODY cmu_cgspeed_01_01.bvh`)."""
import json
import sys

import numpy as np
import pytest
from scipy.spatial import cKDTree

from lazyrig.fit.match import fit_skeleton
from lazyrig.formats.motion_io import read_motion
from lazyrig.mesh.prepare import prepare_cached
from lazyrig.skin.attach import skin_prepared
from lazyrig.skin.gaussian import skin_prepared_gaussian
from lazyrig.skin.metrics import Skeleton, pair_gaps, shell_gap, shell_pairs
from lazyrig.skin.thresholds import SKIN_THRESHOLDS

from conftest import REPO, SHARED, shared_path

sys.path.insert(0, str(REPO / "bench"))
from bench_skinning import MOTION, load_gt, read_obj  # noqa: E402  (the bench's readers of the artist's files)

# Every shared body with artist weights whose mesh has touching shells the artist keeps together
# (robot_expressive's only touching shells are hands resting on the thighs, which its rig parts).
LOOSE_BODIES = ("gdquest_gdbot", "gdquest_mannequiny", "mannequiny_apose", "mannequiny_vpose", "gdquest_sophia",
                "makehuman_parts", "quaternius_female", "quaternius_male", "sintel")


def _folder(body: str):
    folder = SHARED / "meshes" / body
    return folder if folder.exists() else SHARED / "meshes_to_fit" / body


def _fitted(body: str):
    """The body's OBJ rows, the touching pairs its artist's rig keeps together, height, the
    prepared mesh, lazyrig's fit for the bench's motion and its canonical skeleton."""
    folder = _folder(body)
    mesh = shared_path(folder.relative_to(SHARED), "mesh.obj")
    canon = json.loads(shared_path("canon.json").read_text())
    motion = read_motion(shared_path("motions", f"{MOTION}.bvh"))
    gt, gt_skin, height = load_gt(folder, canon)
    verts, faces = read_obj(mesh)
    touching = shell_pairs(verts, faces, height)
    pairs = touching[pair_gaps(verts, touching, height, gt, gt_skin) <= SKIN_THRESHOLDS.gap_limit]
    prepared = prepare_cached(mesh)
    fit = fit_skeleton(prepared, motion.motion.skeleton, motion.motion, motion.path)
    skel = Skeleton.from_names(list(fit.names), fit.parents, prepared.frame.to_input(fit.positions), canon["motions"][MOTION])
    return verts, pairs, height, prepared, fit, skel


def _gap(verts, pairs, height, prepared, skel, skin) -> float:
    rows = cKDTree(prepared.input_vertices).query(verts)[1]
    return shell_gap(verts, pairs, height, skel, (skin.joints[rows].astype(np.int64), skin.weights[rows].astype(np.float64)))


@pytest.mark.parametrize("body", LOOSE_BODIES)
def test_touching_shells_move_together_with_the_default_skin(body):
    verts, pairs, height, prepared, fit, skel = _fitted(body)
    assert len(pairs) > 0, f"{body}: expected touching shells"
    gap = _gap(verts, pairs, height, prepared, skel, skin_prepared(prepared, fit.positions, fit.parents, fit.roles))
    assert gap <= SKIN_THRESHOLDS.gap_limit, f"{body}: touching shells open to {gap:.4f} of height"


def test_unbound_shells_would_part():
    """The measure can fail: the Gaussians alone (no loose binding) tear the face parts of
    gdquest_sophia off the head in the same poses."""
    verts, pairs, height, prepared, fit, skel = _fitted("gdquest_sophia")
    gap = _gap(verts, pairs, height, prepared, skel, skin_prepared_gaussian(prepared, fit.positions, fit.parents, fit.roles))
    assert gap > 2 * SKIN_THRESHOLDS.gap_limit
