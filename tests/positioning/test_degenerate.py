"""Degenerate geometry the schema lets through gives a failed estimate, never an exception
(issue 13, defect 5: ZeroDivisionError in conic.py, LinAlgError and ValueError in
projection.py, NaN reaching the covariance's root find)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from server.positioning import registry
from server.positioning.projection import UndistortionError, undistort_observation
from server.positioning.rotations import R_from_euler_deg
from server.positioning.types import CameraIntrinsics, Ellipse, InputSigmas, Lamp, Observation
from server.positioning.uncertainty import horizontal_radius

CAM = CameraIntrinsics(width=4160, height=3120, fx=3571.0, fy=3571.0, cx=2079.5, cy=1559.5)
LAMP = Lamp(
    position=np.array([0.5, 0.5, 2.0]),
    diameter_m=0.14,
    beacon_offset=np.array([0.085, 0.0]),
)


def _obs(major: float, minor: float, centre=(2079.5, 1559.5), angle: float = 0.0) -> Observation:
    c = np.asarray(centre, dtype=float)
    return Observation(
        center_px=c, ellipse=Ellipse(c, major, minor, angle), beacon_px=c + np.array([150.0, 0.0])
    )


@pytest.mark.parametrize(
    ("major", "minor", "euler"),
    [
        (1e-100, 1e-100, (0.0, 0.0, 0.0)),  # ZeroDivisionError in conic._cone
        (200.0, 1e-300, (0.0, 0.0, 0.0)),  # very thin ellipse
        (1e5, 0.5, (0.0, 90.0, 0.0)),  # pitch 90 degrees with a thin ellipse
        (300.0, 300.0, (0.0, 90.0, 0.0)),
    ],
)
@pytest.mark.parametrize("name", sorted(registry.SINGLE_LAMP_ALGORITHMS - {"beacon-linear"}))
def test_degenerate_outlines_give_a_failed_estimate(name, major, minor, euler) -> None:
    obs = _obs(major, minor)
    est = registry.solve(
        name, obs, LAMP, CAM, R_wc=R_from_euler_deg(*euler), sigmas=InputSigmas(), mode="best"
    )
    if est.ok:
        assert est.position is not None
    else:
        assert est.reason


def test_a_solver_exception_becomes_a_degenerate_geometry_failure(monkeypatch) -> None:
    # Whatever arithmetic a solver trips on at a degenerate geometry, the registry answers a
    # failed estimate naming it (the service then reports it under "failed").
    def boom(*_a, **_k):
        return 1.0 / 0.0

    monkeypatch.setattr(registry, "conic_pose", boom)
    est = registry.solve("conic-pose", _obs(300.0, 200.0), LAMP, CAM, R_wc=np.eye(3), mode="best")
    assert not est.ok and est.reason.startswith("degenerate geometry (ZeroDivisionError")
    monkeypatch.setattr(registry, "multi_lamp", boom)
    est = registry.solve_multi(
        [(_obs(300.0, 200.0), LAMP), (_obs(300.0, 200.0, (100, 100)), LAMP)], CAM, R_wc=np.eye(3)
    )
    assert not est.ok and est.reason.startswith("degenerate geometry")


@pytest.mark.parametrize("scale", [1e-200, 1e-30, 1.0, 1e30, 1e150])
@pytest.mark.parametrize("ratio", [1.0, 0.5, 0.05, 1e-6, 1e-200])
def test_horizontal_radius_scales_without_overflow(scale, ratio) -> None:
    # Variances of 1e212 m^2 made the quadrature's squares overflow and Brent meet NaN.
    unit = horizontal_radius(np.diag([1.0, ratio, 1.0]))
    r = horizontal_radius(np.diag([scale, scale * ratio, 1.0]))
    assert math.isfinite(r) and r == pytest.approx(math.sqrt(scale) * unit, rel=1e-9)


def test_horizontal_radius_refuses_an_infinite_spread() -> None:
    with pytest.raises(ValueError):
        horizontal_radius(np.diag([1e308, 1e308, 1.0]) * 10)


@pytest.mark.parametrize("k", [1000.0, -1000.0])
def test_distortion_that_does_not_invert_is_an_undistortion_error(k) -> None:
    # +-1000 (inside the schema's range): the fixed-point iteration diverged and the refit of
    # the outline raised LinAlgError or ValueError.
    cam = CameraIntrinsics(**{**CAM.__dict__, "distortion": (k, k, 0.0, 0.0, k)})
    with pytest.raises(UndistortionError):
        undistort_observation(_obs(300.0, 200.0, (100.0, 3000.0)), cam)


def test_moderate_distortion_still_undistorts_at_the_corners() -> None:
    cam = CameraIntrinsics(**{**CAM.__dict__, "distortion": (-0.3, 0.1, 0.001, -0.001, 0.0)})
    for corner in [(0.0, 0.0), (4159.0, 3119.0), (0.0, 3119.0)]:
        out = undistort_observation(_obs(40.0, 30.0, corner), cam)
        assert np.isfinite(out.center_px).all() and out.ellipse is not None
