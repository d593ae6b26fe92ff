"""``survey:check``'s PWM pairs found by binary search, and built only when the check lists
them, give the check's list (in order, word for word) and counts of the pairwise loop they
replaced (``pwm_reference.py``): clustered and spread frequencies, equal frequencies, missing
duties, several levels, ITF lamps mixed in, more pairs of a kind than the list holds."""

from __future__ import annotations

import numpy as np
import pytest

from server.db.models import Lamp, Level
from server.services.survey import MAX_ISSUES_PER_KIND, _pwm_issues, _pwm_pairs, listed
from server.settings import Settings
from tests.conftest import ADMIN_KEY
from tests.survey.pwm_reference import pairwise_pwm_issues


def _lamps(seed: int, n: int) -> list[Lamp]:
    rng = np.random.default_rng(seed)
    levels = [Level(ordinal=k) for k in (-1, 0, 3)]
    # Frequencies on a coarse grid (many equal ones) and spread (few neighbours), mixed.
    grid = rng.choice(np.arange(500.0, 4000.0, 125.0), n)
    spread = rng.uniform(500.0, 20_000.0, n)
    out = []
    for i in range(n):
        if rng.random() < 0.1:
            out.append(Lamp(lamp_id=f"I-{i}", level=levels[0], modulation_scheme="itf"))
            continue
        duty = None if rng.random() < 0.2 else float(np.round(rng.uniform(0.1, 0.9), 2))
        f = float(grid[i] if rng.random() < 0.5 else np.round(spread[i], 1))
        out.append(
            Lamp(
                lamp_id=f"P-{i:04d}",
                level=levels[int(rng.integers(0, 3))],
                modulation_scheme="pwm",
                pwm_frequency_hz=f,
                pwm_duty=duty,
            )
        )
    return out


@pytest.mark.parametrize(
    ("seed", "n", "tolerance"), [(1, 60, 0.03), (2, 400, 0.03), (3, 300, 0.1), (4, 900, 0.05)]
)
def test_findings_equal_the_pairwise_loop_s(seed: int, n: int, tolerance: float) -> None:
    settings = Settings(
        database_url="sqlite://", admin_key=ADMIN_KEY, pwm_frequency_tolerance_rel=tolerance
    )
    lamps = _lamps(seed, n)
    _same_findings(lamps, settings)


def _same_findings(lamps: list[Lamp], settings: Settings) -> None:
    expected = pairwise_pwm_issues(lamps, settings)
    assert len({i["kind"] for i in expected}) == 2 or len(lamps) == 500  # both kinds occur
    found = _pwm_issues(lamps, settings)
    assert listed(found.issues, found.unlisted) == listed(expected, {})
    # The pairs not built are only those the list has no room for.
    assert len(found.issues) + sum(found.unlisted.values()) == len(expected)
    assert len(found.issues) <= 2 * MAX_ISSUES_PER_KIND


def test_the_benchmark_level_s_findings_are_unchanged() -> None:
    """The console benchmark's 500-lamp level (1000 + 37 i Hz, duty 0.5)."""
    level = Level(ordinal=0)
    lamps = [
        Lamp(
            lamp_id=f"B-{i:03d}",
            level=level,
            modulation_scheme="pwm",
            pwm_frequency_hz=1000.0 + 37 * i,
            pwm_duty=0.5,
        )
        for i in range(500)
    ]
    settings = Settings(database_url="sqlite://", admin_key=ADMIN_KEY)
    _same_findings(lamps, settings)
    assert sum(_pwm_issues(lamps, settings).unlisted.values()) == 7805 - MAX_ISSUES_PER_KIND


def test_pairs_of_none_one_and_equal_frequencies() -> None:
    empty = _pwm_pairs(np.array([], dtype=float), 0.03)
    assert empty[0].size == empty[1].size == 0
    one = _pwm_pairs(np.array([1000.0]), 0.03)
    assert one[0].size == 0
    first, second = _pwm_pairs(np.array([1000.0, 1000.0, 1000.0, 5000.0]), 0.03)
    assert list(zip(first.tolist(), second.tolist(), strict=True)) == [(0, 1), (0, 2), (1, 2)]
