"""Upload bombs on every route that decodes a frame (issue 13): a progressive-JPEG scan bomb,
a frame of the wrong size, and the limits of the settings on the calibration routes.

Each refusal must come from the header and the markers, before any pixel is decoded: the
decoders are replaced by a function that fails the test when reached.
"""

from __future__ import annotations

import json
from collections.abc import Iterator

import cv2
import numpy as np
import pytest
from fastapi.testclient import TestClient

from tests.api.bodies import CAMERA, assert_problem, make_lab
from tests.reliability.helpers import app_client, migrate
from tests.vision.bombs import progressive_jpeg, scan_bomb

W, H = CAMERA["width"], CAMERA["height"]
FRAME_META = {
    "building_id": "lab",
    "camera_id": CAMERA["camera_id"],
    "orientation": {"euler_deg": {"yaw": 0.0, "pitch": 0.0, "roll": 0.0}},
}
REF_META = {"camera_id": CAMERA["camera_id"], "receiver_position": {"x": 0, "y": 0, "z": 0}}
BOARD_META = {"pattern": "chessboard", "columns": 9, "rows": 6, "square_size_m": 0.025}


@pytest.fixture
def client(sqlite_url: str) -> Iterator[TestClient]:
    migrate(sqlite_url)
    with app_client(sqlite_url, max_image_pixels=13_000_000) as c:
        make_lab(c)
        yield c


def _post(client: TestClient, route: str, data: bytes, meta: dict) -> object:
    return client.post(
        route,
        files={"image": ("f.jpg", data, "image/jpeg")},
        data={"meta": json.dumps(meta)},
        headers={"If-Match": "*"},
    )


ROUTES = {
    "frame": ("/v1/locate/frame", FRAME_META, "undecodable-frame"),
    "reference": ("/v1/buildings/lab/lamps/L-017/references", REF_META, "undecodable-frame"),
    "intrinsics": (f"/v1/cameras/{CAMERA['camera_id']}/intrinsics:calibrate", BOARD_META, None),
    "row-time": (
        f"/v1/cameras/{CAMERA['camera_id']}/row-time:calibrate",
        {"frequencies_hz": [2000.0], "apply": False},
        None,
    ),
}


def _no_decoder(monkeypatch: pytest.MonkeyPatch) -> None:
    def reached(*_a, **_k):
        raise AssertionError("a decoder was called")

    monkeypatch.setattr("server.vision.decode.simplejpeg.decode_jpeg", reached)
    monkeypatch.setattr("server.vision.decode.cv2.imdecode", reached)


@pytest.mark.parametrize("route", list(ROUTES))
def test_scan_bomb_is_refused_before_decoding(client, monkeypatch, route) -> None:
    # 3,000 repeats of the last scan at the camera's size: ~60 s of decoding before the fix.
    path, meta, slug = ROUTES[route]
    bomb = scan_bomb(H, W, repeats=3000)
    # No decoder is reached: the refusal costs the marker walk, whose CPU time
    # tests/vision/test_decode.py bounds (process CPU here also counts other threads).
    _no_decoder(monkeypatch)
    problem = assert_problem(_post(client, path, bomb, meta), 422, slug)
    assert "scans" in problem["detail"]


@pytest.mark.parametrize("route", list(ROUTES))
def test_a_frame_of_the_wrong_size_is_refused_from_its_header(client, monkeypatch, route) -> None:
    # Issue 13: a 751 kB progressive 8000x8000 JPEG took a worker from 170 MB to 598 MB
    # before its size was compared with the profile's.
    path, meta, _ = ROUTES[route]
    wrong = progressive_jpeg(2000, 3000)
    _no_decoder(monkeypatch)
    problem = assert_problem(_post(client, path, wrong, meta), 422, "validation-error")
    assert "3000x2000" in problem["detail"]


@pytest.mark.parametrize("route", list(ROUTES))
def test_calibration_routes_apply_the_settings_pixel_limit(client, monkeypatch, route) -> None:
    # The intrinsics route decoded with the module's 64 MP default, ignoring the settings.
    path, meta, _ = ROUTES[route]
    big = progressive_jpeg(4000, 4000)  # 16 MP: under the default, over the 13 MP setting
    _no_decoder(monkeypatch)
    assert_problem(_post(client, path, big, meta), 413, "payload-too-large")


def test_a_normal_progressive_frame_still_decodes(client) -> None:
    # Grey (6 scans) and colour (10 scans) progressive frames of the profile's size reach the
    # pipeline: a dark frame has no lamp, which is the pipeline's answer, not the decoder's.
    for colour in (False, True):
        y, x = np.mgrid[0:H, 0:W]
        img = ((x + y) % 7).astype(np.uint8)
        src = cv2.merge([img, img, img]) if colour else img
        ok, buf = cv2.imencode(".jpg", src, [cv2.IMWRITE_JPEG_PROGRESSIVE, 1])
        assert ok
        problem = assert_problem(
            _post(client, "/v1/locate/frame", buf.tobytes(), FRAME_META), 422, "undecodable-frame"
        )
        assert problem["detail"] == "No lamp found in the frame."


#: The CPU pool each upload route holds while it decodes (server/api/concurrency.py).
UPLOAD_POOLS = {
    "frame": "frame",
    "reference": "calibration",
    "intrinsics": "calibration",
    "row-time": "calibration",
}


@pytest.mark.parametrize("route", list(ROUTES))
def test_every_upload_route_decodes_inside_a_cpu_slot(sqlite_url: str, route) -> None:
    # Issue 13: the calibration routes decoded their frames with no CPU slot, so survey
    # uploads could run any number of decodes at once beside the frame route's bounded pool.
    migrate(sqlite_url)
    cfg = {"cpu_concurrency": {"frame": 1, "calibration": 1}, "cpu_queue_wait_s": 0.0}
    with app_client(sqlite_url, **cfg) as c:
        make_lab(c)
        path, meta, _ = ROUTES[route]
        frame = progressive_jpeg(H, W)
        with c.app.state.cpu_pools.slot(UPLOAD_POOLS[route]):
            r = _post(c, path, frame, meta)
            assert_problem(r, 503, "overloaded")
            assert r.headers["Retry-After"] == "1"
        assert c.app.state.cpu_pools.pool(UPLOAD_POOLS[route]).in_use == 0
        assert _post(c, path, frame, meta).status_code != 503
