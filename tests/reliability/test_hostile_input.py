"""Regression tests for what the fuzzer and hand-made hostile inputs found (all were 5xx or
wrongly classified before the fix)."""

from __future__ import annotations

import pytest

from tests.api.bodies import assert_problem, lamp, make_lab
from tests.reliability.helpers import app_client, migrate


@pytest.fixture(params=["sqlite", pytest.param("postgres", marks=pytest.mark.postgres)])
def url(request: pytest.FixtureRequest) -> str:
    u: str = request.getfixturevalue("sqlite_url" if request.param == "sqlite" else "postgres_url")
    migrate(u)
    return u


def test_tiny_half_power_angle_is_a_validation_error_not_a_crash(url: str) -> None:
    # Found by schemathesis: 5e-324 degrees made ln(cos(x)) zero (ZeroDivisionError, 500).
    with app_client(url) as c:
        make_lab(c, lamps=())
        for deg in (5e-324, 1e-9, 2.0):
            body = lamp(lamp_id="L-1", half_power_semi_angle_deg=deg)
            body.pop("lambertian_order")
            assert_problem(c.post("/v1/buildings/lab/lamps", json=body), 422, "validation-error")
        body = lamp(lamp_id="L-1", half_power_semi_angle_deg=60.0)
        body.pop("lambertian_order")
        assert c.post("/v1/buildings/lab/lamps", json=body).status_code == 201


def test_nul_characters_are_refused_alike_on_both_databases(url: str) -> None:
    # PostgreSQL refuses NUL in text; that surfaced as 409 conflict (on a GET, too), and
    # SQLite stored it (201): refused alike now (issue 13), in bodies, imports and meta parts.
    with app_client(url) as c:
        r = c.post("/v1/buildings", json={"building_id": "lab", "name": "a\x00b"})
        assert "NUL" in assert_problem(r, 422, "validation-error")["detail"]
        assert c.post("/v1/buildings", json={"building_id": "lab", "name": "ab"}).status_code == 201
        r = c.patch("/v1/buildings/lab", json={"name": "x\x00"}, headers={"If-Match": "*"})
        assert_problem(r, 422, "validation-error")
        r = c.post("/v1/keys", json={"name": "\x00", "scopes": ["locate"]})
        assert_problem(r, 422, "validation-error")
        r = c.get("/v1/buildings/la%00b")
        assert r.status_code in (404, 422), r.text
        r = c.get("/v1/calibrations", params={"lamp_id": "a\x00b"})
        assert r.status_code in (200, 422), r.text


def test_deeply_nested_json_is_refused_cleanly(url: str) -> None:
    # Found by hand: an import body of nested brackets raised RecursionError (500).
    with app_client(url) as c:
        make_lab(c, lamps=())
        deep = "[" * 200_000 + "]" * 200_000
        r = c.post(
            "/v1/buildings/lab/lamps:import",
            content=deep[:900_000],
            headers={"Content-Type": "application/json"},
        )
        assert_problem(r, 422, "validation-error")
        r = c.post(
            "/v1/locate", content=deep[:900_000], headers={"Content-Type": "application/json"}
        )
        assert r.status_code in (400, 422)
        assert_problem(r, r.status_code)


def test_validation_messages_carry_no_python_reprs(url: str) -> None:
    with app_client(url) as c:
        make_lab(c)
        r = c.post(
            "/v1/buildings/lab/lamps/L-017/references",
            files={"image": ("x.png", b"not an image", "image/png")},
            data={"meta": "{"},
        )
        assert r.status_code < 500
        assert "<class" not in r.text


def test_size_and_media_limits(url: str) -> None:
    with app_client(url) as c:
        r = c.post(
            "/v1/buildings",
            content=b"{}",
            headers={"Content-Type": "application/json", "Content-Length": str(10**9)},
        )
        assert_problem(r, 413, "payload-too-large")
        r = c.post("/v1/buildings", content=b"<x/>", headers={"Content-Type": "application/xml"})
        assert_problem(r, 415, "unsupported-media-type")
        obs = {"lamp_id": "L-017", "center_px": [1.0, 2.0]}
        body = {"building_id": "lab", "camera_id": "c", "observations": [obs] * 65}
        assert_problem(c.post("/v1/locate", json=body), 422)
