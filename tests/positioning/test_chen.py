"""beacon-linear (Chen et al. 2024): calibration, paper-faithful fix, the project's options."""

import math
from dataclasses import replace

import numpy as np
import pytest
from vlp_sim import (
    CHEN_CAMERA,
    CHEN_LAMP,
    DEG,
    chen_references,
    grid,
    horizontal_error,
    ideal_observation,
    noisy_observation,
    noisy_R,
    pose,
    tilt_toward,
)

from server.positioning import (
    ChenReference,
    InputSigmas,
    Observation,
    beacon_linear,
    calibrate_chen,
    optical_center_candidates,
)

W, H = CHEN_CAMERA.width, CHEN_CAMERA.height
YAWS = (0.0, 72.0, 144.0, 216.0, 288.0)  # the paper's five azimuths per point


def true_camera(du: float = 0.0, dv: float = 0.0):
    """The phone's real intrinsics: principal point off the profile's nominal one."""
    return replace(CHEN_CAMERA, cx=CHEN_CAMERA.cx + du, cy=CHEN_CAMERA.cy + dv)


def calibrated(cam_true, lamp=CHEN_LAMP, z=0.0, **kw):
    refs = chen_references(lamp, cam_true, (0.2, 0.3), (0.8, 0.7), z=z)
    return calibrate_chen(refs, CHEN_CAMERA, lamp, **kw)


def heading_error(a: float, b: float) -> float:
    return abs(math.remainder(a - b, 2 * math.pi))


def test_design_worked_example():
    # docs/api.md#references-and-calibrations: the example lamp seen by the chen2024 camera from 2 m below, level
    cam = replace(CHEN_CAMERA, cx=2080.0, cy=1560.0)
    refs = [
        ChenReference(
            np.array([0.2, 0.3, 0.0]), np.array([2615.6, 1917.1]), np.array([2767.4, 1917.1])
        ),
        ChenReference(
            np.array([0.8, 0.7, 0.0]), np.array([1544.4, 1202.9]), np.array([1696.1, 1202.9])
        ),
        ChenReference(
            np.array([0.8, 0.7, 0.0]), np.array([1722.9, 2095.6]), np.array([1722.9, 1943.9])
        ),
    ]
    cal = calibrate_chen(refs, cam, CHEN_LAMP)
    assert cal.ok
    np.testing.assert_allclose(cal.optical_center, [2080.0, 1560.0], atol=0.2)
    np.testing.assert_allclose(cal.k, [-2.0 / 3571.0] * 2, rtol=2e-3)  # k = -H / f
    # B = L + x0 H / f per axis
    np.testing.assert_allclose(cal.b, [0.5 + 2080.0 * 2 / 3571, 0.5 + 1560.0 * 2 / 3571], rtol=2e-3)
    assert cal.vertical_distance_m == 2.0
    assert cal.focal_eff_px == pytest.approx(3571.0, rel=2e-3)
    assert abs(cal.residuals["turn_angle_error_deg"]) < 0.1
    assert cal.residuals["ref3_position_m"] < 1e-3


def test_optical_center_candidates_are_the_two_apices():
    o1, o2 = optical_center_candidates([0.0, 0.0], [10.0, 0.0])
    assert sorted([o1, o2]) == [(5.0, -5.0), (5.0, 5.0)]


@pytest.mark.parametrize(
    "offset",
    [
        (0.0, 0.0),
        (0.015 * W, 0.015 * H),
        (-0.015 * W, 0.010 * H),
        (0.007 * W, -0.015 * H),
        (-0.015 * W, -0.015 * H),
    ],
)
def test_calibration_recovers_principal_point_off_nominal(offset):
    cam_true = true_camera(*offset)
    cal = calibrated(cam_true)
    assert cal.ok, cal.reason
    err = np.hypot(*(cal.optical_center - [cam_true.cx, cam_true.cy]))
    assert err < 2.0
    np.testing.assert_allclose(cal.principal_point_offset_px, offset, atol=2.0)
    assert cal.focal_eff_px == pytest.approx(cam_true.fx, rel=1e-6)
    assert cal.residuals["rotation_sense_mismatch"] == 0.0
    assert abs(cal.residuals["k_ratio"]) < 1e-9


