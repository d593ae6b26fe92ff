"""Orientation conventions (docs/conventions.md#orientation): Euler, quaternion, heading, tilt helpers."""

import math

import numpy as np
import pytest

from server.positioning import (
    R_from_euler,
    R_from_euler_deg,
    R_from_quaternion,
    euler_from_R,
    heading_from_R,
    perturb_world,
    quaternion_from_R,
    tilt_angle,
    tilt_from_R,
    tilt_matrix,
    with_yaw,
)
from server.positioning.rotations import is_rotation, rot_x, rot_y, rot_z, rotvec_to_R


def test_all_zero_is_camera_looking_up_with_u_east_v_north():
    R = R_from_euler(0.0, 0.0, 0.0)
    np.testing.assert_array_equal(R, np.eye(3))
    np.testing.assert_allclose(R @ [0, 0, 1], [0, 0, 1])  # optical axis = world +z
    np.testing.assert_allclose(R @ [1, 0, 0], [1, 0, 0])  # image +u = world +x
    np.testing.assert_allclose(R @ [0, 1, 0], [0, 1, 0])  # image +v = world +y


def test_euler_order_is_z_then_y_then_x():
    y, p, r = 0.3, -0.2, 0.5
    np.testing.assert_allclose(R_from_euler(y, p, r), rot_z(y) @ rot_y(p) @ rot_x(r), atol=1e-15)
    np.testing.assert_allclose(
        R_from_euler_deg(30, 10, -5), R_from_euler(*np.radians([30, 10, -5])), atol=1e-15
    )


def test_yaw_turns_image_u_counter_clockwise_from_east():
    R = R_from_euler_deg(90, 0, 0)
    np.testing.assert_allclose(R @ [1, 0, 0], [0, 1, 0], atol=1e-15)  # +u now points north
    assert heading_from_R(R) == pytest.approx(math.pi / 2)


@pytest.mark.parametrize("seed", range(5))
def test_euler_round_trip(seed):
    rng = np.random.default_rng(seed)
    for _ in range(20):
        y, p, r = rng.uniform(-math.pi, math.pi), rng.uniform(-1.5, 1.5), rng.uniform(-3, 3)
        R = R_from_euler(y, p, r)
        assert is_rotation(R)
        y2, p2, r2 = euler_from_R(R)
        np.testing.assert_allclose(R_from_euler(y2, p2, r2), R, atol=1e-12)
        assert heading_from_R(R) == pytest.approx(math.remainder(y, 2 * math.pi), abs=1e-12)
        assert tilt_from_R(R) == pytest.approx((p2, r2))


def test_gimbal_lock_decomposition_reproduces_the_matrix():
    R = R_from_euler(0.7, math.pi / 2, 0.2)
    y, p, r = euler_from_R(R)
    assert p == pytest.approx(math.pi / 2)
    assert r == 0.0
    np.testing.assert_allclose(R_from_euler(y, p, r), R, atol=1e-12)


def test_tilt_matrix_removes_only_heading():
    R = R_from_euler_deg(123, 12, -7)
    Rt = tilt_matrix(R)
    assert heading_from_R(Rt) == pytest.approx(0.0, abs=1e-12)
    np.testing.assert_allclose(rot_z(heading_from_R(R)) @ Rt, R, atol=1e-12)
    np.testing.assert_allclose(Rt, R_from_euler_deg(0, 12, -7), atol=1e-12)
    np.testing.assert_allclose(with_yaw(R, 0.5), R_from_euler(0.5, *np.radians([12, -7])))
    assert tilt_angle(R_from_euler_deg(40, 0, 0)) == pytest.approx(0.0, abs=1e-7)
    assert math.degrees(tilt_angle(R_from_euler_deg(0, 30, 0))) == pytest.approx(30.0)


def test_quaternion_matches_euler_and_round_trips():
    q = [math.cos(math.pi / 4), 0.0, 0.0, math.sin(math.pi / 4)]  # 90 deg about +z
    np.testing.assert_allclose(R_from_quaternion(q), R_from_euler_deg(90, 0, 0), atol=1e-15)
    rng = np.random.default_rng(11)
    for _ in range(20):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        R = R_from_quaternion(q)
        assert is_rotation(R)
        q2 = quaternion_from_R(R)
        np.testing.assert_allclose(q2, q if q[0] >= 0 else -q, atol=1e-12)


@pytest.mark.parametrize(
    "q", [[1.0, 0.0, 0.0, 0.1], [0.5, 0.5, 0.5, 0.0], [0, 0, 0, 0], [1, 0, 0], [np.nan, 0, 0, 1]]
)
def test_quaternion_rejects_non_unit_or_malformed(q):
    with pytest.raises(ValueError, match="quaternion"):
        R_from_quaternion(q)


def test_quaternion_tolerates_rounding():
    R = R_from_quaternion([1.0 + 1e-7, 0.0, 0.0, 0.0])
    np.testing.assert_allclose(R, np.eye(3), atol=1e-12)


def test_perturb_world_is_a_left_rotation_about_world_axes():
    R = R_from_euler_deg(30, 20, 10)
    P = perturb_world(R, 0.0, 0.0, 0.1)
    np.testing.assert_allclose(P, rot_z(0.1) @ R, atol=1e-15)
    assert heading_from_R(P) == pytest.approx(heading_from_R(R) + 0.1)
    np.testing.assert_allclose(rotvec_to_R([0.2, 0, 0]), rot_x(0.2), atol=1e-15)
