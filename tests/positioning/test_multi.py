"""multi-lamp: one 6-DoF pose from several lamps in one frame (the project's own, docs/algorithms.md#multi-lamp)."""

import json
import math
import zlib
from dataclasses import replace

import numpy as np
import pytest
from vlp_sim import (
    auto_choice,
    horizontal_error,
    ideal_observation,
    in_image,
    noisy_lamp,
    noisy_observation,
    noisy_R,
    pose,
    tilt_toward,
)

from server.positioning import (
    CameraIntrinsics,
    InputSigmas,
    Lamp,
    Observation,
    RssModel,
    available_inputs_multi,
    conic_pose,
    heading_from_R,
    horizontal_radius,
    multi_lamp,
    perturb_world,
    project_point,
    solve,
    solve_multi,
)
from server.positioning.multi import _p3p
from tests.realdata import data_set, skip_unless

# A phone camera (4000x3000, 67 deg x 56 deg field of view) under a ceiling of Luxapose-like
# lamps (docs/simulator.md#scenarios has no multi-lamp scenario): four on the corners of 1.0 m x 0.8 m and
# one in the middle, 2.6 m high, 15 cm discs, beacons 10 cm off the centre.
CAM = CameraIntrinsics(4000, 3000, 2800.0, 2800.0, 1999.5, 1499.5)
CEIL = 2.6
XY = [(-0.5, -0.4), (0.5, -0.4), (0.5, 0.4), (-0.5, 0.4), (0.0, 0.0)]
LAMPS = [
    Lamp(
        position=np.array([x, y, CEIL]),
        diameter_m=0.15,
        beacon_offset=np.array([0.1, 0.0]),
        rss_model=RssModel("electrical", 1.0, c=7.6e-5),
    )
    for x, y in XY
]
SUBSETS = {2: [0, 4], 3: [0, 1, 3], 4: [0, 1, 2, 3], 5: [0, 1, 2, 3, 4]}
SIG = InputSigmas()


def features(obs, kind):
    """Keep the features of ``kind``: "ellipse" (outline), "centre" (centre only), "beacon"
    (centre and beacon), "rss" (centre and photodiode)."""
    if kind == "ellipse":
        return Observation(obs.center_px, ellipse=obs.ellipse)
    if kind == "beacon":
        return Observation(obs.center_px, beacon_px=obs.beacon_px)
    if kind == "rss":
        return Observation(obs.center_px, rss=obs.rss)
    return Observation(obs.center_px)


def random_frame(rng, lamps, max_tilt=45.0, margin=40.0):
    """A camera 1.2-1.8 m below the ceiling tilted toward the lamps (any yaw), all in view."""
    cen = np.mean([lp.position for lp in lamps], axis=0)
    for _ in range(5000):
        C = np.array([rng.uniform(-0.7, 0.7), rng.uniform(-0.7, 0.7), rng.uniform(0.8, 1.4)])
        R = tilt_toward(C, cen, rng.uniform(0.0, max_tilt), rng.uniform(-180.0, 180.0))
        obs = [ideal_observation(lp, CAM, C, R, rss=True) for lp in lamps]
        if all(in_image(o.center_px, CAM, margin) for o in obs):
            return C, R, obs
    raise AssertionError("no pose sees all lamps")


def rot_err(R1, R2):
    return math.acos(max(-1.0, min(1.0, (np.trace(R1.T @ R2) - 1.0) / 2.0)))


# ------------------------------------------------------------------------- noise-free


CASES = [
    (n, imu, kind)
    for n in (2, 3, 4, 5)
    for imu in (True, False)
    for kind in ("ellipse", "centre", "beacon", "rss")
    if not (not imu and n == 2 and kind != "beacon")  # two bare lamps need an IMU
    and not (not imu and n == 3 and kind == "centre")  # P3P ambiguity: see below
    and not (not imu and kind == "rss" and n < 4)
]


