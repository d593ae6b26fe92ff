"""Idempotency-Key on admin POSTs and bulk import: a retry never creates a duplicate."""

from __future__ import annotations

import threading
import time
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import pytest
from sqlalchemy import create_engine, text
from sqlalchemy.exc import OperationalError

from server.buildings import service
from server.services import idempotency as svc
from tests.api.bodies import PWM_LAMP, REFERENCES, assert_problem, lamp, make_lab
from tests.reliability.helpers import app_client, migrate, new_key


@pytest.fixture(params=["sqlite", pytest.param("postgres", marks=pytest.mark.postgres)])
def url(request: pytest.FixtureRequest) -> str:
    u: str = request.getfixturevalue("sqlite_url" if request.param == "sqlite" else "postgres_url")
    migrate(u)
    return u


def _sql(url: str, query: str, **params: Any) -> list[Any]:
    engine = create_engine(url)
    try:
        with engine.begin() as conn:
            result = conn.execute(text(query), params)
            return list(result) if result.returns_rows else []
    finally:
        engine.dispose()


def test_retried_create_is_replayed_not_repeated(url: str) -> None:
    with app_client(url) as c:
        h = {"Idempotency-Key": "create-lab-1"}
        first = c.post("/v1/buildings", json={"building_id": "lab", "name": "Lab"}, headers=h)
        assert first.status_code == 201, first.text
        again = c.post("/v1/buildings", json={"building_id": "lab", "name": "Lab"}, headers=h)
        assert again.status_code == 201, again.text
        assert again.json() == first.json()
        assert again.headers["Idempotent-Replayed"] == "true"
        assert again.headers["ETag"] == first.headers["ETag"]
        assert again.headers["Location"] == first.headers["Location"]
        assert "Idempotent-Replayed" not in first.headers
        assert c.get("/v1/buildings").json()["total"] == 1
        # The same key with another body is refused, and changes nothing.
        other = c.post("/v1/buildings", json={"building_id": "lab2", "name": "X"}, headers=h)
        assert_problem(other, 422, "idempotency-key-reused")
        assert c.get("/v1/buildings").json()["total"] == 1
        # Keys are per principal: another API key's same Idempotency-Key is its own.
        _, survey = new_key(c, "survey")
        r = c.post(
            "/v1/buildings",
            json={"building_id": "lab2", "name": "X"},
            headers={**h, "X-API-Key": survey},
        )
        assert r.status_code == 201 and "Idempotent-Replayed" not in r.headers


def test_bulk_import_and_calibration_retries(url: str) -> None:
    with app_client(url) as c:
        make_lab(c, lamps=())
        rows = [lamp(lamp_id=f"L-{i}") for i in range(5)] + [PWM_LAMP]
        h = {"Idempotency-Key": "import-0001"}
        first = c.post("/v1/buildings/lab/lamps:import", json=rows, headers=h)
        assert first.status_code == 200, first.text
        again = c.post("/v1/buildings/lab/lamps:import", json=rows, headers=h)
        assert again.status_code == 200 and again.json() == first.json()
        assert c.get("/v1/buildings/lab/lamps").json()["total"] == 6
        # A CSV body with the same key is another request.
        csv = "lamp_id,level,x,y,z,diameter_m,scheme,frequency_hz,duty\nL-9,0,1,2,2.8,0.15,pwm,3000,0.5\n"
        r = c.post(
            "/v1/buildings/lab/lamps:import",
            content=csv,
            headers={**h, "Content-Type": "text/csv"},
        )
        assert_problem(r, 422, "idempotency-key-reused")

        c.post("/v1/buildings/lab/lamps", json=lamp(lamp_id="L-017"))
        cal = {
            "building_id": "lab",
            "lamp_id": "L-017",
            "camera_id": "vivo-y3",
            "references": REFERENCES,
        }
        hc = {"Idempotency-Key": "cal-1"}
        one = c.post("/v1/calibrations", json=cal, headers=hc)
        assert one.status_code == 201, one.text
        two = c.post("/v1/calibrations", json=cal, headers=hc)
        assert two.json()["calibration_id"] == one.json()["calibration_id"]
        assert c.get("/v1/calibrations").json()["total"] == 1

        # Past the retention window the key is free again (the record is replaced).
        _sql(url, "UPDATE idempotency_records SET expires_at = :t", t="2000-01-01T00:00:00+00:00")
        three = c.post("/v1/calibrations", json=cal, headers=hc)
        assert three.status_code == 201 and "Idempotent-Replayed" not in three.headers
        assert c.get("/v1/calibrations").json()["total"] == 2


def test_a_failed_attempt_releases_the_key(url: str) -> None:
    with app_client(url) as c:
        h = {"Idempotency-Key": "retry-after-fix"}
        bad = c.post("/v1/buildings", json={"building_id": "lab"}, headers=h)
        assert_problem(bad, 422, "validation-error")
        good = c.post("/v1/buildings", json={"building_id": "lab", "name": "Lab"}, headers=h)
        assert good.status_code == 201 and "Idempotent-Replayed" not in good.headers


def test_new_key_secret_is_never_stored_nor_replayed(url: str) -> None:
    with app_client(url) as c:
        h = {"Idempotency-Key": "key-1"}
        first = c.post("/v1/keys", json={"name": "app", "scopes": ["locate"]}, headers=h)
        assert first.status_code == 201
        secret = first.json()["secret"]
        again = c.post("/v1/keys", json={"name": "app", "scopes": ["locate"]}, headers=h)
        assert_problem(again, 409, "idempotency-not-replayable")
        assert c.get("/v1/keys").json()["total"] == 1
        dump = " ".join(
            str(v) for row in _sql(url, "SELECT * FROM idempotency_records") for v in row
        )
        assert secret not in dump and secret.split(".")[-1] not in dump


