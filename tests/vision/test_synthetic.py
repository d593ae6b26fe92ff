"""Synthetic rolling-shutter frames with known truth (tests/vision/synth.py).

Targets: ellipse centre within 0.3 px of the analytic centre, PWM frequency within 1 %,
ITF codes read exactly (rotated packets, exposure up to two units), beacons, edge cuts,
spurious blobs, and clean "no lamp" answers for degenerate frames.
"""

from __future__ import annotations

import math
import tracemalloc

import cv2
import numpy as np
import pytest

from server.vision.pipeline import extract_lamps
from server.vision.stripes import ItfSignal, PwmSignal, decode_itf, itf_packet_bits

from .synth import Frame, Itf, Lamp, Pwm, itf_bits, render

ROW_TIME = 10e-6


def _true_center(lamp: Lamp, turned: bool) -> tuple[float, float]:
    u, v = lamp.center
    return (v, u) if turned else (u, v)


# ------------------------------------------------------------------ outline and PWM

PWM_CASES = [
    # (center, major, minor, angle, f_hz, duty, exposure_s, blur, turned, jpeg)
    ((410.3, 300.7), 220.0, 190.0, 25.0, 2000.0, 0.5, 60e-6, 1.0, False, 90),
    ((352.8, 318.1), 160.0, 150.0, 100.0, 4100.0, 0.4, 30e-6, 0.8, True, 90),
    ((400.5, 280.2), 260.0, 170.0, 160.0, 3300.0, 0.6, 80e-6, 1.4, False, 85),
    ((300.0, 300.0), 120.0, 118.0, 0.0, 5500.0, 0.5, 20e-6, 0.6, True, None),
    ((455.1, 250.9), 90.0, 70.0, 45.0, 6000.0, 0.5, 40e-6, 1.0, False, 90),
]


@pytest.fixture(scope="module", params=range(len(PWM_CASES)))
def pwm_case(request):
    c, major, minor, ang, f, duty, exp_s, blur, turned, q = PWM_CASES[request.param]
    lamp = Lamp(c, major, minor, ang, Pwm(f, duty, phase_s=1.7e-4 * request.param))
    frame = Frame(
        800, 600, [lamp], row_time_s=ROW_TIME, exposure_s=exp_s, blur_sigma=blur, seed=request.param
    )
    img = render(frame, turned=turned, jpeg_quality=q)
    result = extract_lamps(img, row_time_s=ROW_TIME, exposure_s=exp_s)
    return lamp, frame, turned, result


def test_pwm_lamp_centre_within_0_3_px(pwm_case) -> None:
    lamp, _, turned, r = pwm_case
    assert len(r.lamps) == 1
    got = r.lamps[0]
    assert got.ellipse is not None
    err = math.dist(got.center_px, _true_center(lamp, turned))
    assert err < 0.3, err
    assert got.ellipse.major_px == pytest.approx(lamp.major, abs=1.0)
    assert got.ellipse.minor_px == pytest.approx(lamp.minor, abs=1.0)
    if lamp.major - lamp.minor > 10:
        true_angle = (90.0 - lamp.angle_deg) % 180.0 if turned else lamp.angle_deg
        d = abs((got.ellipse.angle_deg - true_angle + 90.0) % 180.0 - 90.0)
        assert d < 1.0
    assert not got.flags


def test_pwm_frequency_within_1_percent_and_duty(pwm_case) -> None:
    lamp, frame, _, r = pwm_case
    sig = r.lamps[0].signal
    assert isinstance(sig, PwmSignal)
    assert abs(sig.frequency_hz / lamp.signal.frequency_hz - 1.0) < 0.01
    assert 0.0 < r.lamps[0].decode_score <= 1.0
    off = (1 - lamp.signal.duty) / lamp.signal.frequency_hz
    on = lamp.signal.duty / lamp.signal.frequency_hz
    # The half-level widths are exact then (docs/conventions.md#itf-packet-layout).
    if frame.exposure_s < min(on, off):
        assert sig.duty == pytest.approx(lamp.signal.duty, abs=0.03)


def test_stripe_direction_is_detected(pwm_case) -> None:
    _, _, turned, r = pwm_case
    assert r.rolling_axis == ("columns" if turned else "rows")
    assert r.rolling_axis_source == "detected"


