"""Every client method sends the contract's request and parses the contract's answer."""

from __future__ import annotations

import email
import email.policy
import json
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import httpx
import pytest

from client import (
    ApiKey,
    Building,
    Calibration,
    Camera,
    CreatedKey,
    ImportReport,
    Lamp,
    Level,
    LocateRequest,
    LocateResponse,
    OneLampClient,
    Page,
    Reference,
)
from client.models import (
    CalibrationReference,
    DeviceErased,
    FrameMeta,
    GeoreferenceResult,
    GeoreferenceTestResult,
    Observation,
    PwmModulation,
    RssFitReport,
    SurveyCheck,
    TaggedResponse,
    Track,
    TrackDetail,
    TrackEpoch,
    TrackEpochResult,
)
from tests.support.answers import estimate, import_report

ETAG = '"7"'

GEOREFERENCE = {"origin_lat": 1.0, "origin_lon": 2.0}
BUILDING = {"building_id": "lab", "name": "Lab", "lamp_db_version": "v1", "version": 7}
LEVEL = {"building_id": "lab", "ordinal": 0, "short_name": "G", "elevation_m": 0.0, "version": 7}
LAMP_BODY = {
    "lamp_id": "L-017",
    "level": 0,
    "position": {"x": 0.5, "y": 0.5, "z": 2.0},
    "diameter_m": 0.14,
    "lambertian_order": 1.0,
    "optical_power_w": 20.0,
    "modulation": {
        "scheme": "itf",
        "code": "47",
        "unit_hz": 20000,
        "wide_ratio": 3,
        "quiet_units": 10,
    },
    "beacon": {"offset_m": {"x": 0.085, "y": 0.0}, "diameter_m": 0.012},
    "rss_model": {"form": "electrical", "c": 7.6e-5, "lambertian_order": 1.0},
}
LAMP = {**LAMP_BODY, "building_id": "lab", "version": 7, "updated_at": "2026-01-01T00:00:00Z"}
CAMERA_BODY = {
    "camera_id": "vivo-y3",
    "width": 4160,
    "height": 3120,
    "fx": 3571.0,
    "fy": 3571.0,
    "cx": 2080.0,
    "cy": 1560.0,
    "distortion": [],
    "row_time_s": 1e-5,
    "exposure_s": 8e-5,
    "rolling_axis": "rows",
}
CAMERA = {**CAMERA_BODY, "version": 7}
REFERENCE_BODY = {
    "camera_id": "vivo-y3",
    "receiver_position": {"x": 0.2, "y": 0.3, "z": 0.0},
    "center_px": [2615.6, 1917.1],
    "beacon_px": [2767.4, 1917.1],
}
REFERENCE = {**REFERENCE_BODY, "reference_id": "ref-1", "building_id": "lab", "lamp_id": "L-017"}
# docs/api.md#references-and-calibrations: Chen's three references, in the paper's order.
CHEN_REFERENCES = [
    {"receiver_position": {"x": x, "y": y, "z": 0.0}, "center_px": center, "beacon_px": beacon}
    for x, y, center, beacon in [
        (0.2, 0.3, [2615.6, 1917.1], [2767.4, 1917.1]),
        (0.8, 0.7, [1544.4, 1202.9], [1696.1, 1202.9]),
        (0.8, 0.7, [1722.9, 2095.6], [1722.9, 1943.9]),
    ]
]
CALIBRATION = {
    "calibration_id": "cal-1",
    "building_id": "lab",
    "lamp_id": "L-017",
    "camera_id": "vivo-y3",
    "optical_center_px": [2080.0, 1560.0],
    "k": [0.00056, -0.00056],
    "b": [-0.66, 1.37],
    "vertical_distance_m": 2.0,
    "residuals": {"rms_m": 0.001},
    "principal_point_offset_px": [0.5, 0.5],
    "effective_focal_px": 3571.0,
    "created_at": "2026-01-01T00:00:00Z",
}
KEY = {"key_id": "key-1", "name": "app", "scopes": ["locate"], "created_at": "2026-01-01T00:00:00Z",
       "revoked_at": None}  # fmt: skip
