"""COMPUTE_TRANS (seed section 2.6): drive the fitted skeleton with the motion's frames.

The fitted skeleton has the motion's joints and hierarchy but the mesh's bone directions and
lengths, and its bind pose has identity rotations (`lazyrig.model.rigged`). For each joint J the
seed rotates the fitted bone OJ onto the motion's rest offset O'J' (axis = cross product,
angle between them); that alignment Q_J is then followed by the motion's own rotations (the
pipeline aligns only the upper arms, forearms, thighs and shins, `aligned`: any other joint keeps
its parent's Q, the root Q = I, so the trunk, hands and feet keep the body's own rest angles
instead of the motion skeleton's anatomy):

    G_J(f) = M W_J(f) M^T Q_J          (world rotation of mesh joint J at frame f)

where W_J(f) is the motion's world rotation and M maps motion coordinates onto the mesh's
input coordinates (both bodies' left, up and front axes). Then for every bone J -> C

    G_J(f) (p_C - p_J)  is parallel to  M W_J(f) o_C,

i.e. each mesh bone points where the motion's bone points. Exported local rotations are
L_J = G_parent^T G_J = Q_parent^T M R_J M^T Q_J (no forward kinematics needed). A joint with
several children (hips, chest) uses the rotation that best aligns all its bones (Kabsch,
weighted by the motion's bone lengths); a joint whose bones have zero length inherits its
parent's alignment.
"""
from __future__ import annotations

import numpy as np

from lazyrig.animate.floor import floor_gap
from lazyrig.animate.kinematics import ENTRIES, entries_map, fork_floor, fork_floor_key, local_entries
from lazyrig.animate.thresholds import ANIMATE_THRESHOLDS
from lazyrig.memo import remembered
from lazyrig.mesh.vec import cross_rows, norm_rows, percentile
from lazyrig.model.skeleton import Motion
from lazyrig.rotations import rotation_between

CHUNK_MATRICES = 12288  # matrices (frames x joints) turned into quaternions at a time, at least (`_chunk_frames`: from this to twice this), so the (9, J, frames) entries and their passes stay near the cache while each chunk's ~150 numpy calls stay few: the 2,752-frame walk (38 joints) in 8 chunks of 384 frames, the 591-frame pirouette in one. Measured on _local_quats, best of 40 alternated, twice (the bits are the same for any chunk of CHUNK_ALIGN frames): walk 1024-frame chunks (before) 13.4 / 13.1 ms, this 7.7 / 7.7, at most 12288 matrices (9 chunks of 320) 9.8 / 10.2, at least 16384 8.9 / 9.0, at most 24576 10.5 / 10.3; pirouette 1.3-1.6 in one chunk, 1.5-2.1 in two
CHUNK_ALIGN = 64  # not tuning: chunks start at multiples of 64 frames, so each frame's column sits where it sat in the 1024-frame chunks before (this OpenBLAS takes a product's columns in blocks of 4: chunks of 1-3 frames gave other last bits, any multiple of 4 the same; 64 leaves room for wider kernels)


def motion_to_mesh_axes(motion_left, motion_up, motion_front, mesh_left, mesh_up, mesh_front) -> np.ndarray:
    """Rotation M (3, 3) taking motion-space vectors to mesh input space, matching the two
    bodies' (left, up, front) frames; re-orthonormalised so M is a proper rotation."""
    a = np.stack([motion_left, motion_up, motion_front]).astype(np.float64)  # rows in motion coords
    b = np.stack([mesh_left, mesh_up, mesh_front]).astype(np.float64)  # rows in mesh coords
    m = b.T @ a  # sends motion axis k to mesh axis k
    u, _, vt = np.linalg.svd(m)
    r = u @ vt
    if np.linalg.det(r) < 0:
        u[:, -1] *= -1
        r = u @ vt
    return r


