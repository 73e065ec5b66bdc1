"""glTF 2.0 animation input (.glb, .gltf): a joint hierarchy and its first animation, resampled.

The skeleton is the joints of the largest skin, or, in a file without skins, the node tree
below the lowest common ancestor of every animated node (nodes holding a mesh or camera and
nothing animated below them are left out). Nodes above the skeleton's root are folded into it,
so world joint positions are the scene's. The rest pose is the nodes' own TRS (or matrix);
the frames are the first animation's translation/rotation/scale channels (``weights`` are
ignored), with STEP, LINEAR (quaternion slerp) and CUBICSPLINE interpolation, sampled at a
uniform rate: the rate of the keys when they lie on a regular grid, else ``DEFAULT_FPS``.
Documents are read by :mod:`.gltf_json`; anything damaged (bad GLB header or chunks, JSON,
out-of-range indices or accessors) is an :class:`InputError`.
"""
from __future__ import annotations

import numpy as np

from lazyrig.formats.gltf_json import Gltf, load_gltf
from lazyrig.rotations import quat_to_matrix
from lazyrig.model.skeleton import Motion
from lazyrig.formats.names import made_unique
from lazyrig.formats.world_motion import motion_from_world

DEFAULT_FPS = 30.0  # when key times are not on a regular grid
GRID_TOLERANCE = 1e-3  # deviation from a regular grid, in steps, still counted as on the grid
FLOAT32_TIME_EPS = 4 * 2.0 ** -24  # key times are float32: a few units of rounding relative to the time
MAX_FRAMES = 200_000  # 28 minutes at 120 fps: a longer span is damaged key times, not a clip
SLERP_LINEAR_BELOW = 1e-9  # sin of the angle between two keys below which slerp is linear
PATHS = ("translation", "rotation", "scale")


def _static_trs(g: Gltf, node: dict, k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]:
    """A node's rest translation, rotation (xyzw), scale, or its matrix (None when TRS)."""
    def vec(key, default, n):
        v = node.get(key, default)
        arr = np.array(v, dtype=np.float64) if isinstance(v, list) and all(
            isinstance(x, (int, float)) and not isinstance(x, bool) for x in v) else None
        if arr is None or arr.shape != (n,) or not np.all(np.isfinite(arr)):
            raise g.fail(f"node {k}: '{key}' is not {n} finite numbers")
        return arr

    matrix = vec("matrix", None, 16).reshape(4, 4).T if "matrix" in node else None
    return vec("translation", [0, 0, 0], 3), vec("rotation", [0, 0, 0, 1], 4), vec("scale", [1, 1, 1], 3), matrix


def trs_matrices(t: np.ndarray, q: np.ndarray, s: np.ndarray) -> np.ndarray:
    """(F, 4, 4) from translations (F, 3), quaternions xyzw (F, 4) and scales (F, 3)."""
    norm = np.linalg.norm(q, axis=-1, keepdims=True)
    q = np.where(norm > 0, q / np.where(norm > 0, norm, 1.0), np.array([0.0, 0.0, 0.0, 1.0]))
    m = np.zeros(t.shape[:-1] + (4, 4))
    m[..., :3, :3] = quat_to_matrix(q) * s[..., None, :]
    m[..., :3, 3] = t
    m[..., 3, 3] = 1.0
    return m


