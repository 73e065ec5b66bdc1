"""What MATCH keeps per prepared mesh for a re-match (the chains' segments for the nearest chain
point, the seed's sorted candidate pools) gives the fit a fresh mesh gives, and is made once."""
from __future__ import annotations

import numpy as np

from lazyrig.fit.landmark import MeshLandmarks
from lazyrig.fit.landmarks import find_landmarks, mesh_evidence
from lazyrig.fit.match import fit_skeleton, seed_candidates, seed_pool
from lazyrig.fit.motion_anatomy import analyse_motion
from lazyrig.formats.motion_io import read_motion
from lazyrig.memo import forget, kept
from lazyrig.sample import walk_motion

from conftest import shared_path
from test_landmarks_memo import _body


def test_a_rematch_fits_as_a_fresh_mesh(tmp_path, monkeypatch):
    prepared = _body(tmp_path, monkeypatch, False)
    asf = shared_path("motions", "cmu_pirouette.asf")
    walk, pirouette = walk_motion(1.75), read_motion(asf, asf.with_suffix(".amc")).motion
    first, second = (analyse_motion(m.skeleton, m, "m") for m in (walk, pirouette))
    fit_skeleton(prepared, walk.skeleton, anatomy=first)  # the memos made for another motion first
    ev = mesh_evidence(prepared)
    marks = find_landmarks(prepared, second)
    assert marks.segments is ev.segments is not None  # laid out once per mesh, not per fit
    pool = seed_pool(prepared, int(second.roles[0]), 0)
    assert kept(prepared, ("seed_pool", int(second.roles[0]), 0)) is pool
    seeds = seed_candidates(prepared, second)
    plain = MeshLandmarks(points=marks.points, confidence=marks.confidence, chains=marks.chains, radii=marks.radii,
                          scale_to_mesh=marks.scale_to_mesh)  # segments made afresh from the chains
    pts = np.concatenate([np.stack(list(marks.points.values())), np.random.default_rng(0).normal(size=(50, 3))])
    assert all(a.tobytes() == b.tobytes() for a, b in zip(marks.nearest_chain_point(pts), plain.nearest_chain_point(pts)))
    again = fit_skeleton(prepared, pirouette.skeleton, anatomy=second)
    forget(prepared)
    fresh = fit_skeleton(prepared, pirouette.skeleton, anatomy=second)
    assert seed_candidates(prepared, second).tolist() == seeds.tolist()
    for name in ("positions", "matched", "candidate", "confidence", "pulled_inside"):
        assert getattr(again, name).tobytes() == getattr(fresh, name).tobytes(), name