CREATED_KEY = {**KEY, "secret": "sk-live-123"}
REPORT = import_report([{"row": 1, "lamp_id": "L-017", "status": "created"}], created=1)
LOCATE_BODY = {
    "building_id": "lab",
    "camera_id": "vivo-y3",
    "observations": [{"lamp_id": "L-017", "center_px": [2101.3, 1533.2]}],
    "orientation": {"euler_deg": {"yaw": 0.0, "pitch": 0.0, "roll": 0.0}},
    "receiver_height_m": None,
    "algorithm": "auto",
}
FIX = {
    "position": {"x": 0.512, "y": 0.487, "z": 0.0, "frame": "building:lab", "unit": "m"},
    "level": {"ordinal": 0, "short_name": "G"},
    "heading_deg": 31.2,
    "accuracy": {"horizontal_m": 0.012, "confidence": 0.95},
    "covariance": {"order": ["x", "y", "z"], "matrix": [[1e-4, 0, 0], [0, 1e-4, 0], [0, 0, 1e-4]]},
    "algorithm": "beacon-linear",
    "mode": "best",
    "estimates": [estimate({"x": 0.5, "y": 0.49, "z": 0.0}, "ellipse-pinhole")],
    "lamps": [{"lamp_id": "L-017", "center_px": [2101.3, 1533.2], "decode_score": 0.98}],
    "features": {"observations": []},
    "quality_flags": [],
    "timing_ms": {"decode": 21.0, "total": 24.9},
    "lamp_db_version": "v1",
    "request_id": "req-1",
    "added_by_a_newer_server": {"anything": 1},
}


SURVEY_CHECK = {
    "building_id": "lab", "lamp_db_version": "v1", "ok": False, "lamps": 2, "cameras": ["cam-1"],
    "parameters": {}, "counts": {"error": 1},
    "issues": [{"kind": "pwm-ambiguous", "severity": "error", "lamp_ids": ["A", "B"], "detail": "d"}],
    "algorithms": [{"lamp_id": "A", "available": ["ellipse-pinhole"], "missing": {}}],
}  # fmt: skip
GEOREFERENCE_RESULT = {
    "building_id": "lab",
    "georeference": GEOREFERENCE,
    "method": "origin",
    "version": 8,
    "lamp_db_version": "v2",
}
GEOREFERENCE_TEST = {
    "georeference": GEOREFERENCE,
    "local_to_wgs84": [
        {"local": {"x": 1.0, "y": 2.0, "z": 3.0}, "wgs84": {"lat": 1.0, "lon": 2.0, "alt": 3.0},
         "round_trip_m": 1e-9}
    ],
    "wgs84_to_local": [],
    "max_round_trip_m": 1e-9,
}  # fmt: skip
RSS_ROWS = [{"position": {"x": 0.0, "y": 0.0, "z": 0.5}, "rss": 10.0 + i} for i in range(5)]
STATS = {"median": 0.05, "p90": 0.2, "rms": 0.1, "max": 0.3}
RSS_FIT = {
    "building_id": "lab", "lamp_id": "L-017", "form": "optical",
    "rss_model": {"form": "optical", "a": 1.0, "lambertian_order": 1.0, "receiver_exponent": 1.0},
    "parameters": {"a": {"value": 1.0, "stderr": 0.01, "fixed": False}}, "notes": [],
    "fit": {"rows": 5, "rms_residual_log": 0.1, "distance_error_m": STATS, "relative_distance_error": STATS},
    "validation": None, "applied": True, "lamp_version": 4, "lamp_db_version": "v3",
    "fitted_at": "2026-01-01T00:00:00Z",
}  # fmt: skip


def page(*items: dict[str, Any], total: int | None = None) -> dict[str, Any]:
    return {"items": list(items), "total": len(items) if total is None else total}


@dataclass
class Case:
    """One method call and what must go over the wire."""

    invoke: Callable[[OneLampClient], Any]
    method: str
    path: str
    answer: tuple[int, Any]
    returns: type | None
    body: Any = None
    params: dict[str, str] = field(default_factory=dict)
    headers: dict[str, str] = field(default_factory=dict)


