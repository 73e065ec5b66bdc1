"""Extra limbs (issue 10, item 4): the project's sample mannequin with a tail (one reaching the
floor), a pair of wings or a second pair of arms is rigged, not refused; the humanoid skeleton is
fitted around the extra limbs as on the plain mannequin, the report names exactly the limbs the
body has (kind and side), their vertices move rigidly with the torso bone they attach to, and
the GLB validates; which leg is left does not depend on where the torso path runs."""
from __future__ import annotations

import contextlib
import io
import json

import numpy as np
import pytest
from scipy.spatial import cKDTree

from lazyrig.cli.main import main
from lazyrig.fit.match import fit_skeleton
from lazyrig.mesh.decimate import decimate
from lazyrig.mesh.frame import orient_body
from lazyrig.mesh.io import read_working_mesh
from lazyrig.mesh.recut import Mesh
from lazyrig.mesh.prepare import prepare_cached
from lazyrig.mesh.skeleton import march_legs
from lazyrig.mesh.store import ContourStore
from lazyrig.model.prepared import CHAIN_ROLES
from lazyrig.sample import GT_NAMES, Proportions, obj_text, varied_extras, varied_mesh, write_sample
from lazyrig.sample.walk import walk_motion
from lazyrig.skin.attach import skin_prepared

from conftest import validate_gltf
from test_match import ACCURACY_TARGET, SAMPLE_GT, SAMPLE_NAMES

PER_JOINT_MAX = 0.06  # the procedural set's bound on any one canonical joint (test_match)
SIDES = {1: "left", -1: "right", 0: "middle"}
# (pose, extras, head scale): every kind in the poses it rigs in (a second pair of arms in a V pose
# is not separated yet: its upper arms fuse with the lower pair's shoulders, see the README). The
# four-armed T body has a head of 1/4 of the height: the plain T mannequin itself is at 0.030.
VARIANTS = {
    "A_tail": ("A", ("tail",), 1.0), "T_tail": ("T", ("tail",), 1.0), "A_tail_floor": ("A", ("tail_floor",), 1.0),
    "V_tail_floor": ("V", ("tail_floor",), 1.0), "T_wings": ("T", ("wings",), 1.0), "A_wings": ("A", ("wings",), 1.0),
    "V_wings": ("V", ("wings",), 1.0), "A_arms": ("A", ("arms",), 1.0), "T_arms": ("T", ("arms",), 2.0),
}


@pytest.fixture(scope="module")
def rigged(tmp_path_factory):
    """Every variant written as OBJ and rigged with the sample's walk: name -> (dir, GT joints, known limbs)."""
    root = tmp_path_factory.mktemp("extra_limbs")
    walk = write_sample(root / "sample")["motion"]
    out = {}
    for name, (pose, extras, head) in VARIANTS.items():
        prop = Proportions(head=head, extras=extras)
        v, f, joints = varied_mesh(pose, prop)
        d = root / name
        d.mkdir()
        (d / "body.obj").write_text(obj_text(v, f, f"sample {name}"))
        with contextlib.redirect_stdout(io.StringIO()):
            code = main(["rig", str(d / "body.obj"), str(walk), "-o", str(d / "out.glb"), "--report", str(d / "report.json"),
                         "--cache-dir", str(root / "cache")])
        out[name] = (d, joints, varied_extras(pose, prop), code)
    return root, out


@pytest.mark.parametrize("name", sorted(VARIANTS))
def test_variant_rigs_with_the_humanoid_fitted(rigged, name):
    """Rigged without refusal; mean canonical-joint error within 0.03 of the height, none beyond 0.06."""
    _, bodies = rigged
    d, joints, _, code = bodies[name]
    assert code == 0, (name, code)
    report = json.loads((d / "report.json").read_text())
    height = float(report["mesh"]["height"])
    pos = {j["name"]: np.asarray(j["position"]) for j in report["joints"]}
    gt = dict(zip(GT_NAMES, joints))
    errs = {k: float(np.linalg.norm(pos[n] - gt[SAMPLE_GT.get(k, k)]) / height) for k, n in SAMPLE_NAMES.items()}
    print(name, round(float(np.mean(list(errs.values()))), 4), {k: round(e, 3) for k, e in errs.items()})
    assert np.mean(list(errs.values())) <= ACCURACY_TARGET, errs
    assert max(errs.values()) < PER_JOINT_MAX, errs


