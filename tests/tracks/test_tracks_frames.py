"""Epochs with frames (``POST /v1/tracks/{id}/epochs:frames``): each frame runs the frame path
of ``/v1/locate/frame`` and its lamps enter the filter as the features would."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from client.sim.dataset import simulate
from tests.api.bodies import assert_problem
from tests.frames.test_frame_endpoint import _lines, _post_frame, _setup


@pytest.fixture(scope="module")
def chen_dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("chen")
    simulate("chen2024", out, seed=11, frames=True, limit=2)
    return out


def _open(client, sc: dict) -> str:
    body = {"building_id": sc["building"]["building_id"], "camera_id": sc["camera"]["camera_id"]}
    r = client.post("/v1/tracks", json=body)
    assert r.status_code == 201, r.text
    return str(r.json()["track_id"])


def _post(client, track: str, epoch: dict, images: list[bytes]):
    files = [("frame", (f"f{i}.jpg", data, "image/jpeg")) for i, data in enumerate(images)]
    return client.post(
        f"/v1/tracks/{track}/epochs:frames", data={"epoch": json.dumps(epoch)}, files=files
    )


def _frame(line: dict, t: float) -> dict:
    meta = line["meta"]
    return {"t": t, "orientation": meta["orientation"], "rolling_axis": meta["rolling_axis"]}


def test_frames_in_an_epoch_are_the_features_of_the_frame_path(client, chen_dataset) -> None:
    sc = _setup(client, chen_dataset)
    line = _lines(chen_dataset)[0]
    image = (chen_dataset / line["file"]).read_bytes()
    # The same frame twice: the second confirms the first lamp (docs/tracking.md#gating).
    stamps = (0.0, 0.2)
    framed = _post(
        client,
        _open(client, sc),
        {"sequence": 1, "frames": [_frame(line, t) for t in stamps]},
        [image, image],
    )
    assert framed.status_code == 200, framed.text
    out = framed.json()
    lamps = [m for m in out["measurements"] if m["kind"] == "lamp"]
    assert [(m["t"], m["lamp_id"]) for m in lamps] == [(t, "L-017") for t in stamps]
    assert out["state"] is not None
    truth = line["truth"]["position"]
    p = out["state"]["position"]
    assert np.hypot(p["x"] - truth["x"], p["y"] - truth["y"]) < 0.1

    # The features /v1/locate/frame extracts from that frame, posted as observations, give the
    # same state.
    features = _post_frame(client, image, line["meta"]).json()["features"]
    obs = [
        {**o, "t": t, "orientation": line["meta"]["orientation"]}
        for t in stamps
        for o in features["observations"]
    ]
    plain = client.post(
        f"/v1/tracks/{_open(client, sc)}/epochs", json={"sequence": 1, "observations": obs}
    )
    assert plain.status_code == 200, plain.text
    assert plain.json()["state"] == out["state"]
    assert plain.json()["measurements"] == out["measurements"]


def test_a_frame_without_a_lamp_is_reported_and_the_epoch_applies(client, chen_dataset) -> None:
    sc = _setup(client, chen_dataset)
    line = _lines(chen_dataset)[0]
    cam = sc["camera"]
    ok, dark = cv2.imencode(".jpg", np.zeros((cam["height"], cam["width"]), np.uint8))
    assert ok
    epoch = {
        "sequence": 1,
        "frames": [_frame(line, 0.0)],
        "steps": [{"t": 0.1, "heading_deg": 10.0}],
    }
    r = _post(client, _open(client, sc), epoch, [dark.tobytes()])
    assert r.status_code == 200, r.text
    frames = [m for m in r.json()["measurements"] if m["kind"] == "frame"]
    assert [(m["t"], m["used"], m["reason"]) for m in frames] == [(0.0, False, "undecodable-frame")]


def test_bad_frame_epochs_are_problems(client, chen_dataset) -> None:
    sc = _setup(client, chen_dataset)
    line = _lines(chen_dataset)[0]
    image = (chen_dataset / line["file"]).read_bytes()
    track = _open(client, sc)
    two = {"sequence": 1, "frames": [_frame(line, 0.0), _frame(line, 0.1)]}
    assert_problem(_post(client, track, two, [image]), 422)  # a frame part missing
    empty = assert_problem(_post(client, track, {"sequence": 1, "frames": []}, [image]), 422)
    # Located under the part's own name, not the frame route's "meta".
    assert empty["errors"][0]["loc"][:3] == ["body", "epoch", "frames"], empty
    stale = {"sequence": 5, "frames": [_frame(line, 0.0)]}
    assert_problem(_post(client, track, stale, [image]), 409, "stale-sequence")
    not_image = _post(client, track, {"sequence": 1, "frames": [_frame(line, 0.0)]}, [b"x" * 64])
    assert not_image.status_code == 200  # reported as the frame's outcome, not a 5xx
    frame = next(m for m in not_image.json()["measurements"] if m["kind"] == "frame")
    assert frame["reason"] == "unsupported-media-type"
    r = client.post(
        f"/v1/tracks/{track}/epochs:frames", json={"sequence": 2, "frames": [_frame(line, 1.0)]}
    )
    assert_problem(r, 415)