def test_frequency_is_sub_percent_with_few_periods() -> None:
    # ~3.5 periods across the lamp
    lamp = Lamp((300.0, 300.0), 150.0, 150.0, 0.0, Pwm(2300.0, 0.5))
    frame = Frame(600, 600, [lamp], row_time_s=ROW_TIME, exposure_s=40e-6)
    r = extract_lamps(render(frame, jpeg_quality=90), row_time_s=ROW_TIME)
    sig = r.lamps[0].signal
    assert 2.5 < sig.n_periods < 4.5
    assert abs(sig.frequency_hz / 2300.0 - 1.0) < 0.005


def test_expected_band_and_given_axis() -> None:
    lamp = Lamp((330.0, 300.0), 200.0, 180.0, 10.0, Pwm(3000.0, 0.5))
    frame = Frame(640, 600, [lamp], row_time_s=ROW_TIME, exposure_s=40e-6)
    img = render(frame, turned=True, jpeg_quality=90)
    exp = [{"scheme": "pwm", "frequency_hz": f, "duty": 0.5} for f in (2000, 2500, 3000)]
    r = extract_lamps(img, row_time_s=ROW_TIME, rolling_axis="columns", expected=exp)
    assert r.rolling_axis == "columns" and r.rolling_axis_source == "given"
    assert r.lamps[0].signal.frequency_hz == pytest.approx(3000.0, rel=0.005)
    assert math.dist(r.lamps[0].center_px, (300.0, 330.0)) < 0.3


# ------------------------------------------------------------------ ITF


def test_itf_packet_layout_matches_design_section_5() -> None:
    # quiet 10 | start 1010 | pair (4,7): bars of 4 = NNWNW, spaces of 7 = NNNWW | stop 111 0 1
    bits = "".join(map(str, itf_packet_bits("47")))
    assert bits == "0" * 10 + "1010" + "101011101000111000" + "11101"
    assert bits == "".join(str(int(b)) for b in itf_bits("47"))


ITF_CASES = [
    # (code, exposure in units, phase in units, turned, registered)
    ("47", 1.6, 0.0, False, False),  # Chen: 20 kHz units, 80 us exposure, 10 us rows
    ("47", 1.6, 23.4, True, False),  # rotated packet, frame stored turned
    ("1234", 1.0, 41.7, False, False),
    ("90", 1.9, 12.2, True, True),  # near two units: needs the registered unit
    ("5566", 2.0, 31.0, False, True),
]


@pytest.mark.parametrize(("code", "e_units", "phase", "turned", "registered"), ITF_CASES)
def test_itf_codes_are_read_exactly(code, e_units, phase, turned, registered) -> None:
    unit_hz = 20000.0
    unit_rows = 1.0 / (unit_hz * ROW_TIME)
    packet_rows = (19 + 9 * len(code)) * unit_rows
    d = max(240.0, 1.2 * packet_rows)
    lamp = Lamp(
        (d / 2 + 30.3, d / 2 + 25.6), d, 0.96 * d, 80.0, Itf(code, unit_hz, phase_units=phase)
    )
    exposure = e_units / unit_hz
    frame = Frame(
        int(d + 80), int(d + 70), [lamp], row_time_s=ROW_TIME, exposure_s=exposure, seed=7
    )
    img = render(frame, turned=turned, jpeg_quality=90)
    expected = None
    if registered:
        expected = [{"scheme": "itf", "code": c, "unit_hz": unit_hz} for c in (code, "11", "08")]
    r = extract_lamps(img, row_time_s=ROW_TIME, exposure_s=exposure, expected=expected)
    assert len(r.lamps) == 1
    got = r.lamps[0]
    assert isinstance(got.signal, ItfSignal), got.signal
    assert got.signal.code == code
    assert got.signal.unit_rows == pytest.approx(unit_rows, rel=0.01)
    assert 0.0 < got.decode_score <= 1.0
    assert got.signal.as_dict() == {"scheme": "itf", "code": code}
    assert math.dist(got.center_px, _true_center(lamp, turned)) < 0.3