TRACK_ID = "0123456789abcdef0123456789abcdef"
TRACK_STATE = {
    "t": 0.5, "position": {"x": 1.0, "y": 2.0, "z": 1.3, "frame": "building:lab", "unit": "m"},
    "velocity": {"x": 1.0, "y": 0.0}, "speed_m_s": 1.0, "heading_deg": 0.0,
    "heading_sigma_deg": 2.0, "level": {"ordinal": 0, "short_name": "G"},
    "accuracy": {"horizontal_m": 0.4, "confidence": 0.95},
    "covariance": {"order": ["x", "y", "z"], "matrix": [[0.02, 0, 0], [0, 0.02, 0], [0, 0, 0.01]]},
    "step_length_m": 0.7,
}  # fmt: skip
TRACK = {"track_id": TRACK_ID, "building_id": "lab", "camera_id": "cam-1", "sequence": 0,
         "created_at": "2026-12-19T10:00:00Z", "expires_at": "2026-12-19T11:00:00Z",
         "state": None}  # fmt: skip
POINT = {"t": 0.5, "position": TRACK_STATE["position"], "horizontal_m": 0.4}
TRACK_DETAIL = {**TRACK, "sequence": 1, "state": TRACK_STATE, "filtered": [POINT],
                "smoothed": [POINT]}  # fmt: skip
EPOCH_RESULT = {"track_id": TRACK_ID, "sequence": 1, "state": TRACK_STATE,
                "measurements": [{"kind": "step", "t": 0.5, "used": True}]}  # fmt: skip
EPOCH = {"sequence": 1, "steps": [{"t": 0.5, "heading_deg": 90.0}]}
# Routes of resources without versions: no If-Match.
UNVERSIONED = ("revoke_key", "delete_track", "erase_device")

