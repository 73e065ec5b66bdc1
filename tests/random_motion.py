"""A random motion on a given joint tree, shared by the tests of COMPUTE_TRANS's batched passes."""
from __future__ import annotations

import numpy as np

from lazyrig.model.skeleton import Motion, Skeleton
from lazyrig.rotations import axis_angle_to_matrix


def random_motion(rng, parents: np.ndarray, frames: int, animated: bool) -> Motion:
    """A random motion of the tree `parents`; with `animated`, every joint's translation moves."""
    n = len(parents)
    skel = Skeleton(tuple(f"j{i}" for i in range(n)), parents, rng.normal(size=(n, 3)), np.zeros(n, bool))
    rot = axis_angle_to_matrix(rng.normal(size=(frames, n, 3)), rng.uniform(-3, 3, size=(frames, n)))
    root = rng.normal(size=(frames, 3))
    trans = None
    if animated:
        trans = skel.offsets + rng.normal(scale=0.1, size=(frames, n, 3))
        trans[:, 0] = root
    return Motion(skel, 1 / 30, root, rot, trans)
