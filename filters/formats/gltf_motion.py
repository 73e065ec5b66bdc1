"""glTF 2.0 animation input (.glb, .gltf): a joint hierarchy and its first animation, resampled.

The skeleton is the joints of the largest skin, or, in a file without skins, the node tree
below the lowest common ancestor of every animated node (nodes holding a mesh or camera and
nothing animated below them are left out). Nodes above the skeleton's root are folded into it,
so world joint positions are the scene's. The rest pose is the nodes' own TRS (or matrix);
the frames are the first animation's translation/rotation/scale channels (``weights`` are
ignored), with STEP, LINEAR (quaternion slerp) and CUBICSPLINE interpolation, sampled at a
uniform rate: the rate of the keys when they lie on a regular grid, else ``DEFAULT_FPS``.
Buffers: the GLB ``BIN`` chunk, ``data:`` URIs, or files next to a ``.gltf``. Anything damaged
(bad GLB header or chunks, JSON, out-of-range indices or accessors) is an :class:`InputError`.
"""
from __future__ import annotations

import base64
import json
import struct
from pathlib import Path

import numpy as np

from lazyrig.errors import InputError
from lazyrig.rotations import quat_to_matrix
from lazyrig.model.skeleton import Motion
from lazyrig.formats.world_motion import motion_from_world

GLB_MAGIC = b"glTF"
CHUNK_JSON, CHUNK_BIN = 0x4E4F534A, 0x004E4942
DEFAULT_FPS = 30.0  # when key times are not on a regular grid
GRID_TOLERANCE = 1e-3  # deviation from a regular grid, in steps, still counted as on the grid
FLOAT32_TIME_EPS = 4 * 2.0 ** -24  # key times are float32: a few units of rounding relative to the time
MAX_FRAMES = 200_000  # 28 minutes at 120 fps: a longer span is damaged key times, not a clip
COMPONENTS = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16, 5125: np.uint32, 5126: np.float32}
NORMALIZE = {5120: 127.0, 5121: 255.0, 5122: 32767.0, 5123: 65535.0}
TYPE_SIZES = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}
PATHS = ("translation", "rotation", "scale")


class _Gltf:
    """The JSON document and its buffers, with checked accessors."""

    def __init__(self, doc: dict, buffers: list[bytes], path: str):
        self.doc, self.buffers, self.path = doc, buffers, path

    def fail(self, message: str) -> InputError:
        return InputError(self.path, f"glTF: {message}")

    def items(self, key: str) -> list:
        value = self.doc.get(key, [])
        if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
            raise self.fail(f"'{key}' is not a list of objects")
        return value

    def index(self, value, key: str, what: str) -> int:
        n = len(self.items(key))
        if not isinstance(value, int) or isinstance(value, bool) or not 0 <= value < n:
            raise self.fail(f"{what} {value!r} is not an index into '{key}' ({n} entries)")
        return value

    def accessor(self, index, what: str) -> np.ndarray:
        """Accessor values as float64 (count, components), normalized integers scaled to [-1, 1]."""
        acc = self.items("accessors")[self.index(index, "accessors", what)]
        ctype, atype, count = acc.get("componentType"), acc.get("type"), acc.get("count")
        if ctype not in COMPONENTS or atype not in TYPE_SIZES or not isinstance(count, int) or count < 0:
            raise self.fail(f"{what}: accessor {index} has a bad componentType/type/count")
        if "sparse" in acc:
            raise self.fail(f"{what}: sparse accessors are not supported")
        dtype = np.dtype(COMPONENTS[ctype]).newbyteorder("<")
        width = TYPE_SIZES[atype]
        if "bufferView" not in acc:
            return np.zeros((count, width))
        view = self.items("bufferViews")[self.index(acc["bufferView"], "bufferViews", f"{what} bufferView")]
        buf = self.buffers[self.index(view.get("buffer"), "buffers", f"{what} buffer")]
        offset = view.get("byteOffset", 0)
        length = view.get("byteLength")
        extra = acc.get("byteOffset", 0)
        stride = view.get("byteStride") or dtype.itemsize * width
        ints = (offset, length, extra, stride)
        if not all(isinstance(v, int) and not isinstance(v, bool) and v >= 0 for v in ints) or stride == 0:
            raise self.fail(f"{what}: bufferView offsets are not non-negative integers")
        if offset + length > len(buf):
            raise self.fail(f"{what}: bufferView runs past its buffer ({offset + length} > {len(buf)} bytes)")
        row = dtype.itemsize * width
        if count and extra + stride * (count - 1) + row > length:
            raise self.fail(f"{what}: accessor {index} runs past its bufferView")
        if count == 0:
            return np.zeros((0, width))
        raw = np.frombuffer(buf, dtype=np.uint8, count=length, offset=offset)[extra:extra + stride * (count - 1) + row]
        if stride == row:
            values = raw.view(dtype).reshape(count, width)
        else:
            values = np.lib.stride_tricks.as_strided(raw, shape=(count, row), strides=(stride, 1)).copy()
            values = values.view(dtype).reshape(count, width)
        with np.errstate(invalid="ignore"):
            out = values.astype(np.float64)
        if acc.get("normalized") and ctype in NORMALIZE:
            out = np.maximum(out / NORMALIZE[ctype], -1.0)
        if not np.all(np.isfinite(out)):
            raise self.fail(f"{what}: accessor {index} holds non-finite values")
        return out


