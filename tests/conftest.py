"""Shared fixtures: the project's own sample data and, when present, ../shared/data."""
from __future__ import annotations

import json
import os
import shutil
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("LAZYRIG_SHARED_DATA", REPO.parent / "shared" / "data"))
JS = REPO / "tests" / "js"  # the JavaScript consumers (gltf-validator, three.js pages)


def validate_gltf(paths, timeout: float = 600) -> list[dict]:
    """Khronos glTF validator reports (tests/js/validate.mjs, one node process for all `paths`);
    skips when node or the validator is not installed."""
    if shutil.which("node") is None or not (JS / "node_modules" / "gltf-validator").is_dir():
        pytest.skip("node or gltf-validator not installed (run .ci/install_consumers)")
    out = subprocess.run(["node", str(JS / "validate.mjs"), *map(str, paths)], capture_output=True, text=True,
                         timeout=timeout, check=True)
    return [json.loads(line) for line in out.stdout.splitlines() if line.strip()]


def shared_path(*parts: str) -> Path:
    """Path inside ../shared/data; skips the test cleanly when the data set is absent."""
    path = SHARED.joinpath(*parts)
    if not path.exists():
        pytest.skip(f"shared data not available: {path}")
    return path


def shared_bodies_with_gt() -> list[str]:
    """Names of shared bodies that have a ground-truth skeleton (empty when absent)."""
    root = SHARED / "meshes"
    if not root.is_dir():
        return []
    return sorted(p.name for p in root.iterdir() if (p / "skeleton_gt.json").exists())


def shared_motions() -> list[str]:
    """Motion files in ../shared/data/motions (BVH and ASF; AMC is paired with ASF)."""
    root = SHARED / "motions"
    if not root.is_dir():
        return []
    return sorted(p.name for p in root.iterdir() if p.suffix.lower() in (".bvh", ".asf"))


@pytest.fixture(scope="session")
def artifacts_dir() -> Path:
    """Folder for test artifacts (screenshots, logs) kept after the run."""
    path = REPO / "artifacts"
    path.mkdir(exist_ok=True)
    return path


@pytest.fixture(scope="module")
def private_cache(tmp_path_factory):
    """Preparations go to a module-private cache (worker processes inherit the variable)."""
    mp = pytest.MonkeyPatch()
    mp.setenv("LAZYRIG_CACHE_DIR", str(tmp_path_factory.mktemp("cache")))
    yield
    mp.undo()


@pytest.fixture(scope="module")
def sample_fit(tmp_path_factory):
    """The procedural A-pose sample prepared (in a private cache) and its walk fitted: (prepared, fit)."""
    from lazyrig.fit.match import fit_skeleton
    from lazyrig.formats.motion_io import read_motion
    from lazyrig.mesh.prepare import prepare_cached
    from lazyrig.sample import write_sample

    d = tmp_path_factory.mktemp("sample")
    paths = write_sample(d, pose="A")
    prepared = prepare_cached(paths["mesh"], d / "cache")
    lm = read_motion(paths["motion"])
    fit = fit_skeleton(prepared, lm.motion.skeleton, lm.motion, lm.path)
    return prepared, fit
