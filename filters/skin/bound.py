"""Loose shells bound to the body for weights made on the input mesh (the default Gaussians):
clothes, eyes and face parts take the weights of the body they touch (`bind_loose_input`)."""
from __future__ import annotations

import numpy as np

from lazyrig.skin.heat import bone_distance
from lazyrig.skin.limits import joint_reach, within_reach
from lazyrig.skin.loose import bind_loose_parts, shells
from lazyrig.skin.weights import SkinWeights


def bind_loose_input(prepared, skin: SkinWeights, joint_positions_work: np.ndarray, parents: np.ndarray) -> SkinWeights:
    """`bind_loose_parts` on the input mesh: every shell after the largest takes the weights of
    the larger shells' surface it touches or sits in, so touching shells move together."""
    pts = prepared.frame.to_working(prepared.input_vertices)
    faces = np.asarray(prepared.input_faces, dtype=np.int64)
    shell = shells(pts, faces)
    if len(shell) == 0 or shell.max() == 0:
        return skin
    parents = np.asarray(parents, dtype=np.int64)
    jp = np.asarray(joint_positions_work, dtype=np.float64)
    reach = joint_reach(parents, jp)
    joints, weights = bind_loose_parts(pts, faces, skin.joints, skin.weights, len(parents), shell, reach,
                                       bone_distance(pts, parents, jp))
    joints, weights = within_reach(joints, weights, reach)
    return SkinWeights(joints=joints, weights=weights, labels=skin.labels, method=skin.method)
