"""fused-range: the size-based (conic) and RSS-based (Hou) ranges of one lamp, fused."""

import math
from dataclasses import replace

import numpy as np
import pytest
from vlp_sim import (
    CHENG_CAMERA,
    CHENG_LAMP,
    DEG,
    auto_choice,
    grid,
    horizontal_error,
    ideal_observation,
    in_image,
    noisy_lamp,
    noisy_observation,
    noisy_R,
    tilt_toward,
)

from server.positioning import (
    InputSigmas,
    RssModel,
    available_inputs,
    conic_pose,
    fused_range,
    heading_from_R,
    horizontal_radius,
    rss_aoa,
    solve,
)

# cheng2024's lamp and camera (docs/simulator.md#cheng2024) with a photodiode 10 cm beside the lens and an
# electrical RSS model of Hou's form (the example lamp of docs/api.md#data-model: c = 7.6e-5, m = 1).
CAM = replace(CHENG_CAMERA, pd_offset_c=(-0.10, 0.0, 0.0))
LAMP = replace(CHENG_LAMP, rss_model=RssModel("electrical", 1.0, c=7.6e-5), lambertian_order=1.0)
SIG = InputSigmas()


def frame(C, tilt, yaw, lamp=LAMP):
    R = tilt_toward(C, lamp.position, tilt, yaw)
    return R, ideal_observation(lamp, CAM, C, R, rss=True)


@pytest.mark.parametrize("tilt", [0.0, 15.0, 30.0, 45.0])
@pytest.mark.parametrize("beacon", [True, False])
def test_noise_free_fusion_is_exact(tilt, beacon):
    n = 0
    for h in (0.8, 1.4, 1.8):
        for x, y in grid(3, -0.4, 0.4):
            C = np.array([x, y, LAMP.position[2] - h])
            R, obs = frame(C, tilt, 30.0 + 40.0 * x)
            if not in_image(obs.center_px, CAM, 60):
                continue
            n += 1
            if not beacon:
                obs = replace(obs, beacon_px=None)
            est = fused_range(obs, LAMP, CAM, R, sigmas=replace(SIG, rss_rel=0.01))
            assert est.ok, est.reason
            assert est.algorithm == "fused-range" and est.mode == "best"
            assert np.linalg.norm(est.position - C) < 1e-3
            d = est.diagnostics
            assert d["range_size_m"] == pytest.approx(d["range_rss_m"], abs=1e-6)
            assert d["range_m"] == pytest.approx(np.linalg.norm(LAMP.position - C), abs=1e-6)
            # BLUE weight, clipped to [0, 1] (strongly correlated ranges would extrapolate)
            assert 0.0 < d["weight_size"] <= 1.0 and abs(d["range_disagreement_sigma"]) < 1e-3
            assert abs(math.remainder(est.heading_rad - heading_from_R(R), 2 * math.pi)) < 1e-6
            assert ("beacon_px" in est.inputs_used) == beacon
            assert ("rss" in est.inputs_used) == (d["weight_size"] < 1.0)
            assert est.covariance is not None
    assert n >= 8
    assert fused_range(obs, LAMP, CAM, R, sigmas=replace(SIG, rss_rel=0.002)).inputs_used[-2:] == (
        "rss",
        "rss_model",
    )


# label, vertical distance, relative RSS sigma, lamp diameter
SETUPS = [
    ("comparable, 1.4 m", 1.4, 0.01, 0.174),
    ("comparable, 1.8 m", 1.8, 0.01, 0.174),
    ("size better (0.8 m, RSS 5 %)", 0.8, 0.05, 0.174),
    ("RSS better (6 cm lamp, 1.8 m)", 1.8, 0.01, 0.06),
]


def test_seeded_fused_range_beats_both_when_comparable_and_never_much_worse():
    """Mean absolute range error (|C - L| against the truth) of the size range (conic-pose),
    the RSS range (rss-aoa, best) and the fusion, on the same noisy inputs (seed 4242)."""
    rng = np.random.default_rng(4242)
    table = {}
    for label, h, rss_rel, diameter in SETUPS:
        s = replace(SIG, rss_rel=rss_rel)
        lamp = replace(LAMP, diameter_m=diameter)
        C = np.array([0.3, -0.2, lamp.position[2] - h])
        R, ideal = frame(C, 20.0, 30.0, lamp)
        d0 = np.linalg.norm(lamp.position - C)
        err = {"size": [], "rss": [], "fused": []}
        for _ in range(150):
            obs = noisy_observation(ideal, rng, s)
            R_imu = noisy_R(R, rng, s)
            surveyed = noisy_lamp(lamp, rng, s.lamp_position_m)
            ests = {
                "size": conic_pose(obs, surveyed, CAM, R_imu),
                "rss": rss_aoa(obs, surveyed, CAM, R_imu, mode="best"),
                "fused": fused_range(obs, surveyed, CAM, R_imu, sigmas=s),
            }
            for k, e in ests.items():
                assert e.ok, (k, e.reason)
                err[k].append(abs(np.linalg.norm(surveyed.position - e.position) - d0))
        m = {k: float(np.mean(v)) for k, v in err.items()}
        table[label] = m
        best = min(m["size"], m["rss"])
        assert m["fused"] <= 1.1 * best, (label, m)
        if 0.6 < m["size"] / m["rss"] < 1.6:
            assert m["fused"] < 0.95 * best, (label, m)
    assert sum(0.6 < t["size"] / t["rss"] < 1.6 for t in table.values()) == 2
    assert table["size better (0.8 m, RSS 5 %)"]["size"] < 0.5 * table[SETUPS[2][0]]["rss"]
    assert table["RSS better (6 cm lamp, 1.8 m)"]["rss"] < 0.5 * table[SETUPS[3][0]]["size"]


