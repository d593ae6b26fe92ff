"""Two uvicorn replicas on one database continue one track: epochs alternate between them,
and two posts of the same sequence number, one to each, are answered once 200 and once 409."""

from __future__ import annotations

from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import httpx
import numpy as np
import pytest

from server.positioning.tracking import ImuBatch, TrackFilter
from tests.e2e.test_service import ADMIN, _start
from tests.tracking.walk_driver import camera_of, measurement, simulate
from tests.tracks.test_tracks_api import _epochs

pytestmark = pytest.mark.e2e


@pytest.fixture
def replicas(database_url: str, tmp_path: Path) -> Iterator[tuple[str, str]]:
    env = {"ONELAMP_DATABASE_URL": database_url, "ONELAMP_DATA_DIR": str(tmp_path)}
    first = _start(env, "--no-demo")
    a = next(first)
    second = _start(env, "--no-demo")
    b = next(second)
    try:
        yield a, b
    finally:
        for gen in (second, first):
            gen.close()


def test_any_replica_continues_the_track(replicas: tuple[str, str]) -> None:
    walk = simulate(7, duration_s=20.0)
    headers = {"X-API-Key": ADMIN}
    a, b = (httpx.Client(base_url=u, headers=headers, timeout=30) for u in replicas)
    assert a.post("/v1/buildings", json={"building_id": "hq", "name": "HQ"}).status_code == 201
    level = {"ordinal": 0, "short_name": "G", "elevation_m": 0.0}
    assert a.post("/v1/buildings/hq/levels", json=level).status_code == 201
    for lamp in walk.lamps:
        assert a.post("/v1/buildings/hq/lamps", json=lamp.to_body()).status_code == 201
    assert a.post("/v1/cameras", json=walk.camera.to_body()).status_code == 201
    r = b.post("/v1/tracks", json={"building_id": "hq", "camera_id": walk.camera.camera_id})
    assert r.status_code == 201, r.text
    track = r.json()["track_id"]
    epochs = _epochs(walk)
    lib, cam = TrackFilter(), camera_of(walk)
    for k, body in enumerate(epochs[:-1]):
        r = (a, b)[k % 2].post(f"/v1/tracks/{track}/epochs", json=body)
        assert r.status_code == 200, r.text
        imu = body["imu"]
        lib.process(
            ImuBatch(np.asarray(imu["t"]), np.asarray(imu["accel"]), np.asarray(imu["gyro"])),
            lamps=[
                measurement({**o, "misidentified": False}, walk, cam) for o in body["observations"]
            ],
        )
    est = lib.estimate()
    p = r.json()["state"]["position"]
    assert est is not None
    np.testing.assert_allclose([p["x"], p["y"], p["z"]], est.position, atol=1e-6)
    # The last epoch sent to both replicas at once: one applies it, the other is told so.
    with ThreadPoolExecutor(2) as pool:
        codes = sorted(
            pool.map(
                lambda c: c.post(f"/v1/tracks/{track}/epochs", json=epochs[-1]).status_code, (a, b)
            )
        )
    assert codes == [200, 409]
    assert b.get(f"/v1/tracks/{track}").json()["sequence"] == len(epochs)


def test_the_python_client_drives_a_track(replicas: tuple[str, str]) -> None:
    from client import OneLampClient
    from client.errors import OneLampError

    walk = simulate(8, duration_s=8.0)
    with OneLampClient(replicas[0], api_key=ADMIN) as ol:
        ol.create_building("hq", "HQ")
        ol.create_level("hq", 0, "G")
        for lamp in walk.lamps:
            ol.create_lamp("hq", lamp.to_body())
        ol.create_camera(walk.camera.to_body())
        track = ol.create_track("hq", walk.camera.camera_id, device_id="phone-2").track_id
        epochs = _epochs(walk)
        for body in epochs:
            answer = ol.post_track_epoch(track, body)
        assert answer.sequence == len(epochs)
        with pytest.raises(OneLampError) as err:
            ol.post_track_epoch(track, epochs[-1])
        assert err.value.status == 409
        detail = ol.get_track(track)
        assert len(detail.smoothed) == len(detail.filtered) > 0
        assert detail.state is not None and detail.state.accuracy.horizontal_m > 0
        ol.delete_track(track)
        with pytest.raises(OneLampError) as err:
            ol.get_track(track)
        assert err.value.status == 404