CASES: dict[str, Case] = {
    "create_building": Case(
        lambda c: c.create_building("lab", "Lab", georeference=GEOREFERENCE),
        "POST", "/v1/buildings", (201, BUILDING), Building,
        body={"building_id": "lab", "name": "Lab", "georeference": GEOREFERENCE},
    ),
    "get_building": Case(
        lambda c: c.get_building("lab"), "GET", "/v1/buildings/lab", (200, BUILDING), Building
    ),
    "list_buildings": Case(
        lambda c: c.list_buildings(limit=10, offset=20), "GET", "/v1/buildings",
        (200, page(BUILDING)), Page, params={"limit": "10", "offset": "20"},
    ),
    "update_building": Case(
        lambda c: c.update_building("lab", if_match='"6"', name="Lab 2", georeference=None),
        "PATCH", "/v1/buildings/lab", (200, BUILDING), Building,
        body={"name": "Lab 2", "georeference": None}, headers={"If-Match": '"6"'},
    ),
    "delete_building": Case(
        lambda c: c.delete_building("lab", if_match="*"), "DELETE", "/v1/buildings/lab",
        (204, None), None, headers={"If-Match": "*"},
    ),
    "create_level": Case(
        lambda c: c.create_level("lab", -1, "B1", -3.5), "POST", "/v1/buildings/lab/levels",
        (201, LEVEL), Level, body={"ordinal": -1, "short_name": "B1", "elevation_m": -3.5},
    ),
    "get_level": Case(
        lambda c: c.get_level("lab", -1), "GET", "/v1/buildings/lab/levels/-1", (200, LEVEL), Level
    ),
    "list_levels": Case(
        lambda c: c.list_levels("lab"), "GET", "/v1/buildings/lab/levels", (200, page(LEVEL)), Page
    ),
    "update_level": Case(
        lambda c: c.update_level("lab", 0, if_match='"7"', short_name="EG"),
        "PATCH", "/v1/buildings/lab/levels/0", (200, LEVEL), Level,
        body={"short_name": "EG"}, headers={"If-Match": '"7"'},
    ),
    "delete_level": Case(
        lambda c: c.delete_level("lab", 0, if_match='"7"'), "DELETE", "/v1/buildings/lab/levels/0",
        (204, None), None, headers={"If-Match": '"7"'},
    ),
    "create_lamp": Case(
        lambda c: c.create_lamp("lab", LAMP_BODY), "POST", "/v1/buildings/lab/lamps",
        (201, LAMP), Lamp, body=LAMP_BODY,
    ),
    "get_lamp": Case(
        lambda c: c.get_lamp("lab", "L-017"), "GET", "/v1/buildings/lab/lamps/L-017",
        (200, LAMP), Lamp,
    ),
    "list_lamps": Case(
        lambda c: c.list_lamps("lab"), "GET", "/v1/buildings/lab/lamps", (200, page(LAMP)), Page
    ),
    "replace_lamp": Case(
        # A lamp read from the server goes back without its read-only fields.
        lambda c: c.replace_lamp("lab", "L-017", Lamp.from_api(LAMP), if_match='"7"'),
        "PUT", "/v1/buildings/lab/lamps/L-017", (200, LAMP), Lamp,
        body=LAMP_BODY, headers={"If-Match": '"7"'},
    ),
    "update_lamp": Case(
        lambda c: c.update_lamp(
            "lab", "L-017", if_match='"7"', modulation=PwmModulation(frequency_hz=2000, duty=0.5),
            beacon=None,
        ),
        "PATCH", "/v1/buildings/lab/lamps/L-017", (200, LAMP), Lamp,
        body={"modulation": {"scheme": "pwm", "frequency_hz": 2000.0, "duty": 0.5}, "beacon": None},
        headers={"If-Match": '"7"'},
    ),
    "delete_lamp": Case(
        lambda c: c.delete_lamp("lab", "L-017", if_match='"7"'), "DELETE",
        "/v1/buildings/lab/lamps/L-017", (204, None), None, headers={"If-Match": '"7"'},
    ),
    "import_lamps": Case(
        lambda c: c.import_lamps("lab", [Lamp.model_validate(LAMP_BODY)], mode="upsert"),
        "POST", "/v1/buildings/lab/lamps:import", (200, REPORT), ImportReport,
        body=[LAMP_BODY], params={"mode": "upsert"},
    ),
    "create_camera": Case(
        lambda c: c.create_camera(Camera.model_validate(CAMERA_BODY)), "POST", "/v1/cameras",
        (201, CAMERA), Camera, body=CAMERA_BODY,
    ),
    "get_camera": Case(
        lambda c: c.get_camera("vivo-y3"), "GET", "/v1/cameras/vivo-y3", (200, CAMERA), Camera
    ),
    "list_cameras": Case(
        lambda c: c.list_cameras(), "GET", "/v1/cameras", (200, page(CAMERA)), Page
    ),
    "replace_camera": Case(
        lambda c: c.replace_camera(CAMERA_BODY, if_match='"7"'), "PUT", "/v1/cameras/vivo-y3",
        (200, CAMERA), Camera, body=CAMERA_BODY, headers={"If-Match": '"7"'},
    ),
    "delete_camera": Case(
        lambda c: c.delete_camera("vivo-y3", if_match='"7"'), "DELETE", "/v1/cameras/vivo-y3",
        (204, None), None, headers={"If-Match": '"7"'},
    ),
    "add_reference": Case(
        lambda c: c.add_reference("lab", "L-017", Reference.model_validate(REFERENCE_BODY)),
        "POST", "/v1/buildings/lab/lamps/L-017/references", (201, REFERENCE), Reference,
        body=REFERENCE_BODY,
    ),
    "list_references": Case(
        lambda c: c.list_references("lab", "L-017"), "GET",
        "/v1/buildings/lab/lamps/L-017/references", (200, page(REFERENCE)), Page,
    ),
    "create_calibration": Case(
        lambda c: c.create_calibration(
            "lab", "L-017", "vivo-y3",
            [CalibrationReference.model_validate(CHEN_REFERENCES[0]), *CHEN_REFERENCES[1:]],
        ),
        "POST", "/v1/calibrations", (201, CALIBRATION), Calibration,
        body={"building_id": "lab", "lamp_id": "L-017", "camera_id": "vivo-y3",
              "references": CHEN_REFERENCES},
    ),
    "list_calibrations": Case(
        lambda c: c.list_calibrations(building_id="lab", camera_id="vivo-y3"),
        "GET", "/v1/calibrations", (200, page(CALIBRATION)), Page,
        params={"building_id": "lab", "camera_id": "vivo-y3"},
    ),
    "create_key": Case(
        lambda c: c.create_key("app", ["locate", "survey"]), "POST", "/v1/keys", (201, CREATED_KEY),
        CreatedKey, body={"name": "app", "scopes": ["locate", "survey"]},
    ),
    "list_keys": Case(lambda c: c.list_keys(), "GET", "/v1/keys", (200, page(KEY)), Page),
    "revoke_key": Case(
        lambda c: c.revoke_key("key-1"), "DELETE", "/v1/keys/key-1", (204, None), None
    ),
    "locate": Case(
        lambda c: c.locate(LOCATE_BODY), "POST", "/v1/locate", (200, FIX), LocateResponse,
        body=LOCATE_BODY,
    ),
    "create_track": Case(
        lambda c: c.create_track("lab", "cam-1", device_id="phone-1"), "POST", "/v1/tracks",
        (201, TRACK), Track, body={"building_id": "lab", "camera_id": "cam-1", "device_id": "phone-1"},
    ),
    "post_track_epoch": Case(
        lambda c: c.post_track_epoch(TRACK_ID, TrackEpoch.model_validate(EPOCH)), "POST",
        f"/v1/tracks/{TRACK_ID}/epochs", (200, EPOCH_RESULT), TrackEpochResult, body=EPOCH,
    ),
    "get_track": Case(
        lambda c: c.get_track(TRACK_ID), "GET", f"/v1/tracks/{TRACK_ID}", (200, TRACK_DETAIL),
        TrackDetail,
    ),
    "delete_track": Case(
        lambda c: c.delete_track(TRACK_ID), "DELETE", f"/v1/tracks/{TRACK_ID}", (204, None), None
    ),
    "erase_device": Case(
        lambda c: c.erase_device("phone-1"), "DELETE", "/v1/devices/phone-1/fixes",
        (200, {"device_id": "phone-1", "deleted": 3, "tracks_deleted": 1}), DeviceErased,
    ),
    "check_survey": Case(
        lambda c: c.check_survey("lab", receiver_height_m=1.2), "GET", "/v1/buildings/lab/survey:check",
        (200, SURVEY_CHECK), SurveyCheck, params={"receiver_height_m": "1.2"},
    ),
    "export_lamps": Case(
        lambda c: c.export_lamps("lab", format="geojson", crs="wgs84"), "GET",
        "/v1/buildings/lab/lamps:export", (200, {"type": "FeatureCollection", "features": []}), str,
        params={"format": "geojson", "crs": "wgs84"},
    ),
    "set_georeference": Case(
        lambda c: c.set_georeference("lab", GEOREFERENCE, if_match='"7"'), "PUT",
        "/v1/buildings/lab/georeference", (200, GEOREFERENCE_RESULT), GeoreferenceResult,
        body=GEOREFERENCE, headers={"If-Match": '"7"'},
    ),
    "try_georeference": Case(
        lambda c: c.try_georeference("lab", local=[{"x": 1, "y": 2, "z": 3}]), "POST",
        "/v1/buildings/lab/georeference:test", (200, GEOREFERENCE_TEST),
        GeoreferenceTestResult, body={"local": [{"x": 1, "y": 2, "z": 3}], "wgs84": []},
    ),
    "fit_rss_model": Case(
        lambda c: c.fit_rss_model("lab", "L-017", RSS_ROWS, validation_rows=RSS_ROWS[:1],
                                  fixed={"receiver_exponent": 1.0}, if_match='"7"'),
        "POST", "/v1/buildings/lab/lamps/L-017/rss-model:fit", (200, RSS_FIT), RssFitReport,
        body={"form": "optical", "rows": RSS_ROWS, "validation_rows": RSS_ROWS[:1], "apply": True,
              "include_rows": True, "fixed": {"receiver_exponent": 1.0}},
        headers={"If-Match": '"7"'},
    ),
    "request_json": Case(
        lambda c: c.request_json("get", "/v1/health", params={"deep": 1}), "GET", "/v1/health",
        (200, {"status": "ok"}), dict, params={"deep": "1"},
    ),
}  # fmt: skip


