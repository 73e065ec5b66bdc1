"""FBX animation input: the LimbNode skeleton and its first animation stack, baked to frames.

Reads binary FBX 7.x and ASCII FBX 7.x (node tree from :mod:`.fbx_read`). The skeleton is the
largest tree of ``LimbNode`` (or ``Limb``/``Root``) models; the transforms of the models above it
(an armature ``Null``, unit scales, axis changes) are folded into the root, so world joint
positions are those of the file, in its own units and axes. Each model's local matrix follows
the FBX SDK::

    T(t + Roff + Rp) @ Rpre @ R @ Rpost^-1 @ T(-Rp + Soff + Sp) @ S @ T(-Sp)

with ``R`` from ``Lcl Rotation`` in the model's ``RotationOrder`` (degrees) and ``Rpre``/``Rpost``
in XYZ order. ``RotationOrder`` and pre/post rotations count only when ``RotationActive`` is set
(as Blender's importer reads them; pivots and offsets always count). The rest pose is the models' static property values; the
frames are the first ``AnimationStack``'s first layer sampled at the file's frame rate
(``GlobalSettings`` ``TimeMode``/``CustomFrameRate``) over the stack's time span. Curves are
evaluated with their own interpolation (constant, linear, cubic Hermite with the stored
slopes; tangent weights are not read). Leaf LimbNodes without rotation curves (Blender's
``*_end`` leaf bones) become end effectors. The rest pose is the ``BindPose`` where the file has
one (files with a skinned mesh: Blender writes the current pose, not the rest, as the models'
property values), else the models' static values. See :mod:`.world_motion` for how the world matrices
become a BVH-convention Motion.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lazyrig.errors import InputError
from lazyrig.model.skeleton import Motion
from lazyrig.formats.fbx_read import FbxDocument, connections, objects_by_id, parse_fbx_bytes, properties70, split_object_name
from lazyrig.formats.fbx_convert import KTIME_PER_SECOND, TIME_MODE_CUSTOM
from lazyrig.formats.fbx_transform import CHANNELS, int_prop, local_matrices, static_channels
from lazyrig.formats.names import made_unique
from lazyrig.formats.world_motion import motion_from_world

JOINT_KINDS = ("LimbNode", "Limb", "Root")
# GlobalSettings TimeMode (FBX SDK FbxTime::EMode) -> frames per second
TIME_MODE_FPS = {1: 120.0, 2: 100.0, 3: 60.0, 4: 50.0, 5: 48.0, 6: 30.0, 7: 30.0, 8: 29.97, 9: 29.97,
                 10: 25.0, 11: 24.0, 12: 1000.0, 13: 23.976, 15: 96.0, 16: 72.0, 17: 59.94, 18: 119.88}
DEFAULT_FPS = 30.0  # FBX SDK's default time mode when the file says nothing
MAX_FRAMES = 200_000  # 28 minutes at 120 fps: a longer span is damaged key times, not a clip
INTERP_CONSTANT, INTERP_LINEAR, INTERP_CUBIC = 0x2, 0x4, 0x8  # KeyAttrFlags interpolation bits


@dataclass
class _Curve:
    """One animation curve: key times (s), values, and per-key interpolation and slopes."""

    times: np.ndarray
    values: np.ndarray
    interp: np.ndarray  # per key: interpolation to the next key
    right_slope: np.ndarray
    next_left_slope: np.ndarray


def _curve(node, path: str) -> _Curve:
    """Decode an AnimationCurve record (KeyTime/KeyValueFloat/KeyAttr*)."""
    get = {c.name: c.prop(0) for c in node.children}
    times, values = get.get("KeyTime"), get.get("KeyValueFloat")
    if values is None:
        values = get.get("KeyValueDouble")
    if not isinstance(times, np.ndarray) or not isinstance(values, np.ndarray) or times.size != values.size:
        raise InputError(path, "FBX AnimationCurve without matching KeyTime and KeyValueFloat arrays")
    n = times.size
    values = values.astype(np.float64)
    times_s = times.astype(np.float64) / KTIME_PER_SECOND
    if not (np.all(np.isfinite(values)) and np.all(np.diff(times_s) > 0)):
        raise InputError(path, "FBX AnimationCurve has non-finite values or key times not increasing")
    interp = np.full(n, INTERP_LINEAR, dtype=np.int64)
    right = np.zeros(n)
    next_left = np.zeros(n)
    flags, data, refs = get.get("KeyAttrFlags"), get.get("KeyAttrDataFloat"), get.get("KeyAttrRefCount")
    if isinstance(flags, np.ndarray) and flags.size:
        counts = refs.astype(np.int64) if isinstance(refs, np.ndarray) and refs.size == flags.size else None
        if counts is None or np.any(counts < 0) or counts.sum() != n:
            counts = np.full(flags.size, 0, dtype=np.int64)
            counts[0] = n  # one attribute set for every key (what some writers do)
        key_attr = np.repeat(np.arange(flags.size), counts)
        bits = flags.astype(np.int64)[key_attr]
        interp = np.where(bits & INTERP_CONSTANT, INTERP_CONSTANT,
                          np.where(bits & INTERP_CUBIC, INTERP_CUBIC, INTERP_LINEAR))
        if isinstance(data, np.ndarray) and data.size >= 4 * flags.size:
            slopes = data[:4 * flags.size].astype(np.float64).reshape(-1, 4)
            right, next_left = slopes[key_attr, 0], slopes[key_attr, 1]
            right = np.where(np.isfinite(right), right, 0.0)
            next_left = np.where(np.isfinite(next_left), next_left, 0.0)
    return _Curve(times_s, values, interp, right, next_left)


def evaluate_curve(curve: _Curve, t: np.ndarray) -> np.ndarray:
    """Curve values at times `t` (s); held constant before the first and after the last key."""
    times, values = curve.times, curve.values
    if times.size == 1:
        return np.full(t.shape, values[0])
    k = np.clip(np.searchsorted(times, t, side="right") - 1, 0, times.size - 2)
    t0, t1 = times[k], times[k + 1]
    dt = t1 - t0
    s = np.clip((t - t0) / dt, 0.0, 1.0)
    v0, v1 = values[k], values[k + 1]
    linear = v0 + s * (v1 - v0)
    s2, s3 = s * s, s * s * s
    cubic = ((2 * s3 - 3 * s2 + 1) * v0 + (s3 - 2 * s2 + s) * dt * curve.right_slope[k]
             + (-2 * s3 + 3 * s2) * v1 + (s3 - s2) * dt * curve.next_left_slope[k])
    mode = curve.interp[k]
    out = np.where(mode == INTERP_CONSTANT, np.where(s >= 1.0, v1, v0), np.where(mode == INTERP_CUBIC, cubic, linear))
    out = np.where(t <= times[0], values[0], out)
    return np.where(t >= times[-1], values[-1], out)


def _frame_rate(doc: FbxDocument) -> float | None:
    """Frames per second GlobalSettings declare (TimeMode or CustomFrameRate); None when unknown."""
    settings = properties70(doc.find("GlobalSettings") or doc)
    mode = int_prop(settings, "TimeMode", 0)
    if mode == TIME_MODE_CUSTOM:
        custom = settings.get("CustomFrameRate")
        if custom and isinstance(custom[0], (int, float)) and np.isfinite(custom[0]) and custom[0] > 0:
            return float(custom[0])
        return None
    return TIME_MODE_FPS.get(mode)


def _animation_layer(doc: FbxDocument, objects: dict, conns, path: str, warnings: list[str]) -> int | None:
    """The first layer of the first AnimationStack (None without one); extra ones are warned about."""
    stacks = [uid for uid, o in objects.items() if o.name == "AnimationStack"]
    if not stacks:
        return None
    if len(stacks) > 1:
        warnings.append(f"{path}: {len(stacks)} animation stacks; read the first "
                        f"({split_object_name(objects[stacks[0]].prop(1, ''))[0]!r})")
    layers = [c for kind, c, p, _ in conns if kind == "OO" and p == stacks[0]
              and c in objects and objects[c].name == "AnimationLayer"]
    if len(layers) > 1:
        warnings.append(f"{path}: {len(layers)} animation layers; read the first (no blending)")
    return layers[0] if layers else None


def _time_span(objects: dict, stack_of_layer: int | None, conns, curves: list[_Curve]) -> tuple[float, float] | None:
    """(start, stop) in s: the stack's LocalStart/LocalStop, else the curves' keys; None without either."""
    for kind, c, p, _ in conns:
        if c == stack_of_layer and p in objects and objects[p].name == "AnimationStack":
            props = properties70(objects[p])
            start, stop = props.get("LocalStart"), props.get("LocalStop")
            if start and stop and isinstance(start[0], int) and isinstance(stop[0], int) and stop[0] >= start[0]:
                return start[0] / KTIME_PER_SECOND, stop[0] / KTIME_PER_SECOND
    if curves:
        return min(float(c.times[0]) for c in curves), max(float(c.times[-1]) for c in curves)
    return None


def _bind_pose(objects: dict, path: str) -> dict[int, np.ndarray]:
    """Global rest matrices {model id: (4, 4)} of the first BindPose (empty when there is none)."""
    for obj in objects.values():
        if obj.name != "Pose" or str(obj.prop(2, "")) != "BindPose":
            continue
        out = {}
        for node in obj.find_all("PoseNode"):
            ref, matrix = node.find("Node"), node.find("Matrix")
            uid = ref.prop(0) if ref is not None else None
            values = matrix.prop(0) if matrix is not None else None
            if isinstance(uid, int) and isinstance(values, np.ndarray) and values.size == 16:
                m = values.astype(np.float64).reshape(4, 4).T  # FBX stores the translation in [12:15]
                if not np.all(np.isfinite(m)):
                    raise InputError(path, "FBX BindPose matrix is not finite")
                out[uid] = m
        return out
    return {}


def fbx_document_motion(doc: FbxDocument, path: str, warnings: list[str] | None = None) -> Motion:
    """The skeleton and first animation stack of an FBX document, as a Motion."""
    warnings = [] if warnings is None else warnings
    objects = objects_by_id(doc)
    conns = connections(doc)
    models = {uid: o for uid, o in objects.items() if o.name == "Model"}
    parent_of, children = _model_hierarchy(models, conns)
    joints, chain = _skeleton(models, parent_of, children, path, warnings)
    layer = _animation_layer(doc, objects, conns, path, warnings)
    curves = _layer_curves(objects, conns, models, layer, path)
    times, rate = _sample_times(doc, objects, conns, layer, curves, path, warnings)
    rest_local, local = _local_poses(models, chain + joints, curves, times, path)
    parents, rest_world, world = _world_matrices(objects, parent_of, chain, joints, rest_local, local, path)
    has_kids = np.zeros(len(joints), dtype=bool)
    has_kids[parents[1:]] = True
    end = np.array([k > 0 and not has_kids[k] and (uid, "Lcl Rotation") not in curves for k, uid in enumerate(joints)])
    names = made_unique([split_object_name(models[uid].prop(1, ""))[0] or f"joint{k}" for k, uid in enumerate(joints)])
    return motion_from_world(names, parents, end, rest_world, world, 1.0 / rate)


def _model_hierarchy(models: dict, conns) -> tuple[dict[int, int], dict[int, list[int]]]:
    """(parent of each model, children of each model or of the root 0), first link wins."""
    parent_of: dict[int, int] = {}
    children: dict[int, list[int]] = {}
    for kind, child, parent, _ in conns:
        if kind == "OO" and child in models and (parent in models or parent == 0) and child not in parent_of:
            parent_of[child] = parent
            children.setdefault(parent, []).append(child)
    return parent_of, children


def _skeleton(models: dict, parent_of: dict, children: dict, path: str, warnings: list[str]
              ) -> tuple[list[int], list[int]]:
    """(the largest joint tree, depth first, root first; its non-joint ancestors, top first)."""
    is_joint = {uid: str(o.prop(2, "")) in JOINT_KINDS for uid, o in models.items()}
    roots = [uid for uid in models if is_joint[uid] and not is_joint.get(parent_of.get(uid, 0), False)]
    if not roots:
        raise InputError(path, "no skeleton in this FBX file (no LimbNode models); is it a mesh-only file?")

    def subtree(root: int) -> list[int]:
        order, stack, seen = [], [root], set()
        while stack:
            uid = stack.pop()
            if uid in seen:
                raise InputError(path, "FBX model hierarchy has a cycle")
            seen.add(uid)
            order.append(uid)
            stack.extend(reversed([c for c in children.get(uid, []) if is_joint[c]]))
        return order

    trees = [subtree(r) for r in roots]
    joints = max(trees, key=len)
    if len(trees) > 1:
        dropped = sum(len(t) for t in trees) - len(joints)
        warnings.append(f"{path}: {len(trees)} separate LimbNode trees; read the largest "
                        f"({len(joints)} joints), {dropped} joints of the others dropped")
    chain = []  # non-joint ancestors of the root, top first
    uid = parent_of.get(joints[0], 0)
    while uid != 0 and uid in models and len(chain) <= len(models):
        chain.append(uid)
        uid = parent_of.get(uid, 0)
    chain.reverse()
    return joints, chain


def _layer_curves(objects: dict, conns, models: dict, layer: int | None, path: str
                  ) -> dict[tuple[int, str], dict[int, _Curve]]:
    """The layer's curves: (model, channel) -> {axis: curve}, through its curve nodes."""
    layer_nodes = {c for kind, c, p, _ in conns if kind == "OO" and p == layer}
    node_target: dict[int, tuple[int, str]] = {}
    for kind, child, parent, prop in conns:
        if kind == "OP" and child in layer_nodes and parent in models and prop in CHANNELS \
                and child in objects and objects[child].name == "AnimationCurveNode":
            node_target[child] = (parent, prop)
    curves: dict[tuple[int, str], dict[int, _Curve]] = {}
    for kind, child, parent, prop in conns:
        if kind == "OP" and parent in node_target and child in objects and objects[child].name == "AnimationCurve":
            axis = {"d|X": 0, "d|Y": 1, "d|Z": 2}.get(prop or "")
            if axis is not None:
                curves.setdefault(node_target[parent], {})[axis] = _curve(objects[child], path)
    return curves