@pytest.mark.parametrize("height", [2.0, 1.5])
@pytest.mark.parametrize("offset", [(0.0, 0.0), (62.0, -47.0)])
def test_noise_free_level_fix_is_exact_at_the_calibrated_height(height, offset):
    cam_true = true_camera(*offset)
    z = CHEN_LAMP.position[2] - height
    cal = calibrated(cam_true, z=z)
    assert cal.vertical_distance_m == pytest.approx(height)
    for x, y in grid(7, 0.0, 1.0):
        for yaw in YAWS:
            C = np.array([x, y, z])
            obs = ideal_observation(CHEN_LAMP, cam_true, C, pose(yaw))
            est = beacon_linear(obs, CHEN_LAMP, cal)
            assert est.ok and est.mode == "paper"
            assert np.linalg.norm(est.position - C) < 1e-3
            assert heading_error(est.heading_rad, yaw * DEG) < 1e-9


@pytest.mark.parametrize("azimuth_deg", [0.0, 180.0, 90.0, 30.0])
def test_beacon_azimuth(azimuth_deg):
    """The paper's per-axis map needs the beacon along world +-x; scale_with_height rotates."""
    a = azimuth_deg * DEG
    lamp = replace(CHEN_LAMP, beacon_offset=0.085 * np.array([math.cos(a), math.sin(a)]))
    cal = calibrated(CHEN_CAMERA, lamp=lamp)
    assert cal.beacon_azimuth_rad == pytest.approx(math.remainder(a, 2 * math.pi))
    paper, best = [], []
    for x, y in grid(4, 0.0, 1.0):
        for yaw in YAWS[:3]:
            C = np.array([x, y, 0.0])
            obs = ideal_observation(lamp, CHEN_CAMERA, C, pose(yaw))
            paper.append(horizontal_error(beacon_linear(obs, lamp, cal).position, C))
            est = beacon_linear(obs, lamp, cal, scale_with_height=True)
            best.append(horizontal_error(est.position, C))
            assert heading_error(est.heading_rad, yaw * DEG) < 1e-9
    assert max(best) < 1e-3
    if azimuth_deg in (0.0, 180.0):
        assert max(paper) < 1e-3
    else:
        assert max(paper) > 0.05
        assert "beacon-not-along-x" in beacon_linear(obs, lamp, cal).quality_flags


def test_scale_with_height_serves_other_heights():
    cal = calibrated(CHEN_CAMERA, z=0.0)  # calibrated at 2.0 m
    z = 0.5  # fixes at 1.5 m
    paper, by_height, by_size = [], [], []
    for x, y in grid(5, 0.0, 1.0):
        for yaw in YAWS:
            C = np.array([x, y, z])
            obs = ideal_observation(CHEN_LAMP, CHEN_CAMERA, C, pose(yaw))
            paper.append(np.linalg.norm(beacon_linear(obs, CHEN_LAMP, cal).position - C))
            e1 = beacon_linear(obs, CHEN_LAMP, cal, scale_with_height=True, receiver_height=z)
            e2 = beacon_linear(obs, CHEN_LAMP, cal, scale_with_height=True)  # from the ellipse
            by_height.append(np.linalg.norm(e1.position - C))
            by_size.append(np.linalg.norm(e2.position - C))
            assert "diameter" in e2.inputs_used and "receiver_height" in e1.inputs_used
    assert max(by_height) < 1e-3
    assert max(by_size) < 1e-3
    assert min(paper) >= 0.5 - 1e-9  # z stays at the calibrated distance
    no_h = beacon_linear(replace(obs, ellipse=None), CHEN_LAMP, cal, scale_with_height=True)
    assert "height-from-calibration" in no_h.quality_flags