def _slerp(q0: np.ndarray, q1: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Spherical interpolation from q0 to q1 (the shorter way) at fractions `s`."""
    dot = np.sum(q0 * q1, axis=-1, keepdims=True)
    q1 = np.where(dot < 0, -q1, q1)
    dot = np.abs(dot).clip(max=1.0)
    theta = np.arccos(dot)
    sin = np.sin(theta)
    small = sin < SLERP_LINEAR_BELOW
    w0 = np.where(small, 1 - s, np.sin((1 - s) * theta) / np.where(small, 1, sin))
    w1 = np.where(small, s, np.sin(s * theta) / np.where(small, 1, sin))
    return w0 * q0 + w1 * q1


def sample_channel(times: np.ndarray, values: np.ndarray, interpolation: str, t: np.ndarray,
                   rotation: bool) -> np.ndarray:
    """Sampler output at times `t`; values are (K, n) or, for CUBICSPLINE, (3K, n) triples."""
    if interpolation == "CUBICSPLINE":
        tangent_in, points, tangent_out = values[0::3], values[1::3], values[2::3]
    else:
        points = values
    n = times.size
    if n == 1:
        return np.repeat(points[:1], t.size, axis=0)
    k = np.clip(np.searchsorted(times, t, side="right") - 1, 0, n - 2)
    dt = times[k + 1] - times[k]
    s = np.clip((t - times[k]) / dt, 0.0, 1.0)[:, None]
    p0, p1 = points[k], points[k + 1]
    if interpolation == "STEP":
        out = np.where(s >= 1.0, p1, p0)
    elif interpolation == "CUBICSPLINE":
        s2, s3, d = s * s, s * s * s, dt[:, None]
        out = ((2 * s3 - 3 * s2 + 1) * p0 + (s3 - 2 * s2 + s) * d * tangent_out[k]
               + (-2 * s3 + 3 * s2) * p1 + (s3 - s2) * d * tangent_in[k + 1])
    elif rotation:
        out = _slerp(p0, p1, s)
    else:
        out = p0 + s * (p1 - p0)
    return out


def _frame_rate(inputs: list[np.ndarray]) -> float:
    """The key rate when the longest key list lies on a regular grid (to float32 precision of the
    times), else DEFAULT_FPS."""
    longest = max(inputs, key=len) if inputs else np.zeros(0)
    if longest.size < 2:
        return DEFAULT_FPS
    step = float(longest[-1] - longest[0]) / (longest.size - 1)
    grid = longest[0] + step * np.arange(longest.size)
    slack = GRID_TOLERANCE * step + FLOAT32_TIME_EPS * float(np.abs(longest).max())
    if step > 0 and np.all(np.abs(longest - grid) <= slack):
        return 1.0 / step
    return DEFAULT_FPS


def gltf_motion(g: Gltf, warnings: list[str], fps: float | None = None) -> Motion:
    """The skeleton and first animation of a loaded glTF, as a Motion."""
    nodes = g.items("nodes")
    parent = _node_parents(g, nodes)
    tracks = _tracks(g, warnings)
    joints = _joint_nodes(g, nodes, parent, {n for n, _ in tracks}, warnings)
    times, rate = _sample_times(g, tracks, fps)
    chain = []
    j = parent[joints[0]]
    while j >= 0:
        chain.append(int(j))
        j = parent[j]
    chain.reverse()
    rest_local, local = _local_transforms(g, nodes, chain + joints, tracks, times)
    top_rest, top = np.eye(4), np.broadcast_to(np.eye(4), (len(times), 4, 4))
    for k in chain:
        top_rest, top = top_rest @ rest_local[k], top @ local[k]
    index = {k: i for i, k in enumerate(joints)}
    parents = np.array([-1] + [index[int(parent[k])] for k in joints[1:]])
    rest_world = np.empty((len(joints), 4, 4))
    world = np.empty((len(times), len(joints), 4, 4))
    for i, k in enumerate(joints):
        p = parents[i]
        rest_world[i] = (top_rest if p < 0 else rest_world[p]) @ rest_local[k]
        world[:, i] = (top if p < 0 else world[:, p]) @ local[k]
    if not (np.all(np.isfinite(world)) and np.all(np.isfinite(rest_world))):
        raise g.fail("node transforms are not finite")
    has_kids = np.zeros(len(joints), dtype=bool)
    has_kids[parents[1:]] = True
    end = np.array([i > 0 and not has_kids[i] and (k, "rotation") not in tracks for i, k in enumerate(joints)])
    return motion_from_world(_joint_names(nodes, joints), parents, end, rest_world, world, 1.0 / rate)


def _node_parents(g: Gltf, nodes: list) -> np.ndarray:
    """Parent node of each node (-1 for roots); InputError unless the nodes form trees."""
    parent = np.full(len(nodes), -1, dtype=np.int64)
    for k, node in enumerate(nodes):
        kids = node.get("children", [])
        if not isinstance(kids, list):
            raise g.fail(f"node {k}: 'children' is not a list")
        for c in kids:
            c = g.index(c, "nodes", f"node {k} child")
            if parent[c] >= 0 or c == k:
                raise g.fail(f"node {c} has more than one parent (not a tree)")
            parent[c] = k
    for k in range(len(nodes)):  # cycle check: every chain reaches a root within len(nodes) steps
        j, steps = k, 0
        while j >= 0 and steps <= len(nodes):
            j, steps = parent[j], steps + 1
        if j >= 0:
            raise g.fail("node hierarchy has a cycle")
    return parent


def _tracks(g: Gltf, warnings: list[str]) -> dict[tuple[int, str], tuple[np.ndarray, np.ndarray, str]]:
    """The first animation's channels: (node, path) -> (key times, values, interpolation)."""
    animations = g.items("animations")
    if not animations:
        raise g.fail("no animations in this file: nothing to read as a motion")
    if len(animations) > 1:
        warnings.append(f"{g.path}: {len(animations)} animations; read the first "
                        f"({animations[0].get('name', 'unnamed')!r})")
    anim = animations[0]
    samplers = anim.get("samplers", [])
    channels = anim.get("channels", [])
    if not isinstance(samplers, list) or not isinstance(channels, list):
        raise g.fail("animation 'samplers'/'channels' are not lists")
    tracks: dict[tuple[int, str], tuple[np.ndarray, np.ndarray, str]] = {}
    for c, ch in enumerate(channels):
        target = ch.get("target") if isinstance(ch, dict) else None
        if not isinstance(target, dict) or target.get("path") not in PATHS or "node" not in target:
            continue
        node = g.index(target["node"], "nodes", f"channel {c} target node")
        si = ch.get("sampler")
        if not isinstance(si, int) or isinstance(si, bool) or not 0 <= si < len(samplers) \
                or not isinstance(samplers[si], dict):
            raise g.fail(f"channel {c}: sampler {si!r} is not an index into the animation's samplers")
        tracks[(node, target["path"])] = _sampler(g, samplers[si], si, target["path"])
    if not tracks:
        raise g.fail("the first animation has no translation/rotation/scale channels")
    return tracks


def _sampler(g: Gltf, sampler: dict, si: int, path: str) -> tuple[np.ndarray, np.ndarray, str]:
    """(key times, values, interpolation) of one sampler driving a `path` channel, checked."""
    interp = sampler.get("interpolation", "LINEAR")
    if interp not in ("LINEAR", "STEP", "CUBICSPLINE"):
        raise g.fail(f"sampler {si}: unknown interpolation {interp!r}")
    times = g.accessor(sampler.get("input"), f"sampler {si} input")[:, 0]
    values = g.accessor(sampler.get("output"), f"sampler {si} output")
    width = 4 if path == "rotation" else 3
    per_key = 3 if interp == "CUBICSPLINE" else 1
    if times.size == 0 or values.shape != (times.size * per_key, width) or np.any(np.diff(times) <= 0):
        raise g.fail(f"sampler {si}: {times.size} key times do not fit {values.shape[0]} {path} "
                     "values, or times do not increase")
    return times, values, interp


def _sample_times(g: Gltf, tracks: dict, fps: float | None) -> tuple[np.ndarray, float]:
    """(frame times over the keys' span at the key rate or `fps`, that rate)."""
    rate = fps or _frame_rate([t for t, _, _ in tracks.values()])
    t0 = min(float(t[0]) for t, _, _ in tracks.values())
    t1 = max(float(t[-1]) for t, _, _ in tracks.values())
    n_frames = int(round((t1 - t0) * rate)) + 1
    if n_frames > MAX_FRAMES:
        raise g.fail(f"animation spans {n_frames} frames at {rate:g} fps (damaged key times?)")
    times = t0 + np.arange(n_frames) / rate
    times[-1] = max(times[-1], t1) if n_frames > 1 else t0  # the last frame shows the last key (float32 times)
    return times, rate


def _local_transforms(g: Gltf, nodes: list, needed: list[int], tracks: dict, times: np.ndarray
                      ) -> tuple[dict[int, np.ndarray], dict[int, np.ndarray]]:
    """Per node: its rest local matrix and its (F, 4, 4) local matrices at `times`."""
    n_frames = len(times)
    rest_local, local = {}, {}
    for k in needed:
        t, q, s, matrix = _static_trs(g, nodes[k], k)
        animated = any((k, p) in tracks for p in PATHS)
        if matrix is not None:
            if animated:
                raise g.fail(f"node {k} has a matrix and animation channels (the spec forbids it)")
            rest_local[k] = matrix
            local[k] = np.broadcast_to(matrix, (n_frames, 4, 4))
            continue
        rest_local[k] = trs_matrices(t[None], q[None], s[None])[0]
        per = {p: np.repeat(v[None], n_frames, axis=0) for p, v in zip(PATHS, (t, q, s))}
        for p in PATHS:
            if (k, p) in tracks:
                kt, kv, interp = tracks[(k, p)]
                per[p] = sample_channel(kt, kv, interp, times, rotation=p == "rotation")
        local[k] = trs_matrices(per["translation"], per["rotation"], per["scale"])
    return rest_local, local


def _joint_names(nodes: list, joints: list[int]) -> list[str]:
    """The joints' node names (node<k> when unnamed), made unique with _2, _3, ..."""
    return made_unique([nodes[k]["name"] if isinstance(nodes[k].get("name"), str) and nodes[k].get("name")
                        else f"node{k}" for k in joints])


def _joint_nodes(g: Gltf, nodes: list, parent: np.ndarray, animated: set[int], warnings: list[str]) -> list[int]:
    """Skeleton nodes in depth-first order, root first (see the module docstring)."""
    children: dict[int, list[int]] = {}
    for k in range(len(nodes)):
        if parent[k] >= 0:
            children.setdefault(int(parent[k]), []).append(k)

    def ancestors(k: int) -> list[int]:
        out = [k]
        while parent[out[-1]] >= 0:
            out.append(int(parent[out[-1]]))
        return out

    skins = g.items("skins")
    if skins:
        skin = max(skins, key=lambda s: len(s.get("joints", [])) if isinstance(s.get("joints"), list) else 0)
        raw = skin.get("joints", [])
        if not isinstance(raw, list) or not raw:
            raise g.fail("skin without joints")
        allowed = {g.index(j, "nodes", "skin joint") for j in raw}
        roots = [j for j in allowed if parent[j] not in allowed]
        keep = None
    else:
        chains = [ancestors(k)[::-1] for k in animated]
        common = chains[0]
        for c in chains[1:]:
            n = 0
            while n < min(len(common), len(c)) and common[n] == c[n]:
                n += 1
            common = common[:n]
        if not common:
            raise g.fail("animated nodes are in separate trees: no single skeleton")
        roots = [common[-1]]
        moving = set()
        for k in animated:
            moving.update(ancestors(k))
        allowed = None
        keep = moving
    trees = []
    for root in roots:
        order, stack = [], [root]
        while stack:
            k = stack.pop()
            order.append(k)
            kids = children.get(k, [])
            if allowed is not None:
                kids = [c for c in kids if c in allowed]
            else:
                kids = [c for c in kids if c in keep or not (("mesh" in nodes[c] or "camera" in nodes[c])
                                                             and c not in keep)]
            stack.extend(reversed(kids))
        trees.append(order)
    best = max(trees, key=len)
    if len(trees) > 1:
        warnings.append(f"{g.path}: {len(trees)} separate joint trees in the skin; read the largest ({len(best)} joints)")
    return best


def parse_gltf_motion(data: bytes, path: str, warnings: list[str] | None = None, fps: float | None = None) -> Motion:
    """GLB/glTF bytes to a Motion; InputError for damage or a file without animation."""
    return gltf_motion(load_gltf(data, path), [] if warnings is None else warnings, fps)
