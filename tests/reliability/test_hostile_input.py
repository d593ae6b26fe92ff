"""Regression tests for what the fuzzer and hand-made hostile inputs found (all were 5xx or
wrongly classified before the fix)."""

from __future__ import annotations

import asyncio
import logging

import pytest

from server.app import create_app
from server.observability.metrics import HTTP_REQUESTS
from tests.api.bodies import assert_problem, lamp, make_lab
from tests.conftest import ADMIN_KEY
from tests.reliability.helpers import app_client, migrate, settings_for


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


def test_a_level_ordinal_beyond_int64_is_not_found(url: str) -> None:
    # SQLite raised OverflowError (500) binding 2**63 in the path; PostgreSQL said 422.
    with app_client(url) as c:
        make_lab(c, lamps=())
        for ordinal in (2**63, -(2**63) - 1, 10**30, 201, -51):
            r = c.get(f"/v1/buildings/lab/levels/{ordinal}")
            assert_problem(r, 404, "not-found")
            r = c.delete(f"/v1/buildings/lab/levels/{ordinal}", headers={"If-Match": "*"})
            assert_problem(r, 404, "not-found")
        assert c.get("/v1/buildings/lab/levels/0").status_code == 200


def test_a_csv_field_over_the_csv_modules_limit_is_refused(url: str) -> None:
    # A field over 131,072 characters raised _csv.Error (500).
    with app_client(url) as c:
        make_lab(c, lamps=())
        csv_text = "lamp_id,level,x,y,z\n" + "L-1,0,1,1," + "1" * 140_000 + "\n"
        r = c.post("/v1/buildings/lab/lamps:import", content=csv_text,
                   headers={"Content-Type": "text/csv"})  # fmt: skip
        assert "line" in assert_problem(r, 422, "validation-error")["detail"]
        assert c.get("/v1/buildings/lab/lamps").json()["total"] == 0


def _disconnecting(app, path: str, ctype: str, first: bytes) -> list[int]:
    """Send ``first`` of a 100 kB body, then disconnect; the statuses the app answered."""
    messages = [
        {"type": "http.request", "body": first, "more_body": True},
        {"type": "http.disconnect"},
    ]
    sent: list[int] = []

    async def receive():
        return messages.pop(0) if messages else {"type": "http.disconnect"}

    async def send(message):
        if message["type"] == "http.response.start":
            sent.append(message["status"])

    headers = [(b"host", b"t"), (b"content-type", ctype.encode()),
               (b"content-length", b"100000"), (b"x-api-key", ADMIN_KEY.encode())]  # fmt: skip
    scope = {"type": "http", "asgi": {"version": "3.0"}, "http_version": "1.1",
             "method": "POST", "scheme": "http", "path": path, "raw_path": path.encode(),
             "query_string": b"", "root_path": "", "headers": headers,
             "client": ("127.0.0.1", 5555), "server": ("t", 80)}  # fmt: skip

    async def run() -> None:
        async with app.router.lifespan_context(app):
            await app(scope, receive, send)

    asyncio.run(run())
    return sent


def _served(status: str) -> float:
    """Requests the process's metrics have counted with ``status``, over every route."""
    samples = HTTP_REQUESTS.collect()[0].samples
    return sum(
        x.value for x in samples if x.name.endswith("_total") and x.labels["status"] == status
    )


@pytest.mark.parametrize(
    ("path", "ctype", "first"),
    [
        ("/v1/locate", "application/json", b'{"building_id": "lab", '),
        ("/v1/buildings/lab/lamps:import", "application/json", b"[{"),
        ("/v1/buildings", "application/json", b'{"building_id": '),
        ("/v1/locate/frame", "multipart/form-data; boundary=xyz",
         b'--xyz\r\nContent-Disposition: form-data; name="image"; filename="f.jpg"\r\n\r\n\xff'),
    ],
)  # fmt: skip
def test_a_client_leaving_mid_body_is_no_500(sqlite_url: str, caplog, path, ctype, first) -> None:
    # Logged as an unhandled 500 with two tracebacks and counted as status="500" before.
    migrate(sqlite_url)
    app = create_app(settings_for(sqlite_url))
    before = _served("500")
    with caplog.at_level(logging.INFO):
        statuses = _disconnecting(app, path, ctype, first)
    assert statuses and statuses[0] < 500, statuses
    assert not [r for r in caplog.records if r.levelno >= logging.ERROR or r.exc_info]
    assert _served("500") == before
