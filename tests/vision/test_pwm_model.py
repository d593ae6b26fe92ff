"""Identification as a decision over the registered signals (server.vision.pwm_model), on
row profiles with an uneven lamp, driver edges, halo, noise and 1.5-6 periods in view."""

from __future__ import annotations

import numpy as np
import pytest

from server.vision.pwm_model import MARGIN_MIN, fit_pwm, score_hypotheses
from server.vision.stripes import decode_pwm
from tests.vision.profiles import LUMIA_ROW_TIME_S, Profile, render

RIG = [(2000.0, 0.5), (2500.0, 0.5), (3000.0, 0.5), (3500.0, 0.5), (4000.0, 0.5)]
ROW = LUMIA_ROW_TIME_S


def _identify(prof: np.ndarray, registered, spec: Profile, row_time_sigma: float = 0.01):
    sig, _, _ = decode_pwm(prof, row_time_s=ROW, band_hz=(1600.0, 5000.0))
    assert sig is not None
    return score_hypotheses(
        prof,
        registered,
        row_time_s=ROW,
        period_hint_rows=sig.period_rows,
        row_time_sigma=row_time_sigma,
        exposure_rows=spec.exposure_rows,
    )


@pytest.mark.parametrize("periods", [2.0, 3.0, 5.0])
@pytest.mark.parametrize("frequency", [2000.0, 3000.0, 4000.0])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_true_signal_wins_with_a_clear_margin(periods, frequency, seed) -> None:
    spec = Profile(frequency, duty=0.5, periods=periods, edge_rows=1.5)
    prof = render(spec, np.random.default_rng(seed))
    hyps, _ = _identify(prof, RIG, spec)
    assert hyps[0].registered_hz == frequency
    assert hyps[0].log_likelihood - hyps[1].log_likelihood >= MARGIN_MIN


@pytest.mark.parametrize("seed", range(4))
def test_a_driver_biased_duty_does_not_change_the_identity(seed) -> None:
    # Real drivers lengthen the on-time (duty 0.5 reads 0.6-0.7 at the half level).
    spec = Profile(3000.0, duty=0.62, periods=2.5, edge_rows=2.0)
    prof = render(spec, np.random.default_rng(seed))
    hyps, _ = _identify(prof, RIG, spec)
    assert hyps[0].registered_hz == 3000.0


@pytest.mark.parametrize("seed", range(3))
def test_a_row_time_error_within_its_sigma_is_absorbed(seed) -> None:
    # The profile's row time 2 % off: every frequency reads 2 % off; 1.5 % sigma covers it.
    spec = Profile(3500.0 * 1.02, periods=3.0)
    prof = render(spec, np.random.default_rng(seed))
    hyps, _ = _identify(prof, RIG, spec, row_time_sigma=0.015)
    assert hyps[0].registered_hz == 3500.0
    # (the period fitted under the hypothesis stays inside its nuisance range; its bias is
    # what bench_pwm_periods.py reports)
    # (the range is the period's: +-3 sigma of the period is -3 sigma .. +3.2 sigma of frequency)
    period_ratio = 3500.0 / hyps[0].frequency_hz
    assert abs(period_ratio - 1.0) <= 3 * 0.015 + 1e-9


@pytest.mark.parametrize("seed", range(3))
def test_an_unregistered_frequency_is_not_named(seed) -> None:
    # 2750 Hz, between two registered neighbours 9 % away: no registered signal explains it.
    spec = Profile(2750.0, periods=4.0)
    prof = render(spec, np.random.default_rng(seed))
    sig, _, _ = decode_pwm(prof, row_time_s=ROW, band_hz=(1600.0, 5000.0))
    free = fit_pwm(prof, sig.period_rows, exposure_rows=spec.exposure_rows, search_rel=0.05)
    hyps, gain = score_hypotheses(
        prof,
        RIG,
        row_time_s=ROW,
        period_hint_rows=sig.period_rows,
        exposure_rows=spec.exposure_rows,
        free=free,
    )
    margin = hyps[0].log_likelihood - hyps[1].log_likelihood
    assert gain is not None and gain > margin, (gain, margin)


def test_a_flat_blob_explains_no_signal() -> None:
    rng = np.random.default_rng(0)
    prof = 120.0 + 30.0 * (1 - np.linspace(-1, 1, 60) ** 2) + rng.normal(0, 2.0, 60)
    hyps, _ = score_hypotheses(prof, RIG, row_time_s=ROW, period_hint_rows=16.0)
    assert all(h.fit.r2 < 0.5 for h in hyps)


@pytest.mark.parametrize("duty", [0.3, 0.5, 0.7])
@pytest.mark.parametrize("periods", [3.0, 6.0])
@pytest.mark.parametrize("seed", range(3))
def test_duties_of_one_frequency_differ_by_their_priors_never_by_a_stalled_search(
    duty, periods, seed
) -> None:
    # One frequency registered with three duties 0.2 apart (the building scenario's office):
    # within a driver's duty bias of 0.1-0.2 the stripes cannot tell them apart, so no
    # other duty may win by the identifying margin; each search fits the same data.
    spec = Profile(2250.0, duty=duty, periods=periods, edge_rows=0.5, unevenness=0.3)
    prof = render(spec, np.random.default_rng(seed))
    hyps, _ = _identify(prof, [(2250.0, d) for d in (0.3, 0.5, 0.7)], spec)
    by_duty = {h.registered_duty: h.log_likelihood for h in hyps}
    rivals = [ll for d, ll in by_duty.items() if d != duty]
    assert max(rivals) - by_duty[duty] < MARGIN_MIN, by_duty