@pytest.mark.parametrize("name", CASES)
def test_request_shape_and_answer(name: str, fake, onelamp: OneLampClient) -> None:
    case = CASES[name]
    status, answer = case.answer
    fake.reply(status, answer, headers={"ETag": ETAG} if answer is not None else None)

    result = case.invoke(onelamp)

    request = fake.last
    assert (request.method, request.url.path) == (case.method, case.path)
    assert dict(request.url.params) == case.params
    assert request.headers["X-API-Key"] == "sk-test"
    for header, value in case.headers.items():
        assert request.headers[header] == value
    if case.method in ("PUT", "PATCH", "DELETE") and name not in UNVERSIONED:
        assert "If-Match" in request.headers
    assert "Idempotency-Key" not in request.headers
    if case.body is None:
        assert request.content == b""
    else:
        assert request.headers["Content-Type"] == "application/json"
        assert json.loads(request.content) == case.body
    if case.returns is None:
        assert result is None
    else:
        assert isinstance(result, case.returns)
    if isinstance(result, Building | Level | Lamp | Camera | TaggedResponse):
        assert result.etag == ETAG
        assert "etag" not in result.model_dump()


def test_every_public_method_has_a_request_case() -> None:
    """A new endpoint method needs a row in CASES (or one of the dedicated tests below)."""
    # Multipart uploads: test_client_survey.py, test_client_row_time.py.
    # Multipart epochs with frames: test_client_tracks.py.
    dedicated = {
        "locate_frame", "close", "calibrate_camera", "calibrate_row_time", "post_track_frames"
    }  # fmt: skip
    public = {
        name
        for name in dir(OneLampClient)
        if not name.startswith("_") and callable(getattr(OneLampClient, name))
        and not name.startswith("iter_")
    }  # fmt: skip
    assert public - dedicated == set(CASES)


