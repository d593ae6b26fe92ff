"""The identity decision's guards (vision.pipeline): which registered signals are scored, and
when the free reading overrules the model's margin."""

from __future__ import annotations

import math

import pytest

from server.vision.pipeline import (
    HYPOTHESES_SCORED,
    MIN_IDENTIFYING_PERIODS,
    MODEL_FIT_BELOW_PERIODS,
    SignalHypothesis,
    _periods_in_view,
    _reading_disagrees,
    _signals_to_score,
)
from server.vision.stripes import PwmSignal

ROW_TIME_S = 10e-6
REGISTERED = [(2000.0 + 250.0 * k, 0.5) for k in range(12)]  # 5-12 % apart


def _reading(hz: float, periods: float) -> PwmSignal:
    period_rows = 1.0 / (hz * ROW_TIME_S)
    return PwmSignal(hz, 0.5, period_rows, periods, "crossings")


def _hypotheses(*hz: float) -> tuple[SignalHypothesis, ...]:
    return tuple(
        SignalHypothesis({"scheme": "pwm", "frequency_hz": f, "duty": 0.5}, -float(k), {})
        for k, f in enumerate(hz)
    )


@pytest.mark.parametrize("periods", [3.0, 6.0])
def test_a_long_window_scores_the_nearest_signals_only(periods: float) -> None:
    scored = _signals_to_score(_reading(3030.0, periods), REGISTERED)
    assert len(scored) == HYPOTHESES_SCORED
    assert {f for f, _ in scored} == {3000.0, 3250.0, 2750.0}


@pytest.mark.parametrize(
    "true_hz, read_hz, periods", [(2000.0, 3000.0, 1.0), (2250.0, 2730.0, 1.2)]
)
def test_a_short_window_scores_every_signal_its_reading_could_be(
    true_hz: float, read_hz: float, periods: float
) -> None:
    # At about one period a reading is off by tens of per cent (bench_gauntlet.py, ``fast``).
    scored = {f for f, _ in _signals_to_score(_reading(read_hz, periods), REGISTERED)}
    assert true_hz in scored
    assert len(scored) > HYPOTHESES_SCORED


@pytest.mark.parametrize(
    "hypotheses, disagrees",
    [
        ((4250.0, 4000.0), True),  # the model's best is not the signal the edges read
        ((4000.0, 4250.0), False),
        ((4250.0, 4500.0), False),  # no scored signal nearer the reading than the best
    ],
)
def test_a_trustworthy_reading_overrules_a_model_that_disagrees(hypotheses, disagrees) -> None:
    reading = _reading(3999.0, MODEL_FIT_BELOW_PERIODS + 1.0)
    assert _reading_disagrees(_hypotheses(*hypotheses), reading, 0.01) is disagrees


def test_a_short_reading_does_not_overrule_the_model() -> None:
    reading = _reading(2160.0, MODEL_FIT_BELOW_PERIODS - 0.5)  # biased high at two periods
    assert not _reading_disagrees(_hypotheses(2000.0, 2250.0), reading, 0.01)


def test_a_reading_within_the_row_time_spread_agrees() -> None:
    reading = _reading(4000.0 * math.exp(0.025), 4.0)  # 2.5 % off: within 3 sigma of 1 %
    assert not _reading_disagrees(_hypotheses(4000.0, 4250.0), reading, 0.01)


@pytest.mark.parametrize("periods", [MODEL_FIT_BELOW_PERIODS, 4.0, 8.0])
def test_the_only_registered_signal_is_refused_far_from_a_trustworthy_reading(periods) -> None:
    # An ITF packet read as 2470 Hz PWM in a building whose only lamp sends 2000 Hz: the
    # model bent its free pulse amplitudes onto 2000 Hz (seen on a rendered chen2024 frame).
    assert _reading_disagrees(_hypotheses(2000.0), _reading(2470.0, periods), 0.01)
    # A reading as far off as its own error allows still agrees.
    near = 2000.0 * math.exp(0.03 + 0.25 / periods)
    assert not _reading_disagrees(_hypotheses(2000.0), _reading(near, periods), 0.01)


@pytest.mark.parametrize(
    "read_hz, best_hz, periods_read, short",
    [
        (3104.0, 4250.0, 1.65, True),  # LED chips made a faster signal fit 53 rows better
        (4200.0, 4250.0, 2.2, False),  # both show more than two periods
        (4250.0, 2000.0, 2.2, True),  # the best itself shows about one period
    ],
)
def test_a_window_holds_the_periods_both_the_best_and_the_reading_show(
    read_hz: float, best_hz: float, periods_read: float, short: bool
) -> None:
    reading = _reading(read_hz, periods_read)
    rows = round(periods_read * reading.period_rows)
    best_period_rows = 1.0 / (best_hz * ROW_TIME_S)
    assert (_periods_in_view(rows, best_period_rows, reading) < MIN_IDENTIFYING_PERIODS) is short