@pytest.mark.parametrize("name", sorted(VARIANTS))
def test_report_names_exactly_the_extra_limbs(rigged, name):
    """The report's extra_limbs are the body's own, kind and side, each reaching near its known tip."""
    _, bodies = rigged
    d, _, known, _ = bodies[name]
    report = json.loads((d / "report.json").read_text())
    found = report["extra_limbs"]
    assert sorted((e["kind"], e["side"]) for e in found) == sorted((k.kind, SIDES[k.side]) for k in known), found
    height = float(report["mesh"]["height"])
    for limb in known:
        mine = [e for e in found if (e["kind"], e["side"]) == (limb.kind, SIDES[limb.side])]
        gap = min(np.linalg.norm(np.asarray(e["tip"]) - np.asarray(limb.tip)) for e in mine) / height
        assert gap < 0.06, (name, limb, mine)  # the end of the limb (its last primitive), not a point on the body
        assert all(0.1 <= e["length"] <= 0.6 and e["faces"] > 0 for e in mine), mine


def test_plain_mannequin_names_no_extra_limb(tmp_path):
    """A plain mannequin (the sample) has none: the report's list is empty."""
    paths = write_sample(tmp_path, pose="A")
    with contextlib.redirect_stdout(io.StringIO()):
        code = main(["rig", str(paths["mesh"]), str(paths["motion"]), "-o", str(tmp_path / "out.glb"),
                     "--report", str(tmp_path / "report.json"), "--cache-dir", str(tmp_path / "cache")])
    assert code == 0
    assert json.loads((tmp_path / "report.json").read_text())["extra_limbs"] == []


@pytest.mark.parametrize("name,torso_joint", [("A_tail_floor", "Hips"), ("T_wings", "Spine"), ("A_arms", "Spine")])
def test_extra_limb_moves_rigidly_with_its_torso_bone(rigged, name, torso_joint):
    """Every input vertex of an extra limb has one influence, a torso joint: the root for a tail,
    a spine joint above it for wings and a second pair of arms (no new joints; the motion's
    skeleton is what is fitted)."""
    root, bodies = rigged
    d = bodies[name][0]
    prepared = prepare_cached(d / "body.obj", root / "cache")
    assert prepared.extra_limbs
    walk = walk_motion(1.75)
    fit = fit_skeleton(prepared, walk.skeleton, walk, "walk.bvh")
    skin = skin_prepared(prepared, fit.positions, fit.parents, fit.roles)
    _, near = cKDTree(prepared.work_vertices).query(prepared.frame.to_working(prepared.input_vertices))
    for limb in prepared.extra_limbs:
        rows = np.flatnonzero(np.isin(near, limb.vertex_ids))
        assert rows.size > 0
        assert np.all(skin.weights[rows, 0] == 1.0) and np.all(skin.weights[rows, 1:] == 0.0)
        owners = np.unique(skin.joints[rows, 0])
        assert len(owners) == 1 and CHAIN_ROLES[int(fit.roles[owners[0]])] == "spine", owners
        assert fit.names[int(owners[0])].startswith(torso_joint), (limb.kind, fit.names[int(owners[0])])
        if torso_joint != "Hips":
            assert fit.names[int(owners[0])] != "Hips"


def test_variant_glbs_validate(rigged):
    """The Khronos validator reports no error and no warning on any variant's GLB."""
    _, bodies = rigged
    reports = validate_gltf([bodies[n][0] / "out.glb" for n in sorted(bodies)], timeout=900)
    assert len(reports) == len(bodies)
    for r in reports:
        assert r["errors"] == 0 and r["warnings"] == 0, r


@pytest.mark.parametrize("shift", (0.0, 0.2, -0.2))
def test_legs_keep_their_sides_when_the_torso_path_is_pulled_aside(tmp_path, shift):
    """Which leg is left comes from the two legs themselves (the left one lies further to +X), not
    from the torso path's x: a torso path pulled aside by extra limbs once refused a four-armed
    character with "both legs are on the same side of the body"."""
    paths = write_sample(tmp_path, pose="A")
    mesh = read_working_mesh(paths["mesh"])
    dv, df, _ = decimate(mesh.vertices, mesh.faces, 50000)
    body = orient_body(dv, df)
    store = ContourStore()
    store.add_loops(body.family0.loops, 0)
    spine_x = float(np.median(body.family0.loops.centroid[body.family0.central][:, 0]))
    legs = march_legs(Mesh.build(body.work_vertices, df), store, body.family0, spine_x + shift)
    assert set(legs) == {1, -1}
    assert np.mean([c.centroid[0] for c in legs[1][0]]) > 0.04 > -0.04 > np.mean([c.centroid[0] for c in legs[-1][0]])
