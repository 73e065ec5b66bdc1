"""The procedural sample: a watertight mannequin mesh with its ground-truth joints, and a walk.

Honest construction, no external assets: the body is an implicit surface (smooth union of
tapered capsules and ellipsoids placed on an anthropometric joint layout, Drillis & Contini
segment ratios of height), polygonised by vectorized marching tetrahedra on a grid symmetric
about the sagittal plane, then decimated to 20k triangles by quadric edge collapse (fast-simplification; pymeshlab with
topology preserved if that result were not one closed genus-0 shell). Finally mesh and joints are moved so the soles rest on y = 0 and
scaled so the height is exactly the requested one.

Frame: Y up, the character faces +Z, its left is +X, metres. The walk (`walk.bvh`) is on a
skeleton of its own (22 joints plus 5 end sites, BVH-style names, centimetres, T-pose rest),
unlike the ground truth's 19 joints named "pelvis", "l_knee", ...
Same arguments give byte-identical files.

Textured variant (`write_sample(..., textured=True)`, extra files beside the plain ones): see
`lazyrig.sample.textured`.

Rooms: the joint layout and implicit body (`body`), marching tetrahedra and decimation
(`polygonise`), the walk (`walk`), the textured variant (`textured`), extra limbs for the
procedural test set (`extras`: a tail, wings, a second pair of arms); this module assembles
the sample, varies its proportions and writes the files.
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from lazyrig.atomic import write_text_atomic
from lazyrig.errors import InputError, OutputError
from lazyrig.formats.bvh import write_bvh
from lazyrig.model.skeleton import Motion
from lazyrig.sample.body import (FOREARM, GT_NAMES, GT_PARENTS, HAND, POSES, UPPER_ARM, arm_direction, mannequin_joints,
                                 primitives)
from lazyrig.sample.extras import ExtraLimb, extra_primitives
from lazyrig.sample.polygonise import GRID_CELLS_PER_HEIGHT, polygonise
from lazyrig.sample.textured import write_textured
from lazyrig.sample.walk import walk_motion

# --- varied proportions (a procedural test set; the defaults stay the sample) -----------------
HEAD_RADII = (0.054, 0.065, 0.062)  # the sample's head ellipsoid (x, y, z), height-1 body
SKIRT_TOP, SKIRT_HEM = 0.54, 0.33  # the skirt's waist and hem heights (height-1 body)
BOX_MARGIN = 0.03  # the polygonisation box's margin around the body (height-1 body)


@dataclass(frozen=True, eq=False)
class Sample:
    """The built sample in memory (metres, Y up, facing +Z)."""

    pose: str
    height: float
    vertices: np.ndarray  # (V, 3)
    faces: np.ndarray  # (F, 3) int64, outward (counter-clockwise seen from outside)
    joint_names: tuple[str, ...]
    joint_parents: tuple[str | None, ...]
    joints: np.ndarray  # (19, 3) ground-truth joint positions
    walk: Motion


def build_mesh(pose: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mesh vertices, faces and GT joints of a height-1 body (before normalisation)."""
    joints = mannequin_joints(pose)
    caps, ells = primitives(pose, joints)
    spacing = 1.0 / GRID_CELLS_PER_HEIGHT
    lo = np.array([-0.62, -0.06, -0.12])
    hi = np.array([0.62, 1.06, 0.2])
    reach = np.max([np.abs(np.r_[a[0], b[0]]).max() + max(ra, rb) for a, b, ra, rb in caps])
    lo[0], hi[0] = -(reach + 0.03), reach + 0.03
    verts, faces = polygonise(caps, ells, lo, hi, spacing)
    return verts, faces, joints


@dataclass(frozen=True)
class Proportions:
    """How a varied body differs from the sample: head scale (1 = the sample's head, about
    1/8 of the height), arm length scale, a skirt from the hips to below the knees."""

    head: float = 1.0
    arm: float = 1.0
    skirt: bool = False
    extras: tuple = ()  # extra limbs (lazyrig.sample.extras.EXTRA_KINDS): "tail", "tail_floor", "wings", "arms"


