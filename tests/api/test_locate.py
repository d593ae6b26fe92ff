"""POST /v1/locate end to end inside the app: identity, algorithms, errors, the lamp cache."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tests.api.bodies import CAMERA, ITF_LAMP, PWM_LAMP, REFERENCES, assert_problem, lamp, make_lab
from tests.api.features import observation, orientation

POSES = [
    ((0.2, 0.3, 0.0), 0.0),
    ((0.8, 0.1, 0.3), 37.0),
    ((0.45, 0.7, 0.5), -120.0),
]


def _references() -> list[dict]:
    refs = []
    for receiver, yaw in [((0.2, 0.3, 0.0), 0.0), ((0.8, 0.7, 0.0), 0.0), ((0.8, 0.7, 0.0), 90.0)]:
        o = observation(ITF_LAMP, receiver, (yaw, 0.0, 0.0))
        refs.append(
            {
                "receiver_position": dict(zip("xyz", receiver, strict=True)),
                "center_px": o["center_px"],
                "beacon_px": o["beacon_px"],
            }
        )
    return refs


def _calibrate(client) -> dict:
    body = {
        "building_id": "lab",
        "lamp_id": "L-017",
        "camera_id": "vivo-y3",
        "references": _references(),
    }
    r = client.post("/v1/calibrations", json=body)
    assert r.status_code == 201, r.text
    return r.json()


def _locate(client, obs: dict, euler=(0.0, 0.0, 0.0), **extra):
    body = {
        "building_id": "lab",
        "camera_id": "vivo-y3",
        "observations": [obs],
        "orientation": orientation(euler),
        **extra,
    }
    return client.post("/v1/locate", json=body)


def _err(resp, truth) -> float:
    p = resp if isinstance(resp, dict) else resp.json()["position"]
    return math.dist((p["x"], p["y"], p["z"]), truth)


def test_design_example_calibration(client) -> None:
    make_lab(client)
    body = {
        "building_id": "lab",
        "lamp_id": "L-017",
        "camera_id": "vivo-y3",
        "references": REFERENCES,
    }
    r = client.post("/v1/calibrations", json=body)
    assert r.status_code == 201, r.text
    cal = r.json()
    # The documented example's numbers (docs/api.md#references-and-calibrations) were made with the principal point at (2080, 1560).
    assert cal["optical_center_px"] == pytest.approx([2080.0, 1560.0], abs=0.2)
    assert cal["vertical_distance_m"] == pytest.approx(2.0)
    assert cal["k"][0] == pytest.approx(-2.0 / 3571.0, rel=2e-3)
    assert cal["effective_focal_px"] == pytest.approx(3571.0, rel=2e-3)
    assert cal["principal_point_offset_px"] == pytest.approx([0.5, 0.5], abs=0.2)
    listed = client.get("/v1/calibrations?lamp_id=L-017").json()
    assert listed["total"] == 1 and listed["items"][0]["calibration_id"] == cal["calibration_id"]


@pytest.mark.parametrize(("receiver", "yaw"), POSES)
@pytest.mark.parametrize(
    "algorithm", ["beacon-linear", "ellipse-pinhole", "rss-aoa", "conic-pose", "fused-range"]
)
def test_each_algorithm_recovers_a_level_pose_within_1mm(client, algorithm, receiver, yaw) -> None:
    make_lab(client)
    _calibrate(client)
    obs = observation(ITF_LAMP, receiver, (yaw, 0.0, 0.0))
    r = _locate(client, obs, (yaw, 0.0, 0.0), algorithm=algorithm, receiver_height_m=receiver[2])
    assert r.status_code == 200, r.text
    out = r.json()
    assert out["algorithm"] == algorithm
    assert _err(r, receiver) < 1e-3
    assert out["position"]["frame"] == "building:lab"
    assert out["level"] == {"ordinal": 0, "short_name": "G"}
    assert out["accuracy"]["horizontal_m"] > 0
    assert np.allclose(
        np.array(out["covariance"]["matrix"]), np.array(out["covariance"]["matrix"]).T
    )
    if algorithm == "beacon-linear":
        assert out["heading_deg"] == pytest.approx(yaw % 360.0, abs=0.05)


def test_all_lists_every_estimate_and_auto_takes_the_first_that_applies(client) -> None:
    make_lab(client)
    _calibrate(client)
    truth = (0.3, 0.6, 0.2)
    obs = observation(ITF_LAMP, truth, (20.0, 0.0, 0.0), by="signal")
    r = _locate(client, obs, (20.0, 0.0, 0.0), algorithm="all", receiver_height_m=0.2)
    assert r.status_code == 200, r.text
    out = r.json()
    names = {e["algorithm"] for e in out["estimates"]}
    assert names == {"beacon-linear", "ellipse-pinhole", "rss-aoa", "conic-pose", "fused-range"}
    assert out["algorithm"] == "beacon-linear"  # the same choice as auto
    # The mode asked for (best by default), by the API's name; each estimate its variant's.
    assert out["mode"] == "best"
    modes = {e["algorithm"]: e["mode"] for e in out["estimates"]}
    assert modes["ellipse-pinhole"] == "paper" and modes["conic-pose"] == "best"
    assert out["lamps"][0]["lamp_id"] == "L-017"
    assert out["lamp_db_version"] == client.get("/v1/buildings/lab").json()["lamp_db_version"]
    assert set(out["timing_ms"]) >= {"solve", "total"}
    auto = _locate(client, obs, (20.0, 0.0, 0.0), receiver_height_m=0.2).json()
    # A calibrated camera's beacon-linear comes first; without a calibration the conic pose.
    assert auto["algorithm"] == "beacon-linear" and auto["estimates"] == []
    assert _err(auto["position"], truth) < 1e-3
    plain = {k: v for k, v in obs.items() if k not in ("beacon_px", "rss")}
    assert _locate(client, plain, (20.0, 0.0, 0.0)).json()["algorithm"] == "conic-pose"
    with_rss = {**plain, "rss": obs["rss"]}
    assert _locate(client, with_rss, (20.0, 0.0, 0.0)).json()["algorithm"] == "fused-range"
    no_imu = client.post(
        "/v1/locate", json={"building_id": "lab", "camera_id": "vivo-y3", "observations": [plain]}
    )
    assert_problem(no_imu, 422, "insufficient-inputs")


def test_tilted_phone_exact_methods(client) -> None:
    make_lab(client)
    euler = (30.0, 12.0, -8.0)
    truth = (0.1, 0.2, 0.4)
    obs = observation(ITF_LAMP, truth, euler)
    for algorithm in ("conic-pose", "rss-aoa"):
        r = _locate(client, obs, euler, algorithm=algorithm)
        assert r.status_code == 200, r.text
        assert _err(r, truth) < 1e-3, algorithm
    # Cheng's mean-axis approximation is not exact when tilted, but stays within centimetres.
    r = _locate(client, obs, euler, algorithm="ellipse-pinhole")
    assert 1e-4 < _err(r, truth) < 0.05


def test_quaternion_orientation(client) -> None:
    make_lab(client)
    truth = (0.4, 0.4, 0.0)
    obs = observation(ITF_LAMP, truth, (90.0, 0.0, 0.0))
    half = math.radians(90.0) / 2
    body = {
        "building_id": "lab",
        "camera_id": "vivo-y3",
        "observations": [obs],
        "algorithm": "conic-pose",
        "orientation": {"quaternion": [math.cos(half), 0.0, 0.0, math.sin(half)]},
    }
    r = client.post("/v1/locate", json=body)
    assert r.status_code == 200, r.text
    assert _err(r, truth) < 1e-3


def test_inline_camera(client) -> None:
    make_lab(client, camera=False)
    truth = (0.2, 0.2, 0.0)
    obs = observation(ITF_LAMP, truth)
    body = {
        "building_id": "lab",
        "camera": {k: v for k, v in CAMERA.items() if k != "camera_id"},
        "observations": [obs],
        "orientation": orientation(),
        "algorithm": "ellipse-pinhole",
    }
    r = client.post("/v1/locate", json=body)
    assert r.status_code == 200, r.text
    assert _err(r, truth) < 1e-3


def test_pwm_identity_with_tolerance_and_ambiguity(client) -> None:
    make_lab(client)
    truth = (3.1, 0.4, 0.0)
    obs = observation(PWM_LAMP, truth, by="signal")
    obs["signal"] = {"scheme": "pwm", "frequency_hz": 2024.0, "duty": 0.47}
    r = _locate(client, obs)
    assert r.status_code == 200, r.text
    assert r.json()["lamps"][0]["lamp_id"] == "L-020"
    obs["signal"] = {"scheme": "pwm", "frequency_hz": 2500.0, "duty": 0.5}
    assert_problem(_locate(client, obs), 404, "unknown-lamp")
    # A second lamp at 2040 Hz makes 2024 Hz ambiguous: answered 409, never guessed.
    near = lamp(
        lamp_id="L-021",
        position={"x": 5, "y": 0.5, "z": 1.8},
        modulation={"scheme": "pwm", "frequency_hz": 2040, "duty": 0.5},
    )
    assert client.post("/v1/buildings/lab/lamps", json=near).status_code == 201
    obs["signal"] = {"scheme": "pwm", "frequency_hz": 2024.0}
    body = assert_problem(_locate(client, obs), 409, "ambiguous-lamp")
    assert body["candidates"] == ["L-020", "L-021"]


def test_a_lamp_id_with_its_signal_is_checked_by_the_identification_rule(client) -> None:
    # A frame echoes lamp_id and the decoded signal; real frames bias the duty by 0.1-0.2.
    # The signal disagrees only if on its own it would not name the lamp.
    make_lab(client)
    obs = observation(PWM_LAMP, (3.1, 0.4, 0.0), by="lamp_id")
    obs["signal"] = {"scheme": "pwm", "frequency_hz": 2010.0, "duty": 0.68}
    out = _locate(client, obs).json()
    assert not [f for f in out["quality_flags"] if f.startswith("signal-mismatch")]
    obs["signal"] = {"scheme": "pwm", "frequency_hz": 2500.0, "duty": 0.5}
    assert "signal-mismatch:L-020" in _locate(client, obs).json()["quality_flags"]
    # With a second lamp in frequency tolerance, the duty decides, as identification would.
    near = lamp(
        lamp_id="L-021",
        position={"x": 5, "y": 0.5, "z": 1.8},
        modulation={"scheme": "pwm", "frequency_hz": 2030, "duty": 0.7},
    )
    assert client.post("/v1/buildings/lab/lamps", json=near).status_code == 201
    assert "signal-mismatch:L-020" in _locate(client, obs).json()["quality_flags"]
    obs["signal"] = {"scheme": "pwm", "frequency_hz": 2010.0, "duty": 0.68}
    assert "signal-mismatch:L-020" in _locate(client, obs).json()["quality_flags"]
    obs["signal"] = {"scheme": "pwm", "frequency_hz": 2010.0, "duty": 0.52}
    flags = _locate(client, obs).json()["quality_flags"]
    assert not [f for f in flags if f.startswith("signal-mismatch")]


def test_itf_identity(client) -> None:
    make_lab(client)
    obs = observation(ITF_LAMP, (0.5, 0.5, 0.0), by="signal")
    assert _locate(client, obs).json()["lamps"][0]["lamp_id"] == "L-017"
    obs["signal"] = {"scheme": "itf", "code": "99"}
    assert_problem(_locate(client, obs), 404, "unknown-lamp")
    del obs["signal"]
    obs["lamp_id"] = "L-404"
    assert_problem(_locate(client, obs), 404, "unknown-lamp")


def test_insufficient_inputs_name_what_is_missing(client) -> None:
    make_lab(client)
    obs = observation(PWM_LAMP, (3.0, 0.5, 0.0))
    body = assert_problem(
        _locate(client, obs, algorithm="beacon-linear"), 422, "insufficient-inputs"
    )
    assert "beacon_px" in body["detail"] and "calibration" in body["detail"]
    body = assert_problem(_locate(client, obs, algorithm="rss-aoa"), 422, "insufficient-inputs")
    assert "rss" in body["detail"]
    r = client.post(
        "/v1/locate",
        json={
            "building_id": "lab",
            "camera_id": "vivo-y3",
            "observations": [obs],
            "algorithm": "ellipse-pinhole",
        },
    )
    assert "orientation" in assert_problem(r, 422, "insufficient-inputs")["detail"]
    bare = {"lamp_id": "L-020", "center_px": obs["center_px"]}
    assert_problem(_locate(client, bare), 422, "insufficient-inputs")


def test_locate_input_errors(client) -> None:
    make_lab(client)
    obs = observation(ITF_LAMP, (0.5, 0.5, 0.0))
    base = {
        "building_id": "lab",
        "camera_id": "vivo-y3",
        "observations": [obs],
        "orientation": orientation(),
    }
    assert_problem(client.post("/v1/locate", json={**base, "building_id": "nowhere"}), 404)
    assert_problem(client.post("/v1/locate", json={**base, "camera_id": "nope"}), 404)
    bad = [
        {**base, "orientation": {"quaternion": [1, 1, 0, 0]}},
        {
            **base,
            "orientation": {
                "quaternion": [1, 0, 0, 0],
                "euler_deg": {"yaw": 0, "pitch": 0, "roll": 0},
            },
        },
        {**base, "observations": []},
        {**base, "observations": [{"center_px": [1, 2]}]},
        {**base, "observations": [{**obs, "center_px": [1]}]},
        {**base, "observations": [{**obs, "ellipse": {**obs["ellipse"], "major_px": -3}}]},
        {**base, "algorithm": "magic"},
        {**base, "mode": "fast"},
        {**base, "unknown": 1},
        {k: v for k, v in base.items() if k != "camera_id"},
        {**base, "camera": {**CAMERA}},
    ]
    for body in bad:
        assert_problem(client.post("/v1/locate", json=body), 422)
    many = {**base, "observations": [obs] * 20}
    assert_problem(client.post("/v1/locate", json=many), 422)
    twice = {**base, "observations": [obs, obs]}
    assert "twice" in assert_problem(client.post("/v1/locate", json=twice), 422)["detail"]


def test_lamp_cache_follows_lamp_db_version(client) -> None:
    make_lab(client)
    truth = (0.5, 0.5, 0.0)
    obs = observation(ITF_LAMP, truth)
    first = _locate(client, obs, algorithm="conic-pose").json()
    assert _err(first["position"], truth) < 1e-3
    # Move the lamp by 10 cm: the next fix must use the new survey, not the cached one.
    tag = client.get("/v1/buildings/lab/lamps/L-017").headers["ETag"]
    moved = {"position": {"x": 0.6, "y": 0.5, "z": 2.0}}
    assert (
        client.patch(
            "/v1/buildings/lab/lamps/L-017", json=moved, headers={"If-Match": tag}
        ).status_code
        == 200
    )
    second = _locate(client, obs, algorithm="conic-pose").json()
    assert second["lamp_db_version"] != first["lamp_db_version"]
    assert second["position"]["x"] == pytest.approx(first["position"]["x"] + 0.1, abs=1e-6)


def test_paper_mode_excludes_the_projects_own_method(client) -> None:
    make_lab(client)
    _calibrate(client)
    obs = observation(ITF_LAMP, (0.3, 0.3, 0.0))
    out = _locate(client, obs, algorithm="all", mode="paper").json()
    assert {e["algorithm"] for e in out["estimates"]} == {
        "beacon-linear",
        "ellipse-pinhole",
        "rss-aoa",
    }
    assert all(e["mode"] == "paper" for e in out["estimates"]) and out["mode"] == "paper"


def test_design_section_6_example_request(client) -> None:
    """The locate example of docs/api.md#locate, verbatim: lamp_id wins over a signal that disagrees."""
    make_lab(client)
    body = {
        "building_id": "lab",
        "camera_id": "vivo-y3",
        "observations": [
            {
                "lamp_id": "L-017",
                "signal": {"scheme": "pwm", "frequency_hz": 2010.0, "duty": 0.49},
                "center_px": [2101.3, 1533.2],
                "ellipse": {
                    "center_px": [2101.3, 1533.2],
                    "major_px": 250.1,
                    "minor_px": 246.0,
                    "angle_deg": 12.0,
                },
                "beacon_px": [2230.0, 1530.1],
                "rss": 1.2e-6,
            }
        ],
        "orientation": {"euler_deg": {"yaw": 0.0, "pitch": 0.0, "roll": 0.0}},
        "receiver_height_m": None,
        "algorithm": "auto",
    }
    r = client.post("/v1/locate", json=body)
    assert r.status_code == 200, r.text
    out = r.json()
    assert "signal-mismatch:L-017" in out["quality_flags"]
    assert 0.4 < out["position"]["x"] < 0.6 and 1.9 < 2.0 - out["position"]["z"] < 2.1


