"""POST /v1/cameras/{camera_id}/row-time:calibrate: the rolling-shutter row time from frames of
PWM lamps, on the real Luxapose frames (read in place from ../shared) and on rendered cheng2024
frames, plus the matching rules and every way the input can be bad."""

from __future__ import annotations

import json
import math
from types import SimpleNamespace

import cv2
import numpy as np
import pytest

from client.sim.dataset import simulate
from server.calibrations.domain import CalibrationRejected
from server.calibrations.row_time import (
    LampReading,
    estimate_row_time,
    measure_frame,
    search_range,
)
from server.vision import decode_grey
from tests.api.bodies import assert_problem
from tests.realdata import data_set, skip_unless

LUX = data_set("luxapose")
LUX_FRAMES = ("small_blob.jpg", "2014-02-27--18-15-03-62.jpg")
LUX_ROW_TIME = 1.0 / 47_540  # 21.035 us (camera.json)
RIG_HZ = [2000.0, 2500.0, 3000.0, 3500.0, 4000.0]
CHENG_SEED = 8  # its true row time is 0.49 % below the nominal one
CHENG_FRAMES = 6

needs_lux = skip_unless("luxapose")


def _route(camera_id: str) -> str:
    return f"/v1/cameras/{camera_id}/row-time:calibrate"


def _post(client, camera_id: str, frames: list[tuple[str, bytes]], meta: dict, **headers):
    files = [("image", (name, data, "image/jpeg")) for name, data in frames]
    return client.post(
        _route(camera_id), files=files, data={"meta": json.dumps(meta)}, headers=headers
    )


# --------------------------------------------------------------------------- the real frames


@pytest.fixture(scope="module")
def lux_bytes() -> list[tuple[str, bytes]]:
    if not LUX.exists():
        pytest.skip("../shared/data/luxapose is missing")
    return [(name, (LUX / name).read_bytes()) for name in LUX_FRAMES]


@pytest.fixture(scope="module")
def lux_grey(lux_bytes) -> list[np.ndarray]:
    """Each 33 MP frame decoded once for the module."""
    return [decode_grey(data) for _, data in lux_bytes]


def _lux_camera() -> dict:
    return json.loads((LUX / "camera.json").read_text())


@needs_lux
@pytest.mark.parametrize("start", [1.03, 0.97])
def test_luxapose_row_time_from_a_nominal_3_percent_off(lux_grey, start: float) -> None:
    cam = SimpleNamespace(**_lux_camera())
    nominal = LUX_ROW_TIME * start
    expected = [{"scheme": "pwm", "frequency_hz": f, "duty": 0.5} for f in RIG_HZ]
    readings: list[LampReading] = []
    turned = []
    for i, grey in enumerate(lux_grey):
        mine, t = measure_frame(grey, cam, i, nominal, expected)
        readings += mine
        turned.append(t)
    assert turned == [False, True]  # the second frame is stored turned by 90 degrees
    r = search_range(RIG_HZ, None)
    # 3500 and 4000 Hz are 14 % apart: nearest-ratio matching holds up to ~5.8 % off.
    assert 0.05 < r < 0.06
    est = estimate_row_time(readings, RIG_HZ, nominal, r, 0.03)
    assert est is not None
    err = est.row_time_s / LUX_ROW_TIME - 1.0
    # Measured: +0.13 % from +3 %, +0.26 % from -3 %; standard error 0.20 %.
    assert abs(err) < 0.01, err
    assert 0 < est.standard_error_s < 0.005 * LUX_ROW_TIME
    assert abs(est.row_time_s - LUX_ROW_TIME) < 3 * est.standard_error_s
    assert est.lamps_used == 8  # five lamps in one frame, three in the other
    assert {r.registered_hz for r in readings} == set(RIG_HZ)