def test_weights_follow_the_sigmas():
    C = np.array([0.3, -0.2, 0.4])
    R, obs = frame(C, 20.0, 30.0)
    w = [
        fused_range(obs, LAMP, CAM, R, sigmas=replace(SIG, rss_rel=r)).diagnostics["weight_size"]
        for r in (0.001, 0.01, 0.1)
    ]
    assert w[0] < 0.1 < w[1] < 0.9 < w[2]
    noisy_axes = replace(SIG, axis_px=5.0, rss_rel=0.05)
    assert fused_range(obs, LAMP, CAM, R, sigmas=noisy_axes).diagnostics["weight_size"] < 0.5


def test_stated_95_percent_radius_covers_95_percent():
    rng = np.random.default_rng(1995)
    s = replace(SIG, rss_rel=0.01)
    C = np.array([0.3, -0.2, 0.4])
    R, ideal = frame(C, 20.0, 30.0)
    n, inside = 300, 0
    for _ in range(n):
        obs = noisy_observation(ideal, rng, s)
        est = fused_range(obs, noisy_lamp(LAMP, rng, s.lamp_position_m), CAM, noisy_R(R, rng, s),
                          sigmas=s)  # fmt: skip
        assert est.ok and est.covariance is not None
        inside += horizontal_error(est.position, C) <= horizontal_radius(est.covariance, 0.95)
    assert 0.92 <= inside / n <= 0.985


def test_a_biased_rss_is_rejected_and_the_size_range_kept():
    """Reflections (NLoS) add light: an RSS 60 % high reads ~11 % short. The ranges disagree by
    many sigmas; the fix falls back to the geometric size range, i.e. conic-pose's position."""
    C = np.array([0.3, -0.2, 0.4])
    R, obs = frame(C, 20.0, 30.0)
    biased = replace(obs, rss=obs.rss * 1.6)
    est = fused_range(biased, LAMP, CAM, R, sigmas=SIG)
    assert est.ok and "rss-range-rejected" in est.quality_flags
    assert est.diagnostics["weight_size"] == 1.0 and est.diagnostics["range_disagreement_sigma"] > 4
    assert "rss" not in est.inputs_used
    np.testing.assert_allclose(est.position, conic_pose(biased, LAMP, CAM, R).position, atol=1e-9)
    kept = fused_range(biased, LAMP, CAM, R, reject_sigma=math.inf)
    assert "rss-range-rejected" not in kept.quality_flags and kept.covariance is None


def test_failures_and_registry():
    C = np.array([0.3, -0.2, 0.4])
    R, obs = frame(C, 20.0, 30.0)
    r = fused_range(replace(obs, rss=None), LAMP, CAM, R)
    assert not r.ok and "rss" in r.reason
    r = fused_range(obs, LAMP, CAM, None)
    assert not r.ok and "orientation" in r.reason
    r = fused_range(obs, replace(LAMP, rss_model=None), CAM, R)
    assert not r.ok and "rss_model" in r.reason
    r = fused_range(obs, replace(LAMP, diameter_m=None), CAM, R)
    assert not r.ok and "diameter" in r.reason
    r = fused_range(replace(obs, ellipse=None), LAMP, CAM, R)
    assert not r.ok and "ellipse" in r.reason
    have = available_inputs(obs, LAMP, R_wc=R)
    assert auto_choice(have) == "fused-range"
    assert auto_choice(have - {"rss"}) == "conic-pose"
    est = solve("fused-range", obs, LAMP, CAM, R_wc=R, sigmas=SIG)
    assert est.ok and est.algorithm == "fused-range" and np.linalg.norm(est.position - C) < 1e-3
    r = solve("fused-range", replace(obs, rss=None), LAMP, CAM, R_wc=R)
    assert not r.ok and r.reason.startswith("insufficient inputs") and "rss" in r.reason


def test_tilt_does_not_bias_the_fusion():
    """The bearing is the conic's projected disc centre, so the RSS angles are exact at any
    tilt (compare ellipse-pinhole's mean-axis approximation)."""
    for tilt in (0.0, 45.0):
        C = np.array([0.2, 0.3, 0.5])
        R, obs = frame(C, tilt, -60.0)
        est = fused_range(obs, LAMP, CAM, R)
        assert np.linalg.norm(est.position - C) < 1e-6, tilt * DEG