def _kabsch(src: np.ndarray, dst: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """Rotation R minimising sum w |R src_i - dst_i|^2 (unit direction rows)."""
    h = (src * weights[:, None]).T @ dst
    u, _, vt = np.linalg.svd(h)
    d = np.sign(np.linalg.det(vt.T @ u.T)) or 1.0
    return vt.T @ np.diag([1.0, 1.0, d]) @ u.T


def alignment_rotations(mesh_positions: np.ndarray, parents: np.ndarray, motion_offsets: np.ndarray,
                        aligned: np.ndarray | None = None) -> np.ndarray:
    """Q_J (J, 3, 3): rotations taking each fitted bone of joint J onto the motion's rest
    offsets (`motion_offsets` already in mesh coordinates), in topological order. `aligned`
    (J,) bool: the joints so aligned (default all); any other keeps its parent's alignment (the
    root: identity, the two bodies' frames M aligning it), so its bones keep the mesh's own rest
    angles to their parent's and turn as the motion's turn from its rest."""
    pos = np.asarray(mesh_positions, dtype=np.float64)
    parents = np.asarray(parents, dtype=np.int64)
    n = len(parents)
    mesh_bone = np.zeros((n, 3))
    mesh_bone[1:] = pos[1:] - pos[parents[1:]]
    motion_bone = np.asarray(motion_offsets, dtype=np.float64).copy()
    motion_bone[0] = 0.0
    mesh_len = norm_rows(mesh_bone)  # (np.linalg.norm(axis=1)'s bits)
    motion_len = norm_rows(motion_bone)
    zero = ANIMATE_THRESHOLDS.zero_length
    usable = (mesh_len > zero * max(1.0, mesh_len.max())) & (motion_len > zero * max(1.0, motion_len.max()))
    usable[0] = False
    children: list[list[int]] = [[] for _ in range(n)]
    for c in range(1, n):
        if usable[c]:
            children[parents[c]].append(c)
    src_unit, dst_unit = _unit_rows(mesh_bone, mesh_len), _unit_rows(motion_bone, motion_len)
    single = {j: k for j, k in _bone_pairs(children, motion_len, src_unit).items() if k >= 0}
    bones = list(single.values())
    turned = rotation_between(mesh_bone[bones], motion_bone[bones]) if bones else ()
    by_joint = dict(zip(single, turned))  # one batched call: the same bits as one call per joint
    q = np.tile(np.eye(3), (n, 1, 1))
    for j in range(n):
        kids = children[j]
        if not kids or (aligned is not None and not aligned[j]):
            q[j] = q[parents[j]] if j > 0 else np.eye(3)
        elif j in by_joint:
            q[j] = by_joint[j]
        else:
            q[j] = _kabsch(src_unit[kids], dst_unit[kids], motion_len[kids])
    return q


def _unit_rows(v: np.ndarray, length: np.ndarray) -> np.ndarray:
    """Rows of `v` divided by their `length` (rows of zero length give inf/nan: never read)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        return v / length[:, None]


def _bone_pairs(children: list, motion_len: np.ndarray, src_unit: np.ndarray) -> dict:
    """Per joint with usable bones: the one child whose bone its alignment turns onto the
    motion's (its only child, or the longest when its bones do not spread), or -1 (Kabsch)."""
    out = {}
    for j, kids in enumerate(children):
        if len(kids) == 1:
            out[j] = kids[0]
        elif kids:
            src = src_unit[kids]
            spread = _has_rank(cross_rows(np.repeat(src[:1], len(kids) - 1, axis=0), src[1:]), ANIMATE_THRESHOLDS.spread_rank_tol)
            out[j] = -1 if spread else kids[int(np.argmax(motion_len[kids]))]
    return out


def _has_rank(a: np.ndarray, tol: float) -> bool:
    """np.linalg.matrix_rank(a, tol=tol) > 0 (its largest singular value above `tol`), decided from the
    Frobenius norm F where that is certain (the largest singular value lies in [F / sqrt(rank), F]:
    F below half of tol, or above twice sqrt(3) tol, leaves a factor 2 for any rounding), by the SVD
    only between: the same answer without an SVD per joint."""
    fro = float(np.sqrt(np.sum(a * a)))
    if fro < 0.5 * tol:
        return False
    if fro > 2.0 * 3.0 ** 0.5 * tol:
        return True
    return bool(np.linalg.matrix_rank(a, tol=tol) > 0)


def _entries(mats: np.ndarray) -> np.ndarray:
    """Matrices (N, 3, 3) as entries (9, N), each row contiguous."""
    return np.ascontiguousarray(mats.reshape(len(mats), -1).T)


def _quats(mats: np.ndarray) -> np.ndarray:
    """Unit quaternions (x y z w) of rotation matrices (..., 3, 3), the bits scipy's
    Rotation.from_matrix gives (`entry_quats`)."""
    shape = mats.shape[:-2]
    return entry_quats(_entries(mats.reshape(-1, 3, 3))).T.reshape(shape + (4,))


def entry_quats(e: np.ndarray) -> np.ndarray:
    """Unit quaternions (4, N) (rows x y z w) of rotation matrices given as entries (9, N), the
    bits scipy's Rotation.from_matrix gives. When a cheap check proves every matrix a proper
    rotation by a wide margin (scipy would convert each as it stands), numpy does scipy's
    conversion operation for operation (`_orthogonal_entries`, on the entries as they are: no
    copy back to matrices, and no scipy.spatial to import); otherwise scipy validates (and
    orthogonalises or refuses) them itself."""
    if _proper_entries(e):
        return _orthogonal_entries(e)
    from scipy.spatial.transform import Rotation

    return Rotation.from_matrix(_matrices(e)).as_quat().T


def _matrices(e: np.ndarray) -> np.ndarray:
    """Entries (9, N) back as matrices (N, 3, 3), contiguous."""
    return np.ascontiguousarray(e.T).reshape(-1, 3, 3)


# Per case of scipy's (the largest of m00, m11, m22), per quaternion component (x, y, z, w),
# its candidate over the entry rows (row 3 i + j: m_ij): (d,) = 1 - trace + 2 m_d, (i, j, +1) =
# m_i + m_j, (i, j, -1) = m_i - m_j (scipy's ten candidates, only the four its case keeps).
_CASE_TERMS = (((0,), (1, 3, 1), (2, 6, 1), (7, 5, -1)),
               ((1, 3, 1), (4,), (5, 7, 1), (2, 6, -1)),
               ((2, 6, 1), (5, 7, 1), (8,), (3, 1, -1)))


def _orthogonal_entries(e: np.ndarray) -> np.ndarray:
    """scipy's conversion of orthogonal matrices, entries (9, N) (`_from_matrix_orthogonal`:
    the case of the largest of m00, m11, m22 and the trace, the first on ties; then normalised),
    operation for operation, so the same bits: (4, N). The trace's case (most turns of a clip)
    is computed on whole rows, each other case on its own columns and its own four candidates."""
    m00, m01, m02, m10, m11, m12, m20, m21, m22 = e
    trace = m00 + m11 + m22
    case = (m11 > m00).astype(np.intp)
    best = np.maximum(m00, m11)
    case[m22 > best] = 2
    case[trace > np.maximum(best, m22)] = 3
    q = np.empty((4, e.shape[1]))
    np.subtract(m21, m12, out=q[0])
    np.subtract(m02, m20, out=q[1])
    np.subtract(m10, m01, out=q[2])
    np.add(1, trace, out=q[3])
    for c in range(3):
        cols = np.flatnonzero(case == c)
        if len(cols):
            for k, term in enumerate(_CASE_TERMS[c]):
                q[k, cols] = _case_term(e, cols, trace, term)
    norm = np.multiply(q[0], q[0])
    term = np.empty_like(norm)
    for k in (1, 2, 3):
        norm += np.multiply(q[k], q[k], out=term)
    q /= np.sqrt(norm, out=norm)
    return q


def _case_term(e: np.ndarray, cols: np.ndarray, trace: np.ndarray, term: tuple) -> np.ndarray:
    """One of scipy's candidates (`_CASE_TERMS`) on the columns `cols` of the entries (9, N)."""
    if len(term) == 1:
        return (1 - trace[cols]) + 2 * e[term[0], cols]
    i, j, sign = term
    return e[i, cols] + e[j, cols] if sign > 0 else e[i, cols] - e[j, cols]


def _proper_rotations(mats: np.ndarray) -> bool:
    """Whether every matrix (N, 3, 3) is a proper rotation by a wide margin (`_proper_entries`)."""
    return _proper_entries(_entries(mats))


def _proper_entries(e: np.ndarray) -> bool:
    """Whether every matrix, entries (9, N), is orthogonal within
    ANIMATE_THRESHOLDS.orthogonal_margin and has determinant +1 (on the entries as contiguous
    vectors: a few passes instead of N small matrix products; two buffers for the sums of
    products, so no pass allocates its own)."""
    r = [[e[3 * i + j] for j in range(3)] for i in range(3)]
    th = ANIMATE_THRESHOLDS
    if e.shape[1] == 0:
        return True
    dot, term = np.empty(e.shape[1]), np.empty(e.shape[1])
    for i in range(3):
        for k in range(i, 3):
            np.multiply(r[i][0], r[k][0], out=dot)
            for c in (1, 2):
                dot += np.multiply(r[i][c], r[k][c], out=term)
            if i == k:
                dot -= 1.0
            if not np.abs(dot, out=dot).max() < th.orthogonal_margin:  # a NaN fails too, as with all(<)
                return False
    (a, b, c), (d, f, g), (h, k, m) = r
    det = np.multiply(a, _minor(f, m, g, k, dot, term), out=np.empty(e.shape[1]))
    det += np.multiply(b, _minor(g, h, d, m, dot, term), out=term)
    det += np.multiply(c, _minor(d, k, f, h, dot, term), out=term)
    return bool(det.min() > th.proper_det)


def _minor(p: np.ndarray, q: np.ndarray, s: np.ndarray, t: np.ndarray, out: np.ndarray, scratch: np.ndarray) -> np.ndarray:
    """p q - s t into `out` (`scratch` holds s t)."""
    np.multiply(p, q, out=out)
    out -= np.multiply(s, t, out=scratch)
    return out


def continuous_quaternions(quats: np.ndarray) -> np.ndarray:
    """Flip signs along the frame axis (axis 0) so consecutive quaternions have a positive dot
    product: linear (slerp) interpolation then takes the short way."""
    q = np.asarray(quats, dtype=np.float64)  # read only: the product below is a new array
    if q.shape[0] < 2:
        return q.copy()
    return q * _continuity_signs(q)[..., None]


def _continuity_signs(q: np.ndarray) -> np.ndarray:
    """(F, ...) the signs (+1, -1) `continuous_quaternions` multiplies each quaternion by: the
    product of the sign flips up to its frame (a flip where consecutive ones have a negative dot)."""
    dots = np.einsum("f...k,f...k->f...", q[1:], q[:-1])
    sign = np.empty((len(q),) + dots.shape[1:])
    sign[0] = 1.0
    # the product of the flips (+-1, exact) is -1 where their count is odd: a running xor (no cumprod of floats)
    np.copyto(sign[1:], np.where(np.logical_xor.accumulate(dots < 0, axis=0), -1.0, 1.0))
    return sign


def motion_fork_floor(motion: Motion, fork: int, up) -> tuple[np.ndarray, np.ndarray]:
    """The fork's world track (F, 3) and each frame's lowest joint height along `up` (F,)
    (`kinematics.fork_floor`): made once per motion, fork and up (they depend on the motion
    alone: the motion cache stores them with the reading)."""
    up = np.asarray(up, dtype=np.float64)
    return remembered(motion, fork_floor_key(fork, up), lambda: fork_floor(motion, fork, up))


def fork_track(motion: Motion, fork: int, up: np.ndarray, stand_height: float) -> tuple[np.ndarray, np.ndarray]:
    """World positions (F, 3) of the hips (the legs' branch point) and the reference point at
    which they would stand as in the analysed pose: horizontally at frame 0, vertically the
    clip's floor + `stand_height`. The mesh's hips follow the displacement from it."""
    up = np.asarray(up, dtype=np.float64)
    track, lowest = motion_fork_floor(motion, fork, up)
    floor = percentile(lowest, ANIMATE_THRESHOLDS.floor_percentile)
    t0 = track[0]
    ref = t0 - (t0 @ up) * up + (floor + stand_height) * up
    return track.copy(), ref


def retarget(
    mesh_positions: np.ndarray,
    parents: np.ndarray,
    motion: Motion,
    motion_to_mesh: np.ndarray,
    scale: float,
    motion_up: np.ndarray,
    fork: int = 0,
    stand_height: float | None = None,
    reference_frame: int | None = None,
    aligned: np.ndarray | None = None,
    surface: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Per-frame local quaternions (F, J, 4, x y z w) and local translations (F, J, 3) for the
    fitted skeleton at `mesh_positions` (input coordinates, bind rotations identity).

    `scale` converts motion lengths into mesh units (body size / motion skeleton size); it
    applies to the hips' displacement only: bones keep the mesh's lengths. Joints above the
    fork (a floor-level root) must sit at the fork in `mesh_positions`; the root's translation
    then carries the hips' track.

    `reference_frame`: when the motion's rest pose is not a standing body (Bandai Namco's zero
    pose), the bones are aligned onto that frame's world bone directions instead, and every frame
    is taken relative to it (W_J(f) W_J(r)^T): bone directions are the same either way, but
    twist and zero-length leaves (a head ending in a zero End Site) then start from a natural
    pose instead of a 90-degree minimal rotation out of the zero pose.

    `surface` (vertices, skin joints, weights, the joints that stand): the root is then moved
    along the up axis so the lower legs' clip floor is the body's floor (`floor_gap`): the feet
    stand as the body's own, whatever the motion's pelvis and feet (the hips' track assumes those)."""
    pos = np.asarray(mesh_positions, dtype=np.float64)
    parents = np.asarray(parents, dtype=np.int64)
    m = np.asarray(motion_to_mesh, dtype=np.float64)
    n = len(parents)
    if reference_frame is None:
        w_ref = np.tile(np.eye(3), (n, 1, 1))
    else:
        w_ref = motion.world_transforms(slice(reference_frame, reference_frame + 1))[0][0]
    w_parent_ref = np.concatenate([np.eye(3)[None], w_ref[parents[1:]]], axis=0)
    offsets_ref = np.einsum("jab,jb->ja", w_parent_ref, motion.skeleton.offsets)  # world bone vectors
    q = alignment_rotations(pos, parents, offsets_ref @ m.T, aligned)
    rot = motion.rotations  # (F, J, 3, 3)
    q_parent = np.concatenate([np.eye(3)[None], q[parents[1:]]], axis=0)
    left = np.swapaxes(q_parent, 1, 2) @ m @ w_parent_ref  # Q_p^T M W_p(r)
    right = np.swapaxes(w_ref, 1, 2) @ m.T @ q  # W_J(r)^T M^T Q_J
    quats = _local_quats(left, rot, right)  # continuous along the frames

    bind_local = pos.copy()
    bind_local[1:] -= pos[parents[1:]]
    trans = np.broadcast_to(bind_local, (motion.n_frames, n, 3)).copy()
    trans[:, 0] = _root_track(pos[fork], motion, fork, scale, m, motion_up, stand_height)
    if surface is not None:
        up = m @ (np.asarray(motion_up, dtype=np.float64) / np.linalg.norm(motion_up))
        trans[:, 0] += floor_gap(surface, pos, quats, trans, parents, up) * up
    return quats, trans


def _local_quats(left: np.ndarray, rot: np.ndarray, right: np.ndarray) -> np.ndarray:
    """(F, J, 4) quaternions of (left_J @ R_J(f)) @ right_J, about CHUNK_MATRICES matrices
    (whole frames of every joint) at a time (`kinematics.local_entries`: no (F, J, 3, 3) temporaries), made continuous along
    the frames as they are made (`continuous_quaternions`: each chunk's flips carried on from the
    last frame before it), on the (4, J, frames) rows the conversion gives."""
    f, n = rot.shape[:2]
    quats = np.empty((f, n, 4))
    last, odd = None, np.zeros(n, dtype=bool)  # the previous chunk's last quaternions, its flip parity
    kron, step = entries_map(left, right), _chunk_frames(f, n)
    for s in range(0, f, step):
        e = local_entries(left, rot, right, slice(s, s + step), kron)  # (9, J, frames)
        q = entry_quats(e.reshape(ENTRIES, -1)).reshape(4, n, -1)
        odd = _flip_signs(q, last, odd)
        last = q[:, :, -1] * np.where(odd, -1.0, 1.0)  # as it was made (the flips undone)
        quats[s : s + step] = q.T
    return quats


def _chunk_frames(frames: int, joints: int) -> int:
    """Frames per chunk of `_local_quats`: the most chunks of at least CHUNK_MATRICES matrices
    (one when the clip has fewer), of equal length rounded up to CHUNK_ALIGN frames (never 0: a
    clip without frames makes an empty range)."""
    chunks = max(1, frames * joints // CHUNK_MATRICES)
    per_chunk = -(-frames // chunks)  # frames / chunks rounded up
    return max(1, -(-per_chunk // CHUNK_ALIGN)) * CHUNK_ALIGN


def _flip_signs(q: np.ndarray, last: np.ndarray | None, odd: np.ndarray) -> np.ndarray:
    """Quaternions (4, J, frames) times -1 where the count of flips (a negative dot with the frame
    before, `last` (4, J) before the first) up to their frame is odd (`odd` (J,): the count before
    them), in place; the parity after their last frame."""
    dots = np.empty(q.shape[1:])
    np.multiply(q[0, :, 1:], q[0, :, :-1], out=dots[:, 1:])
    dots[:, 0] = 0.0 if last is None else q[0, :, 0] * last[0]
    term = np.empty_like(dots)
    for k in (1, 2, 3):
        np.multiply(q[k, :, 1:], q[k, :, :-1], out=term[:, 1:])
        term[:, 0] = 0.0 if last is None else q[k, :, 0] * last[k]
        dots += term
    flips = np.logical_xor.accumulate(dots < 0, axis=1)
    flips ^= odd[:, None]
    q *= np.where(flips, -1.0, 1.0)
    return flips[:, -1].copy()


def _root_track(bind_fork: np.ndarray, motion: Motion, fork: int, scale: float, m: np.ndarray, motion_up,
                stand_height: float | None) -> np.ndarray:
    """(F, 3) the mesh root's world positions: its bind position plus the hips' scaled
    displacement from where they would stand (`fork_track`)."""
    if stand_height is None:
        rest_h = motion.skeleton.rest_positions @ np.asarray(motion_up, dtype=np.float64)
        stand_height = float(rest_h[fork] - rest_h.min())
    track, ref = fork_track(motion, fork, motion_up, stand_height)
    return bind_fork + scale * (track - ref) @ m.T
