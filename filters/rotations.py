"""Rotation conversions, vectorized over any leading shape (frames, joints).

Conventions (used everywhere in lazyrig):

* Rotation matrices act on column vectors: ``v_world = R @ v_local``.
* Euler angles are in **degrees**; ``order`` names the axes in the order the angles are given,
  as in a BVH ``CHANNELS`` line: ``euler_to_matrix([a, b, c], "ZXY") = Rz(a) @ Rx(b) @ Ry(c)``
  (intrinsic rotations; scipy's uppercase ``Rotation.from_euler("ZXY", ..., degrees=True)``).
  All six Tait-Bryan orders (XYZ, XZY, YXZ, YZX, ZXY, ZYX) are supported.
* Quaternions are ``(x, y, z, w)`` (glTF order), unit length; ``matrix_to_quat`` returns the
  representative with ``w >= 0``.
* Axis-angle angles are in **radians**.
"""
from __future__ import annotations

import numpy as np

from lazyrig.mesh.vec import cross_rows, norm_rows

AXES = "XYZ"
# Rows of a (N, 3) x (3, 3) product handed to BLAS per call: 16384 x 3 x 3 stays below OpenBLAS's
# size for using its worker threads (M N K < 262144), which on a few busy cores spin and cost far
# more CPU than the product (an (104k, 3) turn: 28 ms of CPU on its threads, 0.5 ms in blocks).
# Each row's entries are the same sums either way (same bits).
BLAS_ROWS = 16384
EULER_ORDERS = ("XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX")
_GIMBAL_EPS = 1e-9


def rows_times(a, m) -> np.ndarray:
    """a @ m for many rows a (..., K) and a small matrix m (K, L), BLAS_ROWS rows per product:
    the bits of one product, without waking BLAS's threads (see BLAS_ROWS)."""
    a = np.asarray(a, dtype=np.float64)
    m = np.asarray(m, dtype=np.float64)
    if a.ndim < 2 or a.size <= BLAS_ROWS * a.shape[-1]:
        return a @ m
    rows = a.reshape(-1, a.shape[-1])
    out = np.empty((len(rows), m.shape[1]))
    for s in range(0, len(rows), BLAS_ROWS):
        np.matmul(rows[s : s + BLAS_ROWS], m, out=out[s : s + BLAS_ROWS])
    return out.reshape(a.shape[:-1] + (m.shape[1],))


def conjugated(c: np.ndarray, m: np.ndarray) -> np.ndarray:
    """c @ m @ c^T for a stack of matrices m (..., 3, 3) and one c (3, 3): the row-major entries
    of m times kron(c, c)^T, one (N, 9) x (9, 9) product (within rounding of the two small
    products per matrix)."""
    m = np.asarray(m, dtype=np.float64)
    k = self_krons(c)
    return rows_times(m.reshape(-1, k.shape[0]), k.T).reshape(m.shape)


def self_krons(c) -> np.ndarray:
    """np.kron(c, c) of each matrix of a stack (..., 3, 3), as (..., 9, 9): entry (3 i + k, 3 j + l)
    is c_ij c_kl, the one product np.kron makes (its bits), all matrices in one broadcast product."""
    c = np.asarray(c, dtype=np.float64)
    return (c[..., :, None, :, None] * c[..., None, :, None, :]).reshape(c.shape[:-2] + (9, 9))


def _check_order(order: str) -> tuple[int, int, int, float]:
    """Axis indices (i, j, k) of an order and its parity sign (+1 for cyclic XYZ/YZX/ZXY)."""
    key = str(order).upper()
    if key not in EULER_ORDERS:
        raise ValueError(f"unsupported Euler order {order!r}; use one of {', '.join(EULER_ORDERS)}")
    i, j, k = (AXES.index(c) for c in key)
    sign = 1.0 if (j - i) % 3 == 1 else -1.0
    return i, j, k, sign


def elementary_matrix(axis: str | int, angle_deg) -> np.ndarray:
    """Rotation matrices (..., 3, 3) about one coordinate axis by `angle_deg` degrees."""
    entries = _axis_entries(axis, angle_deg, HALF_DEGREES)
    return _entries_matrix(entries, np.shape(angle_deg))


HALF_RADIANS = 0.5  # the half angle of an angle in radians
HALF_DEGREES = np.pi / 360.0  # the half angle, in radians, of an angle in degrees