def varied_mesh(pose: str, prop: Proportions) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mesh vertices, faces and GT joints of a varied body (height-1 units before
    normalisation; same construction as `build_mesh`)."""
    joints = mannequin_joints(pose).copy()
    idx = {n: i for i, n in enumerate(GT_NAMES)}
    for side, tag in ((1, "l"), (-1, "r")):
        d = arm_direction(pose, side)
        sh = joints[idx[f"{tag}_shoulder"]]
        joints[idx[f"{tag}_elbow"]] = sh + prop.arm * UPPER_ARM * d
        joints[idx[f"{tag}_wrist"]] = sh + prop.arm * (UPPER_ARM + FOREARM) * d
    caps, ells = primitives(pose, joints)
    r = np.array(HEAD_RADII) * prop.head
    chin = 0.935 - HEAD_RADII[1]
    ells[-1] = ((0.0, chin + r[1] * 0.95, 0.012), tuple(r))  # the head grows upwards from the chin
    joints[idx["head"]] = (0.0, chin + 0.4 * r[1], 0.008)
    for side, tag in ((1, "l"), (-1, "r")):  # the hand scales with the arm
        w = joints[idx[f"{tag}_wrist"]]
        caps.append((w, w + HAND * 0.85 * prop.arm * arm_direction(pose, side), 0.021, 0.017))
    if prop.skirt:  # a bell of flat discs from the waist to just above the knees (hides the crotch)
        for y in np.linspace(SKIRT_TOP, SKIRT_HEM, 7):
            t = (SKIRT_TOP - y) / (SKIRT_TOP - SKIRT_HEM)
            rad = 0.1 + t * 0.07
            ells.append(((0.0, float(y), 0.0), (rad, 0.025, 0.8 * rad)))
    spacing = 1.0 / GRID_CELLS_PER_HEIGHT
    top = chin + 2.0 * r[1]
    reach = np.max([np.abs(np.r_[a[0], b[0]]).max() + max(ra, rb) for a, b, ra, rb in caps] + [r[0]])
    lo = np.array([-(reach + 0.03), -0.06, -max(0.12, r[2] + 0.05)])
    hi = np.array([reach + 0.03, top + 0.04, max(0.2, r[2] + 0.05)])
    hi[1] = max(hi[1], max(max(a[1], b[1]) + max(ra, rb) for a, b, ra, rb in caps) + BOX_MARGIN)  # a hand raised above the head
    for kind in prop.extras:
        more_caps, more_ells, _ = extra_primitives(kind, pose)
        caps, ells = caps + more_caps, ells + more_ells
        lo, hi = _grown_box(lo, hi, more_caps, more_ells)
    verts, faces = polygonise(caps, ells, lo, hi, spacing)
    return verts, faces, joints


def varied_extras(pose: str, prop: Proportions) -> list[ExtraLimb]:
    """The known extra limbs of a varied body (height-1 units, as `varied_mesh`'s joints)."""
    return [limb for kind in prop.extras for limb in extra_primitives(kind, pose)[2]]


def _grown_box(lo: np.ndarray, hi: np.ndarray, caps: list, ells: list) -> tuple[np.ndarray, np.ndarray]:
    """The polygonisation box grown to hold extra primitives (with the body's 0.03 margin)."""
    pts_lo = [np.minimum(a, b) - max(ra, rb) for a, b, ra, rb in caps] + [np.subtract(c, r) for c, r in ells]
    pts_hi = [np.maximum(a, b) + max(ra, rb) for a, b, ra, rb in caps] + [np.add(c, r) for c, r in ells]
    lo = np.minimum(lo, np.min(pts_lo, axis=0) - BOX_MARGIN)
    hi = np.maximum(hi, np.max(pts_hi, axis=0) + BOX_MARGIN)
    reach = max(-lo[0], hi[0])  # the grid stays symmetric about x = 0
    lo[0], hi[0] = -reach, reach
    lo[1] = min(lo[1], -0.06)
    return lo, hi


@lru_cache(maxsize=8)
def build_sample(pose: str = "A", height: float = 1.75) -> Sample:
    """Build the sample in memory (cached per (pose, height); arrays are read-only)."""
    pose = pose.upper()
    if pose not in POSES:
        raise InputError(None, f"unknown pose {pose!r}: choose one of {', '.join(POSES)}")
    if not (np.isfinite(height) and 0.1 <= height <= 10.0):
        raise InputError(None, f"height {height!r} out of range (0.1 .. 10 m)")
    verts, faces, joints = build_mesh(pose)
    floor = verts[:, 1].min()
    scale = height / (verts[:, 1].max() - floor)
    shift = np.array([0.0, -floor, 0.0])
    verts = (verts + shift) * scale
    joints = (joints + shift) * scale
    for a in (verts, faces, joints):
        a.setflags(write=False)
    return Sample(pose, float(height), verts, faces, GT_NAMES, GT_PARENTS, joints, walk_motion(height))


def obj_text(vertices: np.ndarray, faces: np.ndarray, header: str) -> str:
    """Wavefront OBJ text (1-based faces), fixed 6-decimal formatting for reproducible bytes."""
    v = "\n".join("v " + " ".join(f"{c:.6f}" for c in row) for row in vertices)
    f = "\n".join("f " + " ".join(str(i + 1) for i in row) for row in faces)
    return f"# {header}\n{v}\n{f}\n"


def joints_json(sample: Sample) -> str:
    """Ground truth in the shared skeleton_gt.json shape."""
    doc = {
        "units": "m",
        "up_axis": "Y",
        "joints": [
            {"name": n, "parent": p, "position": [round(float(c), 6) for c in sample.joints[i]]}
            for i, (n, p) in enumerate(zip(sample.joint_names, sample.joint_parents))
        ],
        "source": "lazyrig sample",
        "pose": sample.pose,
        "height": sample.height,
    }
    return json.dumps(doc, indent=1) + "\n"


def write_sample(directory: str | Path, pose: str = "A", height: float = 1.75, textured: bool = False) -> dict[str, Path]:
    """Write mannequin.obj, mannequin_joints.json and walk.bvh into `directory` (created if
    missing), each atomically; with `textured` also the textured variant (write_textured).
    Returns the paths by role ("mesh", "joints", "motion", and the textured ones)."""
    sample = build_sample(pose.upper(), float(height))
    out = Path(directory)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(str(out), exc.strerror or str(exc)) from None
    paths = {"mesh": out / "mannequin.obj", "joints": out / "mannequin_joints.json", "motion": out / "walk.bvh"}
    header = f"lazyrig sample mannequin, pose {sample.pose}, height {sample.height:g} m, Y up, facing +Z"
    write_text_atomic(paths["mesh"], obj_text(sample.vertices, sample.faces, header))
    write_text_atomic(paths["joints"], joints_json(sample))
    write_bvh(paths["motion"], sample.walk)
    if textured:
        paths.update(write_textured(out, sample))
    return paths