@needs_lux
def test_luxapose_row_time_endpoint_sets_the_profile(client, lux_bytes) -> None:
    rig = json.loads((LUX / "rig.json").read_text())
    bid = rig["building_id"]
    assert client.post("/v1/buildings", json={"building_id": bid, "name": "rig"}).status_code == 201
    assert (
        client.post(f"/v1/buildings/{bid}/levels", json={"ordinal": 0, "short_name": "G"})
    ).status_code == 201
    for lamp in rig["lamps"]:
        assert (
            client.post(f"/v1/buildings/{bid}/lamps", json={**lamp, "level": 0}).status_code == 201
        )
    camera = {**_lux_camera(), "row_time_s": LUX_ROW_TIME * 1.03}
    assert client.post("/v1/cameras", json=camera).status_code == 201
    cid = camera["camera_id"]
    tag = client.get(f"/v1/cameras/{cid}").headers["ETag"]
    meta = {"building_id": bid}
    assert_problem(_post(client, cid, lux_bytes, meta), 428, "precondition-required")

    r = _post(client, cid, lux_bytes, meta, **{"If-Match": tag})
    assert r.status_code == 200, r.text
    out = r.json()
    assert abs(out["row_time_s"] / LUX_ROW_TIME - 1) < 0.01
    assert out["initial_row_time_s"] == camera["row_time_s"]
    assert out["relative_change"] == pytest.approx(out["row_time_s"] / camera["row_time_s"] - 1)
    assert -0.035 < out["relative_change"] < -0.02
    assert out["applied"] and out["previous"] == {"row_time_s": camera["row_time_s"]}
    assert out["frequencies_hz"] == RIG_HZ and out["lamps_used"] == 8 and out["frames_used"] == 2
    assert [f["turned"] for f in out["frames"]] == [False, True]
    assert [f["filename"] for f in out["frames"]] == list(LUX_FRAMES)
    assert all(lamp["used"] and lamp["weight"] > 0 for lamp in out["lamps"])
    assert out["resolution_floor_s"] <= out["standard_error_s"] < 0.005 * LUX_ROW_TIME
    stored = client.get(f"/v1/cameras/{cid}")
    assert stored.json()["row_time_s"] == out["row_time_s"]
    assert stored.headers["ETag"] == r.headers["ETag"] != tag
    assert_problem(_post(client, cid, lux_bytes, meta, **{"If-Match": tag}), 412)


# --------------------------------------------------------------------------- rendered frames


@pytest.fixture(scope="module")
def cheng(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict, list[tuple[str, bytes]]]:
    out = tmp_path_factory.mktemp("cheng")
    simulate("cheng2024", out, seed=CHENG_SEED, frames=True, limit=CHENG_FRAMES)
    sc = json.loads((out / "scenario.json").read_text())
    lines = [json.loads(x) for x in (out / "truth.jsonl").read_text().splitlines()]
    return sc, [(line["file"], (out / line["file"]).read_bytes()) for line in lines]


def _setup_cheng(client, sc: dict) -> tuple[str, str]:
    bid = sc["building"]["building_id"]
    assert client.post("/v1/buildings", json=sc["building"]).status_code == 201
    for level in sc["levels"]:
        assert client.post(f"/v1/buildings/{bid}/levels", json=level).status_code == 201
    for lamp in sc["lamps"]:
        assert client.post(f"/v1/buildings/{bid}/lamps", json=lamp).status_code == 201
    assert client.post("/v1/cameras", json=sc["camera"]).status_code == 201
    return bid, sc["camera"]["camera_id"]


def test_rendered_frames_recover_the_true_row_time(client, cheng) -> None:
    sc, frames = cheng
    bid, cid = _setup_cheng(client, sc)
    nominal, true = sc["camera"]["row_time_s"], sc["true_camera"]["row_time_s"]
    assert abs(true / nominal - 1) > 0.004  # the nuisance model moved it: a change to find
    for meta in (
        {"building_id": bid, "apply": False},
        {"building_id": bid, "initial_row_time_s": nominal * 1.03, "apply": False},
        {"frequencies_hz": [2000], "initial_row_time_s": nominal * 0.97, "apply": False},
        # One frequency cannot be confused: a nominal row time 1.9x too long is found too.
        {
            "frequencies_hz": [2000],
            "initial_row_time_s": nominal * 1.9,
            "max_error": 1.0,
            "apply": False,
        },
    ):
        r = _post(client, cid, frames, meta)
        assert r.status_code == 200, r.text
        out = r.json()
        err = out["row_time_s"] / true - 1
        # Measured: 0.004 % from every start (standard error 0.06 %, the resolution floor).
        assert abs(err) < 0.005, (meta, err)
        assert abs(err) < 0.001
        assert out["lamps_used"] == CHENG_FRAMES and not out["applied"]
        assert out["max_error"] == meta.get("max_error", 0.2)  # one frequency: nothing to confuse
    assert client.get(f"/v1/cameras/{cid}").json()["row_time_s"] == nominal  # dry runs
    tag = client.get(f"/v1/cameras/{cid}").headers["ETag"]
    r = _post(client, cid, frames[:1], {"building_id": bid}, **{"If-Match": tag})
    assert r.status_code == 200, r.text
    assert abs(r.json()["row_time_s"] / true - 1) < 0.005
    assert r.json()["spread_standard_error_s"] is None  # one lamp: the floor is the error