def test_distorted_pixels_are_undistorted_before_solving(client) -> None:
    import cv2

    make_lab(client, camera=False)
    cam = {**CAMERA, "camera_id": "wide", "distortion": [-0.12, 0.03, 0.0005, -0.0004, 0.0]}
    assert client.post("/v1/cameras", json=cam).status_code == 201
    truth = (0.9, 0.1, 0.2)
    obs = observation(ITF_LAMP, truth)
    K = np.array([[cam["fx"], 0, cam["cx"]], [0, cam["fy"], cam["cy"]], [0, 0, 1.0]])

    def distort(uv):
        ray = np.array([[(uv[0] - cam["cx"]) / cam["fx"], (uv[1] - cam["cy"]) / cam["fy"], 1.0]])
        out, _ = cv2.projectPoints(ray, np.zeros(3), np.zeros(3), K, np.array(cam["distortion"]))
        return out.ravel().tolist()

    raw = {"lamp_id": "L-017", "center_px": distort(obs["center_px"])}
    body = {
        "building_id": "lab",
        "camera_id": "wide",
        "observations": [raw],
        "orientation": orientation(),
        "algorithm": "rss-aoa",
    }
    raw["rss"] = obs["rss"]
    r = client.post("/v1/locate", json=body)
    assert r.status_code == 200, r.text
    assert _err(r, truth) < 1e-3


