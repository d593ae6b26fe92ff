"""The locate path's one read besides the key (the building's lamp_db_version and the camera
profile) is skipped while the locate inputs' change count read with the key is unchanged,
and never serves a change late: two apps on one database stand for two workers."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import pytest
from sqlalchemy import event

from tests.api.bodies import CAMERA, assert_problem, make_lab
from tests.reliability.helpers import app_client, locate_body, migrate, new_key


@pytest.fixture(params=["sqlite", pytest.param("postgres", marks=pytest.mark.postgres)])
def url(request: pytest.FixtureRequest, tmp_path: Path) -> str:
    if request.param == "sqlite":
        u = f"sqlite:///{tmp_path / 'onelamp.sqlite3'}"
    else:
        u = request.getfixturevalue("postgres_url")
    migrate(u)
    return u


@contextmanager
def statements(client: Any) -> Iterator[list[str]]:
    """The SQL the app behind ``client`` runs inside the block."""
    seen: list[str] = []

    def record(_conn: Any, _cursor: Any, sql: str, *_: Any) -> None:
        seen.append(sql)

    engine = client.app.state.engine
    event.listen(engine, "before_cursor_execute", record)
    try:
        yield seen
    finally:
        event.remove(engine, "before_cursor_execute", record)


def _reads_building(sql: list[str]) -> bool:
    return any("camera_profiles" in s and "lamp_db_version" in s for s in sql)


def _locate(client: Any, key: str) -> Any:
    return client.post("/v1/locate", json=locate_body(), headers={"X-API-Key": key})


def test_the_read_is_skipped_until_something_changes(url: str) -> None:
    with app_client(url) as admin, app_client(url) as worker:
        make_lab(admin)
        _, key = new_key(admin, "locate")
        with statements(worker) as sql:
            first = _locate(worker, key)
        assert first.status_code == 200, first.text
        assert _reads_building(sql)
        with statements(worker) as sql:
            again = _locate(worker, key)
        assert again.status_code == 200
        assert not _reads_building(sql), sql
        assert again.json()["position"] == first.json()["position"]
        assert again.json()["lamp_db_version"] == first.json()["lamp_db_version"]

        # A lamp written through another worker: the very next locate reads and sees it.
        etag = admin.get("/v1/buildings/lab/lamps/L-017").headers["ETag"]
        r = admin.patch(
            "/v1/buildings/lab/lamps/L-017",
            json={"position": {"x": 0.6, "y": 0.5, "z": 2.0}},
            headers={"If-Match": etag},
        )
        assert r.status_code == 200, r.text
        version = admin.get("/v1/buildings/lab").json()["lamp_db_version"]
        assert version != first.json()["lamp_db_version"]
        with statements(worker) as sql:
            moved = _locate(worker, key)
        assert _reads_building(sql)
        assert moved.json()["lamp_db_version"] == version
        assert moved.json()["position"]["x"] == pytest.approx(first.json()["position"]["x"] + 0.1)


def test_a_camera_or_building_changed_elsewhere_is_read_again(url: str) -> None:
    with app_client(url) as admin, app_client(url) as worker:
        make_lab(admin)
        _, key = new_key(admin, "locate")
        assert _locate(worker, key).status_code == 200
        assert _locate(worker, key).status_code == 200

        etag = admin.get("/v1/cameras/vivo-y3").headers["ETag"]
        body = {k: v for k, v in CAMERA.items() if k != "camera_id"}
        r = admin.put("/v1/cameras/vivo-y3", json={**body, "fx": 3000.0, "fy": 3000.0},
                      headers={"If-Match": etag})  # fmt: skip
        assert r.status_code == 200, r.text
        with statements(worker) as sql:
            assert _locate(worker, key).status_code == 200
        assert _reads_building(sql)

        etag = admin.get("/v1/buildings/lab").headers["ETag"]
        assert admin.delete("/v1/buildings/lab", headers={"If-Match": etag}).status_code == 204
        assert_problem(_locate(worker, key), 404)
