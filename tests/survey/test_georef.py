"""WGS84 georeference: ellipsoidal conversions, control-point fits, the georeference endpoints
and ``geo`` in the locate answer."""

from __future__ import annotations

import math

import numpy as np
import pytest

from server.positioning.georef import (
    WGS84_A,
    WGS84_B,
    Georeference,
    GeoreferenceError,
    ecef_to_enu,
    ecef_to_geodetic,
    enu_to_ecef,
    fit_control_points,
    geodetic_to_ecef,
)
from tests.api.bodies import assert_problem, make_lab

E2 = 6.69437999014e-3  # WGS84 first eccentricity squared (NIMA TR8350.2)
ZURICH = Georeference(47.3769, 8.5417, 408.0, 30.0)


def test_known_geodetic_examples() -> None:
    # pymap3d's reference point, and a published ECEF example (QZSS L6 tool's docs).
    assert geodetic_to_ecef([42, -82, 200]) == pytest.approx(
        [660675.2518247, -4700948.68316, 4245737.66222], abs=1e-5
    )
    assert geodetic_to_ecef([34.4401061, 132.4147804, 233.362]) == pytest.approx(
        [-3551876.829, 3887786.860, 3586946.387], abs=2e-3
    )
    assert geodetic_to_ecef([0, 0, 0]) == pytest.approx([WGS84_A, 0, 0], abs=1e-9)
    assert geodetic_to_ecef([90, 0, 0]) == pytest.approx([0, 0, WGS84_B], abs=1e-6)
    assert pytest.approx(6356752.314245, abs=1e-6) == WGS84_B
    assert ecef_to_geodetic([0, 0, -WGS84_B + 1]) == pytest.approx([-90, 0, -1], abs=1e-9)


def test_enu_steps_match_the_radii_of_curvature() -> None:
    """1 m north moves the latitude by 1 / M, 1 m east the longitude by 1 / (N cos lat):
    independent of the ECEF path, so a flat-earth shortcut would fail."""
    lat0, lon0, h0 = 47.3769, 8.5417, 408.0
    s2 = math.sin(math.radians(lat0)) ** 2
    M = WGS84_A * (1 - E2) / (1 - E2 * s2) ** 1.5 + h0
    N = WGS84_A / math.sqrt(1 - E2 * s2) + h0
    north = ecef_to_geodetic(enu_to_ecef([0, 1, 0], [lat0, lon0, h0]))
    east = ecef_to_geodetic(enu_to_ecef([1, 0, 0], [lat0, lon0, h0]))
    assert math.radians(north[0] - lat0) == pytest.approx(1 / M, rel=1e-6)
    assert math.radians(east[1] - lon0) == pytest.approx(
        1 / (N * math.cos(math.radians(lat0))), rel=1e-6
    )
    # pymap3d: 1000 m at azimuth 33°, elevation 70° from (42, -82, 200).
    e, n, u = 1000 * math.cos(math.radians(70)) * np.array(
        [math.sin(math.radians(33)), math.cos(math.radians(33)), 0]
    ) + [0, 0, 1000 * math.sin(math.radians(70))]
    g = ecef_to_geodetic(enu_to_ecef([e, n, u], [42, -82, 200]))
    assert g[:2] == pytest.approx([42.002582, -81.997752], abs=1e-6)
    assert g[2] == pytest.approx(1139.7018, abs=1e-3)
    back = ecef_to_enu(geodetic_to_ecef(g), [42, -82, 200])
    assert back == pytest.approx([e, n, u], abs=1e-7)


@pytest.mark.parametrize(
    "geo", [ZURICH, Georeference(-33.86, 151.21, 30, 251.3), Georeference(89.9, -170, 0, 5)]
)
def test_round_trips_below_a_millimetre(geo: Georeference) -> None:
    rng = np.random.default_rng(0)
    local = rng.uniform(-500, 500, (200, 3))
    back = geo.geodetic_to_local(geo.local_to_geodetic(local))
    assert np.abs(back - local).max() < 1e-6
    wgs = geo.local_to_geodetic(local)
    again = geo.local_to_geodetic(geo.geodetic_to_local(wgs))
    assert (
        np.abs(again[:, :2] - wgs[:, :2]).max() < 1e-11
        and np.abs(again[:, 2] - wgs[:, 2]).max() < 1e-6
    )


