"""A lamp cut by the frame's edge: its centre is the visible part's, so the frame path states
a sigma of its own for it (docs/algorithms.md#identification), echoed in the features."""

from __future__ import annotations

import math

import pytest

from server.services.frames import cut_centre_sigma_px
from server.vision.pipeline import extract_lamps
from tests.vision.synth import Frame, Lamp, Pwm, render

ROW_TIME = 10e-6


@pytest.mark.parametrize("outside", [0.2, 0.35, 0.5])
def test_a_cut_lamp_states_a_centre_sigma_its_error_is_within(outside: float) -> None:
    diameter = 200.0
    centre = (diameter * (0.5 - outside), 200.0)  # ``outside`` of the disc left of the frame
    lamps = [
        Lamp(centre, diameter, diameter, 0.0, Pwm(3000.0)),
        Lamp((420.0, 200.0), 160.0, 150.0, 0.0, Pwm(2500.0)),
    ]
    frame = Frame(560, 400, lamps, row_time_s=ROW_TIME, exposure_s=40e-6)
    found = extract_lamps(render(frame, jpeg_quality=90), row_time_s=ROW_TIME).lamps
    cut = min(found, key=lambda lp: lp.center_px[0])
    whole = max(found, key=lambda lp: lp.center_px[0])
    sigma = cut_centre_sigma_px(cut)
    assert sigma is not None and cut_centre_sigma_px(whole) is None
    error = math.dist(cut.center_px, centre)
    assert error <= 2.0 * sigma  # the stated sigma covers the cut's bias
    assert sigma <= diameter / 2  # and stays a fraction of the lamp