def _sample_times(doc: FbxDocument, objects: dict, conns, layer: int | None, curves: dict, path: str,
                  warnings: list[str]) -> tuple[np.ndarray, float]:
    """(frame times in s over the stack's span at the file's rate, that rate)."""
    all_curves = [c for per_axis in curves.values() for c in per_axis.values()]
    rate = _frame_rate(doc)
    if rate is None:
        rate = DEFAULT_FPS
        warnings.append(f"{path}: no frame rate in GlobalSettings; sampled at {DEFAULT_FPS:g} fps")
    span = _time_span(objects, layer, conns, all_curves)
    if span is None:
        return np.zeros(1), rate
    n = int(round((span[1] - span[0]) * rate)) + 1
    if n > MAX_FRAMES:
        raise InputError(path, f"FBX animation spans {n} frames at {rate:g} fps (damaged time span?)")
    times = span[0] + np.arange(max(n, 1)) / rate
    if n > 1:
        times[-1] = max(times[-1], span[1])  # the last frame shows the last key
    return times, rate


def _local_poses(models: dict, needed: list[int], curves: dict, times: np.ndarray, path: str
                 ) -> tuple[dict[int, np.ndarray], dict[int, np.ndarray]]:
    """Per model: its rest local matrix (4, 4) and its local matrices at `times` (F, 4, 4)."""
    props = {uid: properties70(models[uid]) for uid in needed}
    rest_local, local = {}, {}
    for uid in needed:
        static = static_channels(props[uid], path)
        rest_local[uid] = local_matrices(props[uid], static, path)[0]
        animated = {}
        for c in CHANNELS:
            per_axis = curves.get((uid, c), {})
            values = np.repeat(static[c], len(times), axis=0)
            for axis, curve in per_axis.items():
                values[:, axis] = evaluate_curve(curve, times)
            animated[c] = values
        local[uid] = local_matrices(props[uid], animated, path)
    return rest_local, local


