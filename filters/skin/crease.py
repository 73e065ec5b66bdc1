"""Where a skin creases at the shoulder against an artist's (`bench/bench_crease.py`): the fold measure.

A crease is a narrow line, so the mean vertex distance of `metrics.deformation_error` barely sees it;
the normals do. For each shoulder, a set of strong poses (`shoulder_poses`: the arm raised and lowered
45 / 90 / 135 degrees about the bench's two axes, the arm over the head included, and the clavicle, which
the bench's bends never move, raised, lowered and pushed forward and back) is applied by linear blend
skinning to the reference skin and to ours, each on its own skeleton; over the reference's blend there
(the vertices whose moving share lies strictly between blend_lo and blend_hi, grown by crease_rings
rings: one region for every skin compared, so a wider blend of ours is not a larger denominator) the
fold is the mean of 1 - cos between the two posed face normals, overall and by where the face lies on
the trunk side of the shoulder (top, back = the shoulder blade, under = the armpit, front = the chest).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lazyrig.model.skeleton import topological_order
from lazyrig.rotations import axis_angle_to_matrix
from lazyrig.skin.metrics import Skeleton, bend_poses, body_frame, moving_share
from lazyrig.skin.thresholds import SKIN_THRESHOLDS

PARTS = ("top", "back", "under", "front")  # trunk-side quadrants around a shoulder (`shoulder_parts`)
SHOULDER_ANGLES = (45.0, 90.0, 135.0, -45.0, -90.0, -135.0)  # the arm's bends about each bench axis, degrees
OVERHEAD = (30.0, 120.0)  # the arm over the head: the clavicle raised this much, then the shoulder this much more, degrees
GIRDLE_POSES = (("elevate", 25.0), ("elevate", 40.0), ("elevate", -25.0), ("protract", 25.0), ("protract", -25.0))


@dataclass(frozen=True)
class Pose:
    """A named pose of one shoulder: local rotations (joint, (3, 3)) applied down the tree."""

    name: str
    group: str  # "arm" (the canonical shoulder bent) or "girdle" (the clavicle moved, the arm with it)
    rotations: tuple


def clavicle_of(parents: np.ndarray, roles: np.ndarray, shoulder: int) -> int:
    """The arm's first joint above its canonical shoulder (a rig's clavicle; the top of its chain of the
    arm's role), -1 when the shoulder hangs from the trunk directly."""
    parents, roles = np.asarray(parents, dtype=np.int64), np.asarray(roles, dtype=np.int64)
    top, j = -1, parents[shoulder]
    while j >= 0 and roles[j] == roles[shoulder]:
        top, j = j, parents[j]
    return top


def shoulder_poses(ref: Skeleton, skel: Skeleton, roles: np.ndarray, side: str) -> list[Pose]:
    """The strong poses of one side (`side` "l" / "r") on `skel`, their axes from the reference
    skeleton's frame (as the bench's bends): the arm's bends (the bench's axes x SHOULDER_ANGLES),
    and, where `skel` has a clavicle (`clavicle_of`), the girdle's (GIRDLE_POSES, about the front axis
    to raise, the up axis to push forward) and the arm over the head (the clavicle raised 30 and the
    shoulder 120 more about the front axis)."""
    key = f"{side}_shoulder"
    if key not in skel.keys or key not in ref.keys:
        return []
    shoulder = skel.keys[key]
    axes = [b.axis for b in bend_poses(ref) if b.key == key and b.angle_deg == SKIN_THRESHOLDS.pose_angles_deg[0]]
    poses = [Pose(f"arm{i}{a:+.0f}", "arm", ((shoulder, axis_angle_to_matrix(ax, np.radians(a))),))
             for i, ax in enumerate(axes) for a in SHOULDER_ANGLES]
    clav = clavicle_of(skel.parents, roles, shoulder)
    if clav < 0:
        return poses
    up, _, front = body_frame(ref)
    lift = front if side == "l" else -front  # about +front the left side's outer end rises
    about = {"elevate": lift, "protract": up if side == "l" else -up}
    poses += [Pose(f"{kind}{a:+.0f}", "girdle", ((clav, axis_angle_to_matrix(about[kind], np.radians(a))),)) for kind, a in GIRDLE_POSES]
    poses.append(Pose("overhead", "girdle", ((clav, axis_angle_to_matrix(lift, np.radians(OVERHEAD[0]))),
                                             (shoulder, axis_angle_to_matrix(lift, np.radians(OVERHEAD[1]))))))
    return poses


