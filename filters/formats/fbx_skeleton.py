"""The FBX skeleton: an armature Null holding one LimbNode Model (+ NodeAttribute) per joint,
the Skin Deformer with one Cluster per joint, and the BindPose."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lazyrig.formats.fbx_convert import translation_matrix
from lazyrig.formats.fbx_nodes import array, f64, i32, i64, object_name, p_node, prop, string
from lazyrig.formats.fbx_objects import ObjectGraph
from lazyrig.formats.names import made_unique
from lazyrig.model.rigged import RiggedMesh

JOINT_SIZE = 0.02  # LimbNode display size, a fraction of the skeleton's extent
DEFORM_ACCURACY = 50.0  # Skin Link_DeformAcuracy, the SDK's default


@dataclass(frozen=True, eq=False)
class SkeletonIds:
    """The armature's and every joint's Model id, with what the animation needs of the bind."""

    armature: int
    joints: list[int]
    bind_local: np.ndarray  # (J, 3) bind translations relative to the parent
    extent: float  # largest side of the joints' bounding box (1.0 when flat)


def cluster_members(rigged: RiggedMesh) -> list[tuple[np.ndarray, np.ndarray]]:
    """Per joint: (vertex indices, weights) of every vertex it influences (weight > 0)."""
    joints = np.asarray(rigged.skin_joints, dtype=np.int64)
    weights = np.asarray(rigged.skin_weights, dtype=np.float64)
    v_idx = np.repeat(np.arange(joints.shape[0]), joints.shape[1])
    j_flat, w_flat = joints.ravel(), weights.ravel()
    keep = w_flat > 0
    v_idx, j_flat, w_flat = v_idx[keep], j_flat[keep], w_flat[keep]
    # Merge duplicate (vertex, joint) slots, then group by joint.
    key = j_flat * joints.shape[0] + v_idx
    uniq, inverse = np.unique(key, return_inverse=True)
    w_sum = np.bincount(inverse, weights=w_flat)
    j_u, v_u = uniq // joints.shape[0], uniq % joints.shape[0]
    bounds = np.searchsorted(j_u, np.arange(rigged.n_joints + 1))
    return [(v_u[a:b], w_sum[a:b]) for a, b in zip(bounds[:-1], bounds[1:])]


def unique_names(joint_names, reserved=()) -> list[str]:
    """Joint names made unique and non-empty (readers bind animation by name): repeats and
    clashes with `reserved` get a numeric suffix, empty names become joint<index>."""
    return made_unique([str(name).strip() or f"joint{j}" for j, name in enumerate(joint_names)], reserved)


def add_skeleton(graph: ObjectGraph, rigged: RiggedMesh, armature_name: str, joint_names: list[str]) -> SkeletonIds:
    """The armature Null (importers name the armature after it) and the joint hierarchy under it."""
    arm_id, arm_attr_id = graph.new_id(), graph.new_id()
    graph.model(arm_id, armature_name, "Null", (0, 0, 0))
    attr = graph.add(b"NodeAttribute", i64(arm_attr_id), object_name(armature_name, "NodeAttribute"), string("Null"))
    attr.add(b"TypeFlags", string("Null"))
    graph.connect(arm_attr_id, arm_id)
    graph.connect(arm_id, 0)
    bind_local = rigged.bind_local_translations()
    joint_ids = [graph.new_id() for _ in range(rigged.n_joints)]
    extent = float(np.ptp(rigged.joint_positions, axis=0).max()) or 1.0
    for j, name in enumerate(joint_names):
        graph.model(joint_ids[j], name, "LimbNode", bind_local[j])
        attr_id = graph.new_id()
        attr = graph.add(b"NodeAttribute", i64(attr_id), object_name(name, "NodeAttribute"), string("LimbNode"))
        p70 = p_node(attr)
        prop(p70, "Size", "double", "Number", "", f64(extent * JOINT_SIZE))
        attr.add(b"TypeFlags", string("Skeleton"))
        graph.connect(attr_id, joint_ids[j])
        parent = int(rigged.joint_parents[j])
        graph.connect(joint_ids[j], arm_id if parent < 0 else joint_ids[parent])
    return SkeletonIds(arm_id, joint_ids, bind_local, extent)


def add_skin(graph: ObjectGraph, rigged: RiggedMesh, mesh_name: str, geom_id: int, joint_names: list[str],
             joint_ids: list[int]) -> None:
    """The Skin Deformer on the Geometry and one Cluster per joint (its vertices and weights)."""
    skin_id = graph.new_id()
    skin = graph.add(b"Deformer", i64(skin_id), object_name(mesh_name, "Deformer"), string("Skin"))
    skin.add(b"Version", i32(101))
    skin.add(b"Link_DeformAcuracy", f64(DEFORM_ACCURACY))
    skin.add(b"SkinningType", string("Linear"))
    graph.connect(skin_id, geom_id)
    for j, (indices, weights) in enumerate(cluster_members(rigged)):
        cluster_id = graph.new_id()
        name = joint_names[j]
        cluster = graph.add(b"Deformer", i64(cluster_id), object_name(name, "SubDeformer"), string("Cluster"))
        cluster.add(b"Version", i32(100))
        cluster.add(b"UserData", string(""), string(""))
        cluster.add(b"Indexes", array(b"i", indices))
        cluster.add(b"Weights", array(b"d", weights))
        cluster.add(b"Transform", array(b"d", translation_matrix(-rigged.joint_positions[j])))
        cluster.add(b"TransformLink", array(b"d", translation_matrix(rigged.joint_positions[j])))
        graph.connect(cluster_id, skin_id)
        graph.connect(joint_ids[j], cluster_id)


def add_bind_pose(graph: ObjectGraph, rigged: RiggedMesh, mesh_name: str, mesh_id: int, skeleton: SkeletonIds) -> None:
    """The BindPose: the mesh and armature at the origin, every joint at its bind position."""
    pose = graph.add(b"Pose", i64(graph.new_id()), object_name(f"{mesh_name}_bindpose", "Pose"), string("BindPose"))
    pose.add(b"Type", string("BindPose"))
    pose.add(b"Version", i32(100))
    pose.add(b"NbPoseNodes", i32(rigged.n_joints + 2))
    for node_id, position in [(mesh_id, (0, 0, 0)), (skeleton.armature, (0, 0, 0))] + \
            list(zip(skeleton.joints, rigged.joint_positions)):
        pose_node = pose.add(b"PoseNode")
        pose_node.add(b"Node", i64(node_id))
        pose_node.add(b"Matrix", array(b"d", translation_matrix(position)))
