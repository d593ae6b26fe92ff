"""ITF identification as a decision over the registered codes (server.vision.itf_model), on
frames drawn by tests/vision/synth: named with a clear margin when the packet is read, left to
geometry when the window cannot tell two codes apart, never a registered name for a lamp that
sends another code."""

from __future__ import annotations

import numpy as np
import pytest

from server.vision.pipeline import extract_lamps
from server.vision.pwm_model import MARGIN_MIN
from tests.vision.synth import Frame, Itf, Lamp, render

ROW_TIME = 10e-6
UNIT_HZ = 20_000.0
#: Ten two-digit codes, as the building scenario's corridor registers them.
CODES = ["47", "48", "74", "11", "12", "90", "35", "53", "66", "08"]


def _lamp_features(code: str, diameter: float, exposure_units: float, phase: float, seed: int):
    lamp = Lamp(
        (diameter / 2 + 30.3, diameter / 2 + 25.6),
        diameter,
        0.9 * diameter,
        20.0,
        Itf(code, UNIT_HZ, phase_units=phase),
    )
    exposure = exposure_units / UNIT_HZ
    frame = Frame(
        int(diameter + 80),
        int(diameter + 70),
        [lamp],
        row_time_s=ROW_TIME,
        exposure_s=exposure,
        seed=seed,
    )
    found = extract_lamps(
        render(frame, jpeg_quality=85),
        row_time_s=ROW_TIME,
        exposure_s=exposure,
        expected=[{"scheme": "itf", "code": c, "unit_hz": UNIT_HZ} for c in CODES],
    )
    assert len(found.lamps) == 1
    return found.lamps[0]


@pytest.mark.parametrize("code", ["47", "11", "90", "08"])
@pytest.mark.parametrize("exposure_units", [1.1, 1.8])
@pytest.mark.parametrize("seed", [0, 1])
def test_a_read_packet_names_its_code_with_a_margin_over_the_others(code, exposure_units, seed):
    rng = np.random.default_rng(seed)
    lamp = _lamp_features(code, 260.0, exposure_units, float(rng.uniform(0, 37)), seed)
    identity = lamp.identity
    assert identity.identified, identity.as_dict()
    assert identity.best.signal == {"scheme": "itf", "code": code}
    assert identity.margin >= MARGIN_MIN
    # The runners-up are scored too (what geometry weighs when the reading is unsure).
    assert len(identity.hypotheses) > 1
    assert all(np.isfinite(h.log_likelihood) for h in identity.hypotheses)


@pytest.mark.parametrize("seed", range(8))
def test_a_window_shorter_than_a_packet_never_names_the_wrong_code(seed) -> None:
    rng = np.random.default_rng(100 + seed)
    code = str(rng.choice(CODES))
    lamp = _lamp_features(
        code,
        float(rng.uniform(85, 150)),
        float(rng.uniform(1.0, 1.9)),
        float(rng.uniform(0, 37)),
        seed,
    )
    identity = lamp.identity
    if identity.identified:
        assert identity.best.signal["code"] == code, identity.as_dict()


@pytest.mark.parametrize("code", ["99", "23", "57", "60"])
@pytest.mark.parametrize("seed", range(3))
def test_an_unregistered_code_is_not_given_a_registered_name(code, seed) -> None:
    rng = np.random.default_rng(200 + seed)
    lamp = _lamp_features(
        code,
        float(rng.uniform(90, 260)),
        float(rng.uniform(1.0, 1.9)),
        float(rng.uniform(0, 37)),
        seed,
    )
    assert not lamp.identity.identified, lamp.identity.as_dict()
