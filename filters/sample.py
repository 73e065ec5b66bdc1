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

Textured variant (`write_sample(..., textured=True)`, extra files beside the plain ones):
mannequin_textured.obj (+ .mtl) with a cylindrical UV map about the body's vertical axis (the
seam at the back: vertices of faces across it are split, same position, u + 1), the
mannequin_texture.png checker of two bold colours, and the same mesh as mannequin_textured.glb
(texture embedded) and mannequin_textured.gltf (texture referenced beside it).
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from lazyrig.atomic import write_text_atomic
from lazyrig.errors import InputError, OutputError
from lazyrig.model.skeleton import Motion, Skeleton

POSES = ("T", "A", "V")
ARM_ANGLE_FROM_DOWN = {"T": 90.0, "A": 45.0, "V": 18.0}  # upper arm to the vertical, degrees
TARGET_FACES = 20000
GRID_CELLS_PER_HEIGHT = 170
BLEND = 0.02  # smooth-union width, fraction of height
WALK_SECONDS = 2.0
WALK_FPS = 30
TEXTURE_SIZE = 256  # pixels, square
TEXTURE_CELLS = 8  # checker cells along each side
TEXTURE_COLOURS = ((255, 110, 0), (0, 90, 255))  # orange and blue: hues a lit grey mesh never shows
UV_SEAM_SPREAD = 0.5  # a face whose corners' u spread more than this crosses the seam
UV_DIGITS = 6

# Joint layout as fractions of height (Drillis & Contini): heights above the floor, lateral
# offsets (left positive), segment lengths.
SHOULDER_Y, SHOULDER_X = 0.815, 0.13
HIP_Y, HIP_X = 0.505, 0.085
UPPER_ARM, FOREARM, HAND = 0.186, 0.146, 0.10
KNEE_Y, ANKLE_Y = 0.285, 0.045

GT_NAMES = (
    "pelvis", "spine", "chest", "neck", "head",
    "l_shoulder", "l_elbow", "l_wrist", "r_shoulder", "r_elbow", "r_wrist",
    "l_hip", "l_knee", "l_ankle", "l_toe", "r_hip", "r_knee", "r_ankle", "r_toe",
)
GT_PARENTS = (None, "pelvis", "spine", "chest", "neck",
              "chest", "l_shoulder", "l_elbow", "chest", "r_shoulder", "r_elbow",
              "pelvis", "l_hip", "l_knee", "l_ankle", "pelvis", "r_hip", "r_knee", "r_ankle")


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


def _arm_direction(pose: str, side: int) -> np.ndarray:
    a = np.radians(ARM_ANGLE_FROM_DOWN[pose])
    return np.array([side * np.sin(a), -np.cos(a), 0.0])


def mannequin_joints(pose: str) -> np.ndarray:
    """Ground-truth joint positions for a body of height 1 (before the final normalisation)."""
    j = {
        "pelvis": (0.0, 0.53, 0.0),
        "spine": (0.0, 0.615, -0.008),
        "chest": (0.0, 0.71, 0.0),
        "neck": (0.0, 0.835, -0.004),
        "head": (0.0, 0.885, 0.008),
    }
    for side, tag in ((1, "l"), (-1, "r")):
        d = _arm_direction(pose, side)
        shoulder = np.array([side * SHOULDER_X, SHOULDER_Y, 0.0])
        j[f"{tag}_shoulder"] = shoulder
        j[f"{tag}_elbow"] = shoulder + UPPER_ARM * d
        j[f"{tag}_wrist"] = shoulder + (UPPER_ARM + FOREARM) * d
        j[f"{tag}_hip"] = (side * HIP_X, HIP_Y, 0.0)
        j[f"{tag}_knee"] = (side * HIP_X, KNEE_Y, 0.008)
        j[f"{tag}_ankle"] = (side * HIP_X, ANKLE_Y, -0.008)
        j[f"{tag}_toe"] = (side * (HIP_X + 0.006), 0.014, 0.085)
    return np.array([j[n] for n in GT_NAMES], dtype=np.float64)


