"""Tests of teamloc.geometry: angle wrapping, 2-D rotations, unit vectors, quaternions and body
bearings, against their definitions and against scipy's independent Rotation."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from teamloc.geometry import (
    bearing_in_frame,
    quat_from_yaw,
    quat_to_matrix,
    rot2,
    unit_vectors,
    wrap_angle,
    wrap_scalar,
    wxyz_to_xyzw,
    yaw_of,
)

RNG = np.random.default_rng(2024)
EDGE_ANGLES = np.array(
    [
        0.0,
        -0.0,
        np.pi,
        -np.pi,
        np.nextafter(np.pi, 0.0),
        np.nextafter(-np.pi, -np.inf),
        np.nextafter(-np.pi, 0.0),
        3 * np.pi,
        -3 * np.pi,
        2 * np.pi,
        1e-300,
        -1e-300,
        1e6,
        -1e6,
    ]
)


def _random_quats(k: int) -> np.ndarray:
    q = RNG.normal(size=(k, 4))
    return q / np.linalg.norm(q, axis=1)[:, None]


# --- wrap_angle / wrap_scalar ----------------------------------------------------------------


def test_wrap_angle_is_half_open_and_a_multiple_of_two_pi_away():
    a = np.concatenate([EDGE_ANGLES, RNG.uniform(-50, 50, 1000)])
    w = wrap_angle(a)
    assert np.all(w >= -np.pi) and np.all(w < np.pi)
    turns = (a - w) / (2 * np.pi)
    assert np.all(np.abs(turns - np.round(turns)) <= 1e-9 * np.maximum(1.0, np.abs(a)))
    np.testing.assert_array_equal(wrap_angle(w), w)  # idempotent
    assert wrap_angle(np.pi) == -np.pi
    assert wrap_angle(np.nextafter(-np.pi, -np.inf)) == -np.pi


def test_wrap_scalar_equals_wrap_angle_bit_for_bit():
    a = np.concatenate([EDGE_ANGLES, RNG.uniform(-50, 50, 200)])
    got = np.array([wrap_scalar(float(x)) for x in a])
    np.testing.assert_array_equal(got, wrap_angle(a))


def test_wrap_angle_keeps_shape():
    assert wrap_angle(np.zeros((2, 3))).shape == (2, 3)
    assert np.ndim(wrap_angle(1.0)) == 0


# --- rot2 -------------------------------------------------------------------------------------


def test_rot2_is_a_counter_clockwise_rotation_group():
    a, b = RNG.uniform(-10, 10, 50), RNG.uniform(-10, 10, 50)
    Ra, Rb = rot2(a), rot2(b)
    assert Ra.shape == (50, 2, 2)
    np.testing.assert_allclose(
        Ra @ np.swapaxes(Ra, 1, 2), np.broadcast_to(np.eye(2), Ra.shape), atol=1e-12
    )
    np.testing.assert_allclose(np.linalg.det(Ra), 1.0, atol=1e-12)
    np.testing.assert_allclose(Ra @ Rb, rot2(a + b), atol=1e-12)
    np.testing.assert_allclose(Ra @ [1.0, 0.0], np.column_stack([np.cos(a), np.sin(a)]), atol=1e-12)
    np.testing.assert_allclose(rot2(np.pi / 2) @ [1.0, 0.0], [0.0, 1.0], atol=1e-15)


# --- unit vectors and bearings -----------------------------------------------------------------


def test_unit_vectors_and_bearing_in_frame_are_inverse():
    az = RNG.uniform(-np.pi, np.pi, 100)
    el = RNG.uniform(-1.5, 1.5, 100)
    u = unit_vectors(az, el)
    np.testing.assert_allclose(np.linalg.norm(u, axis=1), 1.0, atol=1e-12)
    got_az, got_el = bearing_in_frame(np.broadcast_to(np.eye(3), (100, 3, 3)), 2.5 * u)
    np.testing.assert_allclose(got_az, az, atol=1e-12)
    np.testing.assert_allclose(got_el, el, atol=1e-12)


def test_bearing_in_frame_is_the_body_direction():
    q = _random_quats(100)
    R = quat_to_matrix(q)
    v = RNG.normal(size=(100, 3))
    az, el = bearing_in_frame(R, v)
    body = np.einsum("kji,kj->ki", R, v)  # R^T v
    np.testing.assert_allclose(
        unit_vectors(az, el), body / np.linalg.norm(body, axis=1)[:, None], atol=1e-12
    )


# --- quaternions (w-x-y-z) against scipy (x-y-z-w) -------------------------------------------


def test_quat_to_matrix_agrees_with_scipy():
    q = _random_quats(200)
    expected = Rotation.from_quat(q[:, [1, 2, 3, 0]]).as_matrix()
    np.testing.assert_allclose(quat_to_matrix(q), expected, atol=1e-12)
    np.testing.assert_allclose(quat_to_matrix(-q), expected, atol=1e-12)  # q and -q: one rotation


def test_quat_to_matrix_keeps_float32_and_batch_shape():
    q = _random_quats(6).astype(np.float32).reshape(2, 3, 4)
    R = quat_to_matrix(q)
    assert R.dtype == np.float32 and R.shape == (2, 3, 3, 3)


def test_wxyz_to_xyzw_is_scipys_order():
    q = _random_quats(20)
    x = wxyz_to_xyzw(q)
    np.testing.assert_array_equal(x, q[:, [1, 2, 3, 0]])
    np.testing.assert_allclose(Rotation.from_quat(x).as_matrix(), quat_to_matrix(q), atol=1e-12)


def test_quat_from_yaw_and_yaw_of():
    yaw = RNG.uniform(-np.pi, np.pi, 100)
    q = quat_from_yaw(yaw)
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-15)
    np.testing.assert_allclose(
        quat_to_matrix(q), Rotation.from_euler("z", yaw[:, None]).as_matrix(), atol=1e-12
    )
    np.testing.assert_allclose(yaw_of(q), yaw, atol=1e-12)
    # Yaw of a general rotation: the first angle of the intrinsic z-y'-x'' decomposition.
    g = _random_quats(100)
    ref = Rotation.from_quat(g[:, [1, 2, 3, 0]]).as_euler("ZYX")[:, 0]
    np.testing.assert_allclose(wrap_angle(yaw_of(g) - ref), 0.0, atol=1e-9)
    assert np.all(yaw_of(g) < np.pi) and np.all(yaw_of(g) >= -np.pi)


@pytest.mark.parametrize("yaw", [np.pi, -np.pi, 3 * np.pi])
def test_yaw_of_half_turn_is_minus_pi(yaw):
    assert yaw_of(quat_from_yaw(yaw)) == pytest.approx(-np.pi, abs=1e-12)