def test_rotation_is_the_bearing_of_plus_y_clockwise_from_north() -> None:
    geo = Georeference(47.0, 8.0, 0.0, 90.0)
    enu = geo.local_to_enu([0, 10, 0])
    assert enu == pytest.approx([10, 0, 0], abs=1e-12)  # +y points east
    assert geo.local_to_enu([10, 0, 0]) == pytest.approx([0, -10, 0], abs=1e-12)  # +x south


def test_control_points_fit_a_similarity_and_report_residuals() -> None:
    rng = np.random.default_rng(3)
    truth = Georeference(47.3769, 8.5417, 408.0, 123.4, scale=1.0002)
    local = rng.uniform(-80, 80, (6, 3))
    wgs = truth.local_to_geodetic(local)
    fit = fit_control_points(local, wgs)
    g = fit.georeference
    assert (g.origin_lat, g.origin_lon, g.origin_alt_m) == pytest.approx(
        (47.3769, 8.5417, 408.0), abs=1e-9
    )
    assert g.rotation_deg == pytest.approx(123.4, abs=1e-8) and g.scale == pytest.approx(1.0002)
    assert fit.rms_m < 1e-6
    noisy = wgs + np.column_stack([rng.normal(0, 1e-7, (6, 2)), rng.normal(0, 0.01, 6)])
    fit = fit_control_points(local, noisy, fit_scale=False)
    assert fit.georeference.scale == 1.0 and 0.001 < fit.rms_m < 0.05
    assert fit.residuals_m.shape == (6, 3)
    with pytest.raises(GeoreferenceError):
        fit_control_points(local[:2], wgs[:2])
    with pytest.raises(GeoreferenceError):
        fit_control_points(np.zeros((3, 3)), wgs[:3])


# --------------------------------------------------------------------------- API

ORIGIN = {"origin_lat": 47.3769, "origin_lon": 8.5417, "origin_alt_m": 408.0, "rotation_deg": 30.0}


def _put(client, body, tag: str | None = None):
    tag = tag or client.get("/v1/buildings/lab").headers["ETag"]
    return client.put("/v1/buildings/lab/georeference", json=body, headers={"If-Match": tag})


def test_set_georeference_from_an_origin_or_control_points(client) -> None:
    make_lab(client)
    assert_problem(client.put("/v1/buildings/lab/georeference", json=ORIGIN), 428)
    v0 = client.get("/v1/buildings/lab").json()["lamp_db_version"]
    r = _put(client, ORIGIN)
    assert r.status_code == 200, r.text
    out = r.json()
    assert out["method"] == "origin" and out["georeference"]["rotation_deg"] == 30.0
    assert r.headers["ETag"] == f'"{out["version"]}"' and out["lamp_db_version"] != v0

    local = [[0, 0, 0], [20, 0, 0], [0, 30, 3], [25, 30, 0], [10, 5, 1]]
    wgs = ZURICH.local_to_geodetic(np.array(local, float))
    points = [
        {
            "local": dict(zip("xyz", p, strict=True)),
            "wgs84": {"lat": g[0], "lon": g[1], "alt": g[2]},
        }
        for p, g in zip(local, wgs, strict=True)
    ]
    r = _put(client, {"control_points": points, "fit_scale": False})
    assert r.status_code == 200, r.text
    out = r.json()
    assert out["method"] == "control-points" and out["rms_m"] < 1e-6
    assert len(out["control_points"]) == 5 and out["control_points"][0]["error_m"] < 1e-6
    stored = client.get("/v1/buildings/lab").json()["georeference"]
    assert stored["rotation_deg"] == pytest.approx(30.0, abs=1e-8)
    assert stored["origin_lat"] == pytest.approx(47.3769, abs=1e-10)

    assert_problem(_put(client, {"control_points": points[:2]}), 422)
    assert_problem(_put(client, {**ORIGIN, "control_points": points}), 422)
    same = [{**p, "local": {"x": 1, "y": 1, "z": 0}} for p in points]
    assert_problem(_put(client, {"control_points": same}), 422, "validation-error")
    assert_problem(_put(client, {"origin_lat": 91, "origin_lon": 0}), 422)
    assert_problem(_put(client, ORIGIN, tag='"999"'), 412)
    assert_problem(
        client.put("/v1/buildings/none/georeference", json=ORIGIN, headers={"If-Match": "*"}), 404
    )