def _primitives(pose: str, joints: np.ndarray):
    """Tapered capsules (a, b, ra, rb) and ellipsoids (centre, radii) of a height-1 body."""
    p = {n: joints[i] for i, n in enumerate(GT_NAMES)}
    caps: list[tuple] = []
    ells: list[tuple] = [
        ((0.0, 0.52, -0.005), (0.095, 0.07, 0.066)),  # pelvis
        ((0.0, 0.6, -0.006), (0.086, 0.075, 0.06)),  # belly
        ((0.0, 0.665, -0.004), (0.088, 0.07, 0.062)),  # waist to ribs
        ((0.0, 0.735, 0.004), (0.1, 0.085, 0.068)),  # chest
        ((0.0, 0.935, 0.012), (0.054, 0.065, 0.062)),  # head
    ]
    caps.append((p["chest"] + [0, 0.06, -0.01], p["neck"] + [0, 0.04, 0], 0.03, 0.026))  # neck
    for side, tag in ((1, "l"), (-1, "r")):
        d = _arm_direction(pose, side)
        shoulder, elbow, wrist = p[f"{tag}_shoulder"], p[f"{tag}_elbow"], p[f"{tag}_wrist"]
        caps.append((np.array([side * 0.03, 0.79, -0.005]), shoulder, 0.045, 0.04))  # shoulder
        caps.append((shoulder, elbow, 0.036, 0.027))
        caps.append((elbow, wrist, 0.026, 0.019))
        caps.append((wrist, wrist + HAND * 0.85 * d, 0.021, 0.017))  # hand, fingers together
        hip, knee, ankle = p[f"{tag}_hip"], p[f"{tag}_knee"], p[f"{tag}_ankle"]
        caps.append((hip + [0, 0.015, 0], knee, 0.058, 0.036))
        caps.append((knee, ankle, 0.034, 0.023))
        heel = ankle + np.array([0.0, -0.016, -0.03])
        toe = np.array([ankle[0] + side * 0.008, 0.022, 0.118])
        caps.append((heel, toe, 0.028, 0.021))  # foot
    return caps, ells


def _capsule_distance(points: np.ndarray, a, b, ra: float, rb: float) -> np.ndarray:
    a = np.asarray(a, float)
    ab = np.asarray(b, float) - a
    t = np.clip(((points - a) @ ab) / float(ab @ ab), 0.0, 1.0)
    return np.linalg.norm(points - (a + t[:, None] * ab), axis=1) - (ra + t * (rb - ra))


def _ellipsoid_distance(points: np.ndarray, c, r) -> np.ndarray:
    r = np.asarray(r, float)
    q = (points - np.asarray(c, float)) / r
    return (np.linalg.norm(q, axis=1) - 1.0) * r.min()  # 1-Lipschitz approximation


def body_field_grid(axes: list[np.ndarray], caps, ells, k: float) -> np.ndarray:
    """Implicit body on a grid (negative inside): smooth union (polynomial smooth-min) of the
    primitives. Each primitive is evaluated only inside its bounding box grown by the blend
    width plus three cells; outside it its distance exceeds that margin, where the smooth-min
    equals the plain min, so the field is unchanged wherever it matters (near the surface)."""
    spacing = float(axes[0][1] - axes[0][0])
    margin = k + 3.0 * spacing
    field = np.full(tuple(len(x) for x in axes), 1.0)
    prims = [(lambda pts, c=c: _capsule_distance(pts, *c), np.minimum(c[0], c[1]) - max(c[2], c[3]),
              np.maximum(c[0], c[1]) + max(c[2], c[3])) for c in caps]
    prims += [(lambda pts, e=e: _ellipsoid_distance(pts, *e), np.asarray(e[0]) - np.asarray(e[1]),
               np.asarray(e[0]) + np.asarray(e[1])) for e in ells]
    for dist, lo, hi in prims:
        sl = tuple(slice(int(np.searchsorted(ax, l - margin)), int(np.searchsorted(ax, h + margin, side="right")))
                   for ax, l, h in zip(axes, np.asarray(lo, float), np.asarray(hi, float)))
        gx, gy, gz = np.meshgrid(axes[0][sl[0]], axes[1][sl[1]], axes[2][sl[2]], indexing="ij")
        d = dist(np.column_stack([gx.ravel(), gy.ravel(), gz.ravel()])).reshape(gx.shape)
        field[sl] = _smooth_min(field[sl], d, k)
    return field


def _smooth_min(a: np.ndarray, b: np.ndarray, k: float) -> np.ndarray:
    h = np.clip(0.5 + 0.5 * (b - a) / k, 0.0, 1.0)
    return b + (a - b) * h - k * h * (1.0 - h)


