"""Work for a client that left is abandoned, not finished, and scan bombs cost little CPU over
real HTTP (issue 13).

Real HTTP through ``onelamp serve`` with one frame slot: two frames hold it while a third is
sent and its connection closed at once. When the slot comes to the third, its client is gone,
so it is dropped before its frame is decoded instead of costing a decode and the vision.
"""

from __future__ import annotations

import json
import re
import socket
import threading
import time
from pathlib import Path
from urllib.parse import urlsplit

import httpx
import pytest

from tests.api.bodies import CAMERA
from tests.reliability.live import Live, live_server
from tests.vision.bombs import progressive_jpeg

META = {
    "building_id": "lab",
    "camera_id": CAMERA["camera_id"],
    "orientation": {"euler_deg": {"yaw": 0.0, "pitch": 0.0, "roll": 0.0}},
}


def _frame_request(live: Live) -> httpx.Request:
    frame = progressive_jpeg(CAMERA["height"], CAMERA["width"])
    return httpx.Request(
        "POST",
        f"{live.url}/v1/locate/frame",
        files={"image": ("f.jpg", frame, "image/jpeg")},
        data={"meta": json.dumps(META)},
        headers={"X-API-Key": live.locate_key},
    )


def _send_and_leave(live: Live) -> None:
    """Send a whole frame request, then close the connection without reading the answer."""
    request = _frame_request(live)
    body = request.read()
    url = urlsplit(live.url)
    head = [f"POST {request.url.raw_path.decode()} HTTP/1.1", f"Host: {url.netloc}"]
    head += [f"{k}: {v}" for k, v in request.headers.items() if k.lower() != "host"]
    with socket.create_connection((url.hostname, live.port)) as s:
        s.sendall(("\r\n".join(head) + "\r\n\r\n").encode() + body)


def _outcomes(live: Live) -> dict[str, float]:
    text = httpx.get(f"{live.url}/metrics", timeout=10).text
    found = re.findall(
        r'^onelamp_locate_requests_total\{outcome="([^"]+)",path="frame"\} (\S+)$'
        r'|^onelamp_locate_requests_total\{path="frame",outcome="([^"]+)"\} (\S+)$',
        text,
        flags=re.M,
    )
    return {a or c: float(b or d) for a, b, c, d in found}


def test_a_frame_whose_client_left_is_dropped_before_its_decode(tmp_path: Path) -> None:
    settings = {"cpu_concurrency": '{"frame": 1}', "cpu_queue_wait_s": 60}
    with live_server(tmp_path, **settings) as live:
        answers: list[int] = []

        def hold() -> None:
            with httpx.Client(timeout=60) as c:
                answers.append(c.send(_frame_request(live)).status_code)

        holders = [threading.Thread(target=hold) for _ in range(2)]
        for t in holders:
            t.start()
            time.sleep(0.05)
        _send_and_leave(live)
        for t in holders:
            t.join(timeout=60)
        assert len(answers) == 2 and all(a == 422 for a in answers), answers
        deadline = time.monotonic() + 20
        while sum(_outcomes(live).values()) < 3 and time.monotonic() < deadline:
            time.sleep(0.1)
        outcomes = _outcomes(live)
        # The two that stayed got their answer (no lamp in the frame); the one that left none.
        assert outcomes == {"undecodable-frame": 2.0, "client-closed-request": 1.0}, outcomes
        text = httpx.get(f"{live.url}/metrics", timeout=10).text
        assert re.search(
            r'^onelamp_abandoned_requests_total\{.*stage="before-decode".*\} 1\.0$', text, re.M
        )


def test_a_client_that_leaves_after_the_decode_gets_no_vision(sqlite_url: str, monkeypatch) -> None:
    from tests.api.bodies import make_lab
    from tests.reliability.helpers import app_client, migrate

    def vision(*_a, **_k):
        raise AssertionError("the vision ran for a client that had left")

    answers = iter([True, False])  # there for the decode, gone after it
    monkeypatch.setattr(
        "server.api.routes.frames.client_present", lambda request: lambda: next(answers)
    )
    monkeypatch.setattr("server.services.frames.extract_lamps", vision)
    migrate(sqlite_url)
    with app_client(sqlite_url) as c:
        make_lab(c)
        frame = progressive_jpeg(CAMERA["height"], CAMERA["width"])
        r = c.post(
            "/v1/locate/frame",
            files={"image": ("f.jpg", frame, "image/jpeg")},
            data={"meta": json.dumps(META)},
        )
        assert r.status_code == 499 and r.json()["type"] == "/problems/client-closed-request"
        assert "before vision" in r.json()["detail"]
        assert 'stage="before-vision"' in c.get("/metrics").text