def test_several_lamps_are_solved_together(client) -> None:
    make_lab(client)
    near = lamp(
        lamp_id="L-018",
        position={"x": 0.9, "y": 0.4, "z": 2.0},
        modulation={"scheme": "itf", "code": "48"},
    )
    third = lamp(
        lamp_id="L-019",
        position={"x": 0.3, "y": 0.9, "z": 2.1},
        modulation={"scheme": "itf", "code": "49"},
    )
    for body in (near, third):
        assert client.post("/v1/buildings/lab/lamps", json=body).status_code == 201
    truth, euler = (0.55, 0.6, 0.3), (40.0, 8.0, -5.0)
    observations = [observation(b, truth, euler) for b in (ITF_LAMP, near, third)]
    body = {
        "building_id": "lab",
        "camera_id": "vivo-y3",
        "observations": observations,
        "orientation": orientation(euler),
    }
    out = client.post("/v1/locate", json={**body, "algorithm": "all"}).json()
    assert out["algorithm"] == "multi-lamp"
    assert _err(out["position"], truth) < 1e-3
    multi = next(e for e in out["estimates"] if e["algorithm"] == "multi-lamp")
    assert multi["lamp_ids"] == ["L-017", "L-018", "L-019"] and multi["lamp_id"] is None
    assert {e["lamp_id"] for e in out["estimates"] if e["algorithm"] != "multi-lamp"} == {
        "L-017",
        "L-018",
        "L-019",
    }
    # Without the IMU, three lamps still fix the full pose.
    no_imu = client.post(
        "/v1/locate", json={k: v for k, v in body.items() if k != "orientation"}
    ).json()
    assert no_imu["algorithm"] == "multi-lamp" and _err(no_imu["position"], truth) < 1e-3
    one = client.post(
        "/v1/locate", json={**body, "observations": observations[:1], "algorithm": "multi-lamp"}
    )
    assert_problem(one, 422, "insufficient-inputs")
    paper = client.post("/v1/locate", json={**body, "mode": "paper", "algorithm": "all"}).json()
    assert all(
        e["algorithm"] not in ("multi-lamp", "conic-pose", "fused-range")
        for e in paper["estimates"]
    )


