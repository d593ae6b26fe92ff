"""POST /v1/locate/frame on rendered scenario frames, and every way an upload can be bad."""

from __future__ import annotations

import json
import math
import struct
import zlib
from pathlib import Path

import cv2
import numpy as np
import pytest

from client.sim.dataset import simulate
from server.vision.pwm_model import MARGIN_MIN
from tests.api.bodies import assert_problem

FRAMES = 4


@pytest.fixture(scope="module")
def chen_dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("chen")
    simulate("chen2024", out, seed=11, frames=True, limit=FRAMES)
    return out


def _setup(client, root: Path) -> dict:
    sc = json.loads((root / "scenario.json").read_text())
    assert client.post("/v1/buildings", json=sc["building"]).status_code == 201
    for level in sc["levels"]:
        assert (
            client.post(
                f"/v1/buildings/{sc['building']['building_id']}/levels", json=level
            ).status_code
            == 201
        )
    for lamp in sc["lamps"]:
        r = client.post(f"/v1/buildings/{sc['building']['building_id']}/lamps", json=lamp)
        assert r.status_code == 201, r.text
    assert client.post("/v1/cameras", json=sc["camera"]).status_code == 201
    cal = sc["calibration"]
    if cal is None:  # a scenario without beacons has no Chen calibration
        return sc
    body = {
        "building_id": sc["building"]["building_id"],
        "lamp_id": cal["lamp_id"],
        "camera_id": sc["camera"]["camera_id"],
        "references": cal["references"],
    }
    assert client.post("/v1/calibrations", json=body).status_code == 201
    return sc


def _lines(root: Path) -> list[dict]:
    return [json.loads(x) for x in (root / "truth.jsonl").read_text().splitlines()]


def _post_frame(
    client, data: bytes, meta: dict, name: str = "frame.jpg", ctype: str = "image/jpeg"
):
    return client.post(
        "/v1/locate/frame", files={"image": (name, data, ctype)}, data={"meta": json.dumps(meta)}
    )


def test_rendered_frames_locate_and_features_resubmit_to_the_same_fix(
    client, chen_dataset: Path
) -> None:
    _setup(client, chen_dataset)
    for line in _lines(chen_dataset):
        data = (chen_dataset / line["file"]).read_bytes()
        meta = {**line["meta"], "algorithm": "all"}
        r = _post_frame(client, data, meta)
        assert r.status_code == 200, r.text
        out = r.json()
        assert out["lamps"][0]["lamp_id"] == "L-017"
        assert set(out["timing_ms"]) >= {"upload", "decode", "vision", "solve", "total"}
        truth = line["truth"]["position"]
        err = math.dist([out["position"][k] for k in "xy"], [truth[k] for k in "xy"])
        assert err < 0.05, (err, out["algorithm"])
        # The echoed features are a /v1/locate body that gives the same fix.
        again = client.post("/v1/locate", json=out["features"])
        assert again.status_code == 200, again.text
        assert again.json()["position"] == pytest.approx(out["position"])
        assert out["features"]["observations"][0]["signal"] == {"scheme": "itf", "code": "47"}


@pytest.mark.parametrize(
    ("rotation", "way"),
    [(cv2.ROTATE_90_CLOCKWISE, "cw"), (cv2.ROTATE_90_COUNTERCLOCKWISE, "ccw")],
)
def test_a_frame_stored_turned_by_90_degrees(
    client, chen_dataset: Path, rotation: int, way: str
) -> None:
    _setup(client, chen_dataset)
    line = _lines(chen_dataset)[0]
    grey = cv2.imread(str(chen_dataset / line["file"]), cv2.IMREAD_GRAYSCALE)
    turned = cv2.rotate(grey, rotation)
    ok, buf = cv2.imencode(".png", turned)
    assert ok
    straight = _post_frame(client, (chen_dataset / line["file"]).read_bytes(), line["meta"]).json()
    r = _post_frame(client, buf.tobytes(), line["meta"], "turned.png", "image/png")
    assert r.status_code == 200, r.text
    out = r.json()
    turns = {f for f in out["quality_flags"] if f.startswith("frame-turned-90")}
    assert turns == {"frame-turned-90", f"frame-turned-90-{way}"}
    assert (
        math.dist([out["position"][k] for k in "xyz"], [straight["position"][k] for k in "xyz"])
        < 0.01
    )


def _png_header(width: int, height: int) -> bytes:
    ihdr = struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)
    chunk = (
        struct.pack(">I", len(ihdr))
        + b"IHDR"
        + ihdr
        + struct.pack(">I", zlib.crc32(b"IHDR" + ihdr))
    )
    return b"\x89PNG\r\n\x1a\n" + chunk