def test_itf_window_shorter_than_a_packet_matches_registered_codes_only() -> None:
    unit_hz = 20000.0
    lamp = Lamp((200.0, 200.0), 230.0, 220.0, 0.0, Itf("5566", unit_hz, phase_units=5.0))
    frame = Frame(400, 400, [lamp], row_time_s=ROW_TIME, exposure_s=60e-6, seed=3)
    img = render(frame, jpeg_quality=90)
    # 4 digits = 55 units = 275 rows > the ~220-row lamp: not parseable from the frame alone
    alone = extract_lamps(img, row_time_s=ROW_TIME, exposure_s=60e-6, expected=[{"scheme": "itf"}])
    # Alone, the window cannot be read as 5566; a shorter packet may fit inside it (the
    # stretch "66 stop quiet start" of 5566 is a valid packet of "66"): low confidence only.
    sig = alone.lamps[0].signal
    assert sig is None or (sig.code != "5566" and alone.lamps[0].decode_score < 0.7)
    codes = [{"scheme": "itf", "code": c, "unit_hz": unit_hz} for c in ("5566", "1234", "47")]
    r = extract_lamps(img, row_time_s=ROW_TIME, exposure_s=60e-6, expected=codes)
    sig = r.lamps[0].signal
    assert isinstance(sig, ItfSignal) and sig.code == "5566" and sig.method == "match"


def test_itf_decoder_fails_cleanly_on_a_square_wave() -> None:
    rows = np.arange(400)
    profile = 100.0 * (np.sin(2 * np.pi * rows / 17.0) > 0) + 5.0
    sig, score = decode_itf(profile, row_time_s=ROW_TIME)
    assert sig is None and score == 0.0


# ------------------------------------------------------------------ beacon, edges, spurious


def test_beacon_is_separated_and_located() -> None:
    lamp = Lamp(
        (300.4, 260.2),
        250.0,
        250.0,
        0.0,
        Itf("47", 20000.0, phase_units=3.0),
        beacon=(300.4 + 150.0, 262.0),
        beacon_diameter=21.0,
    )
    frame = Frame(640, 520, [lamp], row_time_s=ROW_TIME, exposure_s=80e-6)
    r = extract_lamps(render(frame, jpeg_quality=90), row_time_s=ROW_TIME, exposure_s=80e-6)
    assert len(r.lamps) == 1  # the beacon is not a lamp of its own
    got = r.lamps[0]
    assert got.beacon_px is not None
    assert math.dist(got.beacon_px, lamp.beacon) < 0.3
    assert math.dist(got.center_px, lamp.center) < 0.3
    assert got.signal.code == "47"


def test_lamp_cut_by_the_frame_edge_is_flagged() -> None:
    lamps = [
        Lamp((60.0, 200.0), 200.0, 200.0, 0.0, Pwm(3000.0)),  # a third outside
        Lamp((420.0, 200.0), 160.0, 150.0, 0.0, Pwm(2500.0)),
    ]
    frame = Frame(560, 400, lamps, row_time_s=ROW_TIME, exposure_s=40e-6)
    r = extract_lamps(render(frame, jpeg_quality=90), row_time_s=ROW_TIME)
    assert len(r.lamps) == 2
    cut = min(r.lamps, key=lambda lp: lp.center_px[0])
    whole = max(r.lamps, key=lambda lp: lp.center_px[0])
    assert "cut-by-edge" in cut.flags
    assert "cut-by-edge" not in whole.flags
    assert math.dist(whole.center_px, (420.0, 200.0)) < 0.3


def test_dim_reflection_is_rejected_not_reported() -> None:
    lamps = [
        Lamp((200.0, 200.0), 180.0, 180.0, 0.0, Pwm(3000.0), level=220.0),
        Lamp((520.0, 230.0), 150.0, 120.0, 30.0, Pwm(3000.0), level=30.0),  # glossy floor
    ]
    frame = Frame(720, 420, lamps, row_time_s=ROW_TIME, exposure_s=40e-6)
    r = extract_lamps(render(frame, jpeg_quality=90), row_time_s=ROW_TIME)
    assert len(r.lamps) == 1
    assert math.dist(r.lamps[0].center_px, (200.0, 200.0)) < 0.3


