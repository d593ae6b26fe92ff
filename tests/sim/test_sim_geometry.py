"""Geometry: conventions, rotations, projection with distortion, exact disc conics."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from client.sim.geometry import (
    Pose,
    beacon_center,
    conic_to_ellipse,
    disc_boundary,
    disc_conic,
    disc_visibility,
    distort_normalized,
    ellipse_to_conic,
    euler_to_matrix,
    image_ellipse,
    matrix_to_euler,
    matrix_to_quat,
    project_points,
    quat_to_matrix,
    undistort_normalized,
)
from client.sim.models import Camera

CHEN = Camera("vivo-y3", 4160, 3120, 3571.0, 3571.0, 2080.0, 1560.0)


def test_all_zero_euler_looks_up_with_u_along_x_and_v_along_y():
    R = euler_to_matrix(0, 0, 0)
    np.testing.assert_allclose(R, np.eye(3))
    # a point straight above projects to the principal point; +x world moves +u, +y moves +v
    pose = Pose.from_euler((0, 0, 0))
    uv, z = project_points([[0, 0, 2], [0.1, 0, 2], [0, 0.1, 2]], pose, CHEN)
    assert z[0] == pytest.approx(2.0)
    np.testing.assert_allclose(uv[0], [CHEN.cx, CHEN.cy])
    assert uv[1, 0] > CHEN.cx and uv[1, 1] == pytest.approx(CHEN.cy)
    assert uv[2, 1] > CHEN.cy and uv[2, 0] == pytest.approx(CHEN.cx)


def test_euler_order_is_z_then_y_then_x():
    y, p, r = 30.0, -20.0, 10.0
    R = euler_to_matrix(y, p, r)
    c, s = math.cos, math.sin
    Rz = np.array(
        [
            [c(math.radians(y)), -s(math.radians(y)), 0],
            [s(math.radians(y)), c(math.radians(y)), 0],
            [0, 0, 1],
        ]
    )
    Ry = np.array(
        [
            [c(math.radians(p)), 0, s(math.radians(p))],
            [0, 1, 0],
            [-s(math.radians(p)), 0, c(math.radians(p))],
        ]
    )
    Rx = np.array(
        [
            [1, 0, 0],
            [0, c(math.radians(r)), -s(math.radians(r))],
            [0, s(math.radians(r)), c(math.radians(r))],
        ]
    )
    np.testing.assert_allclose(R, Rz @ Ry @ Rx, atol=1e-15)


def test_rotation_round_trips():
    rng = np.random.default_rng(3)
    for _ in range(200):
        y, p, r = rng.uniform(-179, 179), rng.uniform(-89, 89), rng.uniform(-179, 179)
        R = euler_to_matrix(y, p, r)
        np.testing.assert_allclose(matrix_to_euler(R), (y, p, r), atol=1e-9)
        q = matrix_to_quat(R)
        assert q[0] >= 0 and np.linalg.norm(q) == pytest.approx(1.0)
        np.testing.assert_allclose(quat_to_matrix(q), R, atol=1e-12)
    pose = Pose.from_euler((1, 2, 3), 40, 10, -5)
    e = pose.euler_deg()
    assert (e["yaw"], e["pitch"], e["roll"]) == pytest.approx((40, 10, -5))


def test_projection_matches_opencv_with_distortion():
    dist = (-0.12, 0.05, 0.001, -0.0008, -0.01)
    cam = Camera("d", 4000, 3000, 3100.0, 3050.0, 1990.0, 1510.0, distortion=dist)
    pose = Pose.from_euler((0.2, -0.1, 0.3), 25, 12, -7)
    rng = np.random.default_rng(0)
    pts = np.column_stack([rng.uniform(-1, 1.5, 50), rng.uniform(-1, 1, 50), rng.uniform(2, 3, 50)])
    uv, _ = project_points(pts, pose, cam)
    rvec, _ = cv2.Rodrigues(pose.R_wc.T)
    tvec = -pose.R_wc.T @ pose.C
    ref, _ = cv2.projectPoints(
        pts,
        rvec,
        tvec,
        np.array([[cam.fx, 0, cam.cx], [0, cam.fy, cam.cy], [0, 0, 1]]),
        np.array(dist),
    )
    np.testing.assert_allclose(uv, ref.reshape(-1, 2), atol=1e-6)
    x = rng.uniform(-0.5, 0.5, 100)
    y = rng.uniform(-0.4, 0.4, 100)
    xd, yd = distort_normalized(x, y, dist)
    xu, yu = undistort_normalized(xd, yd, dist)
    np.testing.assert_allclose(np.c_[xu, yu], np.c_[x, y], atol=1e-9)


@pytest.mark.parametrize(
    ("position", "euler", "normal"),
    [
        ((0.2, 0.3, 0.0), (0, 0, 0), (0, 0, -1)),
        ((0.9, -0.4, 0.4), (35, -25, 12), (0, 0, -1)),
        ((0.1, 0.2, 0.0), (-60, 15, 30), (0.2, 0.1, -0.97)),
    ],
)
def test_disc_conic_is_exact(position, euler, normal):
    pose = Pose.from_euler(position, *euler)
    n = np.asarray(normal) / np.linalg.norm(normal)
    C = disc_conic((0.5, 0.5, 2.0), n, 0.14, pose, CHEN)
    rim = disc_boundary((0.5, 0.5, 2.0), n, 0.14, 90)
    uv, z = project_points(rim, pose, CHEN)
    assert np.all(z > 0)
    p = np.column_stack([uv, np.ones(len(uv))])
    assert np.max(np.abs(np.einsum("ij,jk,ik->i", p, C, p))) < 1e-12
    e = conic_to_ellipse(C)
    assert e.major_px >= e.minor_px > 0 and 0 <= e.angle_deg < 180
    C2 = ellipse_to_conic(e)
    np.testing.assert_allclose(C2 / np.linalg.norm(C2) * np.sign(C2[2, 2] * C[2, 2]), C, atol=1e-9)
    # the inside of the disc (its centre) is inside the conic
    c_uv, _ = project_points([[0.5, 0.5, 2.0]], pose, CHEN)
    pc = np.array([*c_uv[0], 1.0])
    assert pc @ C @ pc < 0


def test_design_example_references_reproduce():
    """The calibration example of docs/api.md#references-and-calibrations: the chen2024 lamp, level, 2 m below."""
    lamp_c, n = np.array([0.5, 0.5, 2.0]), np.array([0, 0, -1.0])
    b = beacon_center(lamp_c, n, (0.085, 0.0))
    expected = [
        ((0.2, 0.3, 0.0), 0.0, (2615.6, 1917.1), (2767.4, 1917.1)),
        ((0.8, 0.7, 0.0), 0.0, (1544.4, 1202.9), (1696.1, 1202.9)),
        ((0.8, 0.7, 0.0), 90.0, (1722.9, 2095.6), (1722.9, 1943.9)),
    ]
    for pos, yaw, c_px, b_px in expected:
        pose = Pose.from_euler(pos, yaw)
        e = image_ellipse(lamp_c, n, 0.14, pose, CHEN)
        eb = image_ellipse(b, n, 0.012, pose, CHEN)
        np.testing.assert_allclose(e.center_px, c_px, atol=0.06)
        np.testing.assert_allclose(eb.center_px, b_px, atol=0.06)


def test_visibility():
    n = (0, 0, -1)
    assert (
        disc_visibility((0.5, 0.5, 2), n, 0.14, Pose.from_euler((0.5, 0.5, 0)), CHEN, 4160, 3120)
        == "full"
    )
    # far to the side: out of view; above the lamp: sees its back
    assert (
        disc_visibility((0.5, 0.5, 2), n, 0.14, Pose.from_euler((5, 0.5, 0)), CHEN, 4160, 3120)
        == "none"
    )
    assert (
        disc_visibility((0.5, 0.5, 2), n, 0.14, Pose.from_euler((0.5, 0.5, 3)), CHEN, 4160, 3120)
        == "none"
    )
    # lamp centre at the frame's right edge: partial
    x_edge = 0.5 - 2.0 * (4160 - 1 - CHEN.cx) / CHEN.fx
    assert (
        disc_visibility((0.5, 0.5, 2), n, 0.14, Pose.from_euler((x_edge, 0.5, 0)), CHEN, 4160, 3120)
        == "partial"
    )