def test_georeference_test_converts_both_ways(client) -> None:
    make_lab(client)
    body = {
        "local": [{"x": 1.0, "y": 2.0, "z": 3.0}],
        "wgs84": [{"lat": 47.377, "lon": 8.5418, "alt": 410}],
    }
    assert_problem(
        client.post("/v1/buildings/lab/georeference:test", json=body), 422, "no-georeference"
    )
    r = client.post("/v1/buildings/lab/georeference:test", json={**body, "georeference": ORIGIN})
    assert r.status_code == 200, r.text
    out = r.json()
    assert out["max_round_trip_m"] < 1e-6
    want = ZURICH.local_to_geodetic([1.0, 2.0, 3.0])
    got = out["local_to_wgs84"][0]["wgs84"]
    # At the precision of an answered position: 1e-9 degrees and 0.1 mm, not solver noise.
    assert [got["lat"], got["lon"]] == [round(want[0], 9), round(want[1], 9)]
    assert got["alt"] == round(want[2], 4)
    local = out["wgs84_to_local"][0]["local"]
    back = ZURICH.geodetic_to_local([47.377, 8.5418, 410])
    assert [local["x"], local["y"], local["z"]] == [round(float(v), 4) + 0.0 for v in back]
    assert client.get("/v1/buildings/lab").json()["georeference"] is None  # a candidate only
    assert_problem(client.post("/v1/buildings/lab/georeference:test", json={}), 422)
    too_many = {"local": [{"x": 0, "y": 0, "z": 0}] * 1001, "georeference": ORIGIN}
    assert_problem(client.post("/v1/buildings/lab/georeference:test", json=too_many), 422)


LOCATE = {
    "building_id": "lab",
    "camera_id": "vivo-y3",
    "observations": [
        {"lamp_id": "L-017", "center_px": [2615.15, 1916.6],
         "ellipse": {"center_px": [2615.15, 1916.6], "major_px": 249.97, "minor_px": 249.97}}
    ],
    "orientation": {"euler_deg": {"yaw": 0, "pitch": 0, "roll": 0}},
}  # fmt: skip


def test_locate_answers_in_wgs84_once_the_building_is_georeferenced(client) -> None:
    make_lab(client)
    r = client.post("/v1/locate", json=LOCATE)
    assert r.status_code == 200, r.text
    assert r.json()["geo"] is None
    tag = client.get("/v1/buildings/lab").headers["ETag"]
    # PATCH also sets it, and invalidates what locate cached.
    r = client.patch("/v1/buildings/lab", json={"georeference": ORIGIN}, headers={"If-Match": tag})
    assert r.status_code == 200, r.text
    fix = client.post("/v1/locate", json=LOCATE).json()
    p = fix["position"]
    want = ZURICH.local_to_geodetic([p["x"], p["y"], p["z"]])
    # Both are answered at 0.1 mm (1e-9 degrees is 0.11 mm of latitude).
    assert [fix["geo"]["lat"], fix["geo"]["lon"]] == pytest.approx(list(want[:2]), abs=2e-9)
    assert fix["geo"]["alt"] == pytest.approx(want[2], abs=2e-4)
    _put(client, {**ORIGIN, "rotation_deg": 120.0})
    turned = client.post("/v1/locate", json=LOCATE).json()["geo"]
    assert turned != fix["geo"]