def test_scan_bombs_over_http_cost_little_cpu_and_a_frame_beside_them_is_served(
    tmp_path: Path,
) -> None:
    # Issue 13's target: a scan bomb is refused within 1 s of server CPU, whatever its scan
    # count; a benign frame sent at the same time is served. Before the marker walk, a 107 kB
    # bomb cost 22.6 s of CPU and two of them held every frame request for 43 s.
    from tests.vision.bombs import scan_bomb

    bomb = scan_bomb(CAMERA["height"], CAMERA["width"], repeats=30_000)
    with live_server(tmp_path) as live, httpx.Client(timeout=60) as c:

        def post(data: bytes) -> httpx.Response:
            return c.post(
                f"{live.url}/v1/locate/frame",
                files={"image": ("f.jpg", data, "image/jpeg")},
                data={"meta": json.dumps(META)},
                headers={"X-API-Key": live.locate_key},
            )

        before = live.cpu_s()
        for _ in range(2):
            r = post(bomb)
            assert r.status_code == 422 and "scans" in r.json()["detail"], r.text
        assert live.cpu_s() - before < 1.0
        answers: dict[str, httpx.Response] = {}
        threads = [
            threading.Thread(target=lambda k=k, d=d: answers.__setitem__(k, post(d)))
            for k, d in (
                ("bomb", bomb),
                ("frame", progressive_jpeg(CAMERA["height"], CAMERA["width"])),
            )
        ]
        for t in threads:
            t.start()
        for t in threads:
            t.join(timeout=60)
        assert "scans" in answers["bomb"].json()["detail"]
        # The frame reached the pipeline: its answer is the vision's (no readable lamp in a
        # checkerboard), not a refusal of the upload.
        frame = answers["frame"].json()
        assert frame["type"] == "/problems/undecodable-frame" and "No lamp" in frame["detail"]


CALIBRATIONS = {
    "intrinsics": (
        "server.calibrations.endpoints",
        "server.calibrations.intrinsics.detect_board",
        {"pattern": "chessboard", "columns": 9, "rows": 6, "square_size_m": 0.025, "apply": False},
    ),
    "row-time": (
        "server.calibrations.endpoints",
        "server.calibrations.row_time.measure_frame",
        {"frequencies_hz": [2000.0], "apply": False},
    ),
}


@pytest.mark.parametrize("route", list(CALIBRATIONS))
def test_a_calibration_whose_client_left_reads_no_further_image(
    sqlite_url: str, monkeypatch, route: str
) -> None:
    from tests.api.bodies import make_lab
    from tests.reliability.helpers import app_client, migrate

    module, work, meta = CALIBRATIONS[route]
    answers = iter([True, False])  # there for the first view, gone before the second
    monkeypatch.setattr(f"{module}.client_present", lambda request: lambda: next(answers))
    calls: list[int] = []

    def first_view(*_a, **_k):
        calls.append(1)
        return ([], False) if route == "row-time" else None  # what the loop keeps of a view

    monkeypatch.setattr(work, first_view)
    migrate(sqlite_url)
    with app_client(sqlite_url) as c:
        make_lab(c)
        frame = progressive_jpeg(CAMERA["height"], CAMERA["width"])
        r = c.post(
            f"/v1/cameras/{CAMERA['camera_id']}/{route}:calibrate",
            files=[
                ("image", ("a.jpg", frame, "image/jpeg")),
                ("image", ("b.jpg", frame, "image/jpeg")),
            ],
            data={"meta": json.dumps(meta)},
        )
        assert r.status_code == 499 and "before image" in r.json()["detail"], r.text
        assert calls == [1]  # the first view only
        assert f'path="{route}",stage="before-image"' in c.get("/metrics").text


def _discs(n: int = 5) -> bytes:
    """A frame at the lab camera's size with ``n`` bright unmodulated discs: ``n`` candidate
    lamps, each measured by the vision."""
    import cv2
    import numpy as np

    grey = np.full((CAMERA["height"], CAMERA["width"]), 20, np.uint8)
    for i in range(n):
        cv2.circle(grey, (500 + 700 * i, 1500), 120, 230, -1)
    ok, data = cv2.imencode(".jpg", grey)
    assert ok
    return data.tobytes()


def test_a_client_that_leaves_during_the_vision_gets_no_further_candidate(
    sqlite_url: str, monkeypatch
) -> None:
    # Issue 13: a started vision stage ran to its end (every candidate measured) for a client
    # that had left; it now asks before each candidate.
    from server.vision import pipeline
    from tests.api.bodies import make_lab
    from tests.reliability.helpers import app_client, migrate

    # There before the decode, before the vision, for the first region and its outline.
    answers = iter([True, True, True, True] + [False] * 50)
    monkeypatch.setattr(
        "server.api.routes.frames.client_present", lambda request: lambda: next(answers)
    )
    monkeypatch.setattr("server.services.abandon.CHECK_EVERY_S", 0.0)
    measured: list[int] = []
    measure = pipeline._measure_lamp

    def counted(*a, **k):
        measured.append(1)
        return measure(*a, **k)

    monkeypatch.setattr(pipeline, "_measure_lamp", counted)
    migrate(sqlite_url)
    with app_client(sqlite_url) as c:
        make_lab(c)
        r = c.post(
            "/v1/locate/frame",
            files={"image": ("f.jpg", _discs(5), "image/jpeg")},
            data={"meta": json.dumps(META)},
        )
        assert r.status_code == 499 and "during vision" in r.json()["detail"], r.text
        assert measured == [1]  # of five candidates, the first only
        assert 'path="frame",stage="during-vision"' in c.get("/metrics").text