# Freudenthal split of the unit cube into 6 tetrahedra (consistent across neighbouring cubes).
_CUBE = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0], [0, 0, 1], [1, 0, 1], [0, 1, 1], [1, 1, 1]])
_TETS = np.array([[0, 1, 3, 7], [0, 1, 5, 7], [0, 2, 3, 7], [0, 2, 6, 7], [0, 4, 5, 7], [0, 4, 6, 7]])
_TET_EDGES = np.array([[0, 1], [0, 2], [0, 3], [1, 2], [1, 3], [2, 3]])


def marching_tetrahedra(field: np.ndarray, origin: np.ndarray, spacing: float) -> tuple[np.ndarray, np.ndarray]:
    """Zero level set of a grid scalar field (negative inside) as a closed, welded, outward
    triangle mesh. Vertices are shared through the grid edge they lie on."""
    f = np.where(field == 0.0, 1e-12, field)  # no vertex exactly on the surface
    nx, ny, nz = f.shape
    inside = f < 0
    # Cells with a sign change among their 8 corners.
    corner = lambda dx, dy, dz: inside[dx : nx - 1 + dx, dy : ny - 1 + dy, dz : nz - 1 + dz]  # noqa: E731
    any_in = np.zeros((nx - 1, ny - 1, nz - 1), bool)
    all_in = np.ones_like(any_in)
    for dx, dy, dz in _CUBE:
        c = corner(dx, dy, dz)
        any_in |= c
        all_in &= c
    cells = np.argwhere(any_in & ~all_in)
    flat = lambda ijk: (ijk[..., 0] * ny + ijk[..., 1]) * nz + ijk[..., 2]  # noqa: E731
    cube_ids = flat(cells[:, None, :] + _CUBE[None, :, :])  # (C, 8) grid point ids
    tet_ids = cube_ids[:, _TETS].reshape(-1, 4)  # (C*6, 4)
    vals = f.reshape(-1)[tet_ids]
    ins = vals < 0
    count = ins.sum(axis=1)
    keep = (count > 0) & (count < 4)
    tet_ids, vals, ins, count = tet_ids[keep], vals[keep], ins[keep], count[keep]

    # Sort each tet's corners: inside ones first (stable), so the cases reduce to 1 / 2 / 3 in.
    order = np.argsort(~ins, axis=1, kind="stable")
    tid = np.take_along_axis(tet_ids, order, axis=1)
    tv = np.take_along_axis(vals, order, axis=1)

    one = count == 1
    three = count == 3
    two = count == 2
    # 1 inside (corner 0): triangle on edges 0-1, 0-2, 0-3. 3 inside (0,1,2): edges 3-0, 3-1, 3-2.
    pairs1 = np.array([[0, 1], [0, 2], [0, 3]])
    pairs3 = np.array([[0, 3], [1, 3], [2, 3]])
    quad = np.array([[0, 2], [0, 3], [1, 3], [1, 2]])  # 2 inside (0,1): quad around
    tri_rows, tri_pairs = [], []
    for mask, pairs in ((one, pairs1), (three, pairs3)):
        rows = np.flatnonzero(mask)
        tri_rows.append(rows)
        tri_pairs.append(np.broadcast_to(pairs, (len(rows), 3, 2)))
    rows = np.flatnonzero(two)
    for tri in ((0, 1, 2), (0, 2, 3)):
        tri_rows.append(rows)
        tri_pairs.append(np.broadcast_to(quad[list(tri)], (len(rows), 3, 2)))
    rows = np.concatenate(tri_rows)
    pairs = np.concatenate(tri_pairs)  # (T, 3, 2) indices into the tet's sorted corners
    a_ids = np.take_along_axis(tid[rows][:, None, :].repeat(3, 1), pairs[..., :1], axis=2)[..., 0]
    b_ids = np.take_along_axis(tid[rows][:, None, :].repeat(3, 1), pairs[..., 1:], axis=2)[..., 0]
    n_points = np.int64(nx * ny * nz)
    keys = (np.minimum(a_ids, b_ids).astype(np.int64) * n_points + np.maximum(a_ids, b_ids)).reshape(-1)
    uniq_keys, inverse = np.unique(keys, return_inverse=True)
    uniq = np.stack(np.divmod(uniq_keys, n_points), axis=1)
    faces = inverse.reshape(-1, 3).astype(np.int64)

    def coords(ids: np.ndarray) -> np.ndarray:
        i, rem = np.divmod(ids, ny * nz)
        jj, kk = np.divmod(rem, nz)
        return origin + spacing * np.stack([i, jj, kk], axis=-1).astype(np.float64)

    fv = f.reshape(-1)
    f0, f1 = fv[uniq[:, 0]], fv[uniq[:, 1]]
    t = np.clip(f0 / (f0 - f1), 0.0, 1.0)
    p0, p1 = coords(uniq[:, 0]), coords(uniq[:, 1])
    verts = p0 + t[:, None] * (p1 - p0)

    # Orient outward: the normal must point from the tet's inside corners to its outside ones.
    tri = verts[faces]
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    tpos = coords(tid[rows])  # (T, 4, 3)
    n_in = count[rows]
    in_mask = np.arange(4)[None, :] < n_in[:, None]
    c_in = (tpos * in_mask[..., None]).sum(1) / n_in[:, None]
    c_out = (tpos * ~in_mask[..., None]).sum(1) / (4 - n_in)[:, None]
    flip = np.einsum("ij,ij->i", normal, c_out - c_in) < 0
    faces[flip] = faces[flip][:, [0, 2, 1]]
    return verts, faces


