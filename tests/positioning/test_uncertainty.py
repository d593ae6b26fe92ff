"""Covariance propagation and the 95 % horizontal radius; Monte-Carlo honesty per method."""

import math
import zlib
from dataclasses import replace

import numpy as np
import pytest
from vlp_sim import (
    CHEN_CAMERA,
    CHEN_LAMP,
    CHENG_CAMERA,
    CHENG_LAMP,
    DEG,
    HOU_CAMERA,
    HOU_CAMERA_PD,
    HOU_LAMP,
    chen_references,
    horizontal_error,
    ideal_observation,
    noisy_lamp,
    noisy_observation,
    noisy_R,
    pose,
    tilt_toward,
)

from server.positioning import (
    InputSigmas,
    beacon_linear,
    calibrate_chen,
    conic_pose,
    ellipse_pinhole,
    horizontal_radius,
    numerical_jacobian,
    propagate,
    rss_aoa,
)
from server.positioning._util import SolveError


def test_radius_of_a_circular_gaussian_is_the_rayleigh_quantile():
    s = 0.02
    assert horizontal_radius(np.diag([s * s, s * s, 1.0])) == pytest.approx(
        s * math.sqrt(-2 * math.log(0.05)), rel=1e-12
    )
    assert horizontal_radius(np.diag([s * s] * 2), 0.5) == pytest.approx(
        s * math.sqrt(2 * math.log(2)), rel=1e-12
    )


def test_radius_of_a_degenerate_gaussian_is_the_1d_quantile():
    assert horizontal_radius(np.diag([4.0, 0.0])) == pytest.approx(2.0 * 1.959963984540054)
    assert horizontal_radius(np.zeros((3, 3))) == 0.0


@pytest.mark.parametrize("ratio", [1.0, 0.5, 0.1, 0.02, 1e-4])
@pytest.mark.parametrize("confidence", [0.5, 0.95, 0.99])
def test_radius_matches_monte_carlo_for_elongated_errors(ratio, confidence):
    rng = np.random.default_rng(int(ratio * 1000) + int(confidence * 100))
    th = rng.uniform(0, math.pi)
    Rm = np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]])
    cov = Rm @ np.diag([1e-4, 1e-4 * ratio]) @ Rm.T
    r = horizontal_radius(cov, confidence)
    x = rng.multivariate_normal([0, 0], cov, 200_000)
    assert np.mean(np.hypot(*x.T) <= r) == pytest.approx(confidence, abs=0.004)


@pytest.mark.parametrize("confidence", [0.5, 0.95, 0.99])
def test_radius_is_continuous_where_its_two_quadratures_meet(confidence):
    # Above l2/l1 = 0.09 Newton on the polar form, below it Brent on the conditional form:
    # two independent computations that must agree across the switch.
    below = horizontal_radius(np.diag([1.0, 0.09 * (1 - 1e-12)]), confidence)
    above = horizontal_radius(np.diag([1.0, 0.09]), confidence)
    assert above == pytest.approx(below, rel=1e-9)


def test_radius_rejects_bad_input():
    with pytest.raises(ValueError):
        horizontal_radius(np.eye(2), 1.0)
    with pytest.raises(ValueError):
        horizontal_radius(np.full((2, 2), np.nan))


def test_jacobian_and_propagation_of_a_linear_map_are_exact():
    A = np.array([[1.0, 2.0, 0.0], [0.0, -1.0, 3.0]])
    J = numerical_jacobian(lambda x: A @ x, np.array([0.3, -0.2, 5.0]), [0.1, 0.0, 2.0])
    np.testing.assert_allclose(J, A * [1, 0, 1], atol=1e-12)  # zero step skips an input
    cov = propagate(lambda x: A @ x, np.zeros(3), [0.1, 0.2, 0.3])
    np.testing.assert_allclose(cov, A @ np.diag([0.01, 0.04, 0.09]) @ A.T, atol=1e-15)


def test_jacobian_shrinks_the_step_near_a_failure():
    def f(x):
        if abs(x[0]) > 0.5:
            raise SolveError("outside")
        return np.array([x[0] ** 2 + x[0]])

    J = numerical_jacobian(f, np.array([0.0]), [1.0])
    assert J[0, 0] == pytest.approx(1.0)


# ---------------------------------------------------------------- Monte-Carlo honesty


def _chen_cal():
    refs = chen_references(CHEN_LAMP, CHEN_CAMERA, (0.2, 0.3), (0.8, 0.7))
    return calibrate_chen(refs, CHEN_CAMERA, CHEN_LAMP)


