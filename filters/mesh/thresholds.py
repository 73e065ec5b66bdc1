"""Every tuning number of GENERATE and FITTING on the mesh, in one frozen object (trimesh's `tol`).

Lengths are in body heights (the working frame's unit) unless said otherwise; `span` means the
extent along a candidate up axis (before the body height is known), degrees are degrees, and
"x r" a multiple of the current limb or loop radius. Mesh modules read `MESH_THRESHOLDS`.
"""
from lazyrig.records import frozen_record


@frozen_record  # not a frozen dataclass: its generated methods cost import time (lazyrig.records)
class MeshThresholds:
    """Tuning of GENERATE/FITTING, in body-height units unless said otherwise."""

    # --- up axis and legs in one cross-section (fractions of span)
    up_leg_levels: tuple = (0.10, 0.15, 0.20, 0.25, 0.30)  # heights from the low end where legs are looked for
    up_top_levels: tuple = (0.03, 0.06, 0.10)  # depths from the top where one head is looked for
    up_min_leg_levels: int = 2  # an up axis shows two legs at least at this many leg levels
    up_min_extent: float = 0.7  # x the largest extent: axes shorter than this are not up
    up_gap_tol: float = 0.02  # x span: loose ends of the up-test cuts closer than this are bridged
    up_head_weight: float = 0.25  # score per top level showing one head (legs count 1 per level)
    up_extent_weight: float = 2.0  # score per relative shortfall of the axis's extent from the largest
    up_tie_y: float = 0.01  # score bonus of +Y in a tie (file convention)
    up_tie_z: float = 0.005  # score bonus of +Z in a tie, less than +Y
    head_area_share: float = 0.6  # one blob holding this share of a top section's area is one head
    leg_min_radius: float = 0.015  # x span: smaller loops are no legs (fingers, straps)
    blob_overlap: float = 0.9  # x summed radii: loops whose centres are closer form one blob (leg + boot)
    leg_area_ratio: float = 0.35  # the smaller leg's section is at least this x the larger's
    third_blob_ratio: float = 0.6  # x the smaller leg: a blob this large beside the legs is a third leg
    leg_outer_margin: float = 1.25  # other leg-sized blobs (hanging hands) lie this much farther out than the legs
    leg_center_tol: float = 0.12  # x span: the legs' midpoint lies this close below the body's centroid

    # --- family 0 (planes across up): legs seeded, tracked to the crotch, torso above
    family_spacing: float = 0.005  # family 0 / 1 plane spacing
    gap_tol: float = 0.03  # bridge loose ends closer than this (holes)
    leg_seed_min_y: float = 0.06  # the leg seed level is at least this high (above shoes)
    leg_seed_max_y: float = 0.45  # ... and at most this high (below any crotch)
    leg_seed_y: float = 0.15  # the leg seed level nearest this height wins
    contain_reach: float = 3.0  # x reach: a loop containing the previous centre but farther is not the tube
    tube_reach: float = 2.0  # x r: the next loop of a tube lies this close to the previous one
    tube_min_reach: float = 0.02  # ... or at least this close (thin tubes)
    tube_area_window: int = 5  # loops whose median area a sudden widening is measured against
    torso_follow_window: int = 3  # torso loops whose median centre leads the path up (one off-centre merged loop is outvoted)
    leg_max_gaps: int = 6  # more levels without both legs: a leg ends before the crotch
    crotch_max_y: float = 0.75  # legs joining higher leave no torso above them
    leg_down_jump: float = 3.0  # x area: a leg tracked down ends where the section widens this much (the sole)
    torso_max_gap: int = 4  # levels without a torso loop bridged on the way up (neck gaps)
    torso_min_height: float = 0.15  # the torso/head path reaches at least this far above the crotch
    foot_floor_band: float = 0.03  # loops this close above the lowest leg loop belong to the feet
    foot_reach: float = 0.2  # horizontal reach from a shin to its foot's loops
    facing_cue_min: float = 0.01  # a shorter shin-to-foot cue gives no facing (mass fallback)

    # --- limb re-cuts (planes across the limb's own axis)
    limb_step: float = 0.01  # limb re-cut spacing
    cut_gap_share: float = 0.5  # x gap_tol: bridging of a re-cut's loose ends (smaller cuts, smaller holes)
    radius_window: int = 5  # recent sections whose median radius is the reference
    ball_factor: float = 2.2  # x r: faces within this of the prediction are cut
    ball_min: float = 0.04  # ... but at least this
    ball_max: float = 0.2  # ... and at most this
    reach_factor: float = 1.5  # x r: the next section's centre lies this close to the prediction
    reach_min: float = 0.02  # ... or at least this close
    max_misses: int = 3  # planes without a section bridged (gaps between modelled parts)
    combine_radius: float = 2.0  # x r: fingers/toes smaller than this are merged into one section
    sideways_factor: float = 0.75  # x r: a nearest section this far off the prediction is another part
    sideways_min: float = 0.012  # ... or at least this far
    merge_growth: float = 1.6  # x r: a hand's section this much wider whose centre also jumped towards the midline merged into the body beside it (a robot's forearm shell lies straight ahead)
    axis_turn_cos: float = 0.5  # the axis follows the sections when they turn less than 60 degrees
    axis_keep: float = 0.6  # weight of the old axis when it follows the sections
    axis_follow: float = 0.4  # weight of the sections' direction
    seed_ball: float = 0.15  # faces this close to a limb seed are cut
    proximal_max_steps: int = 60  # re-cuts towards the body at most
    distal_max_steps: int = 80  # re-cuts away from the body at most (to the fingertips)
    proximal_jump: float = 1.45  # x r: towards the body the limb ends where it widens this much (armpit, crotch)
    proximal_shrink: float = 0.5  # x r: a section this much thinner dived into an inner part
    rod_ratio: float = 0.4  # x r: ... unless it is a rod this thin (a robot's or doll's limb on a thin rod; limbs of
    # separately modelled parts narrow to 0.5-0.85 x at their connectors) ...
    rod_spread: float = 1.6  # ... steady: its sections within this factor of their median, past the narrowing into it ...
    rod_min_cuts: int = 3  # ... over at least this many sections, and not thinning again (an inner piece would)
    min_steps_before_jump: int = 3  # sections before widening or shrinking can end a march
    arm_min_rise: float = -0.4  # towards the shoulder an arm goes down at most this (sine)
    raised_arm_sine: float = 0.4  # an arm whose axis goes down towards the body more steeply than this (sine) is raised
    raised_arm_flatten: float = 0.3  # a raised arm's step this much less steep (sine) than its axis has turned round the shoulder
    leg_min_rise: float = 0.5  # towards the hip a leg rises at least this (sine: within 60 degrees of vertical)
    axis_head_min: int = 4  # proximal sections fitting a limb's axis at least
    axis_head_max: int = 10  # ... and at most
    joint_reach: float = 0.06  # beyond a limb's last section searched for its next rigid part
    joint_cone_cos: float = 0.3  # ... within this cone (cosine) around the limb's direction: a joint turns less than ~70 degrees
    joint_max_parts: int = 2  # forearm and hand: at most this many further parts are followed
    joint_min_vertices: int = 8  # fewer surface vertices ahead: nothing to continue into
    hand_jump: float = 2.0  # x r: an arm marched outwards ends where it widens this much
    wider_axis_offset: float = 0.5  # x its radius: a wider part centred this near the arm's axis continues the arm

    # --- arms, coarse (tubes of family 0 or family 1)
    arm_tube_below_crotch: float = 0.3  # hanging hands reach at most this far below the crotch
    arm_loop_min_radius: float = 0.004  # thinner family-0 loops are no arm
    beside_torso: float = 0.8  # x torso radius: a loop nearer the torso's centre is in front or behind it
    arm_tube_gap: int = 3  # levels a family-0 arm tube may skip
    arm_tube_link: float = 2.5  # x r: consecutive loops of one tube lie this close
    arm_top_max: float = 0.85  # a family-0 arm tube (V/A pose) stays below this height
    hair_height_weight: float = 2.0  # score per height of a tube's lowest point: hair hangs higher than hands
    arm_mirror_tol: float = 0.03  # a tube and the other side's mirrored tube this close are a pair
    min_limb_radius: float = 0.01  # a finger or a strand of hair is thinner than any arm
    f1_min_above_crotch: float = 0.02  # family-1 arm loops lie at least this far above the crotch
    f1_reach: float = 2.5  # x r: the next family-1 loop of an arm lies this close
    f1_min_reach: float = 0.03  # ... or at least this close
    f1_max_misses: int = 4  # planes without an arm loop bridged
    f1_widen_window: int = 6  # arm loops whose median radius a widening is measured against
    f1_widen_factor: float = 2.0  # x r: only a much wider section (the torso) ends the arm
    f1_torso_radius: float = 0.09  # a lengthwise cut through the torso is wider than any arm section
    min_arm_quality: float = 6.0  # summed length/radius of the two arm tubes: less is no arms
    axis_window: float = 0.12  # coarse centres this close (to the seed) fit a limb's first axis
    arm_radius_window: int = 6  # proximal sections whose median radius is the arm's

    # --- legs re-cut
    leg_hint_above_crotch: float = 0.1  # a leg's proximal end points towards this far above the crotch
    foot_jump: float = 1.45  # x r: a leg marched down ends where the section widens this much (the sole)
    leg_midline: float = 0.015  # a leg's sections stop this close to the body's midline
    leg_recut_short: float = 0.08  # re-cuts stopping this far below the crotch are continued with family 0
    leg_extend_start: float = 0.005  # first family-0 level above the highest re-cut
    leg_extend_stop: float = 0.01  # family-0 continuation stops this far below the crotch
    leg_extend_level_step: int = 2  # every other family-0 level continues the leg
    thigh_band_top: float = 0.03  # the thigh axis is fitted to sections this far below the crotch ...
    thigh_band_bottom: float = 0.15  # ... down to this far (away from the flesh of the groin)
    thigh_min_vertical: float = 0.5  # a thigh axis flatter than this (sine) gives no hip point
    foot_max_reach: float = 0.25  # horizontal reach from an ankle to its foot's faces
    foot_min_length: float = 0.02  # a foot shorter than this in front of the ankle is not cut
    foot_start: float = 0.02  # the first front-to-back cut lies this far in front of the ankle
    foot_end_margin: float = 0.004  # the last cut stays this far behind the toe tip

    # --- arms hanging against the body (lobe of the torso section)
    lobe_axis_points: int = 8  # proximal sections fitting the hanging arm's axis at most
    lobe_min_vertical: float = 0.85  # only near-vertical arms (sine) hang against the body
    lobe_max_steps: int = 45  # lobe sections followed at most
    lobe_ball_factor: float = 6.0  # x r: faces within this of the prediction are cut
    lobe_ball_min: float = 0.1  # ... but at least this
    lobe_band: float = 1.8  # x r: outline points this close belong to the arm's lobe
    lobe_inner_margin: float = 0.2  # x r: outline points this far inwards still count
    lobe_min_points: int = 6  # fewer outline points: no lobe
    lobe_max_residual: float = 0.35  # x r: a worse circle fit is no arm
    lobe_max_shift: float = 0.8  # x r: a circle centre this far off the prediction is no arm
    circle_iters: int = 10  # Gauss-Newton steps of the fixed-radius circle fit

    # --- shoulders, root, neck
    shoulder_min_offset: float = 0.07  # an arm's sections stop this close to the body's midline
    shoulder_reach: float = 0.25  # the upper-arm axis is followed at most this far into the shoulder
    shoulder_midline_share: float = 0.8  # ... and at most this share of the way to the midline
    shoulder_min_step: float = 1e-4  # the axis is sampled at least this finely
    shoulder_surface_gap: float = 1.6  # x r: samples with no surface this close are off the body
    shoulder_max_extension: float = 2.0  # arm radii from the highest arm section to the shoulder point
    arm_min_cuts: int = 8  # an arm with fewer sections is too short to be an arm
    hanging_hand_above_crotch: float = 0.1  # a hanging arm ending higher above the crotch lost its hand
    hanging_lobe_above_crotch: float = 0.0  # a hanging arm ending above the crotch is followed on down its hips' side as a lobe
    # (hands hang to the thighs; the lobe finds nothing where the hand truly ends)
    hanging_distal_descent: float = 0.5  # sine: ... unless its distal third runs less steeply down than this (30 deg): a forearm held out
    neck_min_above_crotch: float = 0.03  # the arms join the body at least this far above the crotch
    root_min_above_crotch: float = 0.02  # the pelvis root sits at least this far above the crotch
    root_max_above_crotch: float = 0.06  # the pelvis root sits at most this far above the crotch

    # --- chain assembly
    fill_gap_steps: float = 1.5  # x limb_step: longer gaps are filled with synthetic candidates
    spine_margin: float = 0.005  # torso loops this close to the root or neck height are left out
    min_extension: float = 1e-4  # a synthetic end point closer than this to the chain is left out

    # --- plausibility (see check_plausible)
    hand_min_height: float = 0.05  # an arm ending this close to the floor stands on it (a front leg); hands hang higher, even below the knees
    foot_max_height: float = 0.25  # the sections may stop at a boot top
    limb_ratio_min: float = 0.6  # the shorter of two paired limbs is at least this x the longer
    arm_leg_ratio_min: float = 0.4  # sectioned arm length / sectioned leg length (humans ~0.7-1.2)
    trunk_off_centre: float = 0.1  # a torso loop centred this far off the mid-plane has an arm merged into it (shared bodies: <= 0.053)
    arm_fold_cos: float = -0.5  # an arm chain turning back more than 120 degrees (over arm_fold_window each way) ran into another part and out
    arm_fold_window: float = 0.05  # arc before and after a section over which the fold is measured (rigid parts' joints zigzag over ~0.03)
    shoulder_dy_max: float = 0.1  # the two shoulders differ in height at most this much
    arm_angle_diff_max: float = 150.0  # degrees: the two arms differ at most this much below the horizontal (arms posed differently are fitted per side: one hanging 10 deg from down, the other raised to 160 from down, measured 67 above level, is 147)

    # --- pose (degrees below the horizontal of the upper arms)
    t_pose_max_deg: float = 20.0  # below this the arms count as horizontal
    a_pose_max_deg: float = 62.5  # above this the arms count as hanging down

    # --- contours
    open_loop_inside: float = 0.9  # x r: a point this close to an open loop's centre is inside it
    nested_loop: float = 0.9  # x r of the larger loop: a loop centred this close is nested in it

    # --- k-lines per chain
    kline_points_per_segment: int = 8  # chain candidates per initial k-line segment
    kline_tol: float = 0.01  # a k-line fits its candidates within this
    kline_max_steps: int = 20  # merge/split rounds at most (the seed's N_step)
    kline_lloyd_rounds: int = 3  # assign/refit rounds before each merge or split
    kline_merge_gap_tols: int = 4  # x tol, plus ...
    kline_merge_gap_share: float = 0.25  # ... x the shorter length: segments farther apart are never one straight piece

    # --- mirror plane
    symmetry_samples: int = 4000  # vertices reflected per step (evenly strided): plenty for a plane
    symmetry_steps: int = 6  # refits of the plane; it settles in 2-3 on modelled bodies
    off_mirror: float = 0.01  # a reflected vertex this far from the surface has no mirror image
    # (a modelled body ~0; one raised arm or a scan's pose is 5 % or more; a pouch on a belt less)
    symmetric_fraction: float = 0.02  # at most this share of vertices without a mirror image: symmetric
    pair_outlier: float = 3.0  # pairs farther apart than this x the median do not steer the plane

    # --- extra limbs (tail, wings, further arm pairs): parts of the surface the humanoid chains do not explain
    explain_radii: float = 2.0  # x the nearest chain section's radius: a vertex this close belongs to that chain ...
    explain_margin: float = 0.05  # ... plus this (skin, muscles, a shoulder cap between sections)
    extra_min_length: float = 0.1  # an unexplained part reaching less far from the body is no limb (a nose, a bun)
    extra_max_above_neck: float = 0.08  # a part attached higher above the neck hangs from the head (hair, horns), no limb
    extra_min_torso_radii: float = 2.0  # x torso radius: a part whose tip stays nearer the spine hugs the torso (armour, a shell)
    attach_reach: float = 0.3  # a part's tip-to-ring line is followed at most this far on into the body to its attachment
    extra_min_faces: int = 40  # an unexplained part of fewer faces is no limb (a strand, a spike)
    flat_ratio: float = 0.3  # thinnest over middle spread of a part below this: a flat lobe (wing), not a tube
    broad_ratio: float = 0.25  # middle over longest spread above this: broad (a wing), not a thin strap
    tail_max_above_root: float = 0.08  # a tail attaches at most this far above the pelvis root ...
    tail_min_below_crotch: float = 0.1  # ... and at most this far below the crotch
    tail_max_offset: float = 0.05  # ... and this close to the spine (it is one, in the middle)
    tail_min_backwards: float = 0.3  # a tail points backwards at least this much (cosine with -front)
    side_offset: float = 0.03  # a part leaving the body this close to the spine's plane is in the middle
    pair_tol: float = 0.06  # two lateral parts whose exits from the body (rings) mirror each other this closely are a pair

    # --- inside test
    inside_grid: int = 48  # cells per side of the triangle bins across each ray axis


MESH_THRESHOLDS = MeshThresholds()