def cos_sin(angle, half: float = HALF_RADIANS) -> tuple[np.ndarray, np.ndarray]:
    """(cos, sin) of angles (radians, or with half=HALF_DEGREES degrees) from the tangent t of the
    half angle: u = 2 / (1 + t^2), cos = u - 1, sin = t u (numpy's float64 tan is a vector loop
    where its sin and cos are libm's scalar ones: on this machine 0.9 against 2 x 18 ms for 750k
    angles). Each within 4.5e-16 of libm's (tests/test_rotations.py), 0 and -0 give 1 and +-0
    exactly, and t stays finite for every finite double (none lies within 1e-19 of an odd multiple
    of pi / 2)."""
    t = np.tan(np.multiply(angle, half, dtype=np.float64))
    if np.ndim(t) == 0:  # a single angle (a numpy scalar: nothing to write into)
        u = 2.0 / (t * t + 1.0)
        return u - 1.0, t * u
    u = np.multiply(t, t)
    u += 1.0
    np.divide(2.0, u, out=u)
    t *= u
    u -= 1.0
    return u, t


def _axis_entries(axis: str | int, angle, half: float = HALF_RADIANS) -> list[list]:
    """The entries [i][j] of `axis_rotation`'s matrices (angles in radians, or with
    half=HALF_DEGREES degrees): arrays (...) for the cosines and sines, the floats 0.0 and 1.0
    elsewhere (the values axis_rotation writes)."""
    a = AXES.index(axis.upper()) if isinstance(axis, str) else int(axis)
    c, s = cos_sin(angle, half)
    m: list[list] = [[0.0] * 3 for _ in range(3)]
    b, d = (a + 1) % 3, (a + 2) % 3
    m[a][a] = 1.0
    m[b][b] = m[d][d] = c
    m[b][d], m[d][b] = -s, s
    return m


def axis_rotation(axis: str | int, angle_rad) -> np.ndarray:
    """Rotation matrices (..., 3, 3) about one coordinate axis by `angle_rad` radians."""
    return _entries_matrix(_axis_entries(axis, angle_rad), np.shape(angle_rad))


def _entries_matrix(entries: list[list], shape: tuple) -> np.ndarray:
    """Matrices (*shape, 3, 3) of entries [i][j] (arrays of `shape` or floats)."""
    m = np.empty(shape + (3, 3))
    for i in range(3):
        for j in range(3):
            m[..., i, j] = entries[i][j]
    return m


def euler_to_matrix(angles_deg, order: str) -> np.ndarray:
    """Rotation matrices (..., 3, 3) from Euler angles (..., 3) in degrees, BVH channel order.

    Entry by entry over all matrices at once (`euler_entries`): the three turns' product within
    rounding (the sums of products in another order than a small matrix product's), without a
    small product per matrix."""
    angles = np.asarray(angles_deg, dtype=np.float64)
    if angles.shape[-1:] != (3,):
        raise ValueError("Euler angles need a last dimension of 3")
    entries = euler_entries(angles[..., 0], angles[..., 1], angles[..., 2], order)
    out = np.empty(angles.shape[:-1] + (3, 3))
    for i in range(3):
        for j in range(3):
            out[..., i, j] = entries[i][j]
    return out


def euler_entries(first_deg, second_deg, third_deg, order: str) -> list[list]:
    """The entries [i][j] of `euler_to_matrix`'s matrices from its three angles (arrays of one
    shape, degrees), each an array of that shape or a structural zero (the float 0.0): the
    first two turns' product (`_turns_entries`), then the last turn's two columns. Elementwise
    throughout, so the same bits whatever the arrays' layout (a caller writes them where it
    keeps them)."""
    _check_order(order)
    key = order.upper()
    first = _turns_entries(_axis_entries(key[0], first_deg, HALF_DEGREES), _axis_entries(key[1], second_deg, HALF_DEGREES))
    a = AXES.index(key[2])
    b, d = (a + 1) % 3, (a + 2) % 3
    cos, sin = cos_sin(third_deg, HALF_DEGREES)
    out: list[list] = [[0.0] * 3 for _ in range(3)]
    for i in range(3):  # row i of first @ axis_rotation(key[2]): column a kept, columns b and d turned
        out[i][a] = first[i][a]
        out[i][b] = first[i][b] * cos + first[i][d] * sin
        out[i][d] = first[i][d] * cos - first[i][b] * sin
    return out


def _turns_entries(a: list[list], b: list[list]) -> list[list]:
    """The entries of a @ b of turns about two different coordinate axes (`_axis_entries`):
    each a sum of the products whose factors are not the float 0.0 (a factor 1.0 passes the
    other on), so a structural zero stays the float 0.0."""
    return [[_entry_sum(a[i], [b[k][j] for k in range(3)]) for j in range(3)] for i in range(3)]


def _entry_sum(row: list, column: list):
    """sum_k row[k] column[k], skipping the products with a float 0.0 factor (0.0 when none is left)."""
    total = 0.0
    for x, y in zip(row, column):
        if isinstance(x, float) and x == 0.0 or isinstance(y, float) and y == 0.0:
            continue
        term = y if isinstance(x, float) and x == 1.0 else x if isinstance(y, float) and y == 1.0 else x * y
        total = term if isinstance(total, float) and total == 0.0 else total + term
    return total