def _setups():
    s = InputSigmas()
    cal = _chen_cal()
    c_chen = np.array([0.3, 0.7, 0.0])
    c_cheng = np.array([0.3, -0.2, 0.4])
    c_hou = np.array([0.6, 0.4, 1.0])
    r_tilt_chen = tilt_toward(c_chen, CHEN_LAMP.position, 20.0, 37.0)
    r_tilt_cheng = tilt_toward(c_cheng, CHENG_LAMP.position, 30.0, 30.0)
    level = replace(s, tilt_rad=0.2 * DEG, yaw_rad=0.0)  # Chen's holder: level within 0.2 deg
    return {
        # paper mode assumes a level camera: the truth is tilted by the holder's sigma
        "beacon-linear/paper": dict(
            lamp=CHEN_LAMP,
            cam=CHEN_CAMERA,
            C=c_chen,
            R=pose(37.0),
            s=level,
            tilt_truth=True,
            solve=lambda o, lp, R: beacon_linear(o, lp, cal, sigmas=level),
        ),
        "beacon-linear/best": dict(
            lamp=CHEN_LAMP,
            cam=CHEN_CAMERA,
            C=c_chen,
            R=r_tilt_chen,
            s=s,
            solve=lambda o, lp, R: beacon_linear(
                o, lp, cal, R_wc=R, imu_derotation=True, scale_with_height=True, sigmas=s
            ),
        ),
        "ellipse-pinhole/level": dict(
            lamp=CHENG_LAMP,
            cam=CHENG_CAMERA,
            C=c_cheng,
            R=pose(30.0),
            s=s,
            solve=lambda o, lp, R: ellipse_pinhole(o, lp, CHENG_CAMERA, R, sigmas=s),
        ),
        "ellipse-pinhole/tilt30": dict(
            lamp=CHENG_LAMP,
            cam=CHENG_CAMERA,
            C=c_cheng,
            R=r_tilt_cheng,
            s=s,
            solve=lambda o, lp, R: ellipse_pinhole(o, lp, CHENG_CAMERA, R, sigmas=s),
        ),
        "conic-pose/beacon": dict(
            lamp=CHENG_LAMP,
            cam=CHENG_CAMERA,
            C=c_cheng,
            R=r_tilt_cheng,
            s=s,
            solve=lambda o, lp, R: conic_pose(o, lp, CHENG_CAMERA, R, sigmas=s),
        ),
        "conic-pose/imu-yaw": dict(
            lamp=CHENG_LAMP,
            cam=CHENG_CAMERA,
            C=c_cheng,
            R=r_tilt_cheng,
            s=s,
            solve=lambda o, lp, R: conic_pose(
                replace(o, beacon_px=None), lp, CHENG_CAMERA, R, sigmas=s
            ),
        ),
        "rss-aoa/best": dict(
            lamp=HOU_LAMP,
            cam=HOU_CAMERA_PD,
            C=c_hou,
            R=pose(-91.0),
            s=s,
            rss=True,
            solve=lambda o, lp, R: rss_aoa(o, lp, HOU_CAMERA_PD, R, mode="best", sigmas=s),
        ),
        "rss-aoa/paper": dict(
            lamp=HOU_LAMP,
            cam=HOU_CAMERA,
            C=c_hou,
            R=pose(-91.0),
            s=s,
            rss=True,
            solve=lambda o, lp, R: rss_aoa(o, lp, HOU_CAMERA, R, sigmas=s),
        ),
    }


SETUPS = _setups()


@pytest.mark.parametrize("name", sorted(SETUPS))
def test_stated_95_percent_radius_covers_95_percent(name):
    """Gaussian input noise exactly as InputSigmas describes it; the radius is computed from each
    noisy fix's own covariance, as a client would."""
    cfg = SETUPS[name]
    rng = np.random.default_rng(zlib.crc32(name.encode()))
    s, C, R0, lamp, cam = cfg["s"], cfg["C"], cfg["R"], cfg["lamp"], cfg["cam"]
    ideal = ideal_observation(lamp, cam, C, R0, rss=cfg.get("rss", False))
    n, inside = 400, 0
    for _ in range(n):
        if cfg.get("tilt_truth"):
            obs = ideal_observation(lamp, cam, C, noisy_R(R0, rng, s), rss=cfg.get("rss", False))
            R_meas = None
        else:
            obs, R_meas = ideal, noisy_R(R0, rng, s)
        obs = noisy_observation(obs, rng, s)
        est = cfg["solve"](obs, noisy_lamp(lamp, rng, s.lamp_position_m), R_meas)
        assert est.ok and est.covariance is not None, est.reason
        inside += horizontal_error(est.position, C) <= horizontal_radius(est.covariance, 0.95)
    assert 0.90 <= inside / n <= 0.99