def test_the_checkpoint_asks_at_most_every_interval(monkeypatch) -> None:
    from server.services import abandon

    asked: list[int] = []

    def present() -> bool:
        asked.append(1)
        return True

    clock = iter([0.0, 0.001, 0.002, 0.5, 0.501])
    monkeypatch.setattr(abandon.time, "monotonic", lambda: next(clock))
    check = abandon.during(present, "frame", "during-vision")
    for _ in range(5):
        check()
    assert len(asked) == 2  # at 0 and at 0.5 s
    assert abandon.during(abandon.always_present, "frame", "x") is abandon._nothing


@pytest.mark.parametrize("gone_at", ["before-vision", "during-vision"])
def test_a_reference_from_a_frame_whose_client_left_gets_no_further_work(
    sqlite_url: str, monkeypatch, gone_at: str
) -> None:
    # Issue 13: the reference-from-frame route did not ask at all.
    from server.vision import pipeline
    from tests.api.bodies import ITF_LAMP, make_lab
    from tests.reliability.helpers import app_client, migrate

    there = 1 if gone_at == "before-vision" else 3  # before-decode [, before-vision, region]
    answers = iter([True] * there + [False] * 50)
    monkeypatch.setattr(
        "server.calibrations.endpoints.client_present", lambda request: lambda: next(answers)
    )
    monkeypatch.setattr("server.services.abandon.CHECK_EVERY_S", 0.0)
    measured: list[int] = []
    monkeypatch.setattr(pipeline, "_measure_lamp", lambda *a, **k: measured.append(1))
    migrate(sqlite_url)
    with app_client(sqlite_url) as c:
        make_lab(c)
        meta = {
            "camera_id": CAMERA["camera_id"],
            "receiver_position": {"x": 1.0, "y": 1.0, "z": 0.0},
        }
        r = c.post(
            f"/v1/buildings/lab/lamps/{ITF_LAMP['lamp_id']}/references",
            files={"image": ("f.jpg", _discs(3), "image/jpeg")},
            data={"meta": json.dumps(meta)},
        )
        assert r.status_code == 499, r.text
        assert gone_at.replace("-", " ") in r.json()["detail"]
        assert measured == []
        assert f'path="reference",stage="{gone_at}"' in c.get("/metrics").text


def test_a_track_epoch_whose_client_left_gets_no_further_frame(
    sqlite_url: str, monkeypatch
) -> None:
    # Issues 13/16: epochs:frames ran the frame path for every frame of a client that had left
    # (no client check was passed), and advanced the track past a sequence nobody read.
    from server.services import frames
    from tests.api.bodies import make_lab
    from tests.reliability.helpers import app_client, migrate

    visions: list[int] = []
    vision = frames.extract_lamps

    def counted(*a, **k):
        found = vision(*a, **k)
        visions.append(1)  # gone once the first frame's vision is done
        return found

    monkeypatch.setattr(frames, "extract_lamps", counted)
    monkeypatch.setattr(  # not there before the fix, hence raising=False: then a 200
        "server.tracks.endpoints.client_present",
        lambda request: lambda: not visions,
        raising=False,
    )
    migrate(sqlite_url)
    with app_client(sqlite_url) as c:
        make_lab(c)
        r = c.post("/v1/tracks", json={"building_id": "lab", "camera_id": CAMERA["camera_id"]})
        assert r.status_code == 201, r.text
        track = r.json()["track_id"]
        frame = progressive_jpeg(CAMERA["height"], CAMERA["width"])
        pose = {"orientation": META["orientation"]}
        epoch = {"sequence": 1, "frames": [{"t": 0.0, **pose}, {"t": 0.1, **pose}]}
        files = [("frame", (f"f{i}.jpg", frame, "image/jpeg")) for i in range(2)]
        r = c.post(
            f"/v1/tracks/{track}/epochs:frames", data={"epoch": json.dumps(epoch)}, files=files
        )
        assert r.status_code == 499 and r.json()["type"] == "/problems/client-closed-request"
        assert "before decode" in r.json()["detail"], r.text
        assert visions == [1]  # of two frames, the first only
        assert 'path="track-frame",stage="before-decode"' in c.get("/metrics").text
        # The track did not advance: the same sequence applies once the client stays.
        visions.clear()
        monkeypatch.setattr(frames, "extract_lamps", vision)
        r = c.post(
            f"/v1/tracks/{track}/epochs:frames", data={"epoch": json.dumps(epoch)}, files=files
        )
        assert r.status_code == 200, r.text
        assert [m["reason"] for m in r.json()["measurements"]] == ["undecodable-frame"] * 2