@pytest.mark.parametrize(("n", "imu", "kind"), CASES)
def test_noise_free_recovery_is_exact(n, imu, kind):
    rng = np.random.default_rng(zlib.crc32(f"{n}{imu}{kind}".encode()))
    lamps = [LAMPS[i] for i in SUBSETS[n]]
    for _ in range(6):
        C, R, obs = random_frame(rng, lamps)
        pairs = [(features(o, kind), lp) for o, lp in zip(obs, lamps, strict=True)]
        est = multi_lamp(pairs, CAM, R if imu else None, sigmas=SIG)
        assert est.ok, est.reason
        assert np.linalg.norm(est.position - C) < 1e-3
        assert rot_err(est.R_wc, R) < 1e-5
        assert abs(math.remainder(est.heading_rad - heading_from_R(R), 2 * math.pi)) < 1e-5
        assert est.covariance is not None and est.orientation_covariance is not None
        assert est.quality_flags == ()
        assert ("orientation" in est.inputs_used) == imu
        assert est.diagnostics["lamps_used"] == n
        for i in range(n):
            assert est.diagnostics[f"lamp{i}.residual_px"] < 1e-2
            assert est.diagnostics[f"lamp{i}.outlier"] == 0.0


def test_imu_yaw_is_weighed_against_the_image():
    """Two lamps determine the pose only together with the IMU prior (4 pixel coordinates for 6
    unknowns), weighted by its sigma: a 10 deg magnetometer error declared as such (indoor
    sigma 10 deg) is corrected almost entirely; declared as 2 deg, the image still removes most
    of it and the fit's chi-square flags the inconsistency."""
    rng = np.random.default_rng(7)
    lamps = [LAMPS[i] for i in SUBSETS[2]]
    C, R, obs = random_frame(rng, lamps, max_tilt=30.0)
    pairs = [(features(o, "centre"), lp) for o, lp in zip(obs, lamps, strict=True)]
    R_imu = perturb_world(R, 0.0, 0.0, math.radians(10.0))
    true_heading = heading_from_R(R)
    errs = {}
    for sy in (10.0, 2.0):
        est = multi_lamp(pairs, CAM, R_imu, sigmas=replace(SIG, yaw_rad=math.radians(sy)))
        assert est.ok, est.reason
        errs[sy] = abs(math.remainder(est.heading_rad - true_heading, 2 * math.pi))
        assert est.diagnostics["imu_yaw_correction_rad"] < -math.radians(9.0) * (sy == 10.0)
    assert errs[10.0] < math.radians(0.1)
    assert errs[2.0] < math.radians(1.0)
    est = multi_lamp(pairs, CAM, R_imu, sigmas=replace(SIG, yaw_rad=math.radians(10.0)))
    assert np.linalg.norm(est.position - C) < 2e-3
    assert "lamps-inconsistent" in multi_lamp(pairs, CAM, R_imu, sigmas=SIG).quality_flags


def test_three_bare_lamps_without_imu_are_exact_up_to_the_p3p_ambiguity():
    """Three centres fit up to four poses exactly (P3P). The one facing the ceiling most
    squarely is kept and the alternative reported; near level that is always the truth."""
    rng = np.random.default_rng(33)
    lamps = [LAMPS[i] for i in SUBSETS[3]]
    right = 0
    for k in range(24):
        C, R, obs = random_frame(rng, lamps, max_tilt=5.0 if k < 12 else 40.0)
        est = multi_lamp(
            [(features(o, "centre"), lp) for o, lp in zip(obs, lamps, strict=True)], CAM
        )
        assert est.ok, est.reason
        alt = np.array([est.diagnostics.get(f"alt_{a}", np.nan) for a in "xyz"])
        hit = np.linalg.norm(est.position - C) < 1e-3
        assert hit or np.linalg.norm(alt - C) < 1e-3
        if "pose-ambiguous" not in est.quality_flags:
            assert hit
        if k < 12:
            assert hit
        right += hit
    assert right >= 18
    # the P3P core returns every root: the truth is among them
    X = np.array([lp.position for lp in lamps])
    Y = (X - C) @ R
    sols = _p3p(X, Y / np.linalg.norm(Y, axis=1, keepdims=True))
    assert min(np.linalg.norm(c - C) + np.linalg.norm(r - R) for r, c in sols) < 1e-9


# ------------------------------------------------------------------------- with noise