def test_duty_separates_lamps_that_share_a_frequency_and_is_ignored_otherwise(client) -> None:
    make_lab(client, lamps=(ITF_LAMP,))
    for lamp_id, duty in (("P-25", 0.25), ("P-75", 0.75)):
        body = lamp(
            lamp_id=lamp_id,
            position={"x": 3.0, "y": 0.5, "z": 1.8},
            modulation={"scheme": "pwm", "frequency_hz": 2000, "duty": duty},
        )
        assert client.post("/v1/buildings/lab/lamps", json=body).status_code == 201
    body = lamp(
        lamp_id="P-3k",
        position={"x": 3.0, "y": 0.5, "z": 1.8},
        modulation={"scheme": "pwm", "frequency_hz": 3000, "duty": 0.5},
    )
    assert client.post("/v1/buildings/lab/lamps", json=body).status_code == 201
    obs = observation(PWM_LAMP, (3.0, 0.5, 0.0))

    def who(frequency: float, duty: float | None):
        sig = {"scheme": "pwm", "frequency_hz": frequency} | (
            {"duty": duty} if duty is not None else {}
        )
        return _locate(client, {**{k: v for k, v in obs.items() if k != "lamp_id"}, "signal": sig})

    assert who(2010, 0.3).json()["lamps"][0]["lamp_id"] == "P-25"
    assert who(1990, 0.7).json()["lamps"][0]["lamp_id"] == "P-75"
    assert_problem(who(2000, None), 409, "ambiguous-lamp")
    assert_problem(who(2000, 0.5), 409, "ambiguous-lamp")
    # A blurred duty of 0.68 does not hide the only 3 kHz lamp.
    assert who(3010, 0.68).json()["lamps"][0]["lamp_id"] == "P-3k"