def test_a_frame_stored_turned_by_90_degrees_gives_the_same_row_time(client, cheng) -> None:
    sc, frames = cheng
    bid, cid = _setup_cheng(client, sc)
    name, data = frames[0]
    grey = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_GRAYSCALE)
    turned = cv2.imencode(".png", cv2.rotate(grey, cv2.ROTATE_90_CLOCKWISE))[1].tobytes()
    meta = {"building_id": bid, "apply": False}
    straight = _post(client, cid, [(name, data)], meta).json()
    r = client.post(
        _route(cid),
        files=[("image", ("turned.png", turned, "image/png"))],
        data={"meta": json.dumps(meta)},
    )
    assert r.status_code == 200, r.text
    assert r.json()["frames"][0]["turned"] is True
    assert r.json()["row_time_s"] == pytest.approx(straight["row_time_s"], rel=1e-3)


def test_bad_inputs_get_clear_problems(client, cheng) -> None:
    sc, frames = cheng
    bid, cid = _setup_cheng(client, sc)
    one = frames[:1]
    dry = {"building_id": bid, "apply": False}
    for meta in (
        {**dry, "unknown": 1},
        {"apply": False},  # neither building_id nor frequencies_hz
        {**dry, "frequencies_hz": [2000]},  # both
        {"frequencies_hz": [], "apply": False},
        {"frequencies_hz": [2000, -1], "apply": False},
        {**dry, "initial_row_time_s": 0},
        {**dry, "initial_row_time_s": 1.0},
        {**dry, "max_error": 2.0},
        {**dry, "outlier_tolerance": 0.9},
        {"frequencies_hz": [2000.0] * 65, "apply": False},
    ):
        assert_problem(_post(client, cid, one, meta), 422, "validation-error")
    r = client.post(
        _route(cid), files=[("image", one[0])], data={"meta": '{"frequencies_hz": [NaN]}'}
    )
    assert_problem(r, 422, "validation-error")
    r = client.post(_route(cid), files=[("image", one[0])], data={"meta": "{not json"})
    assert_problem(r, 422, "validation-error")
    assert_problem(_post(client, cid, one, {**dry, "building_id": "nope"}), 404)
    assert_problem(_post(client, "nope", one, dry), 404)

    # A building without PWM lamps has no frequencies to measure against.
    assert (
        client.post("/v1/buildings", json={"building_id": "empty", "name": "E"}).status_code == 201
    )
    problem = assert_problem(
        _post(client, cid, one, {"building_id": "empty", "apply": False}), 422, "validation-error"
    )
    assert "no PWM lamps" in problem["detail"]

    # Registered frequencies a row-time error could confuse are refused, not guessed.
    problem = assert_problem(
        _post(client, cid, one, {"frequencies_hz": [2000, 4000], "max_error": 0.5, "apply": False}),
        422,
        "calibration-rejected",
    )
    assert (
        problem["reasons"] == ["ambiguous-frequencies"]
        and "2000 Hz and 4000 Hz" in problem["detail"]
    )
    problem = assert_problem(
        _post(client, cid, one, {"frequencies_hz": [2000, 2030], "apply": False}),
        422,
        "calibration-rejected",
    )
    assert "only 1.5% apart" in problem["detail"]
    # ... unless the caller vouches for a small enough error.
    ok = _post(
        client, cid, one, {"frequencies_hz": [2000, 2300], "max_error": 0.05, "apply": False}
    )
    assert ok.status_code == 200, ok.text

    # Frequencies that match nothing measured, and frames with no lamp.
    problem = assert_problem(
        _post(client, cid, one, {"frequencies_hz": [1700], "max_error": 0.1, "apply": False}),
        422,
        "calibration-rejected",
    )
    assert [lamp["reason"] for lamp in problem["lamps"]] == ["out-of-range"]
    assert "further off" in problem["detail"]
    w, h = sc["camera"]["width"], sc["camera"]["height"]
    black = cv2.imencode(".png", np.zeros((h, w), np.uint8))[1].tobytes()
    problem = assert_problem(
        _post(client, cid, [("black.png", black)], dry), 422, "calibration-rejected"
    )
    assert "no lamp was found" in problem["detail"] and problem["frames"][0]["lamps_found"] == 0

    # Uploads: size, type, count, limits.
    small = cv2.imencode(".png", np.zeros((10, 10), np.uint8))[1].tobytes()
    problem = assert_problem(_post(client, cid, [("s.png", small)], dry), 422, "validation-error")
    assert "10x10" in problem["detail"]
    assert_problem(_post(client, cid, [("x.txt", b"hello, not an image")], dry), 415)
    assert_problem(_post(client, cid, [("x.jpg", one[0][1][: len(one[0][1]) // 3])], dry), 422)
    assert_problem(_post(client, cid, one * 41, dry), 422, "validation-error")
    assert_problem(client.post(_route(cid), data={"meta": json.dumps(dry)}), 415)
    assert_problem(client.post(_route(cid), files={"meta": (None, json.dumps(dry))}), 422)
    assert_problem(client.post(_route(cid), json=dry), 415)

    # A profile without a row time needs the nominal one it is decoded at.
    assert (
        client.post(
            "/v1/cameras", json={**sc["camera"], "camera_id": "bare", "row_time_s": None}
        ).status_code
        == 201
    )
    problem = assert_problem(_post(client, "bare", one, dry), 422, "validation-error")
    assert "initial_row_time_s" in problem["detail"]
    ok = _post(client, "bare", one, {**dry, "initial_row_time_s": sc["camera"]["row_time_s"]})
    assert ok.status_code == 200, ok.text


def test_route_needs_the_survey_scope(client) -> None:
    key = client.post("/v1/keys", json={"name": "app", "scopes": ["locate"]}).json()["secret"]
    files = [("image", ("f.jpg", b"x", "image/jpeg"))]
    meta = {"meta": json.dumps({"frequencies_hz": [2000]})}
    assert_problem(
        client.post(_route("c"), files=files, data=meta, headers={"X-API-Key": key}), 403
    )
    assert_problem(
        client.post(_route("c"), files=files, data=meta, headers={"X-API-Key": "no"}), 401
    )


# --------------------------------------------------------------------------- the rules


def _reading(frame: int, hz: float, score: float = 0.9, periods: float = 6.0) -> LampReading:
    return LampReading(frame, (0.0, 0.0), score, hz, 1.0 / (hz * 1e-5), periods)


def test_search_range_refuses_sets_a_row_time_error_could_alias() -> None:
    assert search_range([2000.0], None) == 0.2
    assert search_range([2000.0], 1.0) == 1.0  # a single frequency is never confused
    # 2:1 pair: fine within +-40 %, refused once a 2x error (e.g. binned rows) is allowed.
    assert search_range([2000.0, 4000.0], None) == 0.2
    assert search_range([2000.0, 4000.0], 0.39) == 0.39
    with pytest.raises(CalibrationRejected, match="4000 Hz"):
        search_range([2000.0, 4000.0], 1.0)
    with pytest.raises(CalibrationRejected):
        search_range([2000.0, 2030.0], None)
    limit = math.sqrt(4000 / 3500) / 1.01 - 1
    assert search_range(RIG_HZ, None) == pytest.approx(limit)


def test_estimate_matches_by_ratio_and_leaves_out_outliers() -> None:
    nominal, true = 1e-5, 1.02e-5  # the nominal row time is 2 % short
    rho = true / nominal
    readings = [
        _reading(0, 2000 * rho),
        _reading(0, 3000 * rho),
        _reading(0, 3500 * rho * 1.035),  # misread: 3.5 % off the frame's ratio
        _reading(1, 4000 * rho * 1.002, periods=12.0),
        LampReading(1, (0.0, 0.0), 0.0),  # no signal
        _reading(2, 2500 * 1.5),  # nothing registered within max_error
    ]
    est = estimate_row_time(readings, RIG_HZ, nominal, 0.05, 0.03)
    assert est is not None and est.lamps_used == 3
    assert [r.reason for r in readings] == [
        None, None, "frame-outlier", None, "no-signal", "out-of-range"
    ]  # fmt: skip
    assert [r.registered_hz for r in readings[:4]] == [2000, 3000, 3500, 4000]
    assert est.row_time_s == pytest.approx(true, rel=2e-3)
    assert est.spread_standard_error_s is not None
    assert est.standard_error_s == max(est.spread_standard_error_s, est.resolution_floor_s)
    # The heavier weight (more periods) pulls the mean towards the fourth lamp.
    assert est.row_time_s > true
    one = [_reading(0, 2000 * rho, periods=6.0)]
    est1 = estimate_row_time(one, RIG_HZ, nominal, 0.05, 0.03)
    assert est1 is not None and est1.spread_standard_error_s is None
    span = 6.0 / (2000 * rho * 1e-5)
    assert est1.standard_error_s == pytest.approx(true * 0.5 / span)
    assert estimate_row_time([LampReading(0, (0.0, 0.0), 0.0)], RIG_HZ, nominal, 0.05, 0.03) is None
