"""The motion-free landmark evidence (`landmarks.mesh_evidence`) is made once per prepared mesh:
a re-match reads the same landmarks as a fresh fit, whatever motion made the evidence first."""
from __future__ import annotations

import numpy as np
import pytest

import lazyrig.sample as sample_pkg
from lazyrig.fit.arm_landmarks import arm_landmarks
from lazyrig.fit.landmarks import SIDE_ROLES, find_landmarks, mesh_evidence
from lazyrig.fit.motion_anatomy import analyse_motion
from lazyrig.formats.motion_io import read_motion
from lazyrig.memo import forget
from lazyrig.mesh.prepare import prepare_cached
from lazyrig.sample import walk_motion

from conftest import shared_path
from test_arm_poses import hang_arms

HANGING = 5.0  # upper arms' angle from straight down, degrees: arms and hands fused with the body (test_arm_poses)


def _body(tmp_path, monkeypatch, hanging: bool):
    """A procedural body prepared: the sample's A pose, or with its arms hanging against it."""
    if hanging:
        hang_arms(monkeypatch, HANGING)
    v, f, _ = sample_pkg.varied_mesh("A", sample_pkg.Proportions())
    mesh = tmp_path / "body.obj"
    mesh.write_text("\n".join([f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in v] + [f"f {a+1} {b+1} {c+1}" for a, b, c in f]) + "\n")
    return prepare_cached(mesh, tmp_path / "cache")


def _anatomies():
    """Anatomies of skeletons of different proportions: the sample walk and the CMU pirouette."""
    walk = walk_motion(1.75)
    asf = shared_path("motions", "cmu_pirouette.asf")
    pirouette = read_motion(asf, asf.with_suffix(".amc")).motion
    return [analyse_motion(m.skeleton, m, name) for m, name in ((walk, "walk.bvh"), (pirouette, "pirouette.asf"))]


def _same(a, b) -> None:
    """Two MeshLandmarks equal bit for bit."""
    assert a.points.keys() == b.points.keys()
    for k in a.points:
        assert a.points[k].tobytes() == b.points[k].tobytes(), k
    assert (a.confidence, a.notes, a.evidence, a.symmetry, a.scale_to_mesh) == \
        (b.confidence, b.notes, b.evidence, b.symmetry, b.scale_to_mesh)
    for role in a.chains:
        assert a.chains[role].tobytes() == b.chains[role].tobytes() and a.radii[role].tobytes() == b.radii[role].tobytes()


@pytest.mark.parametrize("hanging", [False, True])
def test_landmarks_of_a_rematch_are_a_fresh_fits(tmp_path, monkeypatch, hanging):
    prepared = _body(tmp_path, monkeypatch, hanging)
    first, second = _anatomies()
    ev = mesh_evidence(prepared)
    assert any(v.any() for v in ev.fused.values()) == hanging  # the hanging arms' path is the one taken
    assert hanging == any(v[-1] for v in ev.fused.values()) and all(
        (p.wrist is None) == (hanging and bool(ev.fused[arm][-1])) for p, (_, arm) in zip(ev.arms.values(), SIDE_ROLES.values()))
    find_landmarks(prepared, first)  # the evidence made for another motion first
    again = find_landmarks(prepared, second)
    assert mesh_evidence(prepared) is ev
    forget(prepared)
    _same(again, find_landmarks(prepared, second))
    assert mesh_evidence(prepared) is not ev


def test_evidence_is_read_only_and_arms_read_it_as_they_would_alone(tmp_path, monkeypatch):
    prepared = _body(tmp_path, monkeypatch, True)
    ev = mesh_evidence(prepared)
    leg = ev.legs["l"]
    for a in (*ev.chains.values(), *ev.radii.values(), ev.root_pt, leg.ankle.point, leg.arc, ev.arms["l"].shoulder.point,
              ev.arms["l"].rad, ev.arms["l"].bends):
        assert not a.flags.writeable
    for anatomy in _anatomies():
        for tag, (_, role) in SIDE_ROLES.items():
            args = (ev.chains[role], ev.radii[role], anatomy, tag, ev.root_pt[0])
            kw = {"fused": ev.fused.get(role), "contours": prepared.contours}
            alone, kept = arm_landmarks(*args, **kw), arm_landmarks(*args, **kw, profile=ev.arms[tag])
            assert alone[1] == kept[1]
            assert {k: (m.point.tobytes(), m.confidence, m.evidence) for k, m in alone[0].items()} == \
                {k: (m.point.tobytes(), m.confidence, m.evidence) for k, m in kept[0].items()}
