"""Rotation conversions against scipy.spatial.transform.Rotation as an independent reference."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from lazyrig.rotations import (
    EULER_ORDERS,
    axis_angle_to_matrix,
    elementary_matrix,
    euler_to_matrix,
    matrix_to_axis_angle,
    matrix_to_euler,
    matrix_to_quat,
    quat_to_matrix,
    rotation_between,
)

RNG = np.random.default_rng(7)
ANGLES = RNG.uniform(-180.0, 180.0, size=(500, 3))


@pytest.mark.parametrize("order", EULER_ORDERS)
def test_euler_to_matrix_matches_scipy_intrinsic(order):
    ours = euler_to_matrix(ANGLES, order)
    ref = Rotation.from_euler(order, ANGLES, degrees=True).as_matrix()
    np.testing.assert_allclose(ours, ref, atol=1e-12)


@pytest.mark.parametrize("order", EULER_ORDERS)
def test_euler_order_is_channel_order_product(order):
    a = np.array([30.0, -50.0, 70.0])
    expected = elementary_matrix(order[0], a[0]) @ elementary_matrix(order[1], a[1]) @ elementary_matrix(order[2], a[2])
    np.testing.assert_allclose(euler_to_matrix(a, order), expected, atol=1e-14)


@pytest.mark.parametrize("order", EULER_ORDERS)
def test_matrix_to_euler_round_trip_and_scipy(order):
    m = Rotation.from_euler(order, ANGLES, degrees=True).as_matrix()
    angles = matrix_to_euler(m, order)
    np.testing.assert_allclose(euler_to_matrix(angles, order), m, atol=1e-10)
    assert np.all(np.abs(angles[:, 1]) <= 90.0 + 1e-9)
    # scipy picks the same branch (middle angle in [-90, 90]) away from gimbal lock
    ref = Rotation.from_matrix(m).as_euler(order, degrees=True)
    diff = (angles - ref + 180.0) % 360.0 - 180.0
    np.testing.assert_allclose(diff, 0.0, atol=1e-8)


@pytest.mark.parametrize("order", EULER_ORDERS)
@pytest.mark.parametrize("middle", [90.0, -90.0])
def test_matrix_to_euler_gimbal_lock(order, middle):
    angles = np.array([[25.0, middle, -40.0], [0.0, middle, 0.0], [-170.0, middle, 10.0]])
    m = euler_to_matrix(angles, order)
    back = matrix_to_euler(m, order)
    np.testing.assert_allclose(euler_to_matrix(back, order), m, atol=1e-9)
    np.testing.assert_allclose(back[:, 2], 0.0, atol=1e-9)


def test_vectorized_shapes():
    a = RNG.uniform(-90, 90, size=(4, 5, 3))
    m = euler_to_matrix(a, "ZXY")
    assert m.shape == (4, 5, 3, 3)
    assert matrix_to_euler(m, "ZXY").shape == (4, 5, 3)
    assert matrix_to_quat(m).shape == (4, 5, 4)
    assert quat_to_matrix(matrix_to_quat(m)).shape == (4, 5, 3, 3)


def test_quaternion_matches_scipy_xyzw():
    rots = Rotation.from_euler("XYZ", ANGLES, degrees=True)
    m = rots.as_matrix()
    q = matrix_to_quat(m)
    ref = rots.as_quat()  # scipy is (x, y, z, w) too
    ref *= np.where(ref[:, 3:4] < 0, -1.0, 1.0)
    np.testing.assert_allclose(q, ref, atol=1e-12)
    assert np.all(q[:, 3] >= 0)
    np.testing.assert_allclose(np.linalg.norm(q, axis=-1), 1.0, atol=1e-14)
    np.testing.assert_allclose(quat_to_matrix(q), m, atol=1e-12)


def test_quaternion_near_half_turns():
    # 180-degree turns exercise the non-w branches of Shepperd's method
    axes = np.array([[1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 0], [1, -1, 1]], dtype=float)
    m = axis_angle_to_matrix(axes, np.pi)
    ref = Rotation.from_rotvec(axes / np.linalg.norm(axes, axis=1, keepdims=True) * np.pi).as_matrix()
    np.testing.assert_allclose(m, ref, atol=1e-12)
    np.testing.assert_allclose(quat_to_matrix(matrix_to_quat(m)), m, atol=1e-12)


def test_quat_to_matrix_normalizes_and_rejects_zero():
    q = np.array([0.0, 0.0, 2.0, 2.0])  # 90 degrees about z, not unit
    np.testing.assert_allclose(quat_to_matrix(q), elementary_matrix("Z", 90.0), atol=1e-12)
    with pytest.raises(ValueError):
        quat_to_matrix([0.0, 0.0, 0.0, 0.0])


def test_axis_angle_matches_scipy_and_round_trips():
    axes = RNG.normal(size=(200, 3))
    angles = RNG.uniform(0.0, np.pi, size=200)
    m = axis_angle_to_matrix(axes, angles)
    unit = axes / np.linalg.norm(axes, axis=1, keepdims=True)
    ref = Rotation.from_rotvec(unit * angles[:, None]).as_matrix()
    np.testing.assert_allclose(m, ref, atol=1e-12)
    axis_back, angle_back = matrix_to_axis_angle(m)
    np.testing.assert_allclose(angle_back, angles, atol=1e-9)
    np.testing.assert_allclose(axis_angle_to_matrix(axis_back, angle_back), m, atol=1e-12)
    np.testing.assert_allclose(axis_angle_to_matrix([0.0, 0.0, 0.0], 1.0), np.eye(3))


def test_rotation_between_generic():
    a = RNG.normal(size=(300, 3))
    b = RNG.normal(size=(300, 3)) * 3.0
    r = rotation_between(a, b)
    ua = a / np.linalg.norm(a, axis=1, keepdims=True)
    ub = b / np.linalg.norm(b, axis=1, keepdims=True)
    np.testing.assert_allclose(np.einsum("nij,nj->ni", r, ua), ub, atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(r), 1.0, atol=1e-12)
    # minimal: rotation angle equals the angle between the vectors
    _, angle = matrix_to_axis_angle(r)
    np.testing.assert_allclose(angle, np.arccos(np.clip(np.sum(ua * ub, axis=1), -1, 1)), atol=1e-7)


@pytest.mark.parametrize("a", [[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0], [0.3, -0.4, 0.5]])
def test_rotation_between_parallel_antiparallel_zero(a):
    a = np.array(a)
    np.testing.assert_allclose(rotation_between(a, 2.5 * a), np.eye(3), atol=1e-12)
    flip = rotation_between(a, -a)
    np.testing.assert_allclose(flip @ a, -a, atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(flip), 1.0, atol=1e-12)
    np.testing.assert_allclose(flip, rotation_between(a, -a))  # deterministic
    np.testing.assert_allclose(rotation_between(a, np.zeros(3)), np.eye(3))
    np.testing.assert_allclose(rotation_between(np.zeros(3), a), np.eye(3))


def test_bad_order_rejected():
    with pytest.raises(ValueError):
        euler_to_matrix([0, 0, 0], "XXY")
    with pytest.raises(ValueError):
        matrix_to_euler(np.eye(3), "ZXZ")


def test_rows_times_has_one_products_bits():
    from lazyrig.rotations import BLAS_ROWS, rows_times

    rng = np.random.default_rng(7)
    m = rng.normal(size=(3, 3))
    for shape in ((3,), (5, 3), (BLAS_ROWS + 7, 3), (3 * BLAS_ROWS // 38, 38, 3)):
        x = rng.normal(size=shape) * 10
        got = rows_times(x, m)
        assert got.shape == (x @ m).shape and got.tobytes() == (x @ m).tobytes()


def test_conjugated_is_c_m_c_transposed():
    from lazyrig.rotations import conjugated

    rng = np.random.default_rng(8)
    c, m = rng.normal(size=(3, 3)), rng.normal(size=(50, 7, 3, 3))
    np.testing.assert_allclose(conjugated(c, m), c @ m @ c.T, rtol=0, atol=1e-13)
    assert conjugated(c, m).shape == m.shape


def test_cos_sin_from_the_half_angle_tangent_are_libms_within_an_ulp_or_two():
    from lazyrig.rotations import cos_sin

    rng = np.random.default_rng(16)
    theta = np.concatenate([rng.uniform(-np.pi, np.pi, 50000), rng.uniform(-60.0, 60.0, 20000),
                            np.radians(np.arange(-720.0, 721.0, 0.5))])
    c, s = cos_sin(theta)
    assert np.abs(c - np.cos(theta)).max() <= 4.5e-16
    assert np.abs(s - np.sin(theta)).max() <= 4.5e-16
    c0, s0 = cos_sin(np.array([0.0, -0.0]))
    assert list(c0) == [1.0, 1.0] and list(s0) == [0.0, 0.0]
    assert np.signbit(s0).tolist() == [False, True]  # sin(-0.0) is -0.0, as libm's
    cs, ss = cos_sin(0.25)  # a 0-d angle as np.cos / np.sin take it
    assert abs(cs - np.cos(0.25)) <= 2.3e-16 and abs(ss - np.sin(0.25)) <= 2.3e-16
    m = euler_to_matrix(rng.uniform(-180, 180, (2000, 3)), "ZXY")
    assert np.abs(m @ np.swapaxes(m, -1, -2) - np.eye(3)).max() < 1e-14
