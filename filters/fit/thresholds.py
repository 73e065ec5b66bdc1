"""Tuning of SEMANTICS and MATCH (`FIT_THRESHOLDS`), one documented field per number.

Units: on the motion side (semantics, motion anatomy) fractions of the skeleton's size H (its
extent along up); on the mesh side (landmarks, match) body heights of the working frame;
otherwise as each comment says.
"""
from __future__ import annotations

from lazyrig.records import frozen_record


@frozen_record  # not a frozen dataclass: its generated methods cost import time (lazyrig.records)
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
    tilt_twin_apart: float = 0.01  # structural twins closer than this (of the pose's size) give no mirror normal
    tilt_min_twins: int = 4  # twin joint pairs standing apart (two limbs of two joints) before a left-right axis is read
    tilt_named: float = 8.0  # degrees off every axis to name a refused rest pose tilted (shared files 0-3.8, rolled copies 20)
    feet_facing_reach: float = 0.06  # feet facing: from this far (arc) up each low chain end to its end
    feet_facing_min: float = 0.01  # ... a summed horizontal direction shorter than this is unclear

    # --- mesh landmarks (body heights of the working frame)
    hips_above_crotch: float = 0.045  # the hip joints' line sits this far above the crotch
    hips_below_root: float = 0.03  # no crotch seen: the hips this far below the candidate skeleton's root
    hip_below_hips: float = 0.015  # the hip joints sit this far below the hips
    thigh_top_below_hip: float = 0.05  # no crotch on a leg: its thigh is read from this far below the hip's height
    thigh_band: float = 0.12  # the thigh's axis is fitted through the leg contours this far below its top
    flat_axis: float = 1e-6  # a thigh axis rising less than this (per unit length) is flat
    hip_fallback_lateral: float = 0.75  # no thigh seen: the hip this fraction of the way out to the first leg contour
    thigh_top_radius: float = 0.75  # x the leg's median contour radius: the first contour this wide tops the thigh
    crotch_apex_min: float = 0.02  # the surface straight above the hips, between the legs, is the crotch when it lies
    # this far below the thigh tops (their first contours can run up a hip's side: 0.02-0.06 on low-poly bodies;
    # closer, they sit at the crotch line, where the offsets below were set) ...
    crotch_apex_reach: float = 0.08  # ... up to this far: further down the ray met something between the legs (a
    # robot's parts, a dress)
    crotch_max_drop: float = 0.16  # a thigh top further than this below the leg chain's start is no crotch
    ankle_min_height: float = 0.025  # the ankle's contour lies above this height ...
    ankle_max_height: float = 0.14  # ... and below this one
    ankle_fallback_height: float = 0.06  # no low leg contour: the ankle at this height on the leg chain
    ankle_hidden_gap: float = 0.045  # between the last leg contour and the foot's turn: more is a boot
    ankle_turn_gap: float = 0.004  # ... less than this, the lowest contour lies on the turn itself and cuts the foot's
    # top: the ankle is the contour above (gdquest_gdbot 0.001, its artist's ankle 0.007 above; every other shared body
    # 0.007-0.038, whose contours stop on the shin)
    shin_axis_skip: float = 0.005  # the ankle's front-back place: on the line through the shin's contour centres from
    # this far above it (the ankle contour itself excluded) ...
    shin_axis_reach: float = 0.05  # ... over this much more (five limb steps: the shin's own slant, not the calf's bulge)
    shin_axis_spread: float = 0.15  # ... through contours within this fraction of their median radius (a cut through
    # the foot's block above a low ankle contour is 0.24 wider on test_mechanical_limbs' robot; shins taper 0.04 a step)
    ankle_heel_step: float = 1.27  # a low leg contour this x wider than the one above it (one limb_step, 0.01, higher)
    # has cut into the heel: the ankle is above it (such cuts widen 1.31-1.32 x a step on the mannequins and
    # quaternius_female; shins that run down to the ankle widen at most 1.23 x: kenney_zombie, quaternius_male)
    ankle_heel_widen: float = 1.53  # ... or this x wider than the shin's narrowest contour within ankle_heel_reach above
    # it (cuts that widen into the heel a little each step: sintel's right leg 1.61-1.95 below its artist's ankle,
    # while every shared body's ankle contour is at most 1.45 x: sintel's left; makehuman, kenney_zombie 1.30-1.40)
    ankle_heel_reach: float = 0.08  # ... over this much of the shin (eight limb steps: up past the ankle's bones)
    foot_turn_window: float = 0.03  # length of chain over which the foot's turn is judged
    foot_turn_steepness: float = 1.5  # descent / horizontal run above which the chain still runs down the shin
    foot_turn_min_descent: float = 0.3  # ... and descends at least this fraction of the window
    hem_probe: float = 0.03  # above the legs' join where the joined section is measured
    hem_section_ratio: float = 3.5  # a pelvis is at most ~3x a leg's radius across; a skirt's bell is wider
    hem_drop: float = 0.12  # a crotch this far below the motion's hips : shoulders proportion is a hem
    # (bodies' own crotches lie within ~0.11 of it, over every shared motion)
    # shoulder (session 13, measured on every shared body with an artist's skeleton): where the arm's skin runs on into the
    # torso's the artists' shoulder lies 0.35-0.90 (median ~0.7) first-contour radii medial of that contour's centre (cesium,
    # riggedfigure 0.017 too far out by the prior); where the arm is modelled apart, 0.5 in to 0.3 out (quaternius, mannequiny).
    # A rule of 0.8 radii medial for a joined arm fixed riggedfigure (b) L1 0.159 -> 0.147 (the artist's own shoulders: 0.147)
    # but moved kenney_zombie (its artist at 0.46) 0.0171 -> 0.0184 and the T sample's shoulder 0.050 -> 0.063: not kept
    # (sintel's (b) agreement 95.1 -> 94.9 % with it, 95.0 % with the artist's own shoulders: the skinning's, not the fit's)
    shoulder_back_radii: float = 1.0  # shoulder: back along the upper-arm axis from the first arm contour, in its radii
    shoulder_axis_reach: float = 0.08  # the upper arm's axis: from the first arm contour to this far along the chain
    landmark_shoulder_lateral: float = 0.1  # mesh landmark: a shoulder sits about this far off the mid-plane
    shoulder_prior_reach: float = 0.1  # ... searched on the arm chain up to this far past its first contour
    arm_inward_steady: float = 1.3  # cuts across the arm continue its first contour inward while each is within this x
    # the radius of the one outward of it (sophia's arm inside her sleeve: 0.031 -> 0.026 over 16 planes, each step
    # <= 1.05; gdbot's elbow connector past its upper arm's piece drops 0.022 -> 0.014, 1.6 x, and ends the run)
    sleeve_plane: float = 0.001  # loops whose centroids lie this close along their planes' normal share one cutting plane
    # (the planes across the arms are 0.005 apart)
    arm_inward_gap: float = 0.012  # ... and lies at most this inward of it (the planes across the arms are 0.005 apart:
    # two planes missed end the run)
    arm_inward_min: float = 0.025  # ... over at least this (a sleeve is a tube: sophia's run 0.055 long; one loop of a
    # chest beside the armpit enclosed quaternius_female's right arm 0.010 inward)
    rod_ratio: float = 0.4  # a limb whose first `rod_reach` of contours is under this x its median radius starts with
    # a thin rod (a mechanical pivot: robots, jointed dolls); anatomical limbs start at 0.75-1.6 x, gdbot's pieces 0.53+
    rod_reach: float = 0.04  # ... measured over this arc length from the first contour
    rod_end_growth: float = 1.5  # the rod ends at the first contour this x wider than the rod's median radius; past it
    ball_growth: float = 0.05  # ... a ball's centre is where the widening slows below this a section (its equator;
    # a shell swallowing the ball widens on) ...
    ball_reach_rods: float = 6.0  # ... within this many rod radii of the rod's end (a ball is ~3 rods in radius: the
    # robot's centre 2 past, a doll's 4); else the pivot is the rod's end (it opens into a cone)
    wrist_search_from: float = 0.3  # the wrist's narrowing is searched from this fraction of the way to the hand
    wrist_beyond_radii: float = 0.8  # the wrist joint lies this many contour radii beyond the narrowest contour
    wrist_rise: float = 1.3  # one contour (limb_step, 0.01) this x wider than the one before it, past the forearm's
    # narrowest, is the hand opening at a wrist's seam: the wrist is there (the mannequins' seams 1.35-1.69; forearms
    # widening gradually into a hand 1.15-1.28 a step: makehuman_base, quaternius_female, riggedfigure, sintel)
    wrist_rise_reach: float = 0.06  # ... within this past the smoothed narrowest (the mannequins' seams 0.030-0.050;
    # thumbs and fingers parting 0.072-0.10 further on: kenney_zombie, gdquest_sophia, makehuman_base)
    fused_hand_share: float = 0.35  # an arm fused with the body whose free part is shorter than this share of the
    # shoulder-to-tip chain holds only the hand there (a hand is about a quarter of the arm): the wrist is where it leaves the body
    fused_hand_share_min: float = 0.15  # a hand lying against the body: the motion's hand share of the arm, kept within
    fused_hand_share_max: float = 0.35  # ... these (Drillis & Contini: 0.25; chibi hands larger; end sites may be short)
    wrist_deeper: float = 0.12  # a later narrowing this much narrower than the first pick is the true wrist ...
    hand_widens: float = 0.12  # ... when the arm widens again beyond it by this fraction (the hand); a
    # forearm's muscle bulge can be wider than a flat hand, so "widest contour = hand" picks the elbow
    cuff_bulge: float = 1.6  # a forearm part this x wider than the forearm's narrowest contour is a cuff/gauntlet ...
    cuff_taper: float = 0.1  # ... when it tapers by at least this fraction of its width ...
    cuff_hand_keep: float = 0.9  # ... into a hand whose contours stay at least this x the taper's end ...
    cuff_hand_min_length: float = 0.05  # ... for at least this long (a big round hand tapers to its tip instead)
    forearm_piece_length: float = 0.05  # a rigid forearm piece is at least this long ...
    forearm_piece_spread: float = 0.1  # ... with contour radii within this fraction of their median ...
    connector_ratio: float = 0.5  # ... entered from an elbow connector at most this x its radius
    piece_min_cover: float = 0.8  # the piece's contours span at least this fraction of its length
    piece_max_bend_deg: float = 15.0  # degrees: a rigid piece bends less than this along its length
    connector_max_reach: float = 0.03  # the connector lies within this before the piece
    connector_min_length: float = 0.02  # a connector shorter than this (one thin contour) is noise
    bend_window: float = 0.035  # arc length before and after a point over which the arm chain's bend is measured
    elbow_bend_lo: float = 0.25  # the elbow's bend is searched from this fraction of shoulder -> wrist ...
    elbow_bend_hi: float = 0.75  # ... to this one
    elbow_min_bend_deg: float = 8.0  # degrees: an arm chain bending less than this has no visible elbow bend
    elbow_narrow_lo: float = 0.3  # the elbow's narrowing is searched from this fraction of shoulder -> wrist ...
    elbow_narrow_hi: float = 0.7  # ... to this one
    elbow_narrow_margin: float = 0.15  # ... and counts only this fraction of that window away from its ends
    narrow_snap: int = 2  # an elbow's narrowing sits at the narrowest contour within this many of the smoothed minimum
    # (`smooth`'s own half-width: a lopsided dip moves the smoothed minimum up to that far off its deepest contour)
    narrow_snap_steady: float = 1.5  # ... among radii varying at most this much (widest / narrowest): every shared body's at most
    # 1.42 (the snapped ones 1.03-1.22), a rod entering a joint ball 2.7 (test_mechanical_limbs), where the smoothed pick sits at the ball
    elbow_narrow_min_conf: float = 0.55  # a narrowing at least this pronounced is clear (not just a taper)
    elbow_frac_min: float = 0.45  # upper arm / (upper arm + forearm) of real and stylised bodies ...
    elbow_frac_max: float = 0.62  # ... a motion's ratio outside it counts a clavicle or a hand bone into the arm
    arm_ratio_max: float = 1.8  # fitted upper arm : forearm beyond this x the bounded motion proportion (either
    # way): the elbow or the wrist is off (stylised arms stay within ~1.5x)
    narrow_ref_percentile: int = 80  # percentile of a window's radii a narrowing's drop is measured against
    neck_drop: float = 0.55  # neck: first contour above the shoulders narrower than this x the widest
    neck_axis_band: float = 0.03  # either side of the neck whose contour centres set its x, z
    neck_above_hips: float = 0.1  # torso contours for the neck start this far above the hips
    neck_above_arms: float = 0.03  # ... and the shoulders' widest contour lies at most this above the arm attachments
    neck_top_default: float = 0.9  # the arm attachments' height when no arm chain exists
    neck_fallback_rise: float = 0.3  # no arm chain either: the neck this far above the hips
    head_fallback_rise: float = 0.12  # no head contour: the head's top this far above the neck
    head_base_reach: float = 0.5  # the head's base (skull on the neck) is sought in this share of neck -> head top ...
    head_base_widening: float = 1.25  # ... at the first contour above the neck's narrowest wider than this x it
    pair_agree: float = 0.03  # mirrored left and right fits closer than this are one reading, averaged

    # --- confidences of mesh landmarks (in [0, 1]: evidence seen directly > a fixed offset > a proportion)
    c_prior_offset: float = 0.5  # a landmark set by a fixed offset from evidence (hips above the crotch, hip
    # joints at the hips' height): weaker than a landmark seen directly
    c_hidden_crotch: float = 0.35  # hips placed by proportion (the crotch is hidden)
    c_hips_root: float = 0.4  # hips below the candidate root (no crotch seen)
    c_hip_fallback: float = 0.35  # a hip placed toward the first leg contour (no thigh seen)
    c_knee: float = 0.6  # a knee halfway between hip and ankle
    c_joint_ball: float = 0.7  # a knee or elbow at the ball ending a thin rod (a mechanical pivot)
    c_ankle_contour: float = 0.7  # an ankle on its own contour
    c_ankle_hidden: float = 0.5  # an ankle between the last leg contour and the foot's turn
    c_ankle_fallback: float = 0.3  # an ankle at a fixed height
    c_toe: float = 0.5  # a toe at the leg chain's end
    c_shoulder: float = 0.6  # a shoulder from the arm's axis and the lateral prior
    c_narrow_base: float = 0.4  # a narrowing's confidence: this plus twice its relative drop ...
    c_narrow_min: float = 0.3  # ... at least this (also a window too short to judge) ...
    c_narrow_max: float = 0.95  # ... at most this
    c_bend_min: float = 0.5  # an elbow bend's confidence: this plus the bend (radians) ...
    c_bend_max: float = 0.95  # ... at most this
    c_elbow_connector: float = 0.75  # an elbow at a mechanical arm's connector
    c_wrist_piece_end: float = 0.5  # a wrist at the end of a rigid forearm piece
    c_wrist_cuff: float = 0.6  # a wrist at a cuff's end: the hand's start is read from the cuff's taper alone
    c_elbow_prior: float = 0.4  # an elbow by the motion's proportion (featureless arm)
    c_wrist_fused: float = 0.45  # a wrist where an arm hanging against the body leaves it: no narrowing seen
    c_wrist_fused_hand: float = 0.3  # a wrist by the motion's hand share on a hand lying against the body: no evidence
    c_hand: float = 0.5  # a hand at the arm chain's end
    c_neck_contour: float = 0.75  # a neck where the torso's contours shrink
    c_neck_fallback: float = 0.4  # a neck between the arm attachments or above the hips
    c_head_top: float = 0.5  # the head's top
    c_head_base: float = 0.6  # the head's base where the neck's contours widen into the head
    c_head_base_narrowest: float = 0.4  # ... at the neck's narrowest contour (no widening seen)
    proportion_conf: float = 0.5  # factor for the elbow and wrist of an arm far from the motion's proportion
    pair_disagree_conf: float = 0.6  # factor when the two sides of a symmetric body read differently

    # --- match
    contour_inside: float = 0.6  # a joint within this x the contour radius of its nearest chain point is inside; so
    # is one this near a sleeved arm's attachment stretch, in its first contour's radii (on the arm's axis: sophia's
    # shoulders lie 0.0005 off it); also the reach off that axis of the cuts that continue the arm inside a sleeve
    pull_bisections: int = 8  # bisection steps pulling an outside joint toward its chain
    c_joint_default: float = 0.6  # a landmark joint without a landmark confidence
    c_joint_between: float = 0.6  # a joint placed between two landmarks
    c_joint_shaped: float = 0.3  # a joint placed by the motion's shape (fingers, toes, face)
    c_joint_above_hips: float = 0.2  # a joint above the hips (placed at the hips)
    low_confidence: float = 0.5  # a joint below this was placed on weak evidence: drawn and counted as weak
    pulled_conf: float = 0.7  # factor for a joint pulled back inside the mesh


FIT_THRESHOLDS = FitThresholds()
