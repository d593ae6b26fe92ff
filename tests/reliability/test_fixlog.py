"""The opt-in fix log: per building, with retention; one device's history can be erased."""

from __future__ import annotations

import hashlib
from typing import Any

import pytest
from sqlalchemy import create_engine, text

from tests.api.bodies import assert_problem, make_lab
from tests.reliability.helpers import app_client, locate_body, migrate, new_key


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


def test_nothing_is_logged_unless_the_building_opts_in(url: str) -> None:
    with app_client(url) as c:
        make_lab(c)
        r = c.get("/v1/buildings/lab/privacy")
        assert r.json() == {
            "building_id": "lab",
            "fix_log_enabled": False,
            "fix_log_retention_days": 30,
            "store_raw_frames": False,
        }
        assert r.headers["ETag"] == '"0"'
        assert (
            c.post("/v1/locate", json=locate_body(), headers={"X-Device-ID": "d1"}).status_code
            == 200
        )
        assert c.get("/v1/buildings/lab/fixes").json()["total"] == 0
        assert _sql(url, "SELECT count(*) FROM fix_log")[0][0] == 0


def test_fix_log_records_erases_a_device_and_applies_retention(url: str) -> None:
    with app_client(url) as c, app_client(url) as other_worker:
        make_lab(c)
        _, phone = new_key(c, "locate")
        ph = {"X-API-Key": phone}
        # The other worker has cached the building's policy (off) before the change.
        assert other_worker.post("/v1/locate", json=locate_body(), headers=ph).status_code == 200
        r = c.put(
            "/v1/buildings/lab/privacy",
            json={"fix_log_enabled": True, "fix_log_retention_days": 7},
            headers={"If-Match": '"0"'},
        )
        assert r.status_code == 200, r.text
        assert r.headers["ETag"] == '"1"'
        assert_problem(
            c.put(
                "/v1/buildings/lab/privacy",
                json={"fix_log_enabled": True},
                headers={"If-Match": '"0"'},
            ),
            412,
        )
        ids = []
        for device, worker in (("dev-1", c), ("dev-1", other_worker), ("dev-2", c)):
            r = worker.post("/v1/locate", json=locate_body(), headers={**ph, "X-Device-ID": device})
            assert r.status_code == 200, r.text
            ids.append(r.json()["request_id"])
        bad = locate_body()
        bad["observations"][0]["signal"] = {"scheme": "itf", "code": "98"}
        r = c.post("/v1/locate", json=bad, headers={**ph, "X-Device-ID": "dev-1"})
        assert_problem(r, 404, "unknown-lamp")
        assert_problem(
            c.post("/v1/locate", json=locate_body(), headers={"X-Device-ID": "not ok!"}), 422
        )

        page = c.get("/v1/buildings/lab/fixes").json()
        assert page["total"] == 4
        rows = {row["request_id"]: row for row in page["items"]}
        assert set(ids) <= set(rows)
        ok = rows[ids[0]]
        assert ok["outcome"] == "fix" and ok["algorithm"] == "ellipse-pinhole"
        assert (
            ok["inputs"]["observations"][0]["center_px"]
            == locate_body()["observations"][0]["center_px"]
        )
        assert ok["result"]["position"]["frame"] == "building:lab"
        assert ok["device_hash"] == hashlib.sha256(b"dev-1").hexdigest()
        assert any(row["outcome"] == "unknown-lamp" for row in page["items"])
        assert "dev-1" not in str(_sql(url, "SELECT * FROM fix_log"))  # only the hash is kept
        assert c.get("/v1/buildings/lab/fixes", params={"device_id": "dev-1"}).json()["total"] == 3

        # Erase one device's history (a locate key may: the app offers "forget me").
        r = c.delete("/v1/devices/dev-1/fixes", headers=ph)
        assert r.status_code == 200 and r.json() == {
            "device_id": "dev-1",
            "deleted": 3,
            "tracks_deleted": 0,
        }
        assert c.get("/v1/buildings/lab/fixes").json()["total"] == 1
        assert c.delete("/v1/devices/dev-1/fixes", headers=ph).json()["deleted"] == 0

        # Retention: a row past it is never listed, and a new worker purges it on its next write.
        _sql(url, "UPDATE fix_log SET created_at = :t", t="2000-01-01T00:00:00+00:00")
        assert c.get("/v1/buildings/lab/fixes").json()["total"] == 0
    with app_client(url) as fresh:
        _, phone = new_key(fresh, "locate")
        assert (
            fresh.post("/v1/locate", json=locate_body(), headers={"X-API-Key": phone}).status_code
            == 200
        )
        assert _sql(url, "SELECT count(*) FROM fix_log")[0][0] == 1


def test_raw_frames_setting_exists_and_defaults_to_never(url: str) -> None:
    from server.db.repositories import BuildingRepository
    from server.services.fixlog import frames_allowed

    with app_client(url) as c:
        make_lab(c)
        factory = c.app.state.session_factory
        with factory() as session:
            assert frames_allowed(session, BuildingRepository(session).get("lab")) is False
        r = c.put(
            "/v1/buildings/lab/privacy", json={"fix_log_enabled": False, "store_raw_frames": True}
        )
        assert r.status_code == 200 and r.json()["store_raw_frames"] is True
        with factory() as session:
            assert frames_allowed(session, BuildingRepository(session).get("lab")) is True
        assert_problem(c.get("/v1/buildings/nope/privacy"), 404)