def matrix_to_euler(m, order: str) -> np.ndarray:
    """Euler angles (..., 3) in degrees with ``euler_to_matrix(result, order) == m``.

    The middle angle lies in [-90, 90]; at gimbal lock (middle angle +-90) the last angle is 0.
    """
    r = np.asarray(m, dtype=np.float64)
    if r.shape[-2:] != (3, 3):
        raise ValueError("rotation matrices need trailing shape (3, 3)")
    i, j, k, s = _check_order(order)
    cos_b = np.hypot(r[..., i, i], r[..., i, j])
    b = np.arctan2(s * r[..., i, k], cos_b)
    a = np.arctan2(-s * r[..., j, k], r[..., k, k])
    c = np.arctan2(-s * r[..., i, j], r[..., i, i])
    locked = cos_b < _GIMBAL_EPS
    if np.any(locked):
        # R = Ri(a) Rj(b) with c = 0: column j of R is e_j rotated about axis i by a.
        a_locked = np.arctan2(s * r[..., k, j], r[..., j, j])
        a = np.where(locked, a_locked, a)
        c = np.where(locked, 0.0, c)
    return np.degrees(np.stack([a, b, c], axis=-1))


def matrix_to_quat(m) -> np.ndarray:
    """Unit quaternions (..., 4) as (x, y, z, w), w >= 0, from rotation matrices (..., 3, 3).

    Shepperd's method: picks the numerically largest of w, x, y, z per matrix.
    """
    r = np.asarray(m, dtype=np.float64)
    if r.shape[-2:] != (3, 3):
        raise ValueError("rotation matrices need trailing shape (3, 3)")
    m00, m11, m22 = r[..., 0, 0], r[..., 1, 1], r[..., 2, 2]
    trace = m00 + m11 + m22
    cand = np.stack([trace, m00, m11, m22], axis=-1)
    pick = np.argmax(cand, axis=-1)
    q = np.empty(r.shape[:-2] + (4,))
    # w largest
    t = np.sqrt(np.maximum(1.0 + trace, 1e-300)) * 2.0
    qw = np.stack([(r[..., 2, 1] - r[..., 1, 2]) / t, (r[..., 0, 2] - r[..., 2, 0]) / t,
                   (r[..., 1, 0] - r[..., 0, 1]) / t, 0.25 * t], axis=-1)
    t = np.sqrt(np.maximum(1.0 + m00 - m11 - m22, 1e-300)) * 2.0
    qx = np.stack([0.25 * t, (r[..., 0, 1] + r[..., 1, 0]) / t, (r[..., 0, 2] + r[..., 2, 0]) / t,
                   (r[..., 2, 1] - r[..., 1, 2]) / t], axis=-1)
    t = np.sqrt(np.maximum(1.0 - m00 + m11 - m22, 1e-300)) * 2.0
    qy = np.stack([(r[..., 0, 1] + r[..., 1, 0]) / t, 0.25 * t, (r[..., 1, 2] + r[..., 2, 1]) / t,
                   (r[..., 0, 2] - r[..., 2, 0]) / t], axis=-1)
    t = np.sqrt(np.maximum(1.0 - m00 - m11 + m22, 1e-300)) * 2.0
    qz = np.stack([(r[..., 0, 2] + r[..., 2, 0]) / t, (r[..., 1, 2] + r[..., 2, 1]) / t, 0.25 * t,
                   (r[..., 1, 0] - r[..., 0, 1]) / t], axis=-1)
    for idx, val in enumerate((qw, qx, qy, qz)):
        sel = pick == idx
        q[sel] = val[sel]
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    q *= np.where(q[..., 3:4] < 0.0, -1.0, 1.0)
    return q