@pytest.mark.parametrize("tilt", [5.0, 15.0, 25.0])
@pytest.mark.parametrize("with_ellipse", [True, False])
def test_imu_derotation_makes_tilted_phones_exact(tilt, with_ellipse):
    cam_true = true_camera(40.0, -30.0)
    cal = calibrated(cam_true)
    rng = np.random.default_rng(int(tilt))
    derot, paper = [], []
    for x, y in grid(4, 0.0, 1.0):
        C = np.array([x, y, 0.0])
        R = tilt_toward(C, CHEN_LAMP.position, tilt, rng.uniform(-180, 180))
        obs = ideal_observation(CHEN_LAMP, cam_true, C, R)
        if not with_ellipse:
            obs = replace(obs, ellipse=None)
        est = beacon_linear(
            obs, CHEN_LAMP, cal, R_wc=R, imu_derotation=True, scale_with_height=with_ellipse
        )
        assert est.ok, est.reason
        derot.append(np.linalg.norm(est.position - C))
        from server.positioning import heading_from_R

        assert heading_error(est.heading_rad, heading_from_R(R)) < 1e-9
        paper.append(horizontal_error(beacon_linear(obs, CHEN_LAMP, cal).position, C))
    assert max(derot) < 1e-3
    assert np.mean(paper) > 0.5 * 2.0 * math.tan(tilt * DEG)  # the level assumption fails


def _chen_errors(height, rng, offset=(0.0, 0.0), nominal_center=False):
    """The paper's protocol: 7x7 points over 1 m x 1 m, 5 azimuths, noisy references."""
    cam_true = true_camera(*offset)
    z = CHEN_LAMP.position[2] - height
    s = InputSigmas(pixel_px=0.5, tilt_rad=0.2 * DEG, yaw_rad=0.0)
    refs = chen_references(CHEN_LAMP, cam_true, (0.2, 0.3), (0.8, 0.7), z=z)
    refs = [
        replace(
            r,
            center_px=r.center_px + rng.normal(0, 0.5, 2),
            beacon_px=r.beacon_px + rng.normal(0, 0.5, 2),
        )
        for r in refs
    ]
    center = (CHEN_CAMERA.cx, CHEN_CAMERA.cy) if nominal_center else None
    cal = calibrate_chen(refs, CHEN_CAMERA, CHEN_LAMP, optical_center=center)
    errs = []
    for x, y in grid(7, 0.0, 1.0):
        for yaw in rng.uniform(-180, 180, 5):
            C = np.array([x, y, z])
            R = noisy_R(pose(yaw), rng, s)  # holder levelness sigma 0.2 deg
            obs = noisy_observation(ideal_observation(CHEN_LAMP, cam_true, C, R), rng, s)
            errs.append(horizontal_error(beacon_linear(obs, CHEN_LAMP, cal).position, C))
    return np.array(errs)


def test_error_shrinks_with_vertical_distance():
    rng = np.random.default_rng(2024)
    e2 = _chen_errors(2.0, rng)
    e15 = _chen_errors(1.5, rng)
    # paper: 1.17 cm at 2 m, 1.00 cm at 1.5 m (mean); ours is noise-limited the same way
    assert 0.004 < e2.mean() < 0.02
    assert e15.mean() < 0.85 * e2.mean()
    assert np.percentile(e15, 90) < np.percentile(e2, 90)


@pytest.mark.parametrize("height", [2.0, 1.5])
def test_calibration_fixes_a_principal_point_offset(height):
    """Fig. 5-6: errors before optical-centre calibration exceed those after."""
    rng = np.random.default_rng(56)
    offset = (0.015 * W, -0.015 * H)
    before = _chen_errors(height, rng, offset, nominal_center=True)
    after = _chen_errors(height, rng, offset)
    assert after.mean() < 0.015
    assert before.mean() > 3.0 * after.mean()


def test_beacon_sense_rule_when_nearest_centre_picks_the_wrong_apex():
    cam_true = true_camera(62.0, 47.0)
    # reference 2 just beside the lamp: both apices are near the image centre
    refs = chen_references(CHEN_LAMP, cam_true, (0.2, 0.2), (0.5, 0.53))
    paper = calibrate_chen(refs, CHEN_CAMERA, CHEN_LAMP)
    sense = calibrate_chen(refs, CHEN_CAMERA, CHEN_LAMP, candidate_rule="beacon-sense")
    true_pp = np.array([cam_true.cx, cam_true.cy])
    assert np.hypot(*(paper.optical_center - true_pp)) > 20.0
    assert paper.residuals["rotation_sense_mismatch"] == 1.0
    assert np.hypot(*(sense.optical_center - true_pp)) < 1e-6
    assert sense.residuals["rotation_sense_mismatch"] == 0.0


