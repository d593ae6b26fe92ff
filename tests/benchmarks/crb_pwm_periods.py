"""The Cramer-Rao bound on the PWM frequency of ``bench_pwm_periods.py``'s profiles.

What any unbiased estimator can reach on those profiles: for each rendered profile the
Fisher information ``J^T J / sigma^2`` of its own generative model (``tests/vision/profiles.py``:
``expected``), with ``J`` the profile's derivative (central differences) with respect to the
frequency and every nuisance -- phase, duty, driver edge, peak, halo, dark level, and the
lamp's texture -- and ``sigma^2`` the profile's noise plus the 8-bit rounding (1/12). Rows
clipped at 255 are left out (they carry almost nothing). The bound's relative standard
deviation per profile gives, by drawing Gaussian errors of that spread, the p95 of the
relative error an efficient estimator would show over the same mix of profiles (Kay,
*Fundamentals of Statistical Signal Processing: Estimation Theory*, 1993, ch. 3).

Two nuisance sets for the texture:

* ``known form``: its three spatial frequencies known, amplitudes and phases free -- an
  estimator that knows how the renderer draws a lamp;
* ``generic``: the frequencies free as well -- a smooth texture of three unknown sinusoids,
  closer to what an estimator that must work on real lamps can assume.

    .venv/bin/python tests/benchmarks/crb_pwm_periods.py [--trials 200] [--seed 0]
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from tests.vision.profiles import TEXTURE_CYCLES, Profile, expected  # noqa: E402

PERIODS = (1.5, 2.0, 2.5, 3.0, 4.0, 6.0)


def _curve(theta: np.ndarray, spec: Profile, n: int) -> np.ndarray:
    """The expected profile at ``theta`` = (f, phase, duty, edge, peak, halo, dark, a1..a3,
    phi1..phi3, c1..c3), ``n`` rows whatever the frequency."""
    f, phase, duty, edge, peak, halo, dark = theta[:7]
    s = replace(spec, frequency_hz=f, duty=duty, edge_rows=edge, peak=peak, halo=halo, dark=dark)
    s = replace(s, periods=n / s.period_rows)
    return expected(
        s,
        phase,
        theta[10:13],
        texture_amplitudes=list(theta[7:10]),
        texture_cycles=list(theta[13:16]),
    )


def relative_sd(spec: Profile, rng: np.random.Generator, free_cycles: bool) -> float:
    """The bound's standard deviation of the frequency over the frequency, one profile."""
    n = max(8, round(spec.periods * spec.period_rows))
    u = spec.unevenness / 3.0
    start = [spec.frequency_hz, rng.uniform(0.0, spec.period_rows), spec.duty, spec.edge_rows]
    texture = [u, u, u, *rng.uniform(0.0, 2.0 * np.pi, 3), *TEXTURE_CYCLES]
    theta = np.array([*start, spec.peak, spec.halo, spec.dark, *texture])
    steps = np.array([1e-3 * spec.frequency_hz, 1e-3 * spec.period_rows, 1e-3, 1e-2] + [0.1] * 3)
    steps = np.concatenate([steps, np.full(9, 1e-3)])
    count = 16 if free_cycles else 13
    ok = _curve(theta, spec, n) < 255.0
    J = np.empty((n, count))
    for i in range(count):
        d = np.zeros(theta.size)
        d[i] = steps[i]
        J[:, i] = (_curve(theta + d, spec, n) - _curve(theta - d, spec, n)) / (2.0 * steps[i])
    fisher = J[ok].T @ J[ok] / (spec.noise**2 + 1.0 / 12.0)
    var = float(np.linalg.pinv(fisher)[0, 0])
    return float(np.sqrt(max(var, 0.0))) / spec.frequency_hz


def _row(periods: float, trials: int, rng: np.random.Generator) -> dict[str, float]:
    """The benchmark's mix of profiles (the same draws as ``bench_pwm_periods._row``)."""
    out: dict[str, list[float]] = {"known": [], "generic": []}
    for _ in range(trials):
        f = float(rng.choice([2000.0, 3000.0, 4000.0]))
        spec = Profile(
            f * float(rng.uniform(0.995, 1.005)),
            duty=float(rng.uniform(0.5, 0.65)),
            periods=periods,
            edge_rows=float(rng.uniform(0.5, 2.0)),
            unevenness=float(rng.uniform(0.2, 0.8)),
            noise=float(rng.uniform(1.0, 4.0)),
        )
        state = rng.bit_generator.state
        out["known"].append(relative_sd(spec, rng, free_cycles=False))
        rng.bit_generator.state = state  # the same phases for both nuisance sets
        out["generic"].append(relative_sd(spec, rng, free_cycles=True))
    res = {}
    for name, sds in out.items():
        sd = np.asarray(sds)
        draws = np.abs(rng.normal(size=(200, sd.size)) * sd)
        res[f"{name}_sd"] = 100.0 * float(np.median(sd))
        res[f"{name}_p95"] = 100.0 * float(np.percentile(draws, 95))
    return res


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=200)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    print(f"seed {args.seed}, {args.trials} profiles per row; in % of the frequency")
    head = "periods | known form: median sd  p95 | generic texture: median sd  p95"
    print(head)
    print("-" * len(head))
    for periods in PERIODS:
        r = _row(periods, args.trials, rng)
        print(
            f"{periods:7.1f} | {r['known_sd']:21.2f} {r['known_p95']:5.2f} |"
            f" {r['generic_sd']:26.2f} {r['generic_p95']:5.2f}"
        )


if __name__ == "__main__":
    main()