def test_bad_uploads_get_clear_problems(client, chen_dataset: Path) -> None:
    _setup(client, chen_dataset)
    line = _lines(chen_dataset)[0]
    meta = line["meta"]
    jpeg = (chen_dataset / line["file"]).read_bytes()
    assert_problem(_post_frame(client, b"hello, not an image", meta, "x.txt", "text/plain"), 415)
    assert_problem(_post_frame(client, jpeg[: len(jpeg) // 2], meta), 422, "undecodable-frame")
    assert_problem(
        _post_frame(client, _png_header(20000, 20000), meta, "bomb.png", "image/png"), 413
    )
    black = cv2.imencode(".png", np.zeros((3120, 4160), np.uint8))[1].tobytes()
    assert_problem(
        _post_frame(client, black, meta, "black.png", "image/png"), 422, "undecodable-frame"
    )
    small = cv2.imencode(".png", np.zeros((10, 10), np.uint8))[1].tobytes()
    assert_problem(_post_frame(client, small, meta, "small.png", "image/png"), 422)
    assert_problem(_post_frame(client, jpeg, {**meta, "observations": []}), 422, "validation-error")
    assert_problem(_post_frame(client, jpeg, {**meta, "building_id": "nope"}), 404)
    assert_problem(client.post("/v1/locate/frame", data={"meta": json.dumps(meta)}), 415)
    only_meta = client.post("/v1/locate/frame", files={"meta": (None, json.dumps(meta))})
    assert_problem(only_meta, 422, "validation-error")
    r = client.post(
        "/v1/locate/frame",
        files={"image": ("f.jpg", jpeg, "image/jpeg")},
        data={"meta": "{not json"},
    )
    assert_problem(r, 422)


def test_frame_route_needs_the_locate_scope(client) -> None:
    r = client.post(
        "/v1/locate/frame",
        headers={"X-API-Key": "wrong"},
        files={"image": ("f.jpg", b"x", "image/jpeg")},
        data={"meta": "{}"},
    )
    assert_problem(r, 401)


def _post_body(client, data: bytes, meta: dict | str | None, ctype: str = "image/jpeg", **headers):
    """The frame as the whole body, its meta in the X-Frame-Meta header."""
    if meta is not None:
        headers["X-Frame-Meta"] = meta if isinstance(meta, str) else json.dumps(meta)
    return client.post("/v1/locate/frame", content=data, headers={"Content-Type": ctype, **headers})


def _same_answer(out: dict) -> dict:
    return {k: v for k, v in out.items() if k not in ("request_id", "timing_ms")}


def test_a_frame_sent_as_the_body_gets_the_multipart_answer(client, chen_dataset: Path) -> None:
    _setup(client, chen_dataset)
    for line in _lines(chen_dataset)[:2]:
        jpeg = (chen_dataset / line["file"]).read_bytes()
        meta = {**line["meta"], "algorithm": "all"}
        parts = _post_frame(client, jpeg, meta)
        body = _post_body(client, jpeg, meta)
        assert parts.status_code == body.status_code == 200, (parts.text, body.text)
        assert _same_answer(body.json()) == _same_answer(parts.json())
        assert body.json()["timing_ms"]["upload"] >= 0
    # PNG too, as multipart takes it; the meta header may carry UTF-8.
    line = _lines(chen_dataset)[0]
    png = cv2.imencode(".png", cv2.imread(str(chen_dataset / line["file"]), 0))[1].tobytes()
    meta = json.dumps(line["meta"], ensure_ascii=False)
    r = _post_body(client, png, meta.encode().decode("latin-1"), "image/png")
    assert r.status_code == 200, r.text
    assert _same_answer(r.json()) == _same_answer(_post_frame(client, png, line["meta"]).json())


def test_bad_whole_body_frames_get_the_multipart_problems(client, chen_dataset: Path) -> None:
    _setup(client, chen_dataset)
    line = _lines(chen_dataset)[0]
    meta = line["meta"]
    jpeg = (chen_dataset / line["file"]).read_bytes()
    # Wrong media type: refused before the body is read; bytes that are no image: as multipart.
    assert_problem(_post_body(client, jpeg, meta, "image/gif"), 415)
    assert_problem(_post_body(client, jpeg, meta, "application/octet-stream"), 415)
    assert_problem(_post_body(client, b"hello, not an image", meta), 415)
    assert_problem(_post_body(client, jpeg[: len(jpeg) // 2], meta), 422, "undecodable-frame")
    assert_problem(_post_body(client, _png_header(20000, 20000), meta, "image/png"), 413)
    # Bad meta: missing, not JSON, not a FrameMeta, too long, or sent twice.
    for bad in (None, "{", json.dumps({**meta, "observations": []}), "x" * 9000):
        r = _post_body(client, jpeg, bad)
        assert_problem(r, 422, "validation-error")
        assert r.json()["errors"][0]["loc"][:2] == ["header", "X-Frame-Meta"], r.json()
    twice = client.post(
        "/v1/locate/frame",
        files={"image": ("f.jpg", jpeg, "image/jpeg")},
        data={"meta": json.dumps(meta)},
        headers={"X-Frame-Meta": json.dumps(meta)},
    )
    assert_problem(twice, 422, "validation-error")
    assert_problem(_post_body(client, jpeg, {**meta, "building_id": "nope"}), 404)


def test_a_whole_body_frame_past_the_image_limit_is_413(app_settings, chen_dataset: Path) -> None:
    from fastapi.testclient import TestClient

    from server.app import create_app
    from tests.conftest import ADMIN_KEY

    line = _lines(chen_dataset)[0]
    jpeg = (chen_dataset / line["file"]).read_bytes()
    small = app_settings.model_copy(update={"max_image_bytes": len(jpeg) - 1})
    with TestClient(create_app(small), raise_server_exceptions=False) as c:
        c.headers["X-API-Key"] = ADMIN_KEY
        _setup(c, chen_dataset)
        # Within the body limit (image + JSON limit), past the image's own.
        assert_problem(_post_body(c, jpeg, line["meta"]), 413)
        assert_problem(_post_frame(c, jpeg, line["meta"]), 413)
        # Past the body limit: refused from the declared length, before it is read.
        assert_problem(_post_body(c, jpeg + b"\0" * small.max_json_bytes, line["meta"]), 413)


def test_a_frame_reads_building_and_camera_from_the_cache_as_locate_does(
    client, chen_dataset: Path
) -> None:
    from tests.reliability.helpers import new_key
    from tests.reliability.test_locate_reads import statements

    _setup(client, chen_dataset)
    _, key = new_key(client, "locate")
    line = _lines(chen_dataset)[0]
    jpeg = (chen_dataset / line["file"]).read_bytes()
    meta = json.dumps(line["meta"])
    assert _post_body(client, jpeg, meta, **{"X-API-Key": key}).status_code == 200
    whole = {"Content-Type": "image/jpeg", "X-Frame-Meta": meta, "X-API-Key": key}
    for kwargs in (
        {"content": jpeg, "headers": whole},
        {
            "files": {"image": ("f.jpg", jpeg)},
            "data": {"meta": meta},
            "headers": {"X-API-Key": key},
        },
    ):
        with statements(client) as sql:
            r = client.post("/v1/locate/frame", **kwargs)
        assert r.status_code == 200, r.text
        # Only the key's own read: no building, camera profile or lamp rows.
        touched = ("camera_profiles", "lamp_db_version", "FROM lamps")
        assert not [s for s in sql if any(t in s for t in touched)], sql


def test_each_lamp_s_decode_margin_is_in_the_answer(client, tmp_path: Path) -> None:
    # cheng2024's one lamp sends PWM 2000 Hz; a second lamp at 2400 Hz elsewhere gives its
    # reading a runner-up, which the identified lamp beat by at least the identification
    # margin (docs/algorithms.md#identification).
    simulate("cheng2024", tmp_path, seed=5, frames=True, limit=1)
    sc = _setup(client, tmp_path)
    decoy = {
        **sc["lamps"][0],
        "lamp_id": "DECOY",
        "position": {"x": 30.0, "y": 30.0, "z": 3.0},
        "modulation": {"scheme": "pwm", "frequency_hz": 2400.0, "duty": 0.5},
    }
    bid = sc["building"]["building_id"]
    assert client.post(f"/v1/buildings/{bid}/lamps", json=decoy).status_code == 201
    line = _lines(tmp_path)[0]
    r = _post_frame(client, (tmp_path / line["file"]).read_bytes(), line["meta"])
    assert r.status_code == 200, r.text
    out = r.json()
    assert out["lamps"], out
    for used in out["lamps"]:
        assert used["decode_margin"] is not None and used["decode_margin"] >= MARGIN_MIN, used
    for other in out["unidentified"]:
        assert "decode_margin" in other
    # /v1/locate reads no stripes: it has no margin to give.
    again = client.post("/v1/locate", json=out["features"])
    assert again.status_code == 200, again.text
    assert all(used["decode_margin"] is None for used in again.json()["lamps"])


def test_an_itf_lamp_has_no_runner_up_so_no_margin(client, chen_dataset: Path) -> None:
    _setup(client, chen_dataset)
    line = _lines(chen_dataset)[0]
    r = _post_frame(client, (chen_dataset / line["file"]).read_bytes(), line["meta"])
    assert r.status_code == 200, r.text
    assert [used["decode_margin"] for used in r.json()["lamps"]] == [None]
