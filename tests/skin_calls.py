"""The `gaussian.skin_vertices` calls of one shared body's skin, captured for tests that replay them."""
from __future__ import annotations

import sys
from pathlib import Path

from conftest import shared_path


def captured_skin_calls(body: str = "makehuman_base", motion: str = "cmu_pirouette.asf") -> list[tuple[tuple, dict]]:
    """(args, kwargs) of every skin_vertices call while `body` is rigged on `motion` (bench_rig's online
    steps: a fitted skeleton, as a user's rig); skipped cleanly when the shared data is absent."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))
    import bench_rig
    import lazyrig.skin.gaussian as gaussian
    from lazyrig.mesh.prepare import prepare_mesh

    prepared = prepare_mesh(shared_path("meshes", body, "mesh.obj"))
    calls = []
    orig = gaussian.skin_vertices
    gaussian.skin_vertices = lambda *a, **k: calls.append((a, k)) or orig(*a, **k)
    try:
        bench_rig.online(prepared, bench_rig.read(shared_path("motions", motion)))
    finally:
        gaussian.skin_vertices = orig
    return calls
