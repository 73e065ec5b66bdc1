"""ATTACH (seed section 2.6): skin weights, by bone heat within the body-part limits.

The stage's entry point: `skin_prepared` picks the method. Its rooms: body-part limits
(`lazyrig.skin.limits`), bone heat (`heat`), Gaussians (`gaussian`) smoothed over the surface
(`smoothing`), loose shells and transfer to the input vertices (`loose`), the weight tables
(`weights`), tuning (`thresholds`).

The cross-section contours say *which part of the body* a vertex belongs to (the role of its
candidate's chain: a leg contour's vertices may only follow leg bones and the pelvis, never the
other leg or a hanging arm next to the torso). Within those limits the weights are Blender's
automatic weights (bone heat, Baran and Popovic 2007): every vertex is heated by its nearest
bone, the distance penalised where the surface faces away from the bone, and the heat diffuses
over the surface, (L + M H) w_J = M H p_J with H = heat_c / d^2 (`skin_prepared_heat`). Influences
stay within one long skeleton link of each other (no leak across body segments), at most 4,
summing to 1; loose shells (clothes, eyes, hair) take the weights of the body they sit on
(`bind_loose_parts`). The working mesh is skinned and the weights carried to the input.

The previous method (Gaussians of the distance to each allowed bone with a width from the
contour's radius, smoothed over the surface; then a shell lying on one bone follows it rigidly,
`rigid`, and touching points of different shells share their weights, `bound.bind_loose_input`) is `skin_prepared_gaussian`, and still the default
of `skin_prepared` (`DEFAULT_SKIN_METHOD`; `lazyrig rig --skin heat` picks bone heat): bone heat
deforms far closer to the artists' rigs in bend poses, but on the fitted skeleton it agrees less
often with the artist's dominant segment on some bodies and takes 1.5 times as long on a
27k-face body, and a default does not trade one number for another (`bench/bench_skinning.py`).
"""
from __future__ import annotations

import numpy as np

from lazyrig.memo import remembered
from lazyrig.skin.weights import SkinWeights

SKIN_METHODS = ("gaussian", "heat")  # `skin_prepared` methods
KEPT_SKINS = 4  # skin weights kept per prepared mesh (the latest skeletons): a dense body's weights are ~10 MB each
DEFAULT_SKIN_METHOD = "gaussian"  # kept until bone heat is no worse on every number (see module docstring)
SKIN_VERSION = "skin-9"  # bump when the weights of a method change: cached weights made before are not served (skin-2: pieces hanging from the head; skin-3: grazing pieces free, hip joints on the pelvis trunk, the blend narrower inside a limb; skin-4: a palm piece with its fingers rigid on the hand, a chest piece off the arms, the shoulder blends at the arm's width; skin-5: a loose ball on a joint blends pole to pole, a hip ball follows the thigh, the flank that faces the arm counts the arm farther, torso labels reach the arm's root; skin-6: a body shell with parts modelled apart keeps its Gaussians outside the parts' contacts, a ball deeper in a limb blends by bone heat over its own surface, a free joint ball on a body of pieces rides on the bone above, head labels near an arm's root reach it too; skin-7: a stud (a rivet, a button, an eye) takes the weights of the surface it sits on; skin-8: the torso's labels follow a hip joint under a pelvis link; a joint ball pivots near its centre, a knee ball below a thigh on the pelvis and a shoulder ball by heat; a trunk piece of a body of pieces by heat over its own surface; on a coarse mesh a tie past a bent ankle's shin end leans to the foot; a loose shell reaching past the mid-plane on both sides (shorts) is never one side's piece, and is smoothed over its own faces; skin-9: the tie rule, equal kept weights lower joint first (slot order only))


def skeleton_key(joint_positions_work: np.ndarray, parents: np.ndarray, joint_roles: np.ndarray, method: str) -> tuple:
    """What the weights of one prepared mesh depend on: the fitted skeleton's exact positions,
    parents and roles, the method and SKIN_VERSION (not the motion's frames)."""
    arrays = (np.asarray(joint_positions_work, dtype=np.float64), np.asarray(parents, dtype=np.int64),
              np.asarray(joint_roles, dtype=np.int64))
    return ("skin", method, SKIN_VERSION) + tuple((a.shape, a.tobytes()) for a in arrays)


def skin_prepared(prepared, joint_positions_work: np.ndarray, parents: np.ndarray, joint_roles: np.ndarray,
                  method: str = DEFAULT_SKIN_METHOD) -> SkinWeights:
    """ATTACH: weights for every input vertex of `prepared` by `method` ("gaussian" or "heat");
    made once per (prepared mesh, fitted skeleton) in a process: a re-match whose skeleton
    lands where an earlier one did reuses them (a copy, so no caller shares arrays)."""
    if method not in SKIN_METHODS:
        raise ValueError(f"unknown skinning method {method!r}: use one of {', '.join(SKIN_METHODS)}")
    key = skeleton_key(joint_positions_work, parents, joint_roles, method)
    made = remembered(prepared, key, lambda: _skin(prepared, joint_positions_work, parents, joint_roles, method),
                      limit=KEPT_SKINS)
    return SkinWeights(joints=made.joints.copy(), weights=made.weights.copy(), labels=made.labels.copy(),
                       method=made.method)


def _skin(prepared, joint_positions_work: np.ndarray, parents: np.ndarray, joint_roles: np.ndarray,
          method: str) -> SkinWeights:
    """The weights made afresh by `method` (its modules imported here: a rig whose weights come
    from the skin cache does not load them)."""
    from lazyrig.skin.bound import bind_loose_input
    from lazyrig.skin.gaussian import skin_prepared_gaussian
    from lazyrig.skin.heat import skin_prepared_heat
    from lazyrig.skin.limits import rigid_extra_limbs

    if method == "heat":
        skin = skin_prepared_heat(prepared, joint_positions_work, parents, joint_roles)
    else:
        skin = skin_prepared_gaussian(prepared, joint_positions_work, parents, joint_roles)
        skin = bind_loose_input(prepared, skin, joint_positions_work, parents, joint_roles)  # rigid pieces; touching shells move together
    return rigid_extra_limbs(prepared, skin, np.asarray(joint_positions_work, dtype=np.float64), parents, joint_roles)