def pose_skin(vertices: np.ndarray, positions: np.ndarray, parents: np.ndarray, joints: np.ndarray,
              weights: np.ndarray, rotations) -> np.ndarray:
    """Linear blend skinning of local rotations [(joint, (3, 3))] about their joints, each joint's
    transform its parent's then its own (a clavicle's carries the arm)."""
    parents = np.asarray(parents, dtype=np.int64)
    local = dict(rotations)
    mats = np.tile(np.eye(4), (len(parents), 1, 1))
    for j in topological_order(parents):
        m = np.eye(4)
        if j in local:
            m[:3, :3] = local[j]
            m[:3, 3] = positions[j] - local[j] @ positions[j]
        mats[j] = mats[parents[j]] @ m if parents[j] >= 0 else m
    w = np.asarray(weights, dtype=np.float64)
    w = w / np.maximum(w.sum(axis=1, keepdims=True), 1e-12)
    moved = np.einsum("vkij,vj->vki", mats[np.asarray(joints, dtype=np.int64)][..., :3, :], np.c_[vertices, np.ones(len(vertices))])
    return np.einsum("vk,vki->vi", w, moved)


def blend_region(share: np.ndarray, faces: np.ndarray, rings: int = SKIN_THRESHOLDS.crease_rings) -> np.ndarray:
    """(V,) the vertices whose share lies strictly between blend_lo and blend_hi, grown `rings` rings over the faces."""
    region = (share > SKIN_THRESHOLDS.blend_lo) & (share < SKIN_THRESHOLDS.blend_hi)
    f = np.asarray(faces, dtype=np.int64)
    for _ in range(rings):
        touched = region[f].any(axis=1)
        region = region.copy()
        region[f[touched].ravel()] = True
    return region


def face_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(F, 3) unit normals (zero-area faces: zero)."""
    n = np.cross(vertices[faces[:, 1]] - vertices[faces[:, 0]], vertices[faces[:, 2]] - vertices[faces[:, 0]])
    return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-15)


def fold(ref_posed: np.ndarray, our_posed: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(F,) 1 - cos between the two posed meshes' face normals: 0 where they bend alike, 2 flipped."""
    return 1.0 - np.einsum("fk,fk->f", face_normals(ref_posed, faces), face_normals(our_posed, faces))


def shoulder_parts(vertices: np.ndarray, ref: Skeleton, side: str) -> np.ndarray:
    """(V,) where each vertex lies about the reference's shoulder: PARTS' index on the trunk side (the
    larger of its offsets up / down and front / back), len(PARTS) past the joint on the arm's side."""
    up, left, front = body_frame(ref)
    rel = vertices - ref.positions[ref.keys[f"{side}_shoulder"]]
    u, f = rel @ up, rel @ front
    part = np.where(np.abs(u) >= np.abs(f), np.where(u >= 0, 0, 2), np.where(f < 0, 1, 3))
    return np.where(rel @ (left if side == "l" else -left) > 0, len(PARTS), part)


def shoulder_crease(vertices: np.ndarray, faces: np.ndarray, ref: Skeleton, ref_skin: tuple, ref_roles: np.ndarray,
                    ours: Skeleton, our_skin: tuple, our_roles: np.ndarray) -> dict:
    """{group: {"all" | part: mean fold}} over both shoulders' `shoulder_poses` ("arm", "girdle"),
    each skin on its own skeleton, over the reference's blend of the moved joint (`blend_region`);
    NaN where a group has no pose or no face."""
    faces = np.asarray(faces, dtype=np.int64)
    sums: dict = {g: {p: [] for p in ("all",) + PARTS} for g in ("arm", "girdle")}
    for side in ("l", "r"):
        ref_poses = {p.name: p for p in shoulder_poses(ref, ref, ref_roles, side)}
        for pose in shoulder_poses(ref, ours, our_roles, side):
            if pose.name not in ref_poses:
                continue
            rp = ref_poses[pose.name]
            share = moving_share(ref.parents, *ref_skin, rp.rotations[0][0])
            faces_in = blend_region(share, faces)[faces].all(axis=1)
            if not faces_in.any():
                continue
            sub = faces[faces_in]
            err = fold(pose_skin(vertices, ref.positions, ref.parents, *ref_skin, rp.rotations),
                       pose_skin(vertices, ours.positions, ours.parents, *our_skin, pose.rotations), sub)
            part = shoulder_parts(vertices, ref, side)[sub[:, 0]]
            sums[pose.group]["all"].append(float(err.mean()))
            for i, name in enumerate(PARTS):
                if (part == i).any():
                    sums[pose.group][name].append(float(err[part == i].mean()))
    return {g: {p: float(np.mean(v)) if v else float("nan") for p, v in parts.items()} for g, parts in sums.items()}

