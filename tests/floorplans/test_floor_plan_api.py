"""A level's floor-plan image and its placement by control points: storage, limits, the fit
and its residuals, If-Match, and the survey scope."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from server.app import create_app
from server.floorplans.schemas import FloorPlanControlPoint
from server.floorplans.service import fit_placement
from server.settings import Settings
from tests.api.bodies import BUILDING, LEVEL, assert_problem
from tests.conftest import ADMIN_KEY

BASE = "/v1/buildings/lab/levels/0/floor-plan"


def _png(width: int = 400, height: int = 300) -> bytes:
    img = np.full((height, width, 3), 255, np.uint8)
    cv2.rectangle(img, (50, 40), (120, 90), (0, 0, 255), -1)
    ok, buf = cv2.imencode(".png", img)
    assert ok
    return buf.tobytes()


def _setup(client) -> None:
    assert client.post("/v1/buildings", json=BUILDING).status_code == 201
    assert client.post("/v1/buildings/lab/levels", json=LEVEL).status_code == 201


def _put_image(client, data: bytes, media: str = "image/png", **headers: str):
    return client.put(f"{BASE}/image", content=data, headers={"Content-Type": media, **headers})


def _points(transform, pixels) -> list[dict]:
    return [{"pixel": list(p), "position": list(transform(*p))} for p in pixels]


def _similarity(u: float, v: float) -> tuple[float, float]:
    # 2 cm per pixel, the image turned 30 degrees, its corner at (3, 12) m; v runs down.
    s, a = 0.02, math.radians(30)
    return (
        3 + s * (math.cos(a) * u + math.sin(a) * v),
        12 + s * (math.sin(a) * u - math.cos(a) * v),
    )


def test_upload_read_place_and_delete(client) -> None:
    _setup(client)
    data = _png()
    r = _put_image(client, data)
    assert r.status_code == 201, r.text
    out = r.json()
    assert (out["width_px"], out["height_px"], out["media_type"]) == (400, 300, "image/png")
    assert out["bytes"] == len(data) and out["fit"] is None and out["control_points"] == []
    tag = r.headers["ETag"]
    img = client.get(f"{BASE}/image")
    assert img.status_code == 200 and img.content == data
    assert img.headers["content-type"] == "image/png"

    # Two points fix a similarity exactly: the fit is the transform, no residual to show.
    body = {"control_points": _points(_similarity, [(0, 0), (400, 300)])}
    assert_problem(client.put(f"{BASE}/placement", json=body), 428)
    r = client.put(f"{BASE}/placement", json=body, headers={"If-Match": tag})
    assert r.status_code == 200, r.text
    fit = r.json()["fit"]
    assert fit["model"] == "similarity" and fit["redundancy"] == 0
    assert fit["scale_m_per_px"] == pytest.approx([0.02, 0.02])
    assert fit["rotation_deg"] == pytest.approx(30)
    m = np.array(fit["matrix"])
    assert m @ [120, 90, 1] == pytest.approx(_similarity(120, 90))
    assert max(fit["residuals_m"]) < 1e-9
    assert client.get(BASE).json()["fit"] == fit  # stored, and fitted again on read
    assert_problem(client.put(f"{BASE}/placement", json=body, headers={"If-Match": tag}), 412)

    assert_problem(client.delete(BASE, headers={"If-Match": tag}), 412)
    assert client.delete(BASE, headers={"If-Match": r.headers["ETag"]}).status_code == 204
    assert_problem(client.get(BASE), 404)
    assert_problem(client.get(f"{BASE}/image"), 404)


def test_a_new_image_replaces_the_old_and_drops_its_points(client) -> None:
    _setup(client)
    tag = _put_image(client, _png()).headers["ETag"]
    body = {"control_points": _points(_similarity, [(0, 0), (400, 300)])}
    tag = client.put(f"{BASE}/placement", json=body, headers={"If-Match": tag}).headers["ETag"]
    assert_problem(_put_image(client, _png(200, 100)), 428)
    r = _put_image(client, _png(200, 100), **{"If-Match": tag})
    assert r.status_code == 200, r.text
    assert r.json()["width_px"] == 200 and r.json()["fit"] is None


def test_more_points_are_averaged_and_each_residual_shown(client) -> None:
    _setup(client)
    tag = _put_image(client, _png()).headers["ETag"]
    pixels = [(0, 0), (400, 0), (400, 300), (0, 300), (200, 150)]
    points = _points(_similarity, pixels)
    points[4]["position"][0] += 0.10  # one point clicked 10 cm off
    r = client.put(
        f"{BASE}/placement",
        json={"control_points": points, "model": "affine"},
        headers={"If-Match": tag},
    )
    assert r.status_code == 200, r.text
    fit = r.json()["fit"]
    assert fit["redundancy"] == 2 * 5 - 6
    # The wrong point stands out; the fit is still the transform to within a few cm.
    worst = int(np.argmax(fit["residuals_m"]))
    assert worst == 4 and fit["residuals_m"][4] > 0.05
    rms = math.sqrt(sum(x * x for x in fit["residuals_m"]) / 5)
    assert fit["rms_m"] == pytest.approx(rms)
    m = np.array(fit["matrix"])
    assert math.dist(m @ [120, 90, 1], _similarity(120, 90)) < 0.05


def test_points_that_do_not_place_the_image_are_refused(client) -> None:
    _setup(client)
    tag = _put_image(client, _png()).headers["ETag"]
    on_a_line = _points(_similarity, [(0, 0), (100, 100), (200, 200)])
    for body, status in (
        ({"control_points": on_a_line, "model": "affine"}, 422),
        ({"control_points": on_a_line[:2], "model": "affine"}, 422),  # too few for affine
        ({"control_points": _points(_similarity, [(10, 10), (10, 10)])}, 422),
        ({"control_points": _points(_similarity, [(0, 0), (401, 300)])}, 422),  # off the image
        ({"control_points": on_a_line[:1]}, 422),
        ({"control_points": [{"pixel": [0, 0], "position": [1e9, 0]}] * 2}, 422),
    ):
        r = client.put(f"{BASE}/placement", json=body, headers={"If-Match": tag})
        assert_problem(r, status)
    assert client.get(BASE).json()["fit"] is None  # nothing was kept


def test_uploads_within_limits_and_of_image_types_only(database_url: str) -> None:
    from fastapi.testclient import TestClient

    settings = Settings(
        database_url=database_url,
        admin_key=ADMIN_KEY,
        seed_demo=False,
        max_floor_plan_bytes=20_000,
        max_floor_plan_pixels=500 * 500,
    )
    with TestClient(create_app(settings), raise_server_exceptions=False) as client:
        client.headers["X-API-Key"] = ADMIN_KEY
        _setup(client)
        noise = np.random.default_rng(1).integers(0, 255, (300, 300, 3), dtype=np.uint8)
        big = cv2.imencode(".png", noise)[1].tobytes()
        assert len(big) > 20_000
        assert_problem(_put_image(client, big), 413)
        wide = cv2.imencode(".png", np.zeros((10, 30_000), np.uint8))[1].tobytes()
        assert_problem(_put_image(client, wide), 413)  # too many pixels, from the header
        assert_problem(_put_image(client, b"not an image at all"), 415)
        assert_problem(_put_image(client, _png(), media="text/plain"), 415)
        assert_problem(_put_image(client, _png()[:-20]), 422)  # truncated
        assert_problem(
            client.put(
                "/v1/buildings/lab/levels/7/floor-plan/image",
                content=_png(),
                headers={"Content-Type": "image/png"},
            ),
            404,
        )
        assert _put_image(client, _png()).status_code == 201


def test_floor_plans_need_the_survey_scope(client) -> None:
    _setup(client)
    r = client.post("/v1/keys", json={"name": "phone", "scopes": ["locate"]})
    secret = r.json()["secret"]
    headers = {"X-API-Key": secret, "Content-Type": "image/png"}
    assert_problem(client.put(f"{BASE}/image", content=_png(), headers=headers), 403)
    assert_problem(client.get(BASE, headers={"X-API-Key": secret}), 403)


def test_the_fit_recovers_a_known_affine_map_from_noisy_points() -> None:
    rng = np.random.default_rng(4)
    true = np.array([[0.011, 0.004, 2.0], [0.003, -0.015, 9.0]])
    pixels = rng.uniform(0, 2000, (12, 2))
    xy = pixels @ true[:, :2].T + true[:, 2] + rng.normal(0, 0.01, (12, 2))
    points = [
        FloorPlanControlPoint(pixel=list(p), position=list(q))
        for p, q in zip(pixels, xy, strict=True)
    ]
    fit = fit_placement(points, "affine")
    assert np.abs(fit.matrix - true).max() < 0.02
    assert 0.005 < fit.rms_m < 0.02  # the 1 cm noise shows in the residuals
    assert fit_placement(points, "similarity").rms_m > 5 * fit.rms_m  # a shear it cannot fit


def test_the_building_lists_its_floor_plans(client) -> None:
    _setup(client)
    assert client.post("/v1/buildings/lab/levels", json={**LEVEL, "ordinal": 1, "short_name": "1"})
    listed = client.get("/v1/buildings/lab/floor-plans")
    assert listed.status_code == 200 and listed.json() == {"items": [], "total": 0}
    for ordinal in (1, 0):
        r = client.put(
            f"/v1/buildings/lab/levels/{ordinal}/floor-plan/image",
            content=_png(100 + ordinal, 80),
            headers={"Content-Type": "image/png"},
        )
        assert r.status_code == 201, r.text
    items = client.get("/v1/buildings/lab/floor-plans").json()["items"]
    assert [(i["level"], i["width_px"]) for i in items] == [(0, 100), (1, 101)]
    # Deleting a level deletes its floor plan.
    assert client.delete("/v1/buildings/lab/levels/1", headers={"If-Match": "*"}).status_code == 204
    assert [i["level"] for i in client.get("/v1/buildings/lab/floor-plans").json()["items"]] == [0]
    assert_problem(client.get("/v1/buildings/nope/floor-plans"), 404)