def quat_to_matrix(q) -> np.ndarray:
    """Rotation matrices (..., 3, 3) from quaternions (..., 4) given as (x, y, z, w).

    Quaternions are normalized first; a zero quaternion raises ValueError.
    """
    qq = np.asarray(q, dtype=np.float64)
    if qq.shape[-1:] != (4,):
        raise ValueError("quaternions need a last dimension of 4 (x, y, z, w)")
    norm = np.linalg.norm(qq, axis=-1, keepdims=True)
    if np.any(norm < 1e-12):
        raise ValueError("cannot convert a zero quaternion to a rotation")
    x, y, z, w = np.moveaxis(qq / norm, -1, 0)
    m = np.empty(qq.shape[:-1] + (3, 3))
    m[..., 0, 0] = 1 - 2 * (y * y + z * z)
    m[..., 0, 1] = 2 * (x * y - z * w)
    m[..., 0, 2] = 2 * (x * z + y * w)
    m[..., 1, 0] = 2 * (x * y + z * w)
    m[..., 1, 1] = 1 - 2 * (x * x + z * z)
    m[..., 1, 2] = 2 * (y * z - x * w)
    m[..., 2, 0] = 2 * (x * z - y * w)
    m[..., 2, 1] = 2 * (y * z + x * w)
    m[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return m


def axis_angle_to_matrix(axis, angle) -> np.ndarray:
    """Rotation matrices (..., 3, 3) about `axis` (..., 3; any length > 0) by `angle` radians
    (Rodrigues' formula). A zero axis gives the identity."""
    ax = np.asarray(axis, dtype=np.float64)
    theta = np.asarray(angle, dtype=np.float64)
    shape = np.broadcast_shapes(ax.shape[:-1], theta.shape)
    ax = np.broadcast_to(ax, shape + (3,))
    theta = np.broadcast_to(theta, shape)
    norm = norm_rows(ax)
    safe = norm > 1e-300
    unit = np.where(safe[..., None], ax / np.where(safe, norm, 1.0)[..., None], 0.0)
    theta = np.where(safe, theta, 0.0)
    x, y, z = np.moveaxis(unit, -1, 0)
    c, s = np.cos(theta), np.sin(theta)
    v = 1.0 - c
    m = np.empty(shape + (3, 3))
    m[..., 0, 0] = c + x * x * v
    m[..., 0, 1] = x * y * v - z * s
    m[..., 0, 2] = x * z * v + y * s
    m[..., 1, 0] = y * x * v + z * s
    m[..., 1, 1] = c + y * y * v
    m[..., 1, 2] = y * z * v - x * s
    m[..., 2, 0] = z * x * v - y * s
    m[..., 2, 1] = z * y * v + x * s
    m[..., 2, 2] = c + z * z * v
    return m


def matrix_to_axis_angle(m) -> tuple[np.ndarray, np.ndarray]:
    """Unit axes (..., 3) and angles in radians (...) in [0, pi] of rotation matrices.

    The identity gives axis (1, 0, 0) and angle 0.
    """
    q = matrix_to_quat(m)
    xyz = q[..., :3]
    sin_half = np.linalg.norm(xyz, axis=-1)
    angle = 2.0 * np.arctan2(sin_half, q[..., 3])
    tiny = sin_half < 1e-15
    axis = np.where(tiny[..., None], np.array([1.0, 0.0, 0.0]),
                    xyz / np.where(tiny, 1.0, sin_half)[..., None])
    return axis, np.where(tiny, 0.0, angle)


def rotation_between(a, b) -> np.ndarray:
    """Minimal rotation matrices (..., 3, 3) taking the direction of `a` onto that of `b`.

    Parallel vectors (or a zero vector on either side) give the identity; antiparallel vectors
    give a half turn about a deterministic axis perpendicular to `a` (its cross product with
    the coordinate axis least aligned with it).
    """
    va = np.asarray(a, dtype=np.float64)
    vb = np.asarray(b, dtype=np.float64)
    shape = np.broadcast_shapes(va.shape, vb.shape)
    # as rows (n, 3): the norms, dots and cross products by `mesh.vec`'s row forms (np.linalg.norm's,
    # np.sum's and np.cross's bits without their per-call overhead)
    va = np.broadcast_to(va, shape).reshape(-1, 3)
    vb = np.broadcast_to(vb, shape).reshape(-1, 3)
    na = norm_rows(va)[:, None]
    nb = norm_rows(vb)[:, None]
    degenerate = ((na < 1e-300) | (nb < 1e-300))[:, 0]
    ua = va / np.where(na < 1e-300, 1.0, na)
    ub = vb / np.where(nb < 1e-300, 1.0, nb)
    cross = cross_rows(ua, ub)
    sin = norm_rows(cross)
    dot = ua * ub
    cos = np.clip(dot[:, 0] + dot[:, 1] + dot[:, 2], -1.0, 1.0)
    angle = np.arctan2(sin, cos)
    # Antiparallel: any perpendicular axis works; pick the one from the least-aligned basis axis.
    least = np.argmin(np.abs(ua), axis=-1)
    basis = np.eye(3)[least]
    perp = cross_rows(ua, basis)
    near_flat = sin < 1e-12
    axis = np.where(near_flat[:, None], perp, cross)
    angle = np.where(near_flat, np.where(cos < 0.0, np.pi, 0.0), angle)
    angle = np.where(degenerate, 0.0, angle)
    return axis_angle_to_matrix(axis, angle).reshape(shape[:-1] + (3, 3))
