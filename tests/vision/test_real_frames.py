"""The real Luxapose frames: every lamp found, nothing spurious, frequencies, stripe axis,
centres consistent with the rig (docs/datasets.md#real-data-the-tests-read).

``small_blob.jpg`` (7712x4352, stripes along rows): five lamps. The one "near the top edge"
(2000 Hz) has its blob starting ~520 px below the top row and its whole outline inside the
frame: it is a complete lamp and must *not* be flagged ``cut-by-edge``.

``2014-02-27--18-15-03-62.jpg`` (4352x7712, stored turned: stripes along columns): three bright
lamps at 3000, 3500 and 4000 Hz.

Each 33 MP frame is decoded once per module (module-scoped fixtures).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from server.vision.decode import decode_grey
from server.vision.pipeline import extract_lamps
from server.vision.stripes import PwmSignal
from tests.realdata import data_set, missing_reason

LUXAPOSE = data_set("luxapose")
if not (LUXAPOSE / "camera.json").exists():  # pragma: no cover - data kept outside the repo
    pytest.skip(missing_reason("luxapose"), allow_module_level=True)

CAMERA = json.loads((LUXAPOSE / "camera.json").read_text())
RIG = json.loads((LUXAPOSE / "rig.json").read_text())
RIG_FREQS = sorted(lamp["modulation"]["frequency_hz"] for lamp in RIG["lamps"])
ROW_TIME = CAMERA["row_time_s"]
EXPOSURE = CAMERA["exposure_s"]
#: Identification tolerance: 2 % of the frequency, well inside half the 500 Hz rig step.
FREQ_TOL = 0.02


@pytest.fixture(scope="module")
def small_blob() -> np.ndarray:
    return decode_grey((LUXAPOSE / "small_blob.jpg").read_bytes())


@pytest.fixture(scope="module")
def rotated() -> np.ndarray:
    return decode_grey((LUXAPOSE / "2014-02-27--18-15-03-62.jpg").read_bytes())


@pytest.fixture(scope="module")
def small_blob_result(small_blob):
    return extract_lamps(small_blob, row_time_s=ROW_TIME, exposure_s=EXPOSURE)


@pytest.fixture(scope="module")
def rotated_result(rotated):
    return extract_lamps(rotated, row_time_s=ROW_TIME, exposure_s=EXPOSURE)


def _identify(lamps) -> dict[int, object]:
    """Rig frequency -> lamp, each measured frequency within FREQ_TOL of its rig lamp."""
    out: dict[int, object] = {}
    for lamp in lamps:
        assert isinstance(lamp.signal, PwmSignal), lamp
        f = lamp.signal.frequency_hz
        rig = min(RIG_FREQS, key=lambda r: abs(r - f))
        assert abs(f - rig) <= FREQ_TOL * rig, (f, rig)
        assert rig not in out, f"two lamps identified as {rig} Hz"
        out[rig] = lamp
    return out


def test_small_blob_sizes(small_blob, rotated) -> None:
    assert small_blob.shape == (4352, 7712)
    assert rotated.shape == (7712, 4352)


def test_small_blob_finds_exactly_the_five_lamps(small_blob_result) -> None:
    r = small_blob_result
    assert r.width == 7712 and r.height == 4352
    assert len(r.lamps) == 5, [lp.center_px for lp in r.lamps]
    ids = _identify(r.lamps)
    assert sorted(ids) == RIG_FREQS
    for lamp in r.lamps:
        assert lamp.ellipse is not None
        assert 40 < lamp.ellipse.minor_px <= lamp.ellipse.major_px < 200
        assert lamp.beacon_px is None  # the rig has no beacons: none may be invented
        assert 0.0 < lamp.decode_score <= 1.0
        # 50 % duty; blur, gamma and LED chips make the half-level widths of real stripes
        # uneven, so the duty is only roughly right (identification is by frequency).
        assert 0.25 < lamp.signal.duty < 0.75


def test_small_blob_stripes_run_along_rows(small_blob_result) -> None:
    assert small_blob_result.rolling_axis == "rows"
    assert small_blob_result.rolling_axis_source == "detected"


def test_small_blob_top_lamp_is_complete_not_cut(small_blob_result) -> None:
    top = min(small_blob_result.lamps, key=lambda lp: lp.center_px[1])
    assert top.signal.frequency_hz == pytest.approx(2000, rel=FREQ_TOL)
    assert 400 < top.center_px[1] < 800  # "near the top edge"
    assert top.bbox[1] > 400
    assert "cut-by-edge" not in top.flags
    assert not any("cut-by-edge" in lp.flags for lp in small_blob_result.lamps)


def test_small_blob_layout_matches_the_rig(small_blob_result) -> None:
    """f4000 is the middle lamp; the corners 2000-2500-3000-3500 go round it in order."""
    ids = _identify(small_blob_result.lamps)
    c = np.array(ids[4000].center_px)
    corners = [2000, 2500, 3000, 3500]
    ang = {f: math.atan2(*(np.array(ids[f].center_px) - c)[::-1]) for f in corners}
    order = sorted(corners, key=lambda f: ang[f])
    k = order.index(2000)
    cyc = order[k:] + order[:k]
    assert cyc in ([2000, 2500, 3000, 3500], [2000, 3500, 3000, 2500])
    # the middle lamp lies inside the quadrilateral of the corners
    poly = np.array([ids[f].center_px for f in cyc])

    def cross(p, q):
        return p[0] * q[1] - p[1] * q[0]

    cross = [cross(poly[(i + 1) % 4] - poly[i], c - poly[i]) for i in range(4)]
    assert all(x > 0 for x in cross) or all(x < 0 for x in cross)


def test_rotated_frame_finds_the_three_bright_lamps(rotated_result) -> None:
    r = rotated_result
    assert r.width == 4352 and r.height == 7712
    assert len(r.lamps) == 3, [lp.center_px for lp in r.lamps]
    ids = _identify(r.lamps)
    assert sorted(ids) == [3000, 3500, 4000]
    for lamp in r.lamps:
        assert "cut-by-edge" not in lamp.flags
        assert lamp.beacon_px is None


def test_rotated_frame_stripes_run_along_columns(rotated_result) -> None:
    assert rotated_result.rolling_axis == "columns"
    assert rotated_result.rolling_axis_source == "detected"


def test_rotated_frame_layout_matches_the_rig(rotated_result) -> None:
    """f4000 in the middle, f3000 and f3500 on two corners of one 71 cm side: the
    half-diagonals meet at ~88 degrees and the side is ~1.39x a half-diagonal."""
    ids = _identify(rotated_result.lamps)
    c = np.array(ids[4000].center_px)
    a = np.array(ids[3000].center_px) - c
    b = np.array(ids[3500].center_px) - c
    angle = math.degrees(math.acos(a @ b / np.linalg.norm(a) / np.linalg.norm(b)))
    assert 78 < angle < 98
    side = np.linalg.norm(a - b)
    assert 1.25 < side / np.linalg.norm(a) < 1.55
    assert 1.25 < side / np.linalg.norm(b) < 1.55


def test_given_axis_and_registered_signals_agree_with_detection(rotated, rotated_result) -> None:
    r = extract_lamps(
        rotated,
        row_time_s=ROW_TIME,
        exposure_s=EXPOSURE,
        rolling_axis="columns",
        expected=RIG["lamps"],
    )
    assert r.rolling_axis_source == "given"
    assert len(r.lamps) == 3
    got = sorted(lp.signal.frequency_hz for lp in r.lamps)
    ref = sorted(lp.signal.frequency_hz for lp in rotated_result.lamps)
    assert got == pytest.approx(ref, rel=2e-3)  # the band only moves the FFT grid
    assert all(lp.identity.identified for lp in r.lamps)
    named = sorted(lp.identity.best.signal["frequency_hz"] for lp in r.lamps)
    assert named == [3000, 3500, 4000]
    # same lamps (the registered duty fixes the closing kernel, which moves the irregular
    # irregular real outlines by about a pixel)
    for lp in r.lamps:
        assert min(math.dist(lp.center_px, q.center_px) for q in rotated_result.lamps) < 3.0


def test_features_are_json_ready(small_blob_result) -> None:
    d = small_blob_result.as_dict()
    json.dumps(d)
    assert {"roi", "shape", "signal", "total"} <= set(d["timings_ms"])
    lamp = d["lamps"][0]
    assert lamp["signal"]["scheme"] == "pwm" and set(lamp["signal"]) == {
        "scheme",
        "frequency_hz",
        "duty",
    }
    assert set(lamp["ellipse"]) == {"center_px", "major_px", "minor_px", "angle_deg"}
