"""Tuning of SEMANTICS and MATCH (`FIT_THRESHOLDS`), one documented field per number.

Units: on the motion side (semantics, motion anatomy) fractions of the skeleton's size H (its
extent along up); on the mesh side (landmarks, match) body heights of the working frame;
otherwise as each comment says.
"""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class FitThresholds:
    """Tuning of SEMANTICS and MATCH, in body-height (mesh) or skeleton-size H (motion) units unless said otherwise."""

    # --- semantics (fractions of H)
    facing_oc_min: float = 0.02  # the seed's OC is a facing cue only when its horizontal part is this long
    facing_feet_min: float = 0.01  # the feet's mean direction is a facing cue only when this long
    facing_mass_min: float = 0.002  # the joints' front/back asymmetry is a facing cue only when this long
    feet_band: float = 0.12  # leaves within this of the lowest joint are chain ends on the floor (feet)
    foot_rise: float = 0.03  # a foot's last segment: from the leaf back to the first joint this far above it
    foot_slope: float = 0.5  # horizontal run / rise at least this: a foot, not a shin
    z_up_cos: float = 0.9  # |up . Z| above this: a Z-up file, whose convention faces -Y
    side_abs_tol: float = 0.0025  # a subtree within this of its parent's sagittal plane is middle
    side_rel_tol: float = 0.05  # ... or within this fraction of its reach from the parent
    tie_tol: float = 1e-6  # leaf distances equal within this are a tie (broken by up, front, left)
    collision_tol: float = 0.01  # Distances (fractions of a chain) this close collide (Theorem 1 check)
    mirror_coarse_step_deg: float = 5.0  # degrees: the mirror plane's normal is searched in these steps ...
    mirror_fine_step_deg: float = 0.5  # ... then in these steps within one coarse step of the best
    rest_min_upright: float = 0.6  # a standing pose is at least this tall against its horizontal span
    feet_below_fork: float = 0.3  # two feet part at least this (of the height) below their branch point
    feet_level: float = 0.15  # ... and lie within this (of the height) of each other
    mean_pose_max_frames: int = 240  # frames (evenly spread) averaged into a mean pose: enough for a neutral stance

    # --- motion anatomy (fractions of the skeleton's size H)
    min_humanoid_joints: int = 8  # joints: fewer cannot make two legs, two arms and a spine
    foot_height_max: float = 0.2  # a foot's end effector lies within this of the lowest joint
    hips_above_feet: float = 0.25  # the legs' common joint (the hips) sits at least this above the feet
    arm_above_hips: float = 0.08  # an arm leaves the middle chain at least this above the hips ...
    arm_min_reach: float = 0.15  # ... and reaches at least this far (arc) from there
    zero_bone: float = 1e-6  # bones shorter than this are zero-length (helper joints)
    down_cos: float = 0.75  # a leg segment runs down when its direction's cosine with -up exceeds this
    hip_search_frac: float = 0.3  # the hip joint lies within this fraction of the leg (fork to ankle)
    anatomy_hip_lateral: float = 0.055  # motion anatomy: a hip joint's lateral offset from the hips
    leg_min_length: float = 0.25  # hip to ankle shorter than this shows no knee in the downward run
    knee_frac_min: float = 0.3  # the knee lies between this ...
    knee_frac_max: float = 0.7  # ... and this fraction of the hip-to-ankle arc
    bone_merge_deg: float = 12.0  # degrees: segments bending less than this are one bone (twist joints)
    leg_min_bone: float = 0.1  # thigh and shin are each at least this long
    reach_decimals: int = 9  # decimals a hand's reach is rounded to when pairing left and right hands
    elbow_fraction: float = 0.69  # the elbow joint sits about this fraction of the arc from attachment to wrist
    anatomy_shoulder_lateral: float = 0.105  # motion anatomy: a shoulder joint's lateral offset from the arm's attachment
    shoulder_lateral_weight: float = 10.0  # weight of the lateral offset's misfit against the log arm-ratio misfit
    upper_to_forearm: float = 1.2  # a motion's upper arm is about this times its forearm
    score_decimals: int = 6  # decimals the shoulder score is rounded to (ties go to the nearer joint)
    same_axis_cos: float = 0.999  # an up candidate this aligned with an earlier one is the same
    feet_facing_reach: float = 0.06  # feet facing: from this far (arc) up each low chain end to its end
    feet_facing_min: float = 0.01  # ... a summed horizontal direction shorter than this is unclear


FIT_THRESHOLDS = FitThresholds()
