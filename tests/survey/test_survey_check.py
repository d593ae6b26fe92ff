"""``GET …/survey:check``: confusable signals, unreadable packets, missing parameters,
misplaced lamps."""

from __future__ import annotations

from typing import Any

import pytest

from tests.api.bodies import BUILDING, CAMERA, LEVEL, REFERENCES, assert_problem


def _pwm(lamp_id: str, x: float, y: float, f: float, duty: float = 0.5, **extra: Any) -> dict:
    level = extra.pop("level", 0)
    return {
        "lamp_id": lamp_id,
        "level": level,
        "position": {"x": x, "y": y, "z": 2.8 + 4.0 * level},
        "diameter_m": 0.15,
        "modulation": {"scheme": "pwm", "frequency_hz": f, "duty": duty},
        **extra,
    }


def _itf(lamp_id: str, x: float, y: float, code: str, **extra: Any) -> dict:
    return {
        "lamp_id": lamp_id,
        "level": extra.pop("level", 0),
        "position": {"x": x, "y": y, "z": extra.pop("z", 2.8)},
        "diameter_m": extra.pop("diameter_m", 0.14),
        "modulation": {"scheme": "itf", "code": code, "unit_hz": extra.pop("unit_hz", 20000)},
        **extra,
    }


def _survey(client, lamps: list[dict], camera: bool = True) -> None:
    assert client.post("/v1/buildings", json=BUILDING).status_code == 201
    assert client.post("/v1/buildings/lab/levels", json=LEVEL).status_code == 201
    r = client.post(
        "/v1/buildings/lab/levels", json={"ordinal": 1, "short_name": "1", "elevation_m": 4.0}
    )
    assert r.status_code == 201
    r = client.post("/v1/buildings/lab/lamps:import", json=lamps)
    assert r.status_code == 200, r.text
    if camera:
        assert client.post("/v1/cameras", json=CAMERA).status_code == 201


def _kinds(report: dict) -> dict[str, list[dict]]:
    out: dict[str, list[dict]] = {}
    for issue in report["issues"]:
        out.setdefault(issue["kind"], []).append(issue)
    return out


BEACON = {"offset_m": {"x": 0.085, "y": 0.0}, "diameter_m": 0.012}
RSS = {"form": "electrical", "c": 7.6e-5, "lambertian_order": 1.0}


def test_a_clean_survey_has_no_errors(client) -> None:
    lamps = [
        _pwm("P-1", 0, 0, 1000, rss_model=RSS),
        _pwm("P-2", 2, 0, 1500, rss_model=RSS),
        _pwm("P-3", 0, 2, 2000, rss_model=RSS),
        _itf("I-1", 2, 2, "47", beacon=BEACON, rss_model=RSS),
    ]
    _survey(client, lamps)
    report = client.get("/v1/buildings/lab/survey:check").json()
    assert report["ok"] and report["counts"]["error"] == 0 and report["counts"]["warning"] == 0
    assert report["lamps"] == 4 and report["cameras"] == ["vivo-y3"]
    by_lamp = {a["lamp_id"]: a for a in report["algorithms"]}
    # The policy's order; an RSS model and a diameter allow the fused range.
    assert by_lamp["P-1"]["available"] == [
        "fused-range",
        "conic-pose",
        "ellipse-pinhole",
        "rss-aoa",
    ]
    # A beacon but no Chen calibration yet.
    assert by_lamp["I-1"]["missing"]["beacon-linear"] == [
        "a Chen calibration (POST /v1/calibrations)"
    ]
    kinds = [i["kind"] for i in report["issues"]]
    assert kinds == ["camera-uncalibrated", "missing-parameters", "missing-parameters"]


