"""Property-based ``POST /v1/tracks/{id}/epochs:frames`` bodies (hypothesis): no 5xx.

schemathesis (``tests/fuzz/test_contract.py``) reaches this route only with track ids that do
not exist. These strategies open a real track (on a building with a rendered ``chen2024`` frame
and its lamp) and draw the whole multipart body: the ``epoch`` part (valid epochs with edge
numbers, broken JSON, wrong types, frames and parts that do not match in number), the
``frame`` parts (the real rendered frame, re-encoded or cropped, tiny and empty images,
truncated files, random bytes, media types that lie), the sequence (next, stale, far ahead)
and time stamps that go back. Every answer is either 200 with finite numbers or an RFC 9457
problem document.

Bounded for CI: ``ONELAMP_TRACK_FRAME_EXAMPLES`` bodies (default 40, derandomized so a run
reproduces); raise it locally for a deeper run::

    ONELAMP_TRACK_FRAME_EXAMPLES=1000 .venv/bin/python -m pytest \
        tests/fuzz/test_track_frames_properties.py -q -p no:randomly
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Iterator
from typing import Any

import cv2
import numpy as np
import pytest
from fastapi.testclient import TestClient
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from client.sim.dataset import simulate
from tests.frames.test_frame_endpoint import _lines, _setup
from tests.fuzz.test_locate_properties import numbers, orientations
from tests.reliability.helpers import app_client, migrate

pytestmark = pytest.mark.slow

EXAMPLES = int(os.environ.get("ONELAMP_TRACK_FRAME_EXAMPLES", "40"))

_MEDIA = ["image/jpeg", "image/png", "image/webp", "application/octet-stream", "text/plain"]


@pytest.fixture(scope="module")
def lab(tmp_path_factory: pytest.TempPathFactory) -> Iterator[dict[str, Any]]:
    root = tmp_path_factory.mktemp("chen")
    simulate("chen2024", root, seed=11, frames=True, limit=1)
    url = f"sqlite:///{tmp_path_factory.mktemp('tfp') / 'onelamp.sqlite3'}"
    migrate(url)
    with app_client(url, rate_limit_enabled=False) as c:
        sc = _setup(c, root)
        line = _lines(root)[0]
        yield {
            "client": c,
            "open": {
                "building_id": sc["building"]["building_id"],
                "camera_id": sc["camera"]["camera_id"],
            },
            "image": (root / line["file"]).read_bytes(),
            "meta": line["meta"],
        }


def _encode(img: np.ndarray, ext: str) -> bytes:
    ok, buf = cv2.imencode(ext, img)
    assert ok
    return bytes(buf.tobytes())


@st.composite
def images(draw: st.DrawFn, real: bytes) -> bytes:
    """The real frame, altered or not, or something that only looks like an image."""
    kind = draw(st.sampled_from(["real", "crop", "png", "tiny", "truncated", "empty", "noise"]))
    if kind == "real":
        return real
    if kind == "truncated":
        return real[: draw(st.integers(0, len(real) - 1))]
    if kind == "empty":
        return b""
    if kind == "noise":
        return draw(st.binary(min_size=1, max_size=2048))
    img = cv2.imdecode(np.frombuffer(real, np.uint8), cv2.IMREAD_GRAYSCALE)
    assert img is not None
    if kind == "tiny":
        side = draw(st.integers(1, 8))
        return _encode(np.full((side, side), draw(st.integers(0, 255)), np.uint8), ".png")
    if kind == "crop":
        h, w = img.shape
        y0, x0 = draw(st.integers(0, h - 2)), draw(st.integers(0, w - 2))
        img = img[y0 : draw(st.integers(y0 + 1, h)), x0 : draw(st.integers(x0 + 1, w))]
    return _encode(img, ".png")


@st.composite
def frame_entries(draw: st.DrawFn, meta: dict[str, Any], t: float) -> dict[str, Any]:
    entry: dict[str, Any] = {"t": t, "orientation": meta["orientation"]}
    if draw(st.integers(0, 3)) == 3:
        entry["orientation"] = draw(orientations())
    if draw(st.booleans()):
        entry["rolling_axis"] = draw(st.sampled_from(["rows", "columns", meta["rolling_axis"]]))
    elif "rolling_axis" in meta:
        entry["rolling_axis"] = meta["rolling_axis"]
    if draw(st.integers(0, 3)) == 3:
        entry["lamp_hint"] = draw(st.sampled_from(["L-017", "L-999", "bad hint!"]))
    if draw(st.integers(0, 3)) == 3:
        entry["sigmas"] = {"pixel_px": draw(numbers(0.0, 1e3)), "tilt_deg": draw(numbers(0, 90))}
    return entry


def _imu(draw: st.DrawFn, t0: float) -> dict[str, Any]:
    n = draw(st.integers(1, 20))
    dt = draw(st.sampled_from([0.005, 1e-9, 0.1]))
    vec = st.lists(numbers(-1e4, 1e4), min_size=3, max_size=3)
    return {
        "t": [t0 + i * dt for i in range(n)],
        "accel": draw(st.lists(vec, min_size=n, max_size=n)),
        "gyro": draw(st.lists(vec, min_size=n, max_size=n)),
    }


@st.composite
def epochs(draw: st.DrawFn, meta: dict[str, Any]) -> tuple[dict[str, Any], int]:
    """An epoch part and how many frame parts to send with it."""
    n = draw(st.integers(1, 3))
    stamps = sorted(draw(st.lists(numbers(-1e3, 1e3), min_size=n, max_size=n)))
    epoch: dict[str, Any] = {
        "sequence": draw(st.sampled_from([1] * 6 + [0, 2, 2**31 - 1])),
        "frames": [draw(frame_entries(meta, t)) for t in stamps],
    }
    if draw(st.booleans()):
        epoch["imu"] = _imu(draw, stamps[0])
    if draw(st.booleans()):
        epoch["steps"] = [{"t": stamps[-1], "heading_deg": draw(numbers(-360, 360))}]
    if draw(st.booleans()):
        pa = st.one_of(st.floats(8e4, 1.1e5), numbers(3e4, 1.2e5))
        epoch["barometer"] = [{"t": stamps[0], "pressure_pa": draw(pa)}]
    parts = draw(st.sampled_from([n] * 8 + [0, n - 1, n + 1, 9]))
    return epoch, parts


def _epoch_text(draw: st.DrawFn, epoch: dict[str, Any]) -> str:
    """The epoch as JSON, or mangled: cut short, a wrong type, an unknown field."""
    kind = draw(st.sampled_from(["json"] * 12 + ["cut", "type", "extra", "text"]))
    text = json.dumps(epoch)
    if kind == "cut":
        return text[: draw(st.integers(0, len(text) - 1))]
    if kind == "type":
        field = draw(st.sampled_from(["sequence", "frames", "imu", "barometer"]))
        return json.dumps({**epoch, field: draw(st.sampled_from(["x", -1, None, [], {}]))})
    if kind == "extra":
        return json.dumps({**epoch, "unexpected": 1})
    if kind == "text":
        return draw(st.text(max_size=64))
    return text


@st.composite
def bodies(draw: st.DrawFn, image: bytes, meta: dict[str, Any]) -> dict[str, Any]:
    epoch, parts = draw(epochs(meta))
    frames = [
        (f"f{i}.img", draw(images(image)), draw(st.sampled_from(_MEDIA))) for i in range(parts)
    ]
    return {
        "epoch": _epoch_text(draw, epoch),
        "frames": frames,
        # An epoch first, before every stamp or after them (which then go back).
        "warm_up": draw(st.sampled_from([None, None, -2e3, -2e3, 1e3])),
    }


def _check(r: Any, body: dict[str, Any]) -> None:
    assert r.status_code < 500, (r.status_code, r.text, body["epoch"][:300])
    if r.status_code >= 400:
        assert r.headers["content-type"].startswith("application/problem+json"), r.text
        problem = r.json()
        assert problem["status"] == r.status_code and problem["type"].startswith("/problems/")
        assert "Traceback" not in r.text
        return
    out = r.json()
    if out["state"] is not None:
        p = out["state"]["position"]
        assert all(math.isfinite(p[k]) for k in "xyz"), out
        assert math.isfinite(out["state"]["accuracy"]["horizontal_m"]), out


@settings(
    max_examples=EXAMPLES,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
    database=None,
)
@given(data=st.data())
def test_frame_epochs_never_answer_5xx(lab: dict[str, Any], data: st.DataObject) -> None:
    c: TestClient = lab["client"]
    body = data.draw(bodies(lab["image"], lab["meta"]))
    r = c.post("/v1/tracks", json=lab["open"])
    assert r.status_code == 201, r.text
    track = r.json()["track_id"]
    if body["warm_up"] is not None:
        first = {"sequence": 1, "steps": [{"t": body["warm_up"]}]}
        warm = c.post(f"/v1/tracks/{track}/epochs", json=first)
        assert warm.status_code == 200, warm.text
        body["epoch"] = body["epoch"].replace('"sequence": 1,', '"sequence": 2,', 1)
    files = [("frame", f) for f in body["frames"]]
    r = c.post(
        f"/v1/tracks/{track}/epochs:frames",
        data={"epoch": body["epoch"]},
        files=files or None,
    )
    _check(r, body)
    # The track is still readable whatever the epoch did.
    detail = c.get(f"/v1/tracks/{track}")
    assert detail.status_code == 200, detail.text
    c.delete(f"/v1/tracks/{track}")