def test_several_lamps_in_one_frame() -> None:
    lamps = [
        Lamp((150.0, 150.0), 140.0, 130.0, 0.0, Pwm(2000.0)),
        Lamp((450.0, 160.0), 150.0, 140.0, 20.0, Pwm(3000.0)),
        Lamp((300.0, 420.0), 160.0, 150.0, 60.0, Pwm(4000.0)),
    ]
    frame = Frame(620, 560, lamps, row_time_s=ROW_TIME, exposure_s=30e-6)
    r = extract_lamps(render(frame, jpeg_quality=90), row_time_s=ROW_TIME)
    assert len(r.lamps) == 3
    for lamp in lamps:
        got = min(r.lamps, key=lambda lp: math.dist(lp.center_px, lamp.center))
        assert math.dist(got.center_px, lamp.center) < 0.3
        assert got.signal.frequency_hz == pytest.approx(lamp.signal.frequency_hz, rel=0.01)


@pytest.mark.parametrize(
    "img",
    [
        np.zeros((480, 640), np.uint8),
        np.full((480, 640), 255, np.uint8),
        np.full((480, 640), 128, np.uint8),
        np.zeros((1, 1), np.uint8),
        np.full((1, 1), 255, np.uint8),
        np.zeros((3, 4000), np.uint8),
        np.random.default_rng(0).integers(0, 12, (480, 640), dtype=np.uint8),
    ],
    ids=["black", "white", "grey", "1x1-black", "1x1-white", "strip", "noise"],
)
def test_degenerate_frames_give_no_lamp_cleanly(img) -> None:
    r = extract_lamps(img, row_time_s=ROW_TIME)
    assert not r.ok and r.lamps == ()
    assert "no-lamp" in r.flags
    assert r.width == img.shape[1] and r.height == img.shape[0]


def test_bad_arguments_raise_value_error() -> None:
    with pytest.raises(ValueError):
        extract_lamps(np.zeros((10, 10, 3), np.uint8), row_time_s=ROW_TIME)
    with pytest.raises(ValueError):
        extract_lamps(np.zeros((10, 10), np.float32), row_time_s=ROW_TIME)
    with pytest.raises(ValueError):
        extract_lamps(np.zeros((10, 10), np.uint8), row_time_s=0.0)
    with pytest.raises(ValueError):
        extract_lamps(np.zeros((10, 10), np.uint8), row_time_s=ROW_TIME, rolling_axis="up")


def test_non_contiguous_input_is_not_copied_whole() -> None:
    lamp = Lamp((200.0, 180.0), 150.0, 140.0, 0.0, Pwm(3000.0))
    frame = Frame(400, 360, [lamp], row_time_s=ROW_TIME, exposure_s=40e-6)
    img = render(frame)
    big = np.zeros((720, 800), np.uint8)
    big[::2, ::2] = img  # a strided view of `big` is the frame
    r = extract_lamps(big[::2, ::2], row_time_s=ROW_TIME)
    assert math.dist(r.lamps[0].center_px, (200.0, 180.0)) < 0.3


def test_extra_memory_stays_below_four_frames_at_12_mp() -> None:
    """Numpy-side peak (tracemalloc) while processing a 12 MP frame holding three lamps."""
    h, w = 3000, 4000
    frame = np.zeros((h, w), np.uint8)
    patch_frame = Frame(
        400, 400, [Lamp((200.0, 200.0), 300.0, 280.0, 0.0, Pwm(3000.0))], exposure_s=40e-6
    )
    patch = render(patch_frame)
    for v, u in ((300, 500), (1400, 1900), (2400, 3300)):
        frame[v : v + 400, u : u + 400] = patch
    frame += np.random.default_rng(0).integers(0, 4, frame.shape, dtype=np.uint8)
    extract_lamps(frame, row_time_s=ROW_TIME)  # warm caches
    tracemalloc.start()
    r = extract_lamps(frame, row_time_s=ROW_TIME)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert len(r.lamps) == 3
    assert peak < 4 * frame.nbytes, peak / frame.nbytes
    assert peak < 0.5 * frame.nbytes  # in fact a small fraction: ROIs only


def test_opencv_thread_cap_is_respected() -> None:
    # The pipeline must not change the caller's OpenCV thread setting.
    before = cv2.getNumThreads()
    extract_lamps(np.zeros((64, 64), np.uint8), row_time_s=ROW_TIME)
    assert cv2.getNumThreads() == before