def test_every_kind_of_problem_is_found(client) -> None:
    lamps = [
        # PWM 2000 vs 2050 Hz at 3 % tolerance: the windows overlap; duty decides.
        _pwm("P-1", 0, 0, 2000, 0.5),
        _pwm("P-2", 2, 0, 2050, 0.55),  # same duty window: ambiguous (error, same level)
        _pwm("P-3", 4, 0, 2040, 0.9),  # duty 0.9: told apart only by the duty
        _pwm("P-4", 0, 2, 2010, 0.5, level=1),  # other level: a warning
        _pwm("P-5", 2, 2, 60000, 0.5),  # 60 kHz at 10 µs rows: under two rows per period
        _itf("I-1", 4, 2, "47"),
        _itf("I-2", 0, 4, "47"),  # duplicate code, same level
        _itf("I-3", 2, 4, "47", level=1, z=6.8),  # and on another level
        # An 8-digit code at 8 kHz (11 ms) cannot fit a 14 cm lamp seen from 1.8 m (2.8 ms).
        _itf("I-4", 4, 4, "12345678", unit_hz=8000),
        _itf("I-5", 40, 2, "55"),  # 36 m beyond its level's other lamps: a typo?
        {**_itf("I-6", 3, 3, "66", z=-0.5), "diameter_m": None},  # below the floor, no diameter
    ]
    lamps[-1].pop("diameter_m")
    _survey(client, lamps)
    report = client.get("/v1/buildings/lab/survey:check").json()
    assert not report["ok"]
    kinds = _kinds(report)

    ambiguous = {tuple(i["lamp_ids"]): i for i in kinds["pwm-ambiguous"]}
    assert ambiguous[("P-1", "P-2")]["severity"] == "error"
    assert ambiguous[("P-1", "P-4")]["severity"] == "warning"
    duty_only = {tuple(i["lamp_ids"]) for i in kinds["pwm-ambiguous-without-duty"]}
    assert ("P-1", "P-3") in duty_only or ("P-3", "P-2") in duty_only
    assert all("P-5" not in i["lamp_ids"] for i in kinds["pwm-ambiguous"])
    assert kinds["pwm-period-too-short"][0]["lamp_ids"] == ["P-5"]

    dup = {(i["severity"], tuple(i["lamp_ids"])) for i in kinds["itf-duplicate-code"]}
    assert ("error", ("I-1", "I-2")) in dup
    assert ("warning", ("I-1", "I-2", "I-3")) in dup

    long = kinds["itf-packet-too-long"]
    assert [i["lamp_ids"] for i in long] == [["I-4"]]
    data = long[0]["data"]
    assert data["packet_units"] == 10 + 4 + 5 + 8 * 9  # docs/conventions.md#itf-packet-layout
    assert data["packet_s"] == data["packet_units"] / 8000
    assert data["lamp_rows"] == pytest.approx(CAMERA["fy"] * 0.14 / 1.8)
    assert data["camera_id"] == "vivo-y3" and data["packets_visible"] < 1

    outside = kinds["outside-footprint"]
    assert [i["lamp_ids"] for i in outside] == [["I-5"]] and outside[0]["data"]["distance_m"] > 30
    assert [i["lamp_ids"] for i in kinds["below-floor"]] == [["I-6"]]
    missing = {i["data"]["algorithm"]: i for i in kinds["missing-parameters"]}
    assert "I-6" in missing["ellipse-pinhole"]["lamp_ids"]
    assert missing["ellipse-pinhole"]["data"]["needs"] == ["diameter_m"]
    assert set(missing["rss-aoa"]["lamp_ids"]) == {lamp["lamp_id"] for lamp in lamps}
    assert report["counts"]["error"] == sum(1 for i in report["issues"] if i["severity"] == "error")
    severities = [i["severity"] for i in report["issues"]]
    assert severities == sorted(severities, key=["error", "warning", "info"].index)

    # A camera closer to the lamp (receiver held higher) sees the whole packet.
    near = client.get("/v1/buildings/lab/survey:check", params={"receiver_height_m": 2.5}).json()
    assert "itf-packet-too-long" not in _kinds(near)
    wide = client.get("/v1/buildings/lab/survey:check", params={"footprint_margin_m": 50}).json()
    assert "outside-footprint" not in _kinds(wide)


def test_a_calibration_makes_beacon_linear_available(client) -> None:
    _survey(client, [_itf("I-1", 0.5, 0.5, "47", z=2.0, beacon=BEACON)])
    r = client.post(
        "/v1/calibrations",
        json={
            "building_id": "lab",
            "lamp_id": "I-1",
            "camera_id": "vivo-y3",
            "references": REFERENCES,
        },
    )
    assert r.status_code == 201, r.text
    report = client.get("/v1/buildings/lab/survey:check").json()
    assert "beacon-linear" in report["algorithms"][0]["available"]


def test_check_validation(client) -> None:
    _survey(client, [_pwm("P-1", 0, 0, 1000)], camera=False)
    assert client.get("/v1/buildings/lab/survey:check").json()["cameras"] == []
    assert_problem(client.get("/v1/buildings/nope/survey:check"), 404)
    assert_problem(
        client.get("/v1/buildings/lab/survey:check", params={"receiver_height_m": -1}), 422
    )
    assert_problem(
        client.get("/v1/buildings/lab/survey:check", params={"footprint_margin_m": "nan"}), 422
    )
    key = client.post("/v1/keys", json={"name": "app", "scopes": ["locate"]}).json()["secret"]
    r = client.get("/v1/buildings/lab/survey:check", headers={"X-API-Key": key})
    assert_problem(r, 403, "forbidden")