def _topology(verts: np.ndarray, faces: np.ndarray) -> dict:
    import pymeshlab

    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(vertex_matrix=verts, face_matrix=faces.astype(np.int32)))
    return ms.get_topological_measures()


def is_watertight(verts: np.ndarray, faces: np.ndarray) -> bool:
    """One closed two-manifold shell of genus 0 (pymeshlab's topological measures)."""
    t = _topology(verts, faces)
    return (t["boundary_edges"] == 0 and t["connected_components_number"] == 1 and t["is_mesh_two_manifold"]
            and t["non_two_manifold_edges"] == 0 and t["genus"] == 0)


def _decimate(verts: np.ndarray, faces: np.ndarray, target: int) -> tuple[np.ndarray, np.ndarray]:
    """Quadric decimation to `target` faces: fast-simplification, or pymeshlab's edge collapse
    with topology preserved when the fast result is not one closed genus-0 shell."""
    import fast_simplification

    v, f = fast_simplification.simplify(
        verts.astype(np.float32), faces.astype(np.int32), target_reduction=float(1.0 - target / len(faces))
    )
    v, f = np.asarray(v, dtype=np.float64), np.asarray(f, dtype=np.int64)
    if is_watertight(v, f):
        return v, f
    import pymeshlab

    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(vertex_matrix=verts, face_matrix=faces.astype(np.int32)))
    ms.meshing_remove_duplicate_vertices()
    ms.meshing_remove_null_faces()
    ms.meshing_decimation_quadric_edge_collapse(
        targetfacenum=int(target), preservetopology=True, preservenormal=True, qualitythr=0.5, autoclean=True
    )
    m = ms.current_mesh()
    return np.asarray(m.vertex_matrix(), dtype=np.float64), np.asarray(m.face_matrix(), dtype=np.int64)