def _load(data: bytes, path: str) -> _Gltf:
    """Parse GLB or glTF JSON bytes (external buffers resolved next to `path`)."""
    bin_chunk = None
    if data[:4] == GLB_MAGIC:
        if len(data) < 20:
            raise InputError(path, "not a GLB file: shorter than its 12-byte header and first chunk")
        _, version, length = struct.unpack_from("<4sII", data, 0)
        if version != 2:
            raise InputError(path, f"GLB version {version} is not supported (glTF 2.0 is read)")
        if length > len(data):
            raise InputError(path, f"GLB header says {length} bytes but the file has {len(data)} (truncated?)")
        pos, chunks = 12, []
        while pos + 8 <= length:
            size, kind = struct.unpack_from("<II", data, pos)
            if pos + 8 + size > length:
                raise InputError(path, f"GLB chunk at byte {pos} runs past the end of the file")
            chunks.append((kind, data[pos + 8:pos + 8 + size]))
            pos += 8 + size
        if not chunks or chunks[0][0] != CHUNK_JSON:
            raise InputError(path, "GLB file does not start with a JSON chunk")
        text = chunks[0][1]
        bin_chunk = next((c for k, c in chunks[1:] if k == CHUNK_BIN), None)
    else:
        if not data.lstrip(b"\xef\xbb\xbf \t\r\n").startswith(b"{"):
            raise InputError(path, "not a GLB file (no 'glTF' magic) nor glTF JSON")
        text = data
    try:
        doc = json.loads(text.decode("utf-8-sig"))
    except (UnicodeDecodeError, ValueError, RecursionError) as exc:
        raise InputError(path, f"glTF JSON is not valid: {str(exc).splitlines()[0][:120]}") from None
    if not isinstance(doc, dict):
        raise InputError(path, "glTF JSON is not an object")
    asset = doc.get("asset")
    version = str(asset.get("version", "")) if isinstance(asset, dict) else ""
    if not version.startswith("2"):
        raise InputError(path, f"glTF asset version {version or '(missing)'!r} is not supported (2.0 is read)")
    g = _Gltf(doc, [], path)
    for k, buf in enumerate(g.items("buffers")):
        uri = buf.get("uri")
        if uri is None:
            if bin_chunk is None:
                raise InputError(path, f"glTF buffer {k} has no uri and the file has no BIN chunk")
            g.buffers.append(bin_chunk)
        elif isinstance(uri, str) and uri.startswith("data:"):
            try:
                g.buffers.append(base64.b64decode(uri.split(",", 1)[1], validate=True))
            except (IndexError, ValueError):
                raise InputError(path, f"glTF buffer {k} has a damaged data: URI") from None
        elif isinstance(uri, str):
            ext = Path(path).parent / uri
            try:
                g.buffers.append(ext.read_bytes())
            except OSError:
                raise InputError(path, f"glTF buffer {k}: cannot read {str(ext)!r}") from None
        else:
            raise InputError(path, f"glTF buffer {k} has a uri that is not a string")
    return g


