"""Real frames made harder: identification must hold, or refuse, never name a wrong lamp.

* Downscaled: the Luxapose frames at 1/2 and 1/3 of their size (lamps of 15-75 px; a row of
  the small frame spans several sensor rows, so its row time and exposure scale alike).
* Cropped: each lamp's window cut to about two stripe periods by darkening its other rows.
"""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from server.vision import sensor_views
from server.vision.decode import decode_grey
from server.vision.pipeline import extract_lamps
from tests.realdata import data_set, missing_reason

LUX = data_set("luxapose")
if not (LUX / "camera.json").exists():  # pragma: no cover - data kept outside the repo
    pytest.skip(missing_reason("luxapose"), allow_module_level=True)

CAMERA = json.loads((LUX / "camera.json").read_text())
RIG = json.loads((LUX / "rig.json").read_text())["lamps"]
RIG_HZ = {lamp["modulation"]["frequency_hz"] for lamp in RIG}
FRAMES = {
    "small_blob.jpg": {2000, 2500, 3000, 3500, 4000},
    "2014-02-27--18-15-03-62.jpg": {3000, 3500, 4000},
    "2014-02-27--18-16-34-97.jpg": {2000, 3000, 3500, 4000},
}


def _sensor(name: str) -> np.ndarray:
    grey = decode_grey((LUX / name).read_bytes())
    turned = grey.shape[0] > grey.shape[1]
    return next(iter(sensor_views(grey, turned)))[1]


def _lamps(sensor: np.ndarray) -> list[tuple[np.ndarray, float]]:
    """Each lamp's centre and frequency from the full frame: its best hypothesis (one lamp cut
    by the frame's edge is short of periods there; the frame path names every one right
    with geometry's help: test_luxapose_frames.py)."""
    full = extract_lamps(
        sensor, row_time_s=CAMERA["row_time_s"], exposure_s=CAMERA["exposure_s"], expected=RIG
    )
    return [
        (np.asarray(lp.center_px), lp.identity.best.signal["frequency_hz"])
        for lp in full.lamps
        if lp.identity.best is not None
    ]


def _readings(features, lamps, scale: float) -> tuple[dict[float, set], list]:
    """Per true lamp (by frequency), what the detections at its place were named (None for a
    detection left unidentified); and the names given to detections on no lamp."""
    at_lamp: dict[float, set] = {hz: set() for _, hz in lamps}
    stray = []
    for lp in features.lamps:
        name = lp.identity.best.signal["frequency_hz"] if lp.identity.identified else None
        centre = np.asarray(lp.center_px) / scale
        near = [hz for c, hz in lamps if np.hypot(*(centre - c)) < 0.5 * _minor(lp) / scale]
        if near:
            at_lamp[near[0]].add(name)
        elif name is not None:
            stray.append(name)
    return at_lamp, stray


def _minor(lp) -> float:
    u0, v0, u1, v1 = lp.bbox
    return float(min(u1 - u0, v1 - v0))


@pytest.fixture(scope="module", params=sorted(FRAMES))
def frame(request):
    sensor = _sensor(request.param)
    return request.param, sensor, _lamps(sensor)


@pytest.mark.parametrize("factor", [2, 3])
def test_downscaled_real_frames_name_every_lamp_right_or_refuse(frame, factor: int) -> None:
    name, sensor, lamps = frame
    assert {hz for _, hz in lamps} == FRAMES[name]
    h, w = sensor.shape
    small = cv2.resize(sensor, (w // factor, h // factor), interpolation=cv2.INTER_AREA)
    found = extract_lamps(
        small,
        row_time_s=CAMERA["row_time_s"] * factor,
        exposure_s=CAMERA["exposure_s"],
        expected=RIG,
    )
    at_lamp, stray = _readings(found, lamps, 1.0 / factor)
    # Never a wrong name, at a lamp or off one (a lamp split into two blobs may be named
    # twice; the frame path's association keeps one and reports the other as a duplicate).
    assert not stray, stray
    assert all(names <= {hz, None} for hz, names in at_lamp.items()), at_lamp
    # Every lamp is still detected; at 1/2 every one is named. At 1/3 (stripes of 5-11 rows
    # per period) a lamp may be left unidentified with its reason, never silently lost.
    assert all(at_lamp.values()), at_lamp
    if factor == 2:
        assert all(hz in names for hz, names in at_lamp.items()), at_lamp


def test_windows_cut_to_two_periods_name_right_or_nothing(frame) -> None:
    name, sensor, _ = frame
    full = extract_lamps(
        sensor, row_time_s=CAMERA["row_time_s"], exposure_s=CAMERA["exposure_s"], expected=RIG
    )
    cut = sensor.copy()
    for lp in full.lamps:
        hz = lp.identity.best.signal["frequency_hz"]
        period_rows = 1.0 / (hz * CAMERA["row_time_s"])
        u0, v0, u1, v1 = lp.bbox
        keep_to = int(v0 + 0.15 * (v1 - v0) + 2.2 * period_rows)
        cut[keep_to:v1, u0:u1] = 0
    found = extract_lamps(
        cut, row_time_s=CAMERA["row_time_s"], exposure_s=CAMERA["exposure_s"], expected=RIG
    )
    # (the cut lamp's centre moves up: match by frequency names, never a wrong one)
    named = {
        lp.identity.best.signal["frequency_hz"] for lp in found.lamps if lp.identity.identified
    }
    assert named <= FRAMES[name], named


def test_a_frame_of_many_glints_is_measured_within_budget() -> None:
    from server.vision.pipeline import MAX_CANDIDATES

    rng = np.random.default_rng(0)
    grey = np.full((3000, 4000), 10, np.uint8)
    for _ in range(3 * MAX_CANDIDATES):
        u, v = int(rng.integers(50, 3950)), int(rng.integers(50, 2950))
        cv2.circle(grey, (u, v), int(rng.integers(12, 30)), 230, -1)
    found = extract_lamps(grey, row_time_s=CAMERA["row_time_s"], exposure_s=CAMERA["exposure_s"])
    over = [r for r in found.rejected if r.reason == "over-budget"]
    assert "candidates-over-budget" in found.flags and over
    assert len(found.lamps) <= MAX_CANDIDATES
