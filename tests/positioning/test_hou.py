"""rss-aoa (Hou et al. 2016): RSS models, photodiode offset, misprints, degradation."""

import math
from dataclasses import replace
from itertools import pairwise

import numpy as np
import pytest
from vlp_sim import (
    DEG,
    HOU_CAMERA,
    HOU_CAMERA_PD,
    HOU_LAMP,
    HOU_M,
    HOU_MODEL,
    grid,
    ideal_observation,
    noisy_observation,
    noisy_R,
    pose,
    tilt_toward,
)

from server.positioning import (
    InputSigmas,
    RssModel,
    distance_from_rss,
    heading_from_R,
    hou_device_offset,
    hou_polar_angle,
    lambertian_order_from_half_angle,
    pd_offset_from_hou,
    rss_aoa,
    rss_electrical,
    rss_optical,
)
from server.positioning.hou import hou_eq15_printed

L = HOU_LAMP.position
HOU_YAW = -91.0  # section 3: pitch 0, roll 0, yaw -91 deg
POINTS = grid(5, 0.0, 0.8)  # 5 x 5 points 0-0.8 m, 2 m below the LED


def test_lambertian_order_from_half_power_angle():
    assert lambertian_order_from_half_angle(62.5 * DEG) == pytest.approx(0.897, abs=5e-4)
    assert lambertian_order_from_half_angle(60.0 * DEG) == pytest.approx(1.0)
    with pytest.raises(ValueError):
        lambertian_order_from_half_angle(math.pi / 2)


def test_forward_models_and_their_inverse():
    pd, up = np.array([0.5, 0.3, 1.0]), np.array([0.0, 0.0, 1.0])
    d = np.linalg.norm(L - pd)
    cphi = (L[2] - pd[2]) / d
    p = rss_electrical(L, [0, 0, -1], pd, up, 0.76e-4, HOU_M)
    assert p == pytest.approx(0.76e-4 * cphi ** (2 * HOU_M + 2) / d**4)  # Hou's fit c cos^{2(m+1)}
    assert distance_from_rss(HOU_MODEL, p, cphi, cphi) == pytest.approx(d)
    opt = RssModel(form="optical", lambertian_order=1.2, a=3e-3, receiver_exponent=1.5)
    q = rss_optical(L, [0, 0, -1], pd, up, 3e-3, 1.2, 1.5)
    assert q == pytest.approx(3e-3 * 2.2 * cphi**1.2 * cphi**1.5 / d**2)
    assert distance_from_rss(opt, q, cphi, cphi) == pytest.approx(d)
    # outside the half-spaces nothing is received
    assert rss_electrical(L, [0, 0, -1], L + np.array([0, 0, 1.0]), up, 1.0, 1.0) == 0.0
    assert rss_electrical(L, [0, 0, -1], pd, -up, 1.0, 1.0) == 0.0


@pytest.mark.parametrize("form", ["electrical", "optical"])
@pytest.mark.parametrize("mode", ["paper", "best"])
def test_noise_free_without_offset_is_exact(form, mode):
    model = HOU_MODEL if form == "electrical" else RssModel("optical", HOU_M, a=2e-3)
    lamp = replace(HOU_LAMP, rss_model=model)
    for x, y in POINTS:
        for tilt in (0.0, 10.0, 25.0):
            C = np.array([x, y, 1.0])
            R = tilt_toward(C, L, tilt, HOU_YAW)
            obs = ideal_observation(lamp, HOU_CAMERA, C, R, rss=True)
            est = rss_aoa(obs, lamp, HOU_CAMERA, R, mode=mode)
            assert est.ok, est.reason
            assert np.linalg.norm(est.position - C) < 1e-3
            assert est.heading_rad == pytest.approx(heading_from_R(R))
            assert "imu_yaw_as_heading" in est.inputs_used


def test_photodiode_offset_exact_in_improved_mode_biased_in_paper_mode():
    paper, best = [], []
    for x, y in POINTS:
        for tilt in (0.0, 15.0):
            C = np.array([x, y, 1.0])
            R = tilt_toward(C, L, tilt, HOU_YAW)
            obs = ideal_observation(HOU_LAMP, HOU_CAMERA_PD, C, R, rss=True)
            best.append(
                np.linalg.norm(rss_aoa(obs, HOU_LAMP, HOU_CAMERA_PD, R, mode="best").position - C)
            )
            paper.append(np.linalg.norm(rss_aoa(obs, HOU_LAMP, HOU_CAMERA_PD, R).position - C))
    assert max(best) < 1e-3
    # the paper's single-bearing angles misplace the camera by up to about the 10 cm offset
    assert 0.005 < np.mean(paper) < 0.10
    assert max(paper) < 0.12


