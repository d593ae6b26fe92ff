"""The pairwise PWM check as it was before the pairs were found by binary search (kept
verbatim, but for reading ``_issue`` and ``_same_level`` from the service's module): the
reference ``tests/survey/test_pwm_check.py`` compares findings with, and
``tests/benchmarks/bench_survey_check.py`` times against."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from server.db.models import Lamp
from server.services.survey import _issue
from server.settings import Settings


def _same_level(a: Lamp, b: Lamp) -> int | None:
    return a.level.ordinal if a.level.ordinal == b.level.ordinal else None


def pairwise_pwm_issues(lamps: Sequence[Lamp], settings: Settings) -> list[dict[str, Any]]:
    t, dt = settings.pwm_frequency_tolerance_rel, settings.pwm_duty_tolerance
    pwm = sorted(
        (lamp for lamp in lamps if lamp.modulation_scheme == "pwm" and lamp.pwm_frequency_hz),
        key=lambda lamp: float(lamp.pwm_frequency_hz or 0.0),
    )
    out = []
    for i, a in enumerate(pwm):
        fa = float(a.pwm_frequency_hz or 0.0)
        for b in pwm[i + 1 :]:
            fb = float(b.pwm_frequency_hz or 0.0)
            # Windows [f (1 - t), f (1 + t)] overlap: some reading is within both tolerances.
            if fb * (1.0 - t) > fa * (1.0 + t):
                break
            level = _same_level(a, b)
            da, db = a.pwm_duty, b.pwm_duty
            duty_close = da is None or db is None or abs(da - db) <= 2.0 * dt
            where = f"on level {level}" if level is not None else "on different levels"
            data = {"frequency_hz": [fa, fb], "duty": [da, db]}
            if duty_close:
                out.append(
                    _issue(
                        "pwm-ambiguous",
                        "error" if level is not None else "warning",
                        (a, b),
                        f"{a.lamp_id} ({fa:g} Hz, duty {da}) and {b.lamp_id} ({fb:g} Hz, duty "
                        f"{db}) {where} are within the decode tolerances of one reading "
                        f"(±{100 * t:g} % frequency, ±{dt:g} duty): a phone cannot tell them "
                        "apart",
                        level,
                        **data,
                    )
                )
            else:
                out.append(
                    _issue(
                        "pwm-ambiguous-without-duty",
                        "warning" if level is not None else "info",
                        (a, b),
                        f"{a.lamp_id} ({fa:g} Hz) and {b.lamp_id} ({fb:g} Hz) {where} differ "
                        f"by less than the frequency tolerance (±{100 * t:g} %): only the "
                        "measured duty tells them apart, which a frame does not (LED drivers "
                        "bias the duty by 0.1-0.2), so a frame needs another lamp in view to "
                        "name either",
                        level,
                        **data,
                    )
                )
    return out