def _world_matrices(objects: dict, parent_of: dict, chain: list[int], joints: list[int], rest_local: dict,
                    local: dict, path: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(joint parents, (J, 4, 4) rest world matrices, the BindPose's where it has them,
    (F, J, 4, 4) world matrices per frame), the chain above the root folded in."""
    n_frames = next(iter(local.values())).shape[0]
    top_rest, top = np.eye(4), np.broadcast_to(np.eye(4), (n_frames, 4, 4))
    for uid in chain:
        top_rest, top = top_rest @ rest_local[uid], top @ local[uid]
    index = {uid: k for k, uid in enumerate(joints)}
    parents = np.array([-1] + [index[parent_of[uid]] for uid in joints[1:]])
    bind = _bind_pose(objects, path)
    rest_world = np.empty((len(joints), 4, 4))
    world = np.empty((n_frames, len(joints), 4, 4))
    for k, uid in enumerate(joints):
        p = parents[k]
        rest_world[k] = bind[uid] if uid in bind else (top_rest if p < 0 else rest_world[p]) @ rest_local[uid]
        world[:, k] = (top if p < 0 else world[:, p]) @ local[uid]
    if not (np.all(np.isfinite(world)) and np.all(np.isfinite(rest_world))):
        raise InputError(path, "FBX transforms are not finite (damaged values?)")
    return parents, rest_world, world


def parse_fbx_motion(data: bytes, path: str, warnings: list[str] | None = None) -> Motion:
    """FBX bytes (binary or ASCII 7.x) to a Motion; InputError for damage or a file without skeleton."""
    return fbx_document_motion(parse_fbx_bytes(data, path), path, warnings)