def test_printed_squared_denominator_of_eq14_17_would_be_wrong():
    C = np.array([0.6, 0.8, 1.0])
    dz, rho = L[2] - C[2], math.hypot(*(L - C)[:2])
    true_polar = math.acos((L[2] - C[2]) / np.linalg.norm(L - C))
    assert hou_polar_angle(rho, dz) == pytest.approx(true_polar)
    printed = hou_polar_angle(rho, dz, printed=True)
    assert abs(math.degrees(printed - true_polar)) > 10.0  # 2 m below: atan(1/4) vs atan(1/2)
    # placing the camera with the printed angle and the true RSS distance misses by decimetres
    d = np.linalg.norm(L - C)
    az = math.atan2(C[1] - L[1], C[0] - L[0])
    guess = L + d * np.array(
        [math.sin(printed) * math.cos(az), math.sin(printed) * math.sin(az), -math.cos(printed)]
    )
    assert np.linalg.norm(guess - C) > 0.3
    # the two agree only at exactly 1 m vertical distance
    assert hou_polar_angle(0.4, 1.0, printed=True) == pytest.approx(hou_polar_angle(0.4, 1.0))


def test_eq15_printed_puts_offsets_along_the_normal_for_a_level_phone():
    printed = hou_eq15_printed(0.05, 0.0, alpha_r=0.3, theta_r=0.0)
    np.testing.assert_allclose(printed, [0.0, 0.0, 0.05])  # vertical: cannot be meant
    meant = hou_device_offset(0.05, math.pi, pose(HOU_YAW))
    assert meant[2] == pytest.approx(0.0) and np.linalg.norm(meant) == pytest.approx(0.05)
    # Hou's experiment: camera w1 = 0, PD w2 = 180 deg, 5 cm each -> PD 10 cm along -x_c
    np.testing.assert_allclose(
        pd_offset_from_hou(0.05, 0.0, 0.05, math.pi), [-0.1, 0.0, 0.0], atol=1e-15
    )


def _errors(rng, rss_rel, points=POINTS, reps=5, cam=HOU_CAMERA_PD):
    s = InputSigmas(rss_rel=rss_rel)
    out = []
    for x, y in points:
        C = np.array([x, y, 1.0])
        R = pose(HOU_YAW)
        obs = ideal_observation(HOU_LAMP, cam, C, R, rss=True)
        for _ in range(reps):
            o, Rn = noisy_observation(obs, rng, s), noisy_R(R, rng, s)
            est = rss_aoa(o, HOU_LAMP, cam, Rn, mode="best")
            out.append(np.linalg.norm(est.position - C))
    return np.array(out)


def test_error_grows_with_rss_error():
    rng = np.random.default_rng(16)
    means = [_errors(rng, r).mean() for r in (0.0, 0.05, 0.10, 0.20)]
    assert all(a < b for a, b in pairwise(means))
    assert means[3] > 2.0 * means[0]


def test_error_grows_away_from_the_lamp():
    rng = np.random.default_rng(17)
    near = _errors(rng, 0.05, points=[(0.0, 0.0), (0.1, 0.0), (0.0, 0.1)], reps=60)
    far = _errors(rng, 0.05, points=[(0.8, 0.8), (0.8, 0.6), (0.6, 0.8)], reps=60)
    assert far.mean() > 1.2 * near.mean()


def _wall_patches(xlim, ylim, zlim, step=0.1):
    """Centres and inward normals of square patches tiling the four walls of a room."""
    cs, ns = [], []
    ax = [np.arange(lo + step / 2, hi, step) for lo, hi in (xlim, ylim, zlim)]
    for i, (lim, other) in enumerate(((xlim, 1), (ylim, 0))):
        for wall, sgn in ((lim[0], 1.0), (lim[1], -1.0)):
            a, z = np.meshgrid(ax[other], ax[2])
            p = np.zeros((a.size, 3))
            p[:, i], p[:, other], p[:, 2] = wall, a.ravel(), z.ravel()
            n = np.zeros(3)
            n[i] = sgn
            cs.append(p)
            ns.append(np.tile(n, (a.size, 1)))
    return np.concatenate(cs), np.concatenate(ns), step * step


