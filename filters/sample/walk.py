"""The sample's walk (`walk.bvh`): a looping in-place walk cycle on a skeleton of its own
(22 joints plus 5 end sites, BVH-style names, centimetres, T-pose rest), unlike the ground
truth's 19 joints named "pelvis", "l_knee", ..."""
from __future__ import annotations

import numpy as np

from lazyrig.model.skeleton import Motion, Skeleton
from lazyrig.rotations import axis_rotation
from lazyrig.sample.body import ANKLE_Y, FOREARM, HAND, HIP_X, HIP_Y, KNEE_Y, SHOULDER_X, SHOULDER_Y, UPPER_ARM

WALK_SECONDS = 2.0
WALK_FPS = 30
WALK_NAMES = (
    "Hips", "Spine", "Spine1", "Spine2", "Neck", "Head",
    "LeftShoulder", "LeftArm", "LeftForeArm", "LeftHand",
    "RightShoulder", "RightArm", "RightForeArm", "RightHand",
    "LeftUpLeg", "LeftLeg", "LeftFoot", "LeftToeBase",
    "RightUpLeg", "RightLeg", "RightFoot", "RightToeBase",
)


def _walk_skeleton(height_cm: float) -> Skeleton:
    """A BVH-style T-pose skeleton (centimetres) with clavicles and end sites."""
    h = height_cm
    names = list(WALK_NAMES)
    par = {"Hips": None, "Spine": "Hips", "Spine1": "Spine", "Spine2": "Spine1", "Neck": "Spine2", "Head": "Neck"}
    pos = {
        "Hips": (0, 0.53, 0), "Spine": (0, 0.6, -0.01), "Spine1": (0, 0.67, -0.008), "Spine2": (0, 0.74, 0),
        "Neck": (0, 0.83, -0.004), "Head": (0, 0.885, 0.008),
    }
    for s, side in ((1, "Left"), (-1, "Right")):
        par.update({f"{side}Shoulder": "Spine2", f"{side}Arm": f"{side}Shoulder", f"{side}ForeArm": f"{side}Arm",
                    f"{side}Hand": f"{side}ForeArm", f"{side}UpLeg": "Hips", f"{side}Leg": f"{side}UpLeg",
                    f"{side}Foot": f"{side}Leg", f"{side}ToeBase": f"{side}Foot"})
        pos.update({
            f"{side}Shoulder": (s * 0.025, 0.80, 0.01), f"{side}Arm": (s * SHOULDER_X, SHOULDER_Y, 0),
            f"{side}ForeArm": (s * (SHOULDER_X + UPPER_ARM), SHOULDER_Y, 0),
            f"{side}Hand": (s * (SHOULDER_X + UPPER_ARM + FOREARM), SHOULDER_Y, 0),
            f"{side}UpLeg": (s * HIP_X, HIP_Y, 0), f"{side}Leg": (s * HIP_X, KNEE_Y, 0.008),
            f"{side}Foot": (s * HIP_X, ANKLE_Y, -0.008), f"{side}ToeBase": (s * HIP_X, 0.014, 0.085),
        })
    ends = {"Head": (0, 1.0, 0.008), "LeftHand": (SHOULDER_X + UPPER_ARM + FOREARM + HAND, SHOULDER_Y, 0),
            "RightHand": (-(SHOULDER_X + UPPER_ARM + FOREARM + HAND), SHOULDER_Y, 0),
            "LeftToeBase": (HIP_X, 0.0, 0.14), "RightToeBase": (-HIP_X, 0.0, 0.14)}
    world = {n: np.array(pos[n], float) * h for n in names}
    parents = [-1 if par[n] is None else names.index(par[n]) for n in names]
    offsets = [world[n] - (world[par[n]] if par[n] else 0.0) for n in names]
    flags = [False] * len(names)
    for parent, p in ends.items():
        names.append(f"{parent}_End")
        parents.append(names.index(parent))
        offsets.append(np.array(p, float) * h - world[parent])
        flags.append(True)
    return Skeleton(tuple(names), np.array(parents), np.array(offsets), np.array(flags))


def walk_motion(height: float) -> Motion:
    """A looping in-place walk cycle (2 s, 30 fps): hip swing with knee bend in swing, ankle
    roll, counter-swinging arms hanging from the T-pose rest, pelvis bob, sway and twist.
    The left leg is forward at a quarter cycle, the right at three quarters."""
    skel = _walk_skeleton(height * 100.0)
    n_frames = int(round(WALK_SECONDS * WALK_FPS))
    phase = np.arange(n_frames) / n_frames  # frame n_frames would equal frame 0: loops
    w = 2.0 * np.pi * phase
    rot = np.tile(np.eye(3), (n_frames, skel.n_joints, 1, 1))
    idx = {n: i for i, n in enumerate(skel.names)}
    deg = np.radians
    for side, s, lag in (("Left", 1.0, 0.0), ("Right", -1.0, 0.5)):
        leg = w - 2 * np.pi * lag
        hip_flex = deg(21.0) * np.sin(leg)  # forward at +quarter phase
        knee = deg(5.0) + deg(40.0) * np.clip(np.cos(leg), 0, None) ** 2  # bent in mid-swing
        rot[:, idx[f"{side}UpLeg"]] = axis_rotation("X", -hip_flex)
        rot[:, idx[f"{side}Leg"]] = axis_rotation("X", knee)
        # Foot kept about level (pitch cancels hip and knee), toes lifted a little in swing.
        rot[:, idx[f"{side}Foot"]] = axis_rotation("X", hip_flex - knee - deg(6.0) * np.clip(np.cos(leg), 0, None))
        arm = w - 2 * np.pi * (lag + 0.5)  # arms counter-swing
        swing = deg(18.0) * np.sin(arm)
        rot[:, idx[f"{side}Shoulder"]] = axis_rotation("Z", np.full(n_frames, -s * deg(4.0)))
        rot[:, idx[f"{side}Arm"]] = axis_rotation("X", -swing) @ axis_rotation("Z", np.full(n_frames, -s * deg(76.0)))
        elbow = deg(14.0) + deg(10.0) * np.clip(np.sin(arm), 0, None)
        rot[:, idx[f"{side}ForeArm"]] = axis_rotation("Y", -s * elbow)
    twist = deg(5.0) * np.sin(w)
    sway = deg(3.0) * np.sin(w)
    rot[:, idx["Hips"]] = axis_rotation("Y", twist) @ axis_rotation("Z", sway)
    rot[:, idx["Spine1"]] = axis_rotation("Y", -0.8 * twist)
    rot[:, idx["Spine2"]] = axis_rotation("Y", -0.5 * twist) @ axis_rotation("X", np.full(n_frames, deg(3.0)))
    rot[:, idx["Neck"]] = axis_rotation("Y", 0.3 * twist)
    root = np.tile(skel.offsets[0], (n_frames, 1))
    root[:, 0] += 0.012 * height * 100.0 * np.sin(w)  # sway over the stance foot
    # Pelvis bob: lower the hips so that the lower ankle stays at its rest height (the stance
    # foot on the floor); the hips dip when the legs are spread, rise at mid-stance.
    flat = Motion(skel, 1.0 / WALK_FPS, root, rot)
    ankles = [idx["LeftFoot"], idx["RightFoot"]]
    lowest = flat.world_positions()[:, ankles, 1].min(axis=1)
    root[:, 1] -= lowest - skel.rest_positions[ankles, 1].min()
    return Motion(skel, 1.0 / WALK_FPS, root, rot)

