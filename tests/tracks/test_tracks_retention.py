"""Tracks follow the building's fix-log retention and are erased with the device's history
(docs/tracking.md#retention): on SQLite and PostgreSQL through the app."""

from __future__ import annotations

from datetime import datetime, timedelta

import pytest
from sqlalchemy import func, select, update

from server.db.base import utcnow
from server.db.track_models import TrackEpochRecord, TrackRecord
from tests.api.bodies import assert_problem
from tests.tracking.walk_driver import simulate
from tests.tracks.test_tracks_api import _epochs, _setup

WEEK_S = 7 * 86_400


@pytest.fixture(scope="module")
def walk():
    return simulate(8, duration_s=10.0)


@pytest.fixture
def app_settings(app_settings):
    # An idle expiry longer than the retention, so the retention is what limits a track.
    return app_settings.model_copy(update={"track_idle_expiry_s": WEEK_S})


def _open(client, walk, device_id: str | None) -> str:
    body = {"building_id": "hq", "camera_id": walk.camera.camera_id}
    if device_id is not None:
        body["device_id"] = device_id
    r = client.post("/v1/tracks", json=body)
    assert r.status_code == 201, r.text
    return str(r.json()["track_id"])


def _count(client, model, *where) -> int:
    with client.app.state.session_factory() as session:
        return int(session.scalar(select(func.count()).select_from(model).where(*where)) or 0)


def _age(client, model, by: timedelta, column: str, *where) -> None:
    with client.app.state.session_factory() as session:
        session.execute(update(model).where(*where).values({column: utcnow() - by}))
        session.commit()


def test_erasing_a_device_deletes_its_tracks(client, walk) -> None:
    _setup(client, walk)
    mine = [_open(client, walk, "phone-1") for _ in range(2)]
    other, anonymous = _open(client, walk, "phone-2"), _open(client, walk, None)
    for track in (*mine, other):
        r = client.post(f"/v1/tracks/{track}/epochs", json=_epochs(walk)[0])
        assert r.status_code == 200, r.text

    r = client.delete("/v1/devices/phone-1/fixes")
    assert r.status_code == 200, r.text
    assert r.json() == {"device_id": "phone-1", "deleted": 0, "tracks_deleted": 2}
    for track in mine:
        assert_problem(client.get(f"/v1/tracks/{track}"), 404, "not-found")
    assert _count(client, TrackEpochRecord, TrackEpochRecord.track_id.in_(mine)) == 0
    for track in (other, anonymous):
        assert client.get(f"/v1/tracks/{track}").status_code == 200
    assert client.delete("/v1/devices/phone-1/fixes").json()["tracks_deleted"] == 0
    # The device id is the X-Device-ID of the locate routes: one that could not be erased is
    # refused when the track is opened.
    body = {"building_id": "hq", "camera_id": walk.camera.camera_id, "device_id": "not ok!"}
    assert_problem(client.post("/v1/tracks", json=body), 422)


def test_tracks_follow_the_buildings_retention(client, walk) -> None:
    _setup(client, walk)
    r = client.get(f"/v1/tracks/{_open(client, walk, None)}").json()
    assert _span(r) == timedelta(seconds=WEEK_S)  # the idle expiry, within the 30-day default
    r = client.put(
        "/v1/buildings/hq/privacy",
        json={"fix_log_enabled": False, "fix_log_retention_days": 1},
        headers={"If-Match": '"0"'},
    )
    assert r.status_code == 200, r.text
    track = _open(client, walk, None)
    assert _span(client.get(f"/v1/tracks/{track}").json()) == timedelta(days=1)

    epochs = _epochs(walk)
    for body in epochs[:-2]:
        assert client.post(f"/v1/tracks/{track}/epochs", json=body).status_code == 200
    whole = len(client.get(f"/v1/tracks/{track}").json()["filtered"])
    first = (
        TrackEpochRecord.track_id == track,
        TrackEpochRecord.sequence == _first_with_nodes(client, track),
    )
    _age(client, TrackEpochRecord, timedelta(days=2), "created_at", *first)
    # An epoch past the retention is never read into the trajectory …
    detail = client.get(f"/v1/tracks/{track}").json()
    assert 0 < len(detail["filtered"]) == len(detail["smoothed"]) < whole
    # … and is purged by the track's next epoch.
    assert _count(client, TrackEpochRecord, *first) == 1
    assert client.post(f"/v1/tracks/{track}/epochs", json=epochs[-2]).status_code == 200
    assert _count(client, TrackEpochRecord, *first) == 0
    left = _count(client, TrackEpochRecord, TrackEpochRecord.track_id == track)
    assert left == len(epochs) - 2

    # A track not advanced within the retention is gone, even before its stored expiry (the
    # building may have shortened the retention since), and the next open purges it.
    _age(client, TrackRecord, timedelta(days=2), "updated_at", TrackRecord.id == track)
    assert_problem(client.get(f"/v1/tracks/{track}"), 404, "not-found")
    assert_problem(client.post(f"/v1/tracks/{track}/epochs", json=epochs[-1]), 404, "not-found")
    _open(client, walk, None)
    assert _count(client, TrackRecord, TrackRecord.id == track) == 0
    assert _count(client, TrackEpochRecord, TrackEpochRecord.track_id == track) == 0


def _first_with_nodes(client, track: str) -> int:
    """The first epoch that gave the smoother nodes (the filter starts at its first lamp)."""
    with client.app.state.session_factory() as session:
        rows = session.scalars(
            select(TrackEpochRecord).where(TrackEpochRecord.track_id == track)
        ).all()
        return min(r.sequence for r in rows if r.nodes)


def _span(track: dict) -> timedelta:
    created, expires = (datetime.fromisoformat(track[k]) for k in ("created_at", "expires_at"))
    return expires - created