def test_seeded_noise_multi_lamp_beats_single_lamp_conic_pose_on_the_same_frames():
    rng = np.random.default_rng(2024)
    rows = {}
    for n in (2, 3, 5):
        lamps = [LAMPS[i] for i in SUBSETS[n]]
        e_multi, e_free, e_conic, e_best = [], [], [], []
        for _ in range(40):
            C, R, ideal = random_frame(rng, lamps, max_tilt=45.0)
            obs = [features(noisy_observation(o, rng, SIG), "ellipse") for o in ideal]
            surveyed = [noisy_lamp(lp, rng, SIG.lamp_position_m) for lp in lamps]
            R_imu = noisy_R(R, rng, SIG)
            pairs = list(zip(obs, surveyed, strict=True))
            est = multi_lamp(pairs, CAM, R_imu, sigmas=SIG)
            assert est.ok, est.reason
            e_multi.append(horizontal_error(est.position, C))
            if n >= 3:
                free = multi_lamp(pairs, CAM, None, sigmas=SIG)
                assert free.ok, free.reason
                e_free.append(horizontal_error(free.position, C))
            single = [conic_pose(o, lp, CAM, R_imu) for o, lp in pairs]
            errs = [horizontal_error(s.position, C) for s in single]
            e_conic.append(np.mean(errs))
            e_best.append(min(errs))
        rows[n] = (np.mean(e_multi), np.mean(e_free) if e_free else np.nan, np.mean(e_conic))
        assert np.mean(e_multi) < 0.6 * np.mean(e_conic)
        assert np.mean(e_multi) < np.mean(e_best)
        if e_free:
            assert np.mean(e_free) < 0.6 * np.mean(e_conic)
    assert rows[5][0] < rows[2][0]  # more lamps, better fix


def _mc_configs():
    lamps5 = [LAMPS[i] for i in SUBSETS[5]]
    lamps3 = [LAMPS[i] for i in SUBSETS[3]]
    lamps2 = [LAMPS[i] for i in SUBSETS[2]]
    C = np.array([0.3, -0.2, 1.1])
    R = tilt_toward(C, np.array([0.0, 0.0, CEIL]), 15.0, 40.0)
    C_level = np.array([0.0, 0.1, 1.3])
    R_level = tilt_toward(C_level, np.array([0.0, 0.0, CEIL]), 5.0, -70.0)
    return {
        "5 outlines + IMU": (lamps5, C, R, "ellipse", True),
        "5 centres, no IMU": (lamps5, C, R, "centre", False),
        "4 outlines, no IMU": (lamps5[:4], C, R, "ellipse", False),
        "3 centres + IMU": (lamps3, C, R, "centre", True),
        "3 centres, no IMU (level)": (lamps3, C_level, R_level, "centre", False),
        "2 outlines + IMU": (lamps2, C, R, "ellipse", True),
        "2 centres + RSS + IMU": (lamps2, C, R, "rss", True),
    }


MC = _mc_configs()


@pytest.mark.parametrize("name", sorted(MC))
def test_stated_95_percent_radius_covers_95_percent(name):
    """Gaussian pixel, outline, IMU, RSS and survey noise as InputSigmas states it; each fix's own
    covariance gives its radius (as a client would use it)."""
    lamps, C, R, kind, imu = MC[name]
    rng = np.random.default_rng(zlib.crc32(name.encode()))
    ideal = [ideal_observation(lp, CAM, C, R, rss=True) for lp in lamps]
    assert all(in_image(o.center_px, CAM, 40) for o in ideal)
    n, inside = 300, 0
    for _ in range(n):
        obs = [features(noisy_observation(o, rng, SIG), kind) for o in ideal]
        surveyed = [noisy_lamp(lp, rng, SIG.lamp_position_m) for lp in lamps]
        R_imu = noisy_R(R, rng, SIG) if imu else None
        est = multi_lamp(list(zip(obs, surveyed, strict=True)), CAM, R_imu, sigmas=SIG)
        assert est.ok and est.covariance is not None, est.reason
        inside += horizontal_error(est.position, C) <= horizontal_radius(est.covariance, 0.95)
    assert 0.92 <= inside / n <= 0.985


# ------------------------------------------------------------------------- outliers