def test_concurrent_attempts_run_once(url: str, monkeypatch) -> None:
    entered, release = threading.Event(), threading.Event()
    original = service.create_building

    def slow(*args: Any, **kwargs: Any) -> Any:
        entered.set()
        assert release.wait(10)
        return original(*args, **kwargs)

    monkeypatch.setattr(service, "create_building", slow)
    with app_client(url) as c:
        h = {"Idempotency-Key": "race-1"}
        body = {"building_id": "lab", "name": "Lab"}
        with ThreadPoolExecutor(1) as pool:
            first = pool.submit(c.post, "/v1/buildings", json=body, headers=h)
            assert entered.wait(10)
            second = c.post("/v1/buildings", json=body, headers=h)
            assert_problem(second, 409, "idempotency-in-progress")
            assert second.headers["Retry-After"] == "1"
            release.set()
            assert first.result(timeout=20).status_code == 201
        third = c.post("/v1/buildings", json=body, headers=h)
        assert third.status_code == 201 and third.headers["Idempotent-Replayed"] == "true"
        assert c.get("/v1/buildings").json()["total"] == 1


def test_abandoned_reservation_is_taken_over_and_the_old_attempt_cannot_commit(url: str) -> None:
    with app_client(url, idempotency_lease_s=1) as c:
        factory = c.app.state.session_factory
        kwargs = {
            "principal": "bootstrap-admin",
            "idem_key": "stuck-1",
            "method": "POST",
            "path": "/v1/buildings",
            "retention_s": 3600,
            "lease_s": 1,
        }
        import json as _json

        raw = _json.dumps({"building_id": "lab", "name": "Lab"}).encode()
        digest = svc.request_hash("POST", "/v1/buildings", "", "application/json", raw)
        old = svc.begin(factory, request_hash_=digest, **kwargs)  # a worker that then died
        assert old.kind == "proceed"
        h = {"Idempotency-Key": "stuck-1", "Content-Type": "application/json"}
        r = c.post("/v1/buildings", content=raw, headers=h)
        assert_problem(r, 409, "idempotency-in-progress")
        time.sleep(1.2)
        r = c.post("/v1/buildings", content=raw, headers=h)
        assert r.status_code == 201, r.text
        with factory() as session, pytest.raises(Exception, match="taken over"):
            svc.mark_committed(session, old.reservation)


def test_lost_response_is_not_rerun(url: str, monkeypatch) -> None:
    def fail(*args: Any, **kwargs: Any) -> None:
        raise OperationalError("store", {}, Exception("connection lost"))

    with app_client(url) as c:
        monkeypatch.setattr(svc, "complete", fail)
        h = {"Idempotency-Key": "lost-1"}
        body = {"building_id": "lab", "name": "Lab"}
        assert c.post("/v1/buildings", json=body, headers=h).status_code == 201
        monkeypatch.undo()
        r = c.post("/v1/buildings", json=body, headers=h)
        assert_problem(r, 409, "idempotency-response-lost")
        assert c.get("/v1/buildings").json()["total"] == 1


def test_invalid_idempotency_key_is_refused(url: str) -> None:
    with app_client(url) as c:
        r = c.post(
            "/v1/buildings",
            json={"building_id": "lab", "name": "Lab"},
            headers={"Idempotency-Key": "x" * 300},
        )
        assert_problem(r, 422, "validation-error")
        assert c.get("/v1/buildings").json()["total"] == 0
        # Locate is read-only: the header is ignored there.
        assert (
            c.post("/v1/locate", json={}, headers={"Idempotency-Key": "x" * 300}).status_code == 422
        )


def test_the_same_json_reordered_or_respaced_is_the_same_request(url: str) -> None:
    with app_client(url) as c:
        h = {"Idempotency-Key": "create-lab-canon", "Content-Type": "application/json"}
        first = c.post("/v1/buildings", content=b'{"building_id":"lab","name":"Lab"}', headers=h)
        assert first.status_code == 201, first.text
        for same in (b'{ "name" : "Lab",\n  "building_id": "lab" }', b'{"name":"Lab","building_id":"lab"}'):  # fmt: skip
            again = c.post("/v1/buildings", content=same, headers=h)
            assert again.status_code == 201, again.text
            assert again.headers["Idempotent-Replayed"] == "true"
        # A changed value is another request; so is the same JSON under another media type.
        other = c.post("/v1/buildings", content=b'{"name":"Lab ","building_id":"lab"}', headers=h)
        assert_problem(other, 422, "idempotency-key-reused")
        assert c.get("/v1/buildings").json()["total"] == 1


def test_canonical_body_keeps_bytes_it_cannot_parse() -> None:
    assert svc.canonical_body("application/json", b'{"b": [1, 2], "a": "\xc3\xa9"}') == (
        '{"a":"\u00e9","b":[1,2]}'.encode()
    )
    for raw in (b"{not json", b"\xff\xfe", b"[" * 100_000, b'"\\ud800"'):
        assert svc.canonical_body("application/json", raw) == raw
    assert svc.canonical_body("text/csv", b'{"b":1, "a":2}') == b'{"b":1, "a":2}'
    assert svc.canonical_body("application/geo+json", b'{"b":1, "a":2}') == b'{"a":2,"b":1}'
