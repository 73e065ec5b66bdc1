"""FBX animation: per clip an AnimationStack with its BaseLayer, and per joint the Lcl Rotation
(eEulerXYZ degrees) and, where it moves, Lcl Translation curve nodes with three curves each."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lazyrig.formats.fbx_convert import KTIME_PER_SECOND, nominal_rate, quats_to_euler_degrees
from lazyrig.formats.fbx_nodes import array, f64, i32, i64, object_name, p_node, prop, string
from lazyrig.formats.fbx_objects import ObjectGraph
from lazyrig.formats.fbx_skeleton import SkeletonIds
from lazyrig.model.rigged import RiggedMesh

KEY_FLAGS_LINEAR = 0x00000004 | 0x00000100  # linear interpolation, auto tangent
KEY_DATA_FLOAT = (0.0, 0.0, 9.419963346924634e-30, 0.0)  # default weights/velocities
STILL_TRANSLATION = 1e-7  # of the skeleton's extent: a joint moving less keeps its bind offset


@dataclass(frozen=True, eq=False)
class ClipKeys:
    """One clip as FBX keys: rotations and translations per frame, key times in KTime."""

    name: str
    fps: float
    ktimes: np.ndarray  # (F,) int64
    rotations: np.ndarray  # (F, J, 4)
    translations: np.ndarray  # (F, J, 3)

    @property
    def stop(self) -> int:
        return int(self.ktimes[-1])


def clip_keys(clip) -> ClipKeys:
    """A clip's keys; a single pose is held for one frame (readers want a non-empty time span)."""
    rotations = np.asarray(clip.rotations, dtype=np.float64)
    translations = np.asarray(clip.translations, dtype=np.float64)
    if rotations.shape[0] == 1:
        rotations, translations = np.repeat(rotations, 2, 0), np.repeat(translations, 2, 0)
    fps = nominal_rate(1.0 / clip.frame_time)
    ktimes = np.round(np.arange(rotations.shape[0]) * (KTIME_PER_SECOND / fps)).astype(np.int64)
    return ClipKeys(str(clip.name), fps, ktimes, rotations, translations)


@dataclass(frozen=True, eq=False)
class _Keys:
    """What every curve of one clip shares: the key times, count, flags and data arrays."""

    times: tuple[bytes, bytes]
    count: tuple[bytes, bytes]
    flags: tuple[bytes, bytes]
    data: tuple[bytes, bytes]


def add_animation(graph: ObjectGraph, rigged: RiggedMesh, clips: list[ClipKeys], skeleton: SkeletonIds) -> None:
    """One AnimationStack (with its BaseLayer) per clip, the joints' curve nodes under it."""
    tolerance = STILL_TRANSLATION * skeleton.extent
    key_flags = array(b"i", [KEY_FLAGS_LINEAR])
    key_data = array(b"f", KEY_DATA_FLOAT)
    for clip in clips:
        layer_id = _stack(graph, clip)
        keys = _Keys(array(b"l", clip.ktimes), array(b"i", [len(clip.ktimes)]), key_flags, key_data)
        euler = quats_to_euler_degrees(clip.rotations)
        for j in range(rigged.n_joints):
            joint_id = skeleton.joints[j]
            moves = np.abs(clip.translations[:, j] - skeleton.bind_local[j]).max() > tolerance
            if j == 0 or rigged.joint_parents[j] < 0 or moves:
                _curve_node(graph, layer_id, joint_id, "T", "Lcl Translation", clip.translations[:, j], keys)
            _curve_node(graph, layer_id, joint_id, "R", "Lcl Rotation", euler[:, j], keys)


def _stack(graph: ObjectGraph, clip: ClipKeys) -> int:
    """The clip's AnimationStack and its BaseLayer; returns the layer's id."""
    stack_id, layer_id = graph.new_id(), graph.new_id()
    stack = graph.add(b"AnimationStack", i64(stack_id), object_name(clip.name, "AnimStack"), string(""))
    p70 = p_node(stack)
    for key in ("LocalStart", "ReferenceStart"):
        prop(p70, key, "KTime", "Time", "", i64(0))
    for key in ("LocalStop", "ReferenceStop"):
        prop(p70, key, "KTime", "Time", "", i64(clip.stop))
    graph.add(b"AnimationLayer", i64(layer_id), object_name("BaseLayer", "AnimLayer"), string(""))
    graph.connect(layer_id, stack_id)
    return layer_id


def _curve_node(graph: ObjectGraph, layer_id: int, model_id: int, short: str, channel: str, values: np.ndarray,
                keys: _Keys) -> None:
    """A curve node driving `channel` of the model, with one curve per axis."""
    node_id = graph.new_id()
    node = graph.add(b"AnimationCurveNode", i64(node_id), object_name(short, "AnimCurveNode"), string(""))
    p70 = p_node(node)
    for axis in range(3):
        prop(p70, f"d|{'XYZ'[axis]}", "Number", "", "A", f64(values[0, axis]))
    graph.connect(node_id, layer_id)
    graph.connect(node_id, model_id, channel)
    for axis in range(3):
        curve_id = graph.new_id()
        curve = graph.add(b"AnimationCurve", i64(curve_id), object_name("", "AnimCurve"), string(""))
        curve.add(b"Default", f64(values[0, axis]))
        curve.add(b"KeyVer", i32(4008))
        curve.add(b"KeyTime", keys.times)
        curve.add(b"KeyValueFloat", array(b"f", values[:, axis]))
        curve.add(b"KeyAttrFlags", keys.flags)
        curve.add(b"KeyAttrDataFloat", keys.data)
        curve.add(b"KeyAttrRefCount", keys.count)
        graph.connect(curve_id, node_id, f"d|{'XYZ'[axis]}")