def test_resources_parse_every_field_and_ignore_unknown_ones(fake, onelamp) -> None:
    fake.reply(200, {**LAMP, "installed_by": "future field"}, headers={"ETag": ETAG})
    lamp = onelamp.get_lamp("lab", "L-017")
    assert lamp.modulation.scheme == "itf" and lamp.modulation.code == "47"
    assert lamp.beacon is not None and lamp.beacon.offset_m.x == 0.085
    assert lamp.rss_model is not None and lamp.rss_model.form == "electrical"
    assert (lamp.version, lamp.building_id, lamp.updated_at.year) == (7, "lab", 2026)
    assert lamp.to_body() == LAMP_BODY


def test_locate_response_parses_the_contract_example(fake, onelamp) -> None:
    fake.reply(200, FIX)
    fix = onelamp.locate(LocateRequest.model_validate(LOCATE_BODY))
    assert fake.last_json() == {k: v for k, v in LOCATE_BODY.items() if v is not None}
    assert (fix.position.x, fix.position.frame, fix.algorithm) == (
        0.512,
        "building:lab",
        "beacon-linear",
    )
    assert fix.accuracy is not None and fix.accuracy.horizontal_m == 0.012
    assert fix.covariance is not None and len(fix.covariance.matrix) == 3
    assert fix.estimates[0].algorithm == "ellipse-pinhole"
    assert fix.lamps[0].decode_score == 0.98
    assert fix.timing_ms["total"] == 24.9 and fix.request_id == "req-1"


def test_key_secret_and_list(fake, onelamp) -> None:
    fake.reply(201, CREATED_KEY)
    assert onelamp.create_key("app", ["locate"]).secret == "sk-live-123"
    fake.reply(200, page(KEY, {**KEY, "key_id": "key-2", "revoked_at": "2026-02-01T00:00:00Z"}))
    keys = onelamp.list_keys().items
    assert [type(k) for k in keys] == [ApiKey, ApiKey]
    assert keys[0].revoked_at is None and keys[1].revoked_at is not None


def test_a_building_scoped_key_sends_its_buildings(fake, onelamp) -> None:
    fake.reply(201, {**CREATED_KEY, "buildings": ["lab"]})
    created = onelamp.create_key("contractor", ["survey"], buildings=["lab"])
    assert created.buildings == ["lab"]
    sent = json.loads(fake.last.content)
    assert sent == {"name": "contractor", "scopes": ["survey"], "buildings": ["lab"]}
    fake.reply(201, CREATED_KEY)
    assert onelamp.create_key("app", ["locate"]).buildings is None
    assert "buildings" not in json.loads(fake.last.content)


def test_iterators_walk_every_page(fake, onelamp) -> None:
    lamps = [{**LAMP, "lamp_id": f"L-{i}"} for i in range(5)]
    fake.reply(200, page(*lamps[:2], total=5)).reply(200, page(*lamps[2:4], total=5))
    fake.reply(200, page(lamps[4], total=5))
    assert [lamp.lamp_id for lamp in onelamp.iter_lamps("lab", page_size=2)] == [
        f"L-{i}" for i in range(5)
    ]
    offsets = [(r.url.params["limit"], r.url.params["offset"]) for r in fake.requests]
    assert offsets == [("2", "0"), ("2", "2"), ("2", "4")]


def test_iterator_stops_on_an_empty_page_even_if_total_says_more(fake, onelamp) -> None:
    fake.reply(200, page(BUILDING, total=10)).reply(200, page(total=10))
    assert len(list(onelamp.iter_buildings())) == 1
    assert len(fake.requests) == 2


