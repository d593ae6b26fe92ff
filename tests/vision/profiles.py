"""Row profiles of one PWM lamp with what real frames showed, for the stripe-model tests and
``tests/benchmarks/bench_pwm_periods.py``.

Written independently of ``server.vision.pwm_model``: the square wave is integrated on a
1/16-row lattice, not through the model's closed form. What shapes a real profile:

* the exposure's box over the square wave, and the LED driver's rise and fall (a linear ramp
  of ``edge_rows`` on each edge, which biases the half-level duty);
* an uneven lamp: a smooth random brightness across the lamp's rows (LED chips, vignetting)
  times ``1 - t^2`` roll-off, so successive pulses differ by up to ``unevenness``;
* a halo (additive dome), a dark level, saturation at 255, Gaussian noise, 8-bit rounding.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

LUMIA_ROW_TIME_S = 21.035e-6
LUMIA_EXPOSURE_S = 60e-6


@dataclass(frozen=True)
class Profile:
    frequency_hz: float
    duty: float = 0.5
    periods: float = 3.0
    row_time_s: float = LUMIA_ROW_TIME_S
    exposure_s: float = LUMIA_EXPOSURE_S
    edge_rows: float = 1.0
    unevenness: float = 0.6
    halo: float = 25.0
    peak: float = 200.0
    noise: float = 2.0
    dark: float = 8.0

    @property
    def period_rows(self) -> float:
        return 1.0 / (self.frequency_hz * self.row_time_s)

    @property
    def exposure_rows(self) -> float:
        return self.exposure_s / self.row_time_s


#: The lamp texture's spatial frequencies (cycles over the window's normalised rows).
TEXTURE_CYCLES = (1.0, 2.0, 3.5)


def expected(
    spec: Profile,
    phase: float,
    texture_phases: Sequence[float],
    *,
    texture_amplitudes: Sequence[float] | None = None,
    texture_cycles: Sequence[float] = TEXTURE_CYCLES,
) -> np.ndarray:
    """The noise-free, unclipped row profile of ``spec`` (float; no rounding).

    ``phase`` is where a pulse starts to rise (rows); the texture is ``1 + sum_k a_k
    sin(pi c_k t + phi_k)`` with ``a_k = unevenness / 3`` unless given.
    """
    sub = 16
    P = spec.period_rows
    n = max(8, round(spec.periods * P))
    e = spec.exposure_rows
    pad = int(np.ceil((e + 2 * spec.edge_rows + 2) * sub))
    y = (np.arange(-pad, n * sub + pad) + 0.5) / sub
    x = (y - phase) % P
    on = spec.duty * P
    ramp = max(spec.edge_rows, 1e-6)
    # trapezoid pulses: rise over `ramp` rows from 0, fall over `ramp` rows after `on`
    wave = np.clip(np.minimum(x / ramp, (on + ramp - x) / ramp), 0.0, 1.0)
    k = max(1, round(e * sub))
    blurred = np.convolve(wave, np.ones(k) / k, mode="same")[pad:-pad]
    g = blurred.reshape(n, sub).mean(axis=1)
    t = np.linspace(-1.0, 1.0, n)
    # smooth random texture across the lamp: a few random Fourier terms
    amps = texture_amplitudes or [spec.unevenness / 3.0] * len(texture_cycles)
    texture = np.ones(n)
    for a, freq, ph in zip(amps, texture_cycles, texture_phases, strict=True):
        texture += a * np.sin(np.pi * freq * t + ph)
    brightness = spec.peak * np.clip(texture, 0.2, None) * (1.0 - 0.5 * t * t)
    return spec.dark + spec.halo * (1.0 - t * t) + brightness * g


def render(spec: Profile, rng: np.random.Generator) -> np.ndarray:
    """The row profile (float, 0..255) of ``spec`` with a random phase and lamp texture."""
    phase = rng.uniform(0.0, spec.period_rows)
    texture_phases = [rng.uniform(0, 2 * np.pi) for _ in TEXTURE_CYCLES]
    prof = expected(spec, phase, texture_phases)
    prof = prof + rng.normal(0.0, spec.noise, prof.size)
    return np.clip(np.round(prof), 0.0, 255.0)