def _static_trs(g: _Gltf, node: dict, k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]:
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
    dot = np.sum(q0 * q1, axis=-1, keepdims=True)
    q1 = np.where(dot < 0, -q1, q1)
    dot = np.abs(dot).clip(max=1.0)
    theta = np.arccos(dot)
    sin = np.sin(theta)
    small = sin < 1e-9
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


def gltf_motion(g: _Gltf, warnings: list[str], fps: float | None = None) -> Motion:
    """The skeleton and first animation of a loaded glTF, as a Motion."""
    path = g.path
    nodes = g.items("nodes")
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
    animations = g.items("animations")
    if not animations:
        raise g.fail("no animations in this file: nothing to read as a motion")
    if len(animations) > 1:
        warnings.append(f"{path}: {len(animations)} animations; read the first "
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
        sampler = samplers[si]
        interp = sampler.get("interpolation", "LINEAR")
        if interp not in ("LINEAR", "STEP", "CUBICSPLINE"):
            raise g.fail(f"sampler {si}: unknown interpolation {interp!r}")
        times = g.accessor(sampler.get("input"), f"sampler {si} input")[:, 0]
        values = g.accessor(sampler.get("output"), f"sampler {si} output")
        width = 4 if target["path"] == "rotation" else 3
        per_key = 3 if interp == "CUBICSPLINE" else 1
        if times.size == 0 or values.shape != (times.size * per_key, width) or np.any(np.diff(times) <= 0):
            raise g.fail(f"sampler {si}: {times.size} key times do not fit {values.shape[0]} {target['path']} "
                         "values, or times do not increase")
        tracks[(node, target["path"])] = (times, values, interp)
    if not tracks:
        raise g.fail("the first animation has no translation/rotation/scale channels")
    joints = _joint_nodes(g, nodes, parent, {n for n, _ in tracks}, warnings)
    rate = fps or _frame_rate([t for t, _, _ in tracks.values()])
    t0 = min(float(t[0]) for t, _, _ in tracks.values())
    t1 = max(float(t[-1]) for t, _, _ in tracks.values())
    n_frames = int(round((t1 - t0) * rate)) + 1
    if n_frames > MAX_FRAMES:
        raise g.fail(f"animation spans {n_frames} frames at {rate:g} fps (damaged key times?)")
    times = t0 + np.arange(n_frames) / rate
    times[-1] = max(times[-1], t1) if n_frames > 1 else t0  # the last frame shows the last key (float32 times)
    chain = []
    j = parent[joints[0]]
    while j >= 0:
        chain.append(int(j))
        j = parent[j]
    chain.reverse()
    rest_local, local = {}, {}
    for k in chain + joints:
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
    top_rest, top = np.eye(4), np.broadcast_to(np.eye(4), (n_frames, 4, 4))
    for k in chain:
        top_rest, top = top_rest @ rest_local[k], top @ local[k]
    index = {k: i for i, k in enumerate(joints)}
    parents = np.array([-1] + [index[int(parent[k])] for k in joints[1:]])
    rest_world = np.empty((len(joints), 4, 4))
    world = np.empty((n_frames, len(joints), 4, 4))
    for i, k in enumerate(joints):
        p = parents[i]
        rest_world[i] = (top_rest if p < 0 else rest_world[p]) @ rest_local[k]
        world[:, i] = (top if p < 0 else world[:, p]) @ local[k]
    if not (np.all(np.isfinite(world)) and np.all(np.isfinite(rest_world))):
        raise g.fail("node transforms are not finite")
    names, taken = [], set()
    for i, k in enumerate(joints):
        base = nodes[k].get("name") if isinstance(nodes[k].get("name"), str) and nodes[k].get("name") else f"node{k}"
        name, n = base, 2
        while name in taken:
            name, n = f"{base}_{n}", n + 1
        taken.add(name)
        names.append(name)
    has_kids = np.zeros(len(joints), dtype=bool)
    has_kids[parents[1:]] = True
    end = np.array([i > 0 and not has_kids[i] and (k, "rotation") not in tracks for i, k in enumerate(joints)])
    return motion_from_world(names, parents, end, rest_world, world, 1.0 / rate)


def _joint_nodes(g: _Gltf, nodes: list, parent: np.ndarray, animated: set[int], warnings: list[str]) -> list[int]:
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
    return gltf_motion(_load(data, path), [] if warnings is None else warnings, fps)