def _rss_with_walls(pd, n_pd, walls, rho=0.8):
    """Electrical RSS with first-order diffuse wall reflections (Komine and Nakagawa 2004):
    P = c (h_los + h_nlos)^2, h = cos^m(phi) cos(psi) / d^2 for the line of sight and
    rho dA cos^m(phi) cos(a) cos(b) cos(psi) / (pi d1^2 d2^2) per wall patch."""
    P, N, dA = walls
    v1 = P - L
    d1 = np.linalg.norm(v1, axis=1)
    cphi, ca = -v1[:, 2] / d1, -np.sum(v1 * N, axis=1) / d1
    v2 = pd - P
    d2 = np.linalg.norm(v2, axis=1)
    cb, cpsi = np.sum(v2 * N, axis=1) / d2, -(v2 @ n_pd) / d2
    ok = (cphi > 0) & (ca > 0) & (cb > 0) & (cpsi > 0)
    h_n = np.sum(
        np.where(
            ok, rho * dA * np.abs(cphi) ** HOU_M * ca * cb * cpsi / (math.pi * d1**2 * d2**2), 0.0
        )
    )
    d = np.linalg.norm(L - pd)
    c0 = (L[2] - pd[2]) / d
    h_l = c0**HOU_M * c0 / d**2
    return HOU_MODEL.c * (h_l + h_n) ** 2


def test_reflections_make_the_ceiling_edge_worse_than_the_centre():
    """Hou Fig. 5-6: 4 x 6 x 3 m room, LED at the ceiling centre vs 1 m from a wall."""
    rng = np.random.default_rng(2016)
    res = {}
    for name, xlim in (("centre", (-2.0, 2.0)), ("edge", (-3.0, 1.0))):
        walls = _wall_patches(xlim, (-3.0, 3.0), (0.0, 3.0))
        errs = []
        for x, y in POINTS:
            C, R = np.array([x, y, 1.0]), pose(HOU_YAW)
            pd = C + R @ np.array(HOU_CAMERA_PD.pd_offset_c)
            obs = ideal_observation(HOU_LAMP, HOU_CAMERA_PD, C, R)
            obs = replace(
                noisy_observation(obs, rng, InputSigmas()), rss=_rss_with_walls(pd, R[:, 2], walls)
            )
            est = rss_aoa(obs, HOU_LAMP, HOU_CAMERA_PD, noisy_R(R, rng, InputSigmas()), mode="best")
            errs.append(np.linalg.norm(est.position - C))
        res[name] = np.mean(errs)
    # paper: 7.3 cm (centre) and 19.1 cm (edge) mean
    assert 0.03 < res["centre"] < 0.12
    assert 0.10 < res["edge"] < 0.30
    assert res["edge"] > 1.8 * res["centre"]


def test_failures():
    C, R = np.array([0.3, 0.3, 1.0]), pose(HOU_YAW)
    obs = ideal_observation(HOU_LAMP, HOU_CAMERA, C, R, rss=True)
    cases = [
        (rss_aoa(replace(obs, rss=None), HOU_LAMP, HOU_CAMERA, R), "rss"),
        (rss_aoa(replace(obs, rss=-1.0), HOU_LAMP, HOU_CAMERA, R), "rss"),
        (rss_aoa(obs, replace(HOU_LAMP, rss_model=None), HOU_CAMERA, R), "rss_model"),
        (rss_aoa(obs, HOU_LAMP, HOU_CAMERA, None), "orientation"),
        (
            rss_aoa(obs, replace(HOU_LAMP, normal=np.array([0.0, 0.0, 1.0])), HOU_CAMERA, R),
            "half-space",
        ),
        (rss_aoa(obs, HOU_LAMP, replace(HOU_CAMERA, pd_normal_c=(0.0, 0.0, -1.0)), R), "faces"),
        (rss_aoa(obs, HOU_LAMP, HOU_CAMERA, R, mode="fancy"), "mode"),
        (
            rss_aoa(obs, replace(HOU_LAMP, rss_model=RssModel("electrical", 1.0)), HOU_CAMERA, R),
            "positive c",
        ),
    ]
    for est, word in cases:
        assert not est.ok
        assert word in est.reason


def test_covariance_and_out_of_image_flag():
    C, R = np.array([0.3, 0.3, 1.0]), pose(HOU_YAW)
    obs = ideal_observation(HOU_LAMP, HOU_CAMERA, C, R, rss=True)
    est = rss_aoa(obs, HOU_LAMP, HOU_CAMERA, R, sigmas=InputSigmas())
    assert est.covariance.shape == (3, 3) and np.all(np.linalg.eigvalsh(est.covariance) > 0)
    far = rss_aoa(replace(obs, center_px=np.array([-50.0, 10.0])), HOU_LAMP, HOU_CAMERA, R)
    assert "center-outside-image" in far.quality_flags
