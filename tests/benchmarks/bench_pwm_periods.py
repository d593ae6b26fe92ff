"""PWM frequency and identification against the number of periods in the window.

Rendered row profiles with known truth (``tests/vision/profiles.py``: Lumia 1020 exposure and
row time, driver edges, an uneven lamp, halo, noise), for each number of periods in view:

* the free frequency estimates -- the FFT/edge decoder (``stripes.decode_pwm``) and the
  parametric model (``pwm_model.fit_pwm``) -- as bias and p95 of the relative error;
* identification over the Luxapose rig's five frequencies (2000-4000 Hz in 500 Hz steps):
  the share named right with a clear margin, named wrong, and left unidentified (the
  pipeline's rule: margin >= MARGIN_MIN and at least MIN_IDENTIFYING_PERIODS in view; an
  unidentified lamp is left to the frame's geometry).

    .venv/bin/python tests/benchmarks/bench_pwm_periods.py [--trials 200] [--seed 0]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from server.vision.pipeline import MIN_IDENTIFYING_PERIODS  # noqa: E402
from server.vision.pwm_model import MARGIN_MIN, fit_pwm, score_hypotheses  # noqa: E402
from server.vision.stripes import decode_pwm  # noqa: E402
from tests.vision.profiles import LUMIA_ROW_TIME_S, Profile, render  # noqa: E402

RIG = [(f, 0.5) for f in (2000.0, 2500.0, 3000.0, 3500.0, 4000.0)]


def _row(periods: float, trials: int, rng: np.random.Generator) -> dict[str, float]:
    fft, model, right, wrong, unid, ms = [], [], 0, 0, 0, 0.0
    for _ in range(trials):
        f = float(rng.choice([2000.0, 3000.0, 4000.0]))
        spec = Profile(
            f * float(rng.uniform(0.995, 1.005)),  # the profile's row time 0.5 % off at most
            duty=float(rng.uniform(0.5, 0.65)),
            periods=periods,
            edge_rows=float(rng.uniform(0.5, 2.0)),
            unevenness=float(rng.uniform(0.2, 0.8)),
            noise=float(rng.uniform(1.0, 4.0)),
        )
        prof = render(spec, rng)
        sig, _, _ = decode_pwm(prof, row_time_s=LUMIA_ROW_TIME_S, band_hz=(1600.0, 5000.0))
        if sig is None:
            unid += 1
            continue
        t0 = time.process_time()
        fit = fit_pwm(prof, sig.period_rows, exposure_rows=spec.exposure_rows)
        hyps, _ = score_hypotheses(
            prof,
            RIG,
            row_time_s=LUMIA_ROW_TIME_S,
            period_hint_rows=sig.period_rows,
            exposure_rows=spec.exposure_rows,
        )
        ms += (time.process_time() - t0) * 1e3
        fft.append(sig.frequency_hz / spec.frequency_hz - 1.0)
        if fit is not None:
            model.append(1.0 / (fit.period_rows * LUMIA_ROW_TIME_S) / spec.frequency_hz - 1.0)
        if len(hyps) < 2:  # no registered signal fits this window: an unidentified lamp
            unid += 1
            continue
        margin = hyps[0].log_likelihood - hyps[1].log_likelihood
        in_view = prof.size / hyps[0].fit.period_rows
        if margin < MARGIN_MIN or in_view < MIN_IDENTIFYING_PERIODS:
            unid += 1
        elif hyps[0].registered_hz == f:
            right += 1
        else:
            wrong += 1
    a, b = np.asarray(fft), np.asarray(model)
    return {
        "fft_bias": 100 * float(np.mean(a)),
        "fft_p95": 100 * float(np.percentile(np.abs(a), 95)),
        "model_bias": 100 * float(np.mean(b)),
        "model_p95": 100 * float(np.percentile(np.abs(b), 95)),
        "right": 100 * right / trials,
        "wrong": 100 * wrong / trials,
        "unidentified": 100 * unid / trials,
        "cpu_ms": ms / trials,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=200)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    print(f"seed {args.seed}, {args.trials} profiles per row; errors in % of the frequency")
    head = (
        "periods | FFT bias  p95 | model bias  p95 | identified right  wrong  unid."
        " | CPU ms (fit + scoring)"
    )
    print(head)
    print("-" * len(head))
    for periods in (1.5, 2.0, 2.5, 3.0, 4.0, 6.0):
        r = _row(periods, args.trials, rng)
        print(
            f"{periods:7.1f} | {r['fft_bias']:+8.2f} {r['fft_p95']:5.2f} |"
            f" {r['model_bias']:+10.2f} {r['model_p95']:5.2f} |"
            f" {r['right']:16.1f} {r['wrong']:6.1f} {r['unidentified']:6.1f} |"
            f" {r['cpu_ms']:6.1f}"
        )


if __name__ == "__main__":
    main()
