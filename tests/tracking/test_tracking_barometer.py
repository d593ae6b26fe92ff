"""The barometer in the tracking filter: the pressure model, the offset state ``b_h``, a
level change, and states stored before ``b_h`` existed."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from server.positioning.tracking import BarometerReading, TrackFilter, rts_smooth
from server.positioning.tracking.barometer import (
    altitude_sigma,
    pressure_altitude,
    pressure_at,
    scale_height,
)
from server.positioning.tracking.types import IBH, IZ, N_STATE
from tests.tracking.test_tracking_filter import _started, _still

GROUND = 50.0  # the building's floor above the reference surface


def _readings(t0: float, seconds: float, z: float, hz: float = 10.0) -> list[BarometerReading]:
    return [
        BarometerReading(t0 + k / hz, pressure_at(GROUND + z)) for k in range(int(seconds * hz))
    ]


def _run(f: TrackFilter, t0: float, seconds: float, z: float) -> list:
    """Half-second epochs of a still phone with the barometer at height ``z``."""
    out = []
    for k in range(int(seconds * 2)):
        a = t0 + 0.5 * k
        out.append(f.process(_still(a, 0.5), barometer=_readings(a, 0.5, z)))
    return out


def test_the_pressure_model_is_the_hypsometric_equation() -> None:
    assert scale_height() == pytest.approx(8581.0, abs=0.5)  # R T / (g M) at 20 °C
    # About 12 Pa per metre near the ground, and exactly invertible.
    assert pressure_at(0.0) - pressure_at(1.0) == pytest.approx(11.8, abs=0.1)
    assert pressure_altitude(pressure_at(123.4)) == pytest.approx(123.4, abs=1e-9)
    assert altitude_sigma(101_325.0, 1.5) == pytest.approx(0.127, abs=1e-3)


def test_the_first_reading_sets_the_offset_and_later_ones_hold_the_height() -> None:
    f = _started()
    z0, pzz0 = float(f.x[IZ]), float(f.P[IZ, IZ])
    res = _run(f, 0.0, 0.5, 1.3)[0]
    baro = [o for o in res.outcomes if o.kind == "barometer"]
    assert len(baro) == 5 and all(o.used for o in baro)
    assert baro[0].reason == "barometer-reference-set"
    # b_h = h - z, so the offset is as uncertain as z and anti-correlated with it.
    assert f.x[IBH] + f.x[IZ] == pytest.approx(GROUND + 1.3, abs=1e-6)
    assert f.P[IBH, IZ] < 0
    # Thirty seconds with no lamp: the height random walk alone would grow z's variance by
    # height_walk^2 * 30 s; the barometer slows that (its own offset drifts, so not to zero).
    _run(f, 0.5, 30.0, 1.3)
    grown = pzz0 + f.config.noise.height_walk**2 * 30.0
    assert f.P[IZ, IZ] < 0.8 * grown
    assert abs(f.x[IZ] - z0) < 0.05


def test_a_level_change_restarts_the_height_from_the_barometer() -> None:
    f = _started()
    _run(f, 0.0, 5.0, 1.3)
    x_before = f.x[:2].copy()
    results = _run(f, 5.0, 4.0, 1.3 + 3.5)  # up one floor (a lift)
    reasons = [o.reason for r in results for o in r.outcomes if o.kind == "barometer"]
    assert "barometer-gated" in reasons
    assert "height-reset-to-barometer" in reasons
    assert f.x[IZ] == pytest.approx(1.3 + 3.5, abs=0.1)
    assert 3 * math.sqrt(f.P[IZ, IZ]) > abs(f.x[IZ] - 4.8)
    np.testing.assert_allclose(f.x[:2], x_before, atol=1e-6)  # the horizontal state stays
    # The restart is a smoother boundary: what came before it is not pulled up a floor.
    nodes = [n for r in results for n in r.nodes]
    assert any(n.reset for n in nodes)
    smoothed = rts_smooth(nodes)
    first_reset = next(k for k, n in enumerate(nodes) if n.reset)
    assert smoothed[0][0][IZ] < 2.0 and smoothed[first_reset][0][IZ] > 4.0


def test_one_outlying_reading_is_gated_not_a_level_change() -> None:
    f = _started()
    _run(f, 0.0, 2.0, 1.3)
    res = f.process(_still(2.0, 0.5), barometer=[BarometerReading(2.1, pressure_at(GROUND + 6.0))])
    assert [o.reason for o in res.outcomes if o.kind == "barometer"] == ["barometer-gated"]
    assert f.x[IZ] == pytest.approx(1.3, abs=0.05)


def test_readings_before_the_first_lamp_are_not_used() -> None:
    f = TrackFilter()
    res = f.process(_still(0.0, 0.5), barometer=_readings(0.0, 0.5, 1.3))
    assert {(o.used, o.reason) for o in res.outcomes} == {(False, "not-initialized")}


def test_a_state_stored_before_the_barometer_continues() -> None:
    f = _started()
    d = json.loads(json.dumps(f.to_dict()))
    d["x"], d["P"] = d["x"][:7], [row[:7] for row in d["P"][:7]]
    d["F"] = [row[:7] for row in d["F"][:7]]
    for k in ("baro_ready", "baro_rejected"):
        d.pop(k)
    g = TrackFilter.from_dict(d)
    assert g.x.shape == (N_STATE,) and g.P.shape == (N_STATE, N_STATE)
    res = _run(g, 0.0, 1.0, 1.3)
    assert all(o.used for r in res for o in r.outcomes if o.kind == "barometer")
    np.testing.assert_allclose(g.x[:7], f.x[:7], atol=0.05)