def _refs():
    return chen_references(CHEN_LAMP, CHEN_CAMERA, (0.2, 0.3), (0.8, 0.7))


@pytest.mark.parametrize(
    ("mutate", "reason"),
    [
        (lambda r: [r[0], r[1], replace(r[2], center_px=r[1].center_px)], "coincide"),
        (lambda r: [replace(r[0], beacon_px=r[0].center_px), r[1], r[2]], "beacon coincides"),
        (lambda r: r[:2], "exactly 3"),
        (lambda r: [replace(r[0], center_px=np.array([np.nan, 1.0])), r[1], r[2]], "finite"),
        (
            lambda r: [replace(r[0], receiver_position=np.array([0.8, 0.3, 0.0])), r[1], r[2]],
            "corrected pixel x",
        ),
        (
            lambda r: [replace(r[0], receiver_position=np.array([0.2, 0.7, 0.0])), r[1], r[2]],
            "corrected pixel y",
        ),
    ],
)
def test_degenerate_references_fail_cleanly(mutate, reason):
    refs = _refs()
    if "pixel x" in reason or "pixel y" in reason:
        # the images must match the moved receiver for the pixel distance to vanish
        moved = mutate(refs)[0]
        obs = ideal_observation(CHEN_LAMP, CHEN_CAMERA, moved.receiver_position, pose(0))
        refs = [replace(moved, center_px=obs.center_px, beacon_px=obs.beacon_px), *refs[1:]]
    else:
        refs = mutate(refs)
    cal = calibrate_chen(refs, CHEN_CAMERA, CHEN_LAMP)
    assert not cal.ok
    assert reason in cal.reason
    est = beacon_linear(
        Observation(np.array([1.0, 2.0]), beacon_px=np.array([3.0, 2.0])), CHEN_LAMP, cal
    )
    assert not est.ok and "calibration" in est.reason


def test_fix_failures_are_reported_not_raised():
    cal = calibrated(CHEN_CAMERA)
    obs = ideal_observation(CHEN_LAMP, CHEN_CAMERA, np.array([0.3, 0.3, 0.0]), pose(10))
    no_beacon = beacon_linear(replace(obs, beacon_px=None), CHEN_LAMP, cal)
    assert not no_beacon.ok and "beacon_px" in no_beacon.reason
    same = beacon_linear(replace(obs, beacon_px=obs.center_px), CHEN_LAMP, cal)
    assert not same.ok and "coincides" in same.reason
    wall = beacon_linear(obs, replace(CHEN_LAMP, normal=np.array([0.0, 1.0, 0.0])), cal)
    assert not wall.ok and "ceiling" in wall.reason
    no_imu = beacon_linear(obs, CHEN_LAMP, cal, imu_derotation=True)
    assert not no_imu.ok and "orientation" in no_imu.reason
    nan = beacon_linear(replace(obs, center_px=np.array([np.inf, 0.0])), CHEN_LAMP, cal)
    assert not nan.ok and "finite" in nan.reason


def test_covariance_is_filled_when_sigmas_are_given():
    cal = calibrated(CHEN_CAMERA)
    obs = ideal_observation(CHEN_LAMP, CHEN_CAMERA, np.array([0.3, 0.3, 0.0]), pose(10))
    est = beacon_linear(obs, CHEN_LAMP, cal, sigmas=InputSigmas(tilt_rad=0.2 * DEG))
    cov = est.covariance
    assert cov.shape == (3, 3)
    np.testing.assert_allclose(cov, cov.T)
    assert np.all(np.linalg.eigvalsh(cov) >= -1e-15)
    # the level assumption dominates: 0.2 deg at 2 m ~ 7 mm per axis
    assert math.sqrt(cov[0, 0]) == pytest.approx(2.0 * 0.2 * DEG, rel=0.15)
    assert beacon_linear(obs, CHEN_LAMP, cal).covariance is None