def test_rss_model_error_widens_the_stated_accuracy(client) -> None:
    make_lab(client)
    obs = observation(ITF_LAMP, (0.4, 0.3, 0.0))
    # The receiver is nearly below the lamp: an RSS range error is mostly vertical.
    tight = _locate(client, obs, algorithm="rss-aoa").json()["accuracy"]["vertical_m"]
    tag = client.get("/v1/buildings/lab/lamps/L-017").headers["ETag"]
    rss = {**ITF_LAMP["rss_model"], "sigma_rel": 0.4}
    assert (
        client.patch(
            "/v1/buildings/lab/lamps/L-017", json={"rss_model": rss}, headers={"If-Match": tag}
        ).status_code
        == 200
    )
    wide = _locate(client, obs, algorithm="rss-aoa").json()["accuracy"]["vertical_m"]
    assert wide > 3 * tight


def test_one_calibration_serves_other_lamps_of_the_model_in_best_mode(client) -> None:
    make_lab(client)
    _calibrate(client)
    other = lamp(
        lamp_id="L-018",
        position={"x": 2.0, "y": 1.5, "z": 2.4},
        modulation={"scheme": "itf", "code": "48"},
    )
    assert client.post("/v1/buildings/lab/lamps", json=other).status_code == 201
    truth = (1.8, 1.2, 0.3)
    obs = observation(other, truth, (33.0, 0.0, 0.0))
    r = _locate(
        client, obs, (33.0, 0.0, 0.0), algorithm="beacon-linear", receiver_height_m=truth[2]
    )
    assert r.status_code == 200, r.text
    out = r.json()
    assert _err(out["position"], truth) < 1e-3
    assert "calibration-from-lamp:L-017" in out["quality_flags"]
    # Without a height or the lamp's size the map's vertical distance is unknown: no borrowing.
    bare = {k: v for k, v in obs.items() if k != "ellipse"}
    assert_problem(
        _locate(client, bare, (33.0, 0.0, 0.0), algorithm="beacon-linear"),
        422,
        "insufficient-inputs",
    )
    # Chen's paper map belongs to the lamp and distance it was made at.
    paper = _locate(
        client,
        obs,
        (33.0, 0.0, 0.0),
        algorithm="beacon-linear",
        receiver_height_m=truth[2],
        mode="paper",
    )
    assert_problem(paper, 422, "insufficient-inputs")
