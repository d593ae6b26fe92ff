"""Lamp export (JSON, CSV, GeoJSON in the building frame or WGS84) and import of the same,
all-or-nothing with a row-by-row report."""

from __future__ import annotations

import csv
import io
import json

import pytest

from tests.api.bodies import BUILDING, ITF_LAMP, LEVEL, PWM_LAMP, assert_problem, lamp

ORIGIN = {"origin_lat": 47.3769, "origin_lon": 8.5417, "origin_alt_m": 408.0, "rotation_deg": 30.0}
SURVEYED = lamp(
    lamp_id="L-030",
    position={"x": -3.25, "y": 7.125, "z": 2.75},
    normal=[0.0, 0.6, -0.8],
    lambertian_order=None,
    half_power_semi_angle_deg=60.0,
    modulation={
        "scheme": "itf",
        "code": "0042",
        "unit_hz": 18000,
        "wide_ratio": 2,
        "quiet_units": 12,
    },
    rss_model={"form": "optical", "a": 1.5e-5, "lambertian_order": 0.9, "receiver_exponent": 1.2},
    survey={"surveyed_by": "ana", "surveyed_at": "2026-03-01T10:00:00Z", "position_sigma_m": 0.004},
)


def _lab(client, name: str = "lab", georeference: dict | None = None) -> None:
    body = {**BUILDING, "building_id": name}
    if georeference:
        body["georeference"] = georeference
    assert client.post("/v1/buildings", json=body).status_code == 201
    assert client.post(f"/v1/buildings/{name}/levels", json=LEVEL).status_code == 201


def _lamps(client, building: str) -> list[dict]:
    items = client.get(f"/v1/buildings/{building}/lamps").json()["items"]
    drop = {"building_id", "version", "updated_at"}
    return [{k: v for k, v in item.items() if k not in drop} for item in items]


def _export(client, building: str = "lab", **params: str):
    r = client.get(f"/v1/buildings/{building}/lamps:export", params=params)
    assert r.status_code == 200, r.text
    return r


@pytest.mark.parametrize(
    ("fmt", "media", "filename"),
    [
        ("json", "application/json", "lab-lamps.json"),
        ("csv", "text/csv", "lab-lamps.csv"),
        # Building-frame features are not RFC 7946 GeoJSON (WGS84 only): plain JSON.
        ("geojson", "application/json", "lab-lamps.local.json"),
    ],
)
def test_export_imports_back_unchanged(client, fmt: str, media: str, filename: str) -> None:
    _lab(client)
    r = client.post("/v1/buildings/lab/lamps:import", json=[ITF_LAMP, PWM_LAMP, SURVEYED])
    assert r.status_code == 200, r.text
    exported = _export(client, format=fmt)
    assert exported.headers["content-type"].startswith(media)
    assert f'filename="{filename}"' in exported.headers["content-disposition"]
    _lab(client, "copy")
    r = client.post(
        "/v1/buildings/copy/lamps:import",
        content=exported.content,
        headers={"Content-Type": media},
    )
    assert r.status_code == 200, r.text
    assert r.json()["created"] == 3
    assert _lamps(client, "copy") == _lamps(client, "lab")


def test_csv_export_has_the_import_columns_and_keeps_itf_leading_zeros(client) -> None:
    _lab(client)
    client.post("/v1/buildings/lab/lamps:import", json=[SURVEYED])
    rows = list(csv.DictReader(io.StringIO(_export(client, format="csv").text)))
    assert rows[0]["code"] == "0042" and rows[0]["surveyed_by"] == "ana"
    assert rows[0]["x"] == "-3.25" and rows[0]["rss_form"] == "optical"


def test_only_wgs84_features_are_served_as_geojson(client) -> None:
    # RFC 7946 section 4: GeoJSON coordinates are WGS84 lon/lat; building metres are not.
    _lab(client, georeference=ORIGIN)
    client.post("/v1/buildings/lab/lamps:import", json=[ITF_LAMP])
    local = _export(client, format="geojson", crs="local")
    assert local.headers["content-type"] == "application/json"
    assert local.json()["frame"] == "building:lab"
    wgs84 = _export(client, format="geojson", crs="wgs84")
    assert wgs84.headers["content-type"] == "application/geo+json"
    assert 'filename="lab-lamps.geojson"' in wgs84.headers["content-disposition"]
    assert "crs" not in wgs84.json()  # RFC 7946 section 4 removed the crs member