def test_iter_calibrations_passes_filters_to_every_page(fake, onelamp) -> None:
    fake.reply(200, page(CALIBRATION, total=1))
    assert [c.calibration_id for c in onelamp.iter_calibrations(lamp_id="L-017")] == ["cal-1"]
    assert fake.last.url.params["lamp_id"] == "L-017"
    assert "building_id" not in fake.last.url.params


def test_ids_are_percent_encoded_in_paths(fake, onelamp) -> None:
    fake.reply(200, LAMP)
    onelamp.get_lamp("lab", "L:017/x")
    assert fake.last.url.raw_path == b"/v1/buildings/lab/lamps/L%3A017%2Fx"
    with pytest.raises(ValueError):
        onelamp.get_lamp("lab", "..")


def test_no_api_key_sends_no_header_and_user_agent_is_set(fake) -> None:
    with OneLampClient(
        "http://onelamp.test/", transport=httpx.MockTransport(fake), user_agent="ua/1"
    ) as c:
        fake.reply(200, BUILDING)
        c.get_building("lab")
    assert "X-API-Key" not in fake.last.headers
    assert fake.last.headers["User-Agent"] == "ua/1"
    assert str(fake.last.url) == "http://onelamp.test/v1/buildings/lab"


def test_base_url_with_a_path_prefix_is_kept(fake) -> None:
    with OneLampClient("http://gw.test/onelamp", transport=httpx.MockTransport(fake)) as c:
        fake.reply(200, BUILDING)
        c.get_building("lab")
    assert fake.last.url.path == "/onelamp/v1/buildings/lab"


def test_idempotency_key_is_sent_on_creates(fake, onelamp) -> None:
    fake.reply(201, BUILDING)
    onelamp.create_building("lab", "Lab", idempotency_key="create-lab-1")
    assert fake.last.headers["Idempotency-Key"] == "create-lab-1"


# --- bulk import ------------------------------------------------------------------------------


CSV = "lamp_id,level,x,y,z,scheme,frequency_hz,duty\nL-1,0,0,0,2,pwm,2000,0.5\n"


def test_import_csv_text(fake, onelamp) -> None:
    fake.reply(200, REPORT)
    report = onelamp.import_lamps("lab", CSV)
    assert fake.last.headers["Content-Type"] == "text/csv"
    assert fake.last.content.decode() == CSV
    assert fake.last.url.params["mode"] == "create"
    assert report.created == 1 and report.rows[0].status == "created"


def test_import_files_by_extension(fake, onelamp, tmp_path: Path) -> None:
    fake.reply(200, REPORT)
    csv_file = tmp_path / "lamps.CSV"
    csv_file.write_text(CSV)
    onelamp.import_lamps("lab", csv_file)
    assert fake.last.headers["Content-Type"] == "text/csv"

    scenario = tmp_path / "scenario.json"  # a data set's scenario.json holds them under "lamps"
    scenario.write_text(json.dumps({"format": "onelamp-dataset/1", "lamps": [LAMP_BODY]}))
    onelamp.import_lamps("lab", scenario)
    assert fake.last_json() == [LAMP_BODY]

    plain = tmp_path / "lamps.json"
    plain.write_text(json.dumps([LAMP_BODY, LAMP_BODY]))
    onelamp.import_lamps("lab", plain)
    assert len(fake.last_json()) == 2

    with pytest.raises(ValueError, match=r"\.json or \.csv"):
        onelamp.import_lamps("lab", tmp_path / "lamps.yaml")


# --- multipart --------------------------------------------------------------------------------


def multipart_parts(request: httpx.Request) -> dict[str, email.message.EmailMessage]:
    head = f"Content-Type: {request.headers['Content-Type']}\r\n\r\n".encode()
    message = email.message_from_bytes(head + request.content, policy=email.policy.HTTP)
    assert message.is_multipart()
    return {
        part.get_param("name", header="content-disposition"): part for part in message.iter_parts()
    }  # type: ignore[attr-defined]


JPEG = b"\xff\xd8\xff\xe0" + b"\x00" * 16
PNG = b"\x89PNG\r\n\x1a\n" + b"\x00" * 16
WEBP = b"RIFF\x10\x00\x00\x00WEBPVP8 " + b"\x00" * 8


