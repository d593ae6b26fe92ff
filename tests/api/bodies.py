"""Request bodies shared by the API tests: a small lab with one lamp of each scheme."""

from __future__ import annotations

import copy
from typing import Any

BUILDING = {"building_id": "lab", "name": "Lab"}
LEVEL = {"ordinal": 0, "short_name": "G", "elevation_m": 0.0}

ITF_LAMP: dict[str, Any] = {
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

PWM_LAMP: dict[str, Any] = {
    "lamp_id": "L-020",
    "level": 0,
    "position": {"x": 3.0, "y": 0.5, "z": 1.8},
    "diameter_m": 0.174,
    "modulation": {"scheme": "pwm", "frequency_hz": 2000, "duty": 0.5},
}

CAMERA: dict[str, Any] = {
    "camera_id": "vivo-y3",
    "width": 4160,
    "height": 3120,
    "fx": 3571.0,
    "fy": 3571.0,
    "cx": 2079.5,
    "cy": 1559.5,
    "distortion": [0, 0, 0, 0, 0],
    "row_time_s": 1e-5,
    "exposure_s": 8e-5,
    "rolling_axis": "rows",
}

# The example references of docs/api.md#references-and-calibrations: the ITF lamp seen from 2 m below.
REFERENCES = [
    {
        "receiver_position": {"x": 0.2, "y": 0.3, "z": 0.0},
        "center_px": [2615.6, 1917.1],
        "beacon_px": [2767.4, 1917.1],
    },
    {
        "receiver_position": {"x": 0.8, "y": 0.7, "z": 0.0},
        "center_px": [1544.4, 1202.9],
        "beacon_px": [1696.1, 1202.9],
    },
    {
        "receiver_position": {"x": 0.8, "y": 0.7, "z": 0.0},
        "center_px": [1722.9, 2095.6],
        "beacon_px": [1722.9, 1943.9],
    },
]


def lamp(**changes: Any) -> dict[str, Any]:
    body = copy.deepcopy(ITF_LAMP)
    body.update(changes)
    return body


def make_lab(
    client: Any, *, lamps: tuple[dict[str, Any], ...] = (ITF_LAMP, PWM_LAMP), camera: bool = True
) -> None:
    assert client.post("/v1/buildings", json=BUILDING).status_code == 201
    assert client.post("/v1/buildings/lab/levels", json=LEVEL).status_code == 201
    for body in lamps:
        r = client.post("/v1/buildings/lab/lamps", json=body)
        assert r.status_code == 201, r.text
    if camera:
        r = client.post("/v1/cameras", json=CAMERA)
        assert r.status_code == 201, r.text


def assert_problem(response: Any, status: int, slug: str | None = None) -> dict[str, Any]:
    assert response.status_code == status, response.text
    assert response.headers["content-type"].startswith("application/problem+json")
    body = response.json()
    assert body["status"] == status
    assert body["type"].startswith("/problems/")
    assert body["title"] and body["detail"]
    assert body["request_id"]
    if slug is not None:
        assert body["type"] == f"/problems/{slug}", body
    assert "Traceback" not in response.text
    return body