def test_geojson_in_wgs84_goes_through_the_georeference(client) -> None:
    _lab(client, georeference=ORIGIN)
    client.post("/v1/buildings/lab/lamps:import", json=[ITF_LAMP, SURVEYED])
    doc = json.loads(_export(client, format="geojson", crs="wgs84").text)
    assert doc["type"] == "FeatureCollection" and doc["frame"] == "wgs84"
    feature = doc["features"][0]
    assert feature["id"] == "L-017" and feature["geometry"]["type"] == "Point"
    lon, lat, alt = feature["geometry"]["coordinates"]
    test = client.post(
        "/v1/buildings/lab/georeference:test", json={"local": [ITF_LAMP["position"]]}
    ).json()["local_to_wgs84"][0]["wgs84"]
    # georeference:test answers at a position's precision (1e-9 degrees, 0.1 mm); the export
    # keeps full precision, so that a re-import gives the positions back to < 1 um.
    assert (lat, lon) == pytest.approx((test["lat"], test["lon"]), abs=5e-10)
    assert alt == pytest.approx(test["alt"], abs=5e-5)
    assert "position" not in feature["properties"]

    # Into another building with the same georeference: positions back to < 1 µm.
    _lab(client, "twin", georeference=ORIGIN)
    r = client.post("/v1/buildings/twin/lamps:import", json=doc)
    assert r.status_code == 200, r.text
    for a, b in zip(_lamps(client, "twin"), _lamps(client, "lab"), strict=True):
        assert [a["position"][k] for k in "xyz"] == pytest.approx(
            [b["position"][k] for k in "xyz"], abs=1e-6
        )
        assert {**a, "position": None} == {**b, "position": None}

    # Without a georeference, WGS84 rows are row errors; nothing is written.
    _lab(client, "plain")
    problem = assert_problem(
        client.post("/v1/buildings/plain/lamps:import", json=doc), 422, "import-rejected"
    )
    assert all("georeference" in row["errors"][0]["msg"] for row in problem["rows"])
    assert client.get("/v1/buildings/plain/lamps").json()["total"] == 0
    assert_problem(
        client.get(
            "/v1/buildings/plain/lamps:export", params={"format": "geojson", "crs": "wgs84"}
        ),
        422,
        "no-georeference",
    )


def test_geojson_import_reports_every_bad_feature(client) -> None:
    _lab(client)
    good = {
        "type": "Feature",
        "id": "L-1",
        "geometry": {"type": "Point", "coordinates": [1.0, 2.0, 2.8]},
        "properties": {
            "level": 0,
            "modulation": {"scheme": "pwm", "frequency_hz": 2000, "duty": 0.5},
        },
    }
    features = [
        good,
        {**good, "id": "L-2", "geometry": {"type": "Point", "coordinates": [1.0, 2.0]}},
        {**good, "id": "L-3", "geometry": {"type": "LineString", "coordinates": [[0, 0], [1, 1]]}},
        {**good, "id": "L-4", "properties": {**good["properties"], "position": {"x": 0}}},
        {**good, "id": "L-5", "properties": {**good["properties"], "level": 7}},
        "not a feature",
        {**good, "id": "L-6", "properties": {**good["properties"], "diameter_m": -1}},
    ]
    doc = {"type": "FeatureCollection", "frame": "building:lab", "features": features}
    problem = assert_problem(
        client.post("/v1/buildings/lab/lamps:import", json=doc), 422, "import-rejected"
    )
    status = [row["status"] for row in problem["rows"]]
    assert status == ["ok", "error", "error", "error", "error", "error", "error"]
    assert problem["rows"][1]["lamp_id"] == "L-2"
    assert client.get("/v1/buildings/lab/lamps").json()["total"] == 0
    bad_frame = {**doc, "frame": "EPSG:2056", "features": [good]}
    assert_problem(client.post("/v1/buildings/lab/lamps:import", json=bad_frame), 422)
    r = client.post(
        "/v1/buildings/lab/lamps:import",
        content=json.dumps({**doc, "features": [good]}),
        headers={"Content-Type": "application/geo+json"},
    )
    assert r.status_code == 200 and r.json()["created"] == 1


def test_export_validation(client) -> None:
    _lab(client)
    assert json.loads(_export(client).text) == []
    assert_problem(client.get("/v1/buildings/lab/lamps:export", params={"format": "xml"}), 422)
    assert_problem(
        client.get("/v1/buildings/lab/lamps:export", params={"format": "csv", "crs": "wgs84"}), 422
    )
    assert_problem(client.get("/v1/buildings/nope/lamps:export"), 404)
