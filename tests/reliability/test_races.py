"""Racing admin writes on PostgreSQL, with threads: If-Match loses nothing."""

from __future__ import annotations

import threading
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import pytest

from server.buildings import endpoints as lamp_routes
from server.cameras import endpoints as camera_routes
from tests.api.bodies import CAMERA, PWM_LAMP, make_lab
from tests.reliability.helpers import app_client, migrate

pytestmark = pytest.mark.postgres


@pytest.fixture
def url(postgres_url: str) -> str:
    migrate(postgres_url)
    return postgres_url


def _both_past_the_check(monkeypatch: pytest.MonkeyPatch, module: Any) -> threading.Barrier:
    """Make two requests both pass their If-Match check before either writes."""
    barrier = threading.Barrier(2, timeout=10)
    original = module.check_if_match

    def check_then_wait(*args: Any, **kwargs: Any) -> None:
        original(*args, **kwargs)
        barrier.wait()

    monkeypatch.setattr(module, "check_if_match", check_then_wait)
    return barrier


def test_same_lamp_same_if_match_one_wins_one_gets_412(url: str, monkeypatch) -> None:
    with app_client(url) as c:
        make_lab(c)
        etag = c.get("/v1/buildings/lab/lamps/L-017").headers["ETag"]
        _both_past_the_check(monkeypatch, lamp_routes)

        def patch(power: float) -> Any:
            return c.patch(
                "/v1/buildings/lab/lamps/L-017",
                json={"optical_power_w": power},
                headers={"If-Match": etag},
            )

        with ThreadPoolExecutor(2) as pool:
            results = list(pool.map(patch, (21.0, 22.0)))
        statuses = sorted(r.status_code for r in results)
        assert statuses == [200, 412], [r.text for r in results]
        winner = next(r for r in results if r.status_code == 200)
        loser = next(r for r in results if r.status_code == 412)
        assert loser.headers["content-type"].startswith("application/problem+json")
        monkeypatch.undo()
        now = c.get("/v1/buildings/lab/lamps/L-017")
        assert now.json()["optical_power_w"] == winner.json()["optical_power_w"]
        assert now.headers["ETag"] == winner.headers["ETag"] != etag


def test_writes_to_different_lamps_of_one_building_both_land(url: str, monkeypatch) -> None:
    with app_client(url) as c:
        make_lab(c)
        tags = {
            lamp_id: c.get(f"/v1/buildings/lab/lamps/{lamp_id}").headers["ETag"]
            for lamp_id in ("L-017", PWM_LAMP["lamp_id"])
        }
        version_before = c.get("/v1/buildings/lab").json()["lamp_db_version"]
        _both_past_the_check(monkeypatch, lamp_routes)

        def patch(lamp_id: str) -> Any:
            return c.patch(
                f"/v1/buildings/lab/lamps/{lamp_id}",
                json={"optical_power_w": 30.0},
                headers={"If-Match": tags[lamp_id]},
            )

        with ThreadPoolExecutor(2) as pool:
            results = list(pool.map(patch, tags))
        assert [r.status_code for r in results] == [200, 200], [r.text for r in results]
        monkeypatch.undo()
        for lamp_id in tags:
            assert c.get(f"/v1/buildings/lab/lamps/{lamp_id}").json()["optical_power_w"] == 30.0
        # Both writes bumped the building's lamp_db_version, so every cache sees them.
        assert c.get("/v1/buildings/lab").json()["lamp_db_version"] != version_before


def test_camera_put_race(url: str, monkeypatch) -> None:
    with app_client(url) as c:
        assert c.post("/v1/cameras", json=CAMERA).status_code == 201
        etag = c.get("/v1/cameras/vivo-y3").headers["ETag"]
        _both_past_the_check(monkeypatch, camera_routes)

        def put(fx: float) -> Any:
            return c.put(
                "/v1/cameras/vivo-y3", json={**CAMERA, "fx": fx}, headers={"If-Match": etag}
            )

        with ThreadPoolExecutor(2) as pool:
            results = list(pool.map(put, (3000.0, 3100.0)))
        assert sorted(r.status_code for r in results) == [200, 412], [r.text for r in results]
        monkeypatch.undo()
        winner = next(r for r in results if r.status_code == 200)
        assert c.get("/v1/cameras/vivo-y3").json()["fx"] == winner.json()["fx"]


def test_racing_if_match_star_writes_one_wins_one_gets_412(url: str, monkeypatch) -> None:
    """``If-Match: *`` skips the ETag comparison, not the version check at write time: of two
    ``*`` writes that race, one lands and the other is 412 with nothing written, as
    docs/api.md#etags-and-if-match states (a client retries it, with ``*`` again)."""
    with app_client(url) as c:
        make_lab(c)
        _both_past_the_check(monkeypatch, lamp_routes)

        def patch(power: float) -> Any:
            return c.patch(
                "/v1/buildings/lab/lamps/L-017",
                json={"optical_power_w": power},
                headers={"If-Match": "*"},
            )

        with ThreadPoolExecutor(2) as pool:
            results = list(pool.map(patch, (31.0, 32.0)))
        assert sorted(r.status_code for r in results) == [200, 412], [r.text for r in results]
        winner = next(r for r in results if r.status_code == 200)
        loser = next(r for r in results if r.status_code == 412)
        assert loser.json()["type"] == "/problems/precondition-failed"
        monkeypatch.undo()
        now = c.get("/v1/buildings/lab/lamps/L-017")
        assert now.json()["optical_power_w"] == winner.json()["optical_power_w"]
        assert now.headers["ETag"] == winner.headers["ETag"]
        # Retried with '*' once the race is over, the loser's change lands.
        retry = patch(33.0)
        assert retry.status_code == 200 and retry.json()["optical_power_w"] == 33.0