FRAME_META = {
    "building_id": "lab",
    "camera_id": "vivo-y3",
    "algorithm": "auto",
    "rss": 1.2e-6,
    "lamp_hint": "L-017",
}


@pytest.mark.parametrize(
    ("image", "expected_type"), [(JPEG, "image/jpeg"), (PNG, "image/png"), (WEBP, "image/webp")]
)
def test_locate_frame_sends_the_image_as_the_body(fake, onelamp, image, expected_type) -> None:
    fake.reply(200, FIX)
    meta = FrameMeta(building_id="lab", camera_id="vivo-y3", rss=1.2e-6, lamp_hint="L-017")
    fix = onelamp.locate_frame(image, meta)
    assert isinstance(fix, LocateResponse)
    request = fake.last
    assert (request.method, request.url.path) == ("POST", "/v1/locate/frame")
    assert request.headers["Content-Type"] == expected_type
    assert request.content == image
    assert json.loads(request.headers["X-Frame-Meta"]) == FRAME_META


@pytest.mark.parametrize(
    ("image", "expected_type", "multipart"),
    [
        (JPEG, "image/jpeg", True),
        (PNG, "image/png", True),
        (b"????", "application/octet-stream", False),  # no body form for it: multipart
    ],
)
def test_locate_frame_sends_image_and_meta_parts(
    fake, onelamp, image, expected_type, multipart
) -> None:
    fake.reply(200, FIX)
    meta = FrameMeta(building_id="lab", camera_id="vivo-y3", rss=1.2e-6, lamp_hint="L-017")
    fix = onelamp.locate_frame(image, meta, multipart=multipart)
    assert isinstance(fix, LocateResponse)
    request = fake.last
    assert (request.method, request.url.path) == ("POST", "/v1/locate/frame")
    assert request.headers["Content-Type"].startswith("multipart/form-data; boundary=")
    assert "X-Frame-Meta" not in request.headers
    parts = multipart_parts(request)
    assert set(parts) == {"image", "meta"}
    assert parts["image"].get_content_type() == expected_type
    assert parts["image"].get_payload(decode=True) == image
    assert json.loads(parts["meta"].get_content()) == FRAME_META


def test_locate_frame_from_a_path_uses_its_name_and_an_explicit_type(
    fake, onelamp, tmp_path
) -> None:
    frame = tmp_path / "000123.png"
    frame.write_bytes(b"not really a png")
    fake.reply(200, FIX)
    onelamp.locate_frame(frame, {"building_id": "lab", "camera_id": "vivo-y3"})
    assert fake.last.headers["Content-Type"] == "image/png"
    onelamp.locate_frame(frame, {"building_id": "lab", "camera_id": "vivo-y3"}, multipart=True)
    image = multipart_parts(fake.last)["image"]
    assert image.get_filename() == "000123.png" and image.get_content_type() == "image/png"

    onelamp.locate_frame(
        JPEG, {"building_id": "lab", "camera_id": "c"}, content_type="image/x-test"
    )
    assert multipart_parts(fake.last)["image"].get_content_type() == "image/x-test"


def test_add_reference_with_an_image_is_multipart(fake, onelamp) -> None:
    fake.reply(201, REFERENCE)
    reference = {"camera_id": "vivo-y3", "receiver_position": {"x": 0.2, "y": 0.3, "z": 0.0}}
    result = onelamp.add_reference("lab", "L-017", reference, image=JPEG)
    assert isinstance(result, Reference) and result.reference_id == "ref-1"
    parts = multipart_parts(fake.last)
    assert json.loads(parts["meta"].get_content()) == reference
    assert fake.last.url.path == "/v1/buildings/lab/lamps/L-017/references"


def test_inline_camera_in_a_locate_request_goes_without_read_only_fields(fake, onelamp) -> None:
    fake.reply(200, FIX)
    camera = Camera.from_api(CAMERA, etag=ETAG)
    request = LocateRequest(
        building_id="lab",
        camera=camera,
        observations=[Observation(lamp_id="L-017", center_px=(1.0, 2.0))],
        orientation={"quaternion": [1.0, 0.0, 0.0, 0.0]},
    )
    onelamp.locate(request)
    sent = fake.last_json()
    assert sent["camera"] == CAMERA_BODY
    assert sent["orientation"] == {"quaternion": [1.0, 0.0, 0.0, 0.0]}