@pytest.mark.parametrize(("imu", "kind"), [(True, "ellipse"), (True, "centre"), (False, "centre")])
@pytest.mark.parametrize("bad", [0, 2, 4])
def test_a_misidentified_lamp_is_flagged_and_rejected(imu, kind, bad):
    rng = np.random.default_rng(100 + bad)
    C = np.array([0.3, -0.2, 1.1])
    R = tilt_toward(C, np.array([0.0, 0.0, CEIL]), 15.0, 40.0)
    ideal = [ideal_observation(lp, CAM, C, R) for lp in LAMPS]
    obs = [features(noisy_observation(o, rng, SIG), kind) for o in ideal]
    surveyed = [noisy_lamp(lp, rng, SIG.lamp_position_m) for lp in LAMPS]
    # the frame pipeline named the wrong lamp: its survey is that of a lamp 0.9 m away
    surveyed[bad] = replace(
        surveyed[bad], position=surveyed[bad].position + np.array([0.0, 0.9, 0.0])
    )
    pairs = list(zip(obs, surveyed, strict=True))
    R_imu = noisy_R(R, rng, SIG) if imu else None
    est = multi_lamp(pairs, CAM, R_imu, sigmas=SIG)
    assert est.ok, est.reason
    assert "outlier-lamp-rejected" in est.quality_flags
    d = est.diagnostics
    assert [i for i in range(5) if d[f"lamp{i}.outlier"]] == [bad]
    assert d[f"lamp{bad}.residual_px"] > 100.0  # far above its 0.5 px sigma
    assert max(d[f"lamp{i}.residual_px"] for i in range(5) if i != bad) < 10.0
    assert d["lamps_used"] == 4
    assert horizontal_error(est.position, C) < horizontal_radius(est.covariance, 0.999)
    # without rejection the fit is kept and flagged, or refused when no pose sees every lamp
    kept = multi_lamp(pairs, CAM, R_imu, sigmas=SIG, reject_outliers=False)
    if kept.ok:
        assert "lamps-inconsistent" in kept.quality_flags and kept.diagnostics["chi2_p"] < 1e-3
    else:
        assert "identity" in kept.reason


def test_two_swapped_identities_are_both_rejected_with_imu():
    rng = np.random.default_rng(5)
    C = np.array([0.2, 0.1, 1.0])
    R = tilt_toward(C, np.array([0.0, 0.0, CEIL]), 10.0, -120.0)
    obs = [features(noisy_observation(ideal_observation(lp, CAM, C, R), rng, SIG), "ellipse")
           for lp in LAMPS]  # fmt: skip
    lamps = list(LAMPS)
    lamps[1], lamps[3] = lamps[3], lamps[1]
    est = multi_lamp(list(zip(obs, lamps, strict=True)), CAM, noisy_R(R, rng, SIG), sigmas=SIG)
    assert est.ok and "outlier-lamp-rejected" in est.quality_flags
    assert {i for i in range(5) if est.diagnostics[f"lamp{i}.outlier"]} == {1, 3}
    assert horizontal_error(est.position, C) < 0.03


def test_consistent_frames_are_not_flagged():
    rng = np.random.default_rng(9)
    flagged = 0
    for _ in range(60):
        _, R, ideal = random_frame(rng, LAMPS, max_tilt=30.0)
        obs = [features(noisy_observation(o, rng, SIG), "ellipse") for o in ideal]
        est = multi_lamp(list(zip(obs, LAMPS, strict=True)), CAM, noisy_R(R, rng, SIG))
        flagged += bool(est.quality_flags)
    assert flagged <= 2  # the test's false-alarm rate is alpha = 1e-3 per fit


# ------------------------------------------------------------------------- failures


def test_degenerate_inputs_fail_clearly():
    C = np.array([0.1, 0.05, 1.2])
    R = tilt_toward(C, np.array([0.0, 0.0, CEIL]), 10.0, 20.0)
    lamps = [LAMPS[0], LAMPS[4], LAMPS[2]]  # on the diagonal: collinear
    obs = [features(ideal_observation(lp, CAM, C, R), "centre") for lp in lamps]
    pairs = list(zip(obs, lamps, strict=True))
    r = multi_lamp(pairs, CAM)
    assert not r.ok and "collinear" in r.reason and r.algorithm == "multi-lamp"
    assert multi_lamp(pairs, CAM, R).ok  # an IMU fixes the roll about the line
    r = solve_multi(pairs, CAM)
    assert not r.ok and r.reason.startswith("insufficient inputs")
    assert "lamp_triangle" in r.reason and "orientation" in r.reason
    # two bare lamps without an IMU: collinear too
    assert not multi_lamp(pairs[:2], CAM).ok
    # one lamp is not multi-lamp
    r = multi_lamp(pairs[:1], CAM, R)
    assert not r.ok and "at least 2 lamps" in r.reason
    # a missing centre names its lamp
    r = multi_lamp([pairs[0], (Observation(None), lamps[1])], CAM, R)
    assert not r.ok and "lamp 1" in r.reason and "center_px" in r.reason


