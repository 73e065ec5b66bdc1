"""COMPUTE_TRANS's frames on disk, beside the mesh cache (`pipeline.online_cache`'s rules).

A cached rig (mesh, motion reading and skin weights from the cache) still retargeted every
frame of the first motion: on the 2,752-frame CMU walk the largest step left of a cached
command. Here it is one more entry:

  retarget-KEY.arrays  the first motion's local rotations (F, J, 4) and translations (F, J, 3)
                       on the fitted skeleton and the motion-to-mesh scale, as
                       `pipeline.assemble.retarget_motion` gives them; keyed by the prepared mesh
                       (the mesh cache's key, faces used, vertex count) and the source's path
                       (the exported surface the feet stand on), the motion (its bytes' sha256,
                       its path and AMC's), the fitted skeleton's exact positions, parents and
                       roles, the fit's mesh scale and the skinning method (the weights the feet
                       are posed with: determined by the mesh, that skeleton and the method).

Every input of the retarget is among those, so a hit gives the bits a miss makes. Further
motions of a run (one clip each) are retargeted as before; clip options apply after it.
"""
from __future__ import annotations

import numpy as np

from lazyrig.pipeline.online_cache import find_entry, keep_entry, mesh_fields, motion_fields, skeleton_digest

KIND = "retarget"  # the entry's kind: retarget-KEY.arrays (`cache_limit.ENTRY_NAME` matches it)


def _fields(prepared, loaded, fit, skin_method: str, face_budget: int) -> dict:
    """What the first motion's retarget depends on (see the module's docstring)."""
    return {**mesh_fields(prepared, face_budget), "path": str(prepared.source_path), **motion_fields(loaded),
            "skeleton": skeleton_digest(fit, skin_method), "scale_to_mesh": float(fit.landmarks.scale_to_mesh).hex(),
            "method": skin_method}


def cached_pose(prepared, loaded, fit, skin_method: str, face_budget: int,
                cache_dir=None) -> tuple[tuple[np.ndarray, np.ndarray, float] | None, str]:
    """((rotations, translations, scale), "hit") from the cache, or (None, "miss")."""
    found = find_entry(cache_dir, KIND, _fields(prepared, loaded, fit, skin_method, face_budget))
    if found is None:
        return None, "miss"
    arrays, meta = found
    try:
        rot, trans, scale = arrays["rotations"], arrays["translations"], float.fromhex(meta["scale"])
    except (KeyError, TypeError, ValueError):  # a damaged entry: made again
        return None, "miss"
    frames, joints = loaded.motion.n_frames, len(fit.parents)
    if rot.shape != (frames, joints, 4) or trans.shape != (frames, joints, 3):
        return None, "miss"
    return (rot, trans, scale), "hit"


def save_pose(prepared, loaded, fit, skin_method: str, face_budget: int, pose: tuple, cache_dir=None) -> None:
    """After a miss, the retarget's frames and scale written to the cache."""
    rot, trans, scale = pose
    keep_entry(cache_dir, KIND, _fields(prepared, loaded, fit, skin_method, face_budget),
               {"rotations": np.asarray(rot), "translations": np.asarray(trans)}, {"scale": float(scale).hex()})
