"""The tuning of ATTACH (skin weights) and of its metrics, in one frozen object.

Lengths are in body heights (the working frame) unless said otherwise; the values are the
ones the weights and the benches were measured with (`bench/bench_skinning.py`).
"""
from __future__ import annotations

from lazyrig.records import frozen_record


@frozen_record  # not a frozen dataclass: its generated methods cost import time (lazyrig.records)
class SkinThresholds:
    """Tuning of ATTACH, in body-height units unless said otherwise."""

    # --- weights of any method
    min_weight: float = 1e-3  # an influence below this share is dropped (the others renormalised)
    # --- Gaussian weights (`skin_prepared_gaussian`)
    sigma_per_radius: float = 0.5  # Gaussian width (along the bone, of d^2 - d_min^2) as a share of the vertex's contour radius
    blend_per_bone: float = 0.15  # a joint's blend (Gaussian width) at most this share of the longer bone that meets there: a neck/head or finger blend stays within its short bones (0.25: riggedfigure (a) agreement 87.0 -> 85.4 %; of the shorter bone: gdbot (a) L1 +0.004)
    blend_share: float = 0.6  # inside a limb (the elbow, knee, wrist, ankle) the Gaussian's width is this share of the one above, on a mesh fine enough (blend_edge_floor) and not on loose shells (their weights decide rigid pieces: narrowed, whole robot plates flipped, robot_expressive (b) 87.2 -> 80.6 %): makehuman_base's artist blends elbows and knees over 1.2 contour radii (15-85 %), the full width over 3; where a limb leaves the trunk its artist blends over 2 and the width stays (narrowed there too: makehuman_base (a) L1 0.0298 -> 0.0308); 1.0 (past_end alone): makehuman_base (a) 0.0313
    blend_edge_floor: float = 1.0  # ... never narrower than this many of the vertex's mean edge lengths: a coarse mesh cannot show a sharper blend, its rings only tip between bones (0.5: kenney_zombie (a) agreement 95.6 -> 94.6 %, wrist rings at 0.51 / 0.49 tipped to the hand)
    past_end: float = 2.0  # where the blend narrows, a point's distance beyond a bone's joined end counts 1 + this in its square: a heel, past the shin's end and before the foot's start (a tie before), goes to the foot as artists paint it, and along a straight limb the blend narrows by sqrt(1 + this) more (makehuman_base (a) L1 0.033 -> 0.030, (b) 0.041 -> 0.036); 1-4 give the bench within 0.001; a free end (the root's start, a leaf's tail) never counts (at 2 cesium_man's head top then took the clavicles': deformation 0.0004 -> 0.0048)
    tie_past_end: float = 0.1  # on a mesh too coarse to narrow the blend (no past_end there), a point's distance beyond a bent leg joint's parent bone (`ties.bent_ends`: the ankle) counts 1 + this in its square: a tie between the shin's end and the foot's start (riggedfigure's foot rings, kenney_zombie's) goes to the foot; riggedfigure (a) L1 0.141 -> 0.138, (b) 0.159 -> 0.153, kenney_zombie (a) 0.099 -> 0.095 / agreement 96.1 -> 96.9 %, (b) 0.127 -> 0.122 / 91.4 -> 91.7 %, cesium_man (b) 0.049 -> 0.047, makehuman_base (a) 0.025 -> 0.024, (b) 0.033 -> 0.032, nothing worse (`bench/bench_skinning.py`; at the elbows too: makehuman (a) agreement +0.1 more, kenney_zombie's T-pose stretch p99 0.210 -> 0.227); 0.05: half the gains; 0.15: the same but quaternius_female (a) agreement -0.1; 0.25: kenney (b) agreement -0.6 (its 0.5 / 0.5 ties flip); 0.5-2: kenney (b) -1.5 to -3.6, cesium (b) -0.2 to -0.9; at every joint of the limb, the hip and shoulder too: riggedfigure (a) agreement -4.3
    bend_cos: float = 0.8  # ... a joint bends where the cosine between its parent bone and a bone going on from it is below this (riggedfigure's artist ankle 0.75; a straight knee ~1): 0.9 the same bench; 0.7 loses riggedfigure (a)'s gain
    root_back: float = 1.0  # a limb's root joint (`skin.roots`) is the one nearest where its tube begins (first contour) stepped back this many of that contour's radii towards the trunk: the canonical shoulder on all 18 shared bodies' artist rigs and fitted skeletons (makehuman's upperarm01, not its shoulder01 or twist joint)
    root_past: float = 0.5  # ... among the limb's joints at most this many radii past where the tube begins: the shared bodies' shoulders lie -3.5 to +0.4 radii from it, their elbows +1.1 or more (gdbot's left elbow, nearest otherwise)
    facing_cos: float = 0.5  # at a limb root, a point whose normal makes a cosine below this with the direction to it from its nearest arm bone faces the arm (the flank under the armpit: -0.6 to 0.4; the arm's own surface 0.9-1): the arm's bones count farther there (facing_gain). As bone heat, whose ray to the arm's bone crosses the arm's skin there (makehuman_base (a) L1 0.0285 -> 0.0249 against bone heat's 0.0270, deformation 0.000178 -> 0.000162 against 0.000176; 0.3: the same within 0.0001)
    facing_gain: float = 1.0  # ... by 1 + this x (facing_cos - cos), the arm's nearest bone that many times as far (the same square added to its other bones: the arm's own blends stay); a flank point at cos 0.1 counts the arm 1.4 times as far (2: the bench within 0.0001)
    facing_most: float = 1.5  # ... and at most this many times as far: a trunk more than this farther never takes the arm's point (sophia's sleeve edges, whose normals run along the arm 2-3 radii past the shoulder, trunk 1.6-2.5 times as far: at 1.7 (a) L1 0.0585 -> 0.0599, at 2.5 0.0635; 1.3: makehuman_parts (a) 0.0291 -> 0.0288 but cesium_man 0.0326 -> 0.0330)
    head_root_reach: float = 3.0  # a head-labelled point within this many of the arm's radii from its root joint is the torso's, and may follow the arm's root chain (`roots.head_near_roots`: a neck contour spilling over the shoulder; riggedfigure's chest-top corners lie 2.0 radii away (2.2: its (a) L1 0.1516 against 0.1413), cesium_man's shoulder tops from 1.05; unbounded, the head's lower back over cesium's fitted neck base, 4-5 radii, took the clavicles: cesium_tpose (b) deformation 0.00319 -> 0.00329)
    facing_min_distance: float = 1e-9  # a point this near its arm bone's axis has no direction from it: its cosine is taken as 0
    min_sigma: float = 0.004  # the narrowest Gaussian: thin contours still blend across a joint
    unlabelled_sigma: float = 0.03  # Gaussian width of a vertex when the mesh has no contours
    trunk_other_below_arms: float = 0.15  # trunk vertices of no chain this far below the arms' attachment may not follow the arms (hips beside hanging hands); the shoulders above may
    label_edge_floor: float = 1e-9  # added to each edge's length when labels spread over the surface: zero-length edges stay edges
    trunk_label_reach: float = 0.25  # a torso section's faces farther than this from its centre are an arm's (T pose); torsos reach <= 0.21
    mislabel_radii: float = 1.5  # a vertex this many radii farther from its allowed bones than from any is mislabelled
    bone_sampling: float = 0.005  # spacing of the points along the bones in the nearest-bone KD-tree
    gaussian_block: int = 131072  # entries of one (points, bones) block of the distance arrays: ~3000 points x 44 bones, 1 MB arrays (32768 entries: makehuman_base skin_vertices 20-21 -> 17-18 ms at 131072, the per-block calls dominate; 8192: 31 ms; makehuman_dense unchanged, 0.41 s; the weights are the same for any size)
    smoothing_iterations: int = 4  # neighbour averaging of the weights over the surface
    smoothing_keep: float = 0.5  # share of a vertex's own weights kept in each iteration
    smoothing_reach: float = 0.08  # an edge longer than this joins nothing in the smoothing: a coarse mesh's long edge spans a body part (riggedfigure, a box figure: median edge 0.074; the organic bodies' 99th percentile <= 0.06; 0.06 cost cesium_man and kenney_zombie agreement, 0.1 riggedfigure's (a) 0.5 points)
    head_piece_share: float = 0.5  # a loose shell with this share of its weight on head joints hangs from the head (hair, ribbons): its unlabelled vertices follow no limb (sophia's ribbons carry 0.64 before; 0.4 and 0.6 give the same bench numbers)
    # --- bone heat (Baran and Popovic 2007, `skin_prepared_heat`)
    heat_c: float = 4.0  # Blender's C_WEIGHT 1 on its Laplacian scaled by 1 / (4 x mixed area); the mass here is a third of the ring area
    normal_slack: float = 1.001  # Blender's: a bone right behind the surface is 2000 times farther
    tie_epsilon: float = 1e-4  # bones this nearly as near (shared joint ends) share a vertex's heat
    min_bone_length: float = 1e-3  # a shorter bone (a zero-length hip joint) is a main bone only if none is longer
    floor_root: float = 0.05  # a root joint this low (on the floor, under the body: a rig handle) owns no bone (heat and Gaussian)
    leaf_bone: float = 0.5  # a leaf joint's bone continues its parent's bone for this share of its length (Blender's tail; heat and Gaussian)
    source_chunk: int = 4096  # points per block of the (P, B, 3) bone-distance arrays
    mislabel_ratio: float = 2.0  # a vertex whose allowed bones are this much farther (penalised) than the nearest is mislabelled
    mislabel_margin: float = 0.02  # added to that bound, so near ties never count as mislabels
    weight_end: float = 0.025  # heat below this is no influence (Blender's WEIGHT_LIMIT_END)
    weight_start: float = 0.05  # heat ramps from 0 at weight_end to this (Blender's WEIGHT_LIMIT_START)
    min_heat_distance: float = 5.7e-5  # vertices nearer their bone than this are pulled as if this far (Blender's 1e-4 at 1.75 m)
    cot_cap: float = 20.0  # cotangent weights clamped to [0, cot_cap]: degenerate and obtuse triangles stay harmless
    mass_floor: float = 1e-12  # mass of a vertex in no triangle, so the system stays definite
    carry_neighbours: int = 4  # working vertices blended (inverse distance) for each input vertex
    # --- body-part limits
    long_bone: float = 0.02  # a link at least this long separates body parts (a clavicle, an upper arm)
    # --- loose shells (clothes, eyes, hair: `bind_loose_parts`)
    body_shell_share: float = 0.5  # a largest shell holding this share of the vertices is the body itself, its parts modelled apart (eyes, hands, a head): its own vertices keep their Gaussians without the reach limit, as the same body in one piece (makehuman_parts 0.76; the shared bodies of pieces and clothed bodies 0.08-0.29, whose Gaussians need the limit: without it quaternius_female (a) agreement -0.25 points, gdquest_sophia (b) -0.22)
    bind_near: float = 0.006  # a loose shell's point this near the body (or inside it) moves with the body
    bind_far: float = 0.02  # beyond this a loose shell keeps its own weights (fading in between)
    bind_inside: float = 0.05  # inside the largest shell and this near a larger shell's surface: bound (eyes, teeth)
    stud_size: float = 0.04  # a loose shell whose bounding-box diagonal is at most this, touching no other shell and wholly within bind_far of a wider shell's surface, is a stud on it and takes that surface's weights (`bound.bind_studs`): robot_expressive's 34 rivets 0.016-0.037, half sunk in the head or belt ring, 0.0001-0.015 off it; its smallest plates 0.085; the mannequins', sintel's and quaternius' small pieces (0.012-0.035) touch their neighbours and are welded instead (taken as studs: mannequiny (b) L1 0.036 -> 0.043)
    own_bone: float = 0.06  # a loose point this near its own bone belongs to it (a hand, not a ponytail)
    snap: float = 0.002  # a loose point this near body vertices takes their mean weights (no fade)
    snap_vertices: int = 3  # at most this many touching body vertices are averaged for one loose point
    bind_candidates: int = 6  # nearest body vertices whose triangles are tried for a point's nearest surface point
    weld_iterations: int = 4  # averaging steps over touching points of different shells (default ATTACH)
    shell_weld: float = 1e-7  # vertices this close are one point when finding shells
    # --- rigid parts (`lazyrig.skin.rigid`: bodies made of separate pieces)
    rigid_share: float = 0.65  # a shell whose main joint carries this mean share of its weight lies on that bone (0.6 takes mannequiny's joint-spanning pieces off their artist's side)
    one_side: float = 0.7  # a shell with this share of its limb weight on one side (a shoe, a glove; trousers ~0.5) drops the other side's joints
    span_share: float = 0.3  # a shell with this share of its vertices beyond an end of its main bone spans a joint and is not rigid, unless on a body of separate pieces (pieces_share) (0.2 took gdbot's (b) L1 0.127 -> 0.149)
    pieces_share: float = 0.5  # a body with this share of its vertices on shells touching no other is made of separate pieces, whose joint-spanning pieces go rigid (robot_expressive 0.85, gdquest_gdbot 0.73; every other shared body <= 0.29)
    pieces_largest: float = 0.2  # ... and no shell holds more than this share of them (robot_expressive's largest 0.08, gdquest_gdbot's 0.05; a body shell under clothes a little apart holds more: sintel's 0.25, makehuman_parts' 0.76)
    graze_share: float = 0.1  # on a body of pieces, a shell with at most this share of its vertices touching others only grazes them and counts as free (robot_expressive's knee and shoulder plates 0.02-0.06: (b) L1 0.134 -> 0.097; seams hold more: gdbot's finger joints 0.23-0.29, robot's shoulder cap 0.25; 0.07-0.2 give the same bench numbers, 0.05 robot (b) 0.106)
    trunk_piece_share: float = 0.85  # a loose shell with this share of its weight on the trunk and the limbs' first joints drops the limbs' further joints (the mannequins' chest pieces 0.86-0.95: (a) L1 0.035 -> 0.032, (b) 0.052 -> 0.047; sintel (b) 0.088 -> 0.085; 0.7 took sintel's top (0.785) and mannequiny (b)'s 0.78-0.80 pieces onto the trunk: sintel (a) 0.101 -> 0.118, mannequiny (b) 0.047 -> 0.052; 0.8 also gains sophia (b) 0.068 -> 0.062 (a piece at 0.843) but sits 0.01 above those)
    ball_centre: float = 0.5  # a loose shell whose centre lies this many of its mean radii from a joint is centred on it (a mannequin's joint balls 0.1-0.35)
    ball_round: float = 1.4  # ... and a ball when its spread along its longest principal axis is at most this many times its shortest (the mannequins' joint balls, spheres opened where the rods enter, 1.23-1.36; sintel's knee guard and ankle cuffs, which its artist puts on the shin and the foot, 1.66 and 2.02)
    ball_turn: float = 0.5  # a ball at the end of a link from the trunk whose own bone turns from that link by more than 60 degrees (cosine below this) follows its own bone alone: a hip ball (the thigh leaves the pelvis link at cos 0.10-0.42 on the fitted skeletons, 0.34 on the mannequins' own), not a shoulder ball (the arm runs on from the clavicle link: >= 0.63 on the fitted skeletons; an artist's clavicle with its own length is no trunk link)
    ball_pivot: float = 0.75  # a ball deeper in a limb (elbow, wrist, ankle) blends by bone heat about a pivot this share of the way from its joint to its centre: the artists' joints sit 0.07-0.2 of the ball's radius off its centre, a fit's elbows and knees 0.35-0.5 (mannequins (a) / (b) L1 0.024 / 0.038 -> 0.021 / 0.036; with the shoulder balls too, 0: (a) 0.016 but (b) 0.052; 1: (a) 0.025; 0.5: (b) 0.042; the shoulder balls lose (a) or (b) at any share and keep the ramp)
    # --- metrics (`lazyrig.skin.metrics`)
    pose_angles_deg: tuple[float, ...] = (45.0, 90.0)  # the bends of the fixed pose set, degrees
    parallel_cos: float = 0.9  # a bone this aligned with the facing takes its bend axes from up instead
    leak_weight: float = 1e-3  # a segment weighted above this counts for a leak
    touch: float = 0.002  # points of different shells this close at rest are touching
    metric_weld: float = 1e-9  # vertices this close are one point (split at a UV seam or normal crease)
    gap_limit: float = 0.005  # touching shells that belong together open at most this far in any pose
    tie_height: float = 0.005  # a vertex whose two nearest body segments are this near alike (of height) is a tie (`metrics.segment_ties`): riggedfigure's box seams sit on its joints, 56 % of its vertices within this (0.002: 39 %, 0.01: 58 %), the organic bodies' 7-19 %; the artists' pick there is no distance's


SKIN_THRESHOLDS = SkinThresholds()