def test_a_lamp_behind_the_camera_fails_clearly():
    C = np.array([0.1, 0.05, 1.2])
    R = tilt_toward(C, np.array([0.0, 0.0, CEIL]), 10.0, 20.0)
    obs = [features(ideal_observation(lp, CAM, C, R), "centre") for lp in LAMPS]
    # the IMU says the camera looks at the floor: every lamp is behind it
    down = pose(20.0, 0.0, 180.0)
    for fn in (multi_lamp, solve_multi):
        r = fn(list(zip(obs, LAMPS, strict=True)), CAM, R_wc=down)
        assert not r.ok and "behind" in r.reason
    # one lamp (a lamp of the level below, mistaken for lamp 2) lies below the camera
    lamps = list(LAMPS)
    lamps[2] = replace(LAMPS[2], position=np.array([0.5, 0.4, 0.2]))
    pairs = list(zip(obs, lamps, strict=True))
    r = multi_lamp(pairs, CAM, R, reject_outliers=False)
    assert not r.ok and "lamp 2" in r.reason and "behind the camera" in r.reason
    # with outlier rejection (default) it is left out instead, and said so
    r = multi_lamp(pairs, CAM, R)
    assert r.ok and r.diagnostics["lamp2.outlier"] == 1.0
    assert (
        r.diagnostics["lamp2.behind_camera"] == 1.0 and "lamp0.behind_camera" not in r.diagnostics
    )
    assert all(r.diagnostics[f"lamp{i}.residual_px"] < 1e-3 for i in (0, 1, 3, 4))
    assert np.linalg.norm(r.position - C) < 1e-3
    # a lamp that faces away from the camera cannot be seen from this pose
    lamps = list(LAMPS)
    lamps[0] = replace(LAMPS[0], normal=np.array([0.0, 0.0, 1.0]))
    r = multi_lamp(list(zip(obs, lamps, strict=True)), CAM, R, reject_outliers=False)
    assert not r.ok and "emitting face" in r.reason


# ------------------------------------------------------------------------- registry


def test_registry_offers_multi_lamp_only_for_several_lamps():
    C, R = np.array([0.1, 0.05, 1.2]), pose(30.0)
    obs = [ideal_observation(lp, CAM, C, R) for lp in LAMPS]
    pairs = list(zip(obs, LAMPS, strict=True))
    have = available_inputs_multi(pairs, R_wc=R)
    assert {"several_lamps", "lamp_triangle", "center", "ellipse", "orientation"} <= have
    assert auto_choice(have) == "multi-lamp"
    one = available_inputs_multi(pairs[:1], R_wc=R)
    assert "several_lamps" not in one and auto_choice(one) == "conic-pose"
    two = [pairs[0], pairs[4]]
    assert auto_choice(available_inputs_multi(two)) == "multi-lamp"  # + beacons: 4 points
    assert auto_choice(available_inputs_multi(pairs[:2])) != "multi-lamp"  # all on y = -0.4
    bare = [(Observation(o.center_px), lp) for o, lp in two]
    assert auto_choice(available_inputs_multi(bare)) is None
    est = solve_multi(pairs, CAM, R_wc=R, sigmas=SIG)
    assert est.ok and est.algorithm == "multi-lamp" and np.linalg.norm(est.position - C) < 1e-3
    r = solve("multi-lamp", obs[0], LAMPS[0], CAM, R_wc=R)
    assert not r.ok and "solve_multi" in r.reason and r.reason.startswith("insufficient")
    assert not solve_multi(pairs, CAM, mode="fast").ok


# ------------------------------------------------------------------------- Luxapose rig


# The real frames of docs/datasets.md#real-data-the-tests-read (luxapose/): rig.json and camera.json, repeated here so the test does
# not depend on the shared data (checked against it below when it is there).
LUX_XY = {
    "f2000": (-0.3556, -0.3683),
    "f2500": (0.3556, -0.3683),
    "f3000": (0.3556, 0.3683),
    "f3500": (-0.3556, 0.3683),
    "f4000": (0.0, 0.0),
}
LUX_Z = 2.46
LUX_CAM = CameraIntrinsics(7712, 4352, 5620.0, 5620.0, 3855.5, 2175.5)
LUX_DIR = data_set("luxapose")


