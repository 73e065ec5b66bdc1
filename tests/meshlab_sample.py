"""Shared inputs for the MeshLab-side tests: the procedural sample, written once per sample
version into the temp folder (so the four test files do not each rebuild it)."""
from __future__ import annotations

import functools
import hashlib
import inspect
import tempfile
from pathlib import Path


@functools.lru_cache(maxsize=4)
def sample_files(pose: str = "T", height: float = 1.75) -> dict[str, Path]:
    """{"mesh", "motion", ...} of `lazyrig.sample.write_sample(dir, pose, height)`."""
    from lazyrig import sample

    version = hashlib.sha256(inspect.getsource(sample).encode()).hexdigest()[:12]
    folder = Path(tempfile.gettempdir()) / f"lazyrig_meshlab_sample_{version}_{pose}_{height}"
    done = folder / ".complete"
    if not done.exists():
        folder.mkdir(parents=True, exist_ok=True)
        sample.write_sample(folder, pose, height)
        done.write_text("ok")
    return {"mesh": folder / "mannequin.obj", "motion": folder / "walk.bvh", "joints": folder / "mannequin_joints.json"}