def build_mesh(pose: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mesh vertices, faces and GT joints of a height-1 body (before normalisation)."""
    joints = mannequin_joints(pose)
    caps, ells = _primitives(pose, joints)
    spacing = 1.0 / GRID_CELLS_PER_HEIGHT
    lo = np.array([-0.62, -0.06, -0.12])
    hi = np.array([0.62, 1.06, 0.2])
    reach = np.max([np.abs(np.r_[a[0], b[0]]).max() + max(ra, rb) for a, b, ra, rb in caps])
    lo[0], hi[0] = -(reach + 0.03), reach + 0.03
    verts, faces = _polygonise(caps, ells, lo, hi, spacing)
    return verts, faces, joints


def _polygonise(caps, ells, lo: np.ndarray, hi: np.ndarray, spacing: float) -> tuple[np.ndarray, np.ndarray]:
    """The body's smooth union polygonised on a grid over [lo, hi] (symmetric about x = 0), then
    decimated to the sample's face budget."""
    n = np.ceil((hi - lo) / spacing).astype(int) + 1
    n[0] += (n[0] + 1) % 2  # odd count: the grid is symmetric about x = 0 with a node on it
    origin = np.array([-(n[0] - 1) / 2 * spacing, lo[1], lo[2]])
    axes = [origin[i] + spacing * np.arange(n[i]) for i in range(3)]
    field = body_field_grid(axes, caps, ells, BLEND)
    verts, faces = marching_tetrahedra(field, origin, spacing)
    return _decimate(verts, faces, TARGET_FACES)


# --- varied proportions (a procedural test set; the defaults above stay the sample) -----------

HEAD_RADII = (0.054, 0.065, 0.062)  # the sample's head ellipsoid (x, y, z), height-1 body
SKIRT_TOP, SKIRT_HEM = 0.54, 0.33  # the skirt's waist and hem heights (height-1 body)


@dataclass(frozen=True)
class Proportions:
    """How a varied body differs from the sample: head scale (1 = the sample's head, about
    1/8 of the height), arm length scale, a skirt from the hips to below the knees."""

    head: float = 1.0
    arm: float = 1.0
    skirt: bool = False


def varied_mesh(pose: str, prop: Proportions) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mesh vertices, faces and GT joints of a varied body (height-1 units before
    normalisation; same construction as `build_mesh`)."""
    joints = mannequin_joints(pose).copy()
    idx = {n: i for i, n in enumerate(GT_NAMES)}
    for side, tag in ((1, "l"), (-1, "r")):
        d = _arm_direction(pose, side)
        sh = joints[idx[f"{tag}_shoulder"]]
        joints[idx[f"{tag}_elbow"]] = sh + prop.arm * UPPER_ARM * d
        joints[idx[f"{tag}_wrist"]] = sh + prop.arm * (UPPER_ARM + FOREARM) * d
    caps, ells = _primitives(pose, joints)
    r = np.array(HEAD_RADII) * prop.head
    chin = 0.935 - HEAD_RADII[1]
    ells[-1] = ((0.0, chin + r[1] * 0.95, 0.012), tuple(r))  # the head grows upwards from the chin
    joints[idx["head"]] = (0.0, chin + 0.4 * r[1], 0.008)
    for side, tag in ((1, "l"), (-1, "r")):  # the hand scales with the arm
        w = joints[idx[f"{tag}_wrist"]]
        caps.append((w, w + HAND * 0.85 * prop.arm * _arm_direction(pose, side), 0.021, 0.017))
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
    verts, faces = _polygonise(caps, ells, lo, hi, spacing)
    return verts, faces, joints


# --- walk ------------------------------------------------------------------------------------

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


def _rx(a: np.ndarray) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    r = np.zeros(a.shape + (3, 3))
    r[..., 0, 0] = 1
    r[..., 1, 1], r[..., 1, 2], r[..., 2, 1], r[..., 2, 2] = c, -s, s, c
    return r


def _ry(a: np.ndarray) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    r = np.zeros(a.shape + (3, 3))
    r[..., 1, 1] = 1
    r[..., 0, 0], r[..., 0, 2], r[..., 2, 0], r[..., 2, 2] = c, s, -s, c
    return r


def _rz(a: np.ndarray) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    r = np.zeros(a.shape + (3, 3))
    r[..., 2, 2] = 1
    r[..., 0, 0], r[..., 0, 1], r[..., 1, 0], r[..., 1, 1] = c, -s, s, c
    return r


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
        rot[:, idx[f"{side}UpLeg"]] = _rx(-hip_flex)
        rot[:, idx[f"{side}Leg"]] = _rx(knee)
        # Foot kept about level (pitch cancels hip and knee), toes lifted a little in swing.
        rot[:, idx[f"{side}Foot"]] = _rx(hip_flex - knee - deg(6.0) * np.clip(np.cos(leg), 0, None))
        arm = w - 2 * np.pi * (lag + 0.5)  # arms counter-swing
        swing = deg(18.0) * np.sin(arm)
        rot[:, idx[f"{side}Shoulder"]] = _rz(np.full(n_frames, -s * deg(4.0)))
        rot[:, idx[f"{side}Arm"]] = _rx(-swing) @ _rz(np.full(n_frames, -s * deg(76.0)))
        elbow = deg(14.0) + deg(10.0) * np.clip(np.sin(arm), 0, None)
        rot[:, idx[f"{side}ForeArm"]] = _ry(-s * elbow)
    twist = deg(5.0) * np.sin(w)
    sway = deg(3.0) * np.sin(w)
    rot[:, idx["Hips"]] = _ry(twist) @ _rz(sway)
    rot[:, idx["Spine1"]] = _ry(-0.8 * twist)
    rot[:, idx["Spine2"]] = _ry(-0.5 * twist) @ _rx(np.full(n_frames, deg(3.0)))
    rot[:, idx["Neck"]] = _ry(0.3 * twist)
    root = np.tile(skel.offsets[0], (n_frames, 1))
    root[:, 0] += 0.012 * height * 100.0 * np.sin(w)  # sway over the stance foot
    # Pelvis bob: lower the hips so that the lower ankle stays at its rest height (the stance
    # foot on the floor); the hips dip when the legs are spread, rise at mid-stance.
    flat = Motion(skel, 1.0 / WALK_FPS, root, rot)
    ankles = [idx["LeftFoot"], idx["RightFoot"]]
    lowest = flat.world_positions()[:, ankles, 1].min(axis=1)
    root[:, 1] -= lowest - skel.rest_positions[ankles, 1].min()
    return Motion(skel, 1.0 / WALK_FPS, root, rot)


# --- assembly and output ---------------------------------------------------------------------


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
    from lazyrig.formats.bvh import write_bvh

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


# --- textured variant ---------------------------------------------------------------------


def texture_image() -> np.ndarray:
    """(S, S, 3) uint8 checker of TEXTURE_COLOURS."""
    cell = np.arange(TEXTURE_SIZE) * TEXTURE_CELLS // TEXTURE_SIZE
    odd = (cell[:, None] + cell[None, :]) % 2
    return np.asarray(TEXTURE_COLOURS, dtype=np.uint8)[odd]


def textured_mesh(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Vertices, faces and UVs (v up, rounded to UV_DIGITS) of a cylindrical map about the
    vertical axis through the body's centre; the corners of seam-crossing faces with u < 0.5
    become copies with u + 1, so no triangle interpolates across the seam."""
    v = np.asarray(vertices, dtype=np.float64)
    centre = 0.5 * (v.min(axis=0) + v.max(axis=0))
    height = float(np.ptp(v[:, 1]))
    u = np.arctan2(v[:, 0] - centre[0], v[:, 2] - centre[2]) / (2 * np.pi) + 0.5
    uv = np.stack([u, (v[:, 1] - v[:, 1].min()) / height], axis=1)
    f = np.asarray(faces, dtype=np.int64).copy()
    fu = uv[f, 0]
    crossing = np.ptp(fu, axis=1) > UV_SEAM_SPREAD
    low = crossing[:, None] & (fu < 0.5)
    copies, where = np.unique(f[low], return_inverse=True)
    f[low] = len(v) + where.reshape(-1)
    verts = np.concatenate([v, v[copies]])
    uvs = np.concatenate([uv, uv[copies] + np.array([1.0, 0.0])])
    used = np.zeros(len(verts), dtype=bool)
    used[f.ravel()] = True  # a vertex whose every face crossed the seam lives on as its copy only
    remap = np.cumsum(used) - 1
    return verts[used], remap[f], np.round(uvs[used], UV_DIGITS)


def textured_obj_text(vertices: np.ndarray, faces: np.ndarray, uvs: np.ndarray, mtl_name: str, header: str) -> str:
    """OBJ text with `vt`, one per vertex (corners written i/i), and the MTL reference."""
    v = "\n".join("v " + " ".join(f"{c:.6f}" for c in row) for row in vertices)
    t = "\n".join("vt " + " ".join(f"{c:.6f}" for c in row) for row in uvs)
    f = "\n".join("f " + " ".join(f"{i + 1}/{i + 1}" for i in row) for row in faces)
    return f"# {header}\nmtllib {mtl_name}\n{v}\n{t}\nusemtl mannequin\n{f}\n"


def mtl_text(texture_name: str) -> str:
    """The MTL of the textured OBJ: white diffuse under the checker texture."""
    return f"# lazyrig sample material\nnewmtl mannequin\nKd 1.000000 1.000000 1.000000\nd 1.0\nmap_Kd {texture_name}\n"


def textured_gltf(vertices: np.ndarray, faces: np.ndarray, uvs: np.ndarray, png: bytes, *, binary: bool,
                  image_uri: str) -> bytes:
    """A static textured glTF of the mesh: GLB with the PNG embedded, or .gltf with an
    embedded buffer and the PNG referenced by `image_uri` beside it."""
    import base64

    import pygltflib as g

    from lazyrig.mesh.normals import vertex_normals

    pos = np.asarray(vertices, dtype=np.float32)
    parts = [pos, vertex_normals(vertices, faces).astype(np.float32),
             np.stack([uvs[:, 0], 1.0 - uvs[:, 1]], axis=1).astype(np.float32),
             np.asarray(faces, dtype=np.uint32).reshape(-1)]
    blob, views = bytearray(), []
    for k, arr in enumerate(parts + ([np.frombuffer(png, dtype=np.uint8)] if binary else [])):
        while len(blob) % 4:
            blob.append(0)
        target = (34963 if k == 3 else 34962) if k < 4 else None
        views.append(g.BufferView(buffer=0, byteOffset=len(blob), byteLength=arr.nbytes, target=target))
        blob.extend(arr.tobytes())
    while len(blob) % 4:
        blob.append(0)
    n = len(pos)
    accessors = [
        g.Accessor(bufferView=0, componentType=g.FLOAT, count=n, type=g.VEC3,
                   min=[float(x) for x in pos.min(axis=0)], max=[float(x) for x in pos.max(axis=0)]),
        g.Accessor(bufferView=1, componentType=g.FLOAT, count=n, type=g.VEC3),
        g.Accessor(bufferView=2, componentType=g.FLOAT, count=n, type=g.VEC2),
        g.Accessor(bufferView=3, componentType=g.UNSIGNED_INT, count=int(faces.size), type=g.SCALAR),
    ]
    image = g.Image(name="mannequin_texture", bufferView=4, mimeType="image/png") if binary else \
        g.Image(name="mannequin_texture", uri=image_uri)
    doc = g.GLTF2(
        asset=g.Asset(version="2.0", generator="lazyrig sample"), scene=0,
        scenes=[g.Scene(nodes=[0])], nodes=[g.Node(name="mannequin", mesh=0)],
        meshes=[g.Mesh(name="mannequin", primitives=[g.Primitive(
            attributes=g.Attributes(POSITION=0, NORMAL=1, TEXCOORD_0=2), indices=3, material=0)])],
        materials=[g.Material(name="mannequin", pbrMetallicRoughness=g.PbrMetallicRoughness(
            baseColorTexture=g.TextureInfo(index=0), metallicFactor=0.0, roughnessFactor=1.0))],
        textures=[g.Texture(sampler=0, source=0)], images=[image],
        samplers=[g.Sampler(magFilter=9729, minFilter=9987, wrapS=10497, wrapT=10497)],
        accessors=accessors, bufferViews=views, buffers=[g.Buffer(byteLength=len(blob))],
    )
    if binary:
        doc.set_binary_blob(bytes(blob))
        return b"".join(doc.save_to_bytes())
    doc.buffers[0].uri = "data:application/octet-stream;base64," + base64.b64encode(bytes(blob)).decode("ascii")
    return doc.to_json(separators=(",", ":")).encode("utf-8")


def write_textured(out: Path, sample: Sample) -> dict[str, Path]:
    """The textured variant's files in `out` (see the module docstring), each atomically."""
    from lazyrig.atomic import write_bytes_atomic
    from lazyrig.report.render import encode_png

    paths = {"textured_mesh": out / "mannequin_textured.obj", "material": out / "mannequin_textured.mtl",
             "texture": out / "mannequin_texture.png", "textured_glb": out / "mannequin_textured.glb",
             "textured_gltf": out / "mannequin_textured.gltf"}
    verts, faces, uvs = textured_mesh(sample.vertices, sample.faces)
    png = encode_png(texture_image())
    header = f"lazyrig sample mannequin, textured, pose {sample.pose}, height {sample.height:g} m, Y up, facing +Z"
    write_bytes_atomic(paths["texture"], png)
    write_text_atomic(paths["material"], mtl_text(paths["texture"].name))
    write_text_atomic(paths["textured_mesh"], textured_obj_text(verts, faces, uvs, paths["material"].name, header))
    write_bytes_atomic(paths["textured_glb"], textured_gltf(verts, faces, uvs, png, binary=True, image_uri=""))
    write_bytes_atomic(paths["textured_gltf"], textured_gltf(verts, faces, uvs, png, binary=False,
                                                             image_uri=paths["texture"].name))
    return paths