def _lux_pairs(C, R, cam, ids, rng=None, px=0.0):
    out = []
    for i in ids:
        lamp = Lamp(position=np.array([*LUX_XY[i], LUX_Z]))  # no diameter was published
        uv = project_point(lamp.position, C, R, cam)
        if rng is not None:
            uv = uv + rng.normal(0.0, px, 2)
        out.append((Observation(uv), lamp))
    return out


@pytest.mark.parametrize("stored_turned", [False, True])
def test_luxapose_rig_three_lamp_centres_no_imu(stored_turned):
    """The frame pipeline will hand over lamp centres only (no diameters, no IMU): three lamps
    (the 3000, 3500 and 4000 Hz ones of the second frame) and a camera below, looking up."""
    cam = LUX_CAM
    if stored_turned:  # 4352 x 7712 storage: fx/fy and cx/cy swap (docs/conventions.md#frames-stored-turned-by-90-degrees)
        cam = CameraIntrinsics(4352, 7712, 5620.0, 5620.0, 2175.5, 3855.5)
    rng = np.random.default_rng(46)
    ids = ("f3000", "f3500", "f4000")
    errs, n = [], 0
    while n < 10:
        C = np.array([rng.uniform(-0.2, 0.2), rng.uniform(-0.1, 0.3), rng.uniform(0.9, 1.4)])
        R = tilt_toward(C, np.array([0.0, 0.18, LUX_Z]), rng.uniform(0, 5), rng.uniform(-180, 180))
        pairs = _lux_pairs(C, R, cam, ids)
        if not all(in_image(o.center_px, cam, 20) for o, _ in pairs):
            continue
        n += 1
        est = multi_lamp(pairs, cam)
        assert est.ok, est.reason
        # three centres: exact up to the P3P ambiguity (flagged, the alternative reported)
        alt = np.array([est.diagnostics.get(f"alt_{a}", np.nan) for a in "xyz"])
        assert np.linalg.norm(est.position - C) < 1e-3 or (
            "pose-ambiguous" in est.quality_flags and np.linalg.norm(alt - C) < 1e-3
        )
        assert est.position[2] < LUX_Z and est.R_wc[2, 2] > 0.9  # below, looking up
        noisy = multi_lamp(
            _lux_pairs(C, R, cam, ids, rng, 2.0), cam, sigmas=replace(SIG, pixel_px=2.0)
        )
        assert noisy.ok, noisy.reason
        if noisy.covariance is None:  # on the danger cylinder the fit is singular, and says so
            assert {"p3p-near-singular", "covariance-unavailable"} <= set(noisy.quality_flags)
        errs.append(horizontal_error(noisy.position, C))
    # 2 px of centre noise at 5620 px focal length; survey perfect here
    assert np.median(errs) < 0.05 and max(errs) < 0.15


def test_luxapose_rig_five_lamps_with_outlier_check():
    C = np.array([0.05, -0.1, 1.1])
    R = tilt_toward(C, np.array([0.0, 0.0, LUX_Z]), 8.0, 75.0)
    pairs = _lux_pairs(C, R, LUX_CAM, tuple(LUX_XY), np.random.default_rng(3), 1.0)
    est = multi_lamp(pairs, LUX_CAM, sigmas=replace(SIG, pixel_px=1.0))
    assert est.ok and est.quality_flags == ()
    assert horizontal_error(est.position, C) < 0.02


@skip_unless("luxapose", "rig.json", "camera.json")
def test_luxapose_constants_match_the_shared_data():
    rig = json.loads((LUX_DIR / "rig.json").read_text())
    got = {lp["lamp_id"]: (lp["position"]["x"], lp["position"]["y"]) for lp in rig["lamps"]}
    assert got == LUX_XY
    assert {lp["position"]["z"] for lp in rig["lamps"]} == {LUX_Z}
    cam = json.loads((LUX_DIR / "camera.json").read_text())
    assert (cam["width"], cam["height"], cam["fx"], cam["fy"], cam["cx"], cam["cy"]) == (
        LUX_CAM.width,
        LUX_CAM.height,
        LUX_CAM.fx,
        LUX_CAM.fy,
        LUX_CAM.cx,
        LUX_CAM.cy,
    )
