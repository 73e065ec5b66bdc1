"""Points sampled along bones and each query point's distance to the nearest (the Gaussian
ATTACH re-fits its few mislabelled points against every bone with it), without scipy's k-d
tree unless this process has loaded it already."""
from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from lazyrig.mesh.nearest import brute_nearest_distance, kd_tree, tree_loaded
from lazyrig.skin.thresholds import SKIN_THRESHOLDS


def bone_samples(a: np.ndarray, b: np.ndarray) -> "BoneSamples":
    """Points sampled every SKIN_THRESHOLDS.bone_sampling along all bones."""
    length = np.linalg.norm(b - a, axis=1)
    n = np.maximum(2, np.ceil(length / SKIN_THRESHOLDS.bone_sampling).astype(np.int64) + 1)
    idx = np.repeat(np.arange(len(a)), n)
    ends = np.cumsum(n)
    t = np.arange(int(n.sum())) - np.repeat(ends - n, n)  # np.linspace(0, 1, k) of each bone, at once:
    t = t * np.repeat(1.0 / (n - 1), n)              # i * (1 / (k - 1)), the last 1.0: its bits
    t[ends - 1] = 1.0
    return BoneSamples(a[idx] + t[:, None] * (b - a)[idx])


@dataclass(frozen=True, eq=False)
class BoneSamples:
    """The points `data` (N, 3) along the bones, and each query point's distance to the nearest."""

    data: np.ndarray

    def nearest_distance(self, points: np.ndarray) -> np.ndarray:
        """(P,) distance to the nearest sample, as scipy's cKDTree.query gives it bit for bit (its
        squared distance summed x, y, z in that order, the least one exact in any order, one sqrt;
        only the distance is asked, so its ties do not matter): a new skeleton asks it of a few
        points, and loading scipy's k-d tree (with scipy.sparse, when the process has not) took
        longer than this brute force; when this process has the tree already (a preparation
        did), it is used (faster on many points)."""
        if tree_loaded():
            return self._tree.query(points)[0]
        return self.brute_force_distance(points)

    @functools.cached_property
    def _tree(self):
        """scipy's k-d tree of the samples (mesh.nearest.kd_tree), built once."""
        return kd_tree(self.data)

    def brute_force_distance(self, points: np.ndarray) -> np.ndarray:
        """nearest_distance without scipy: every sample's squared distance, a block at a time."""
        block = max(1, SKIN_THRESHOLDS.gaussian_block // max(len(self.data), 1))  # (points, samples) arrays of one block
        return brute_nearest_distance(points, self.data, block)
