"""``survey:check``'s PWM pairs on a 500-lamp level: the binary-search version that builds only
the issues the check lists (``server.services.survey._pwm_issues``) against the pairwise loop
it replaced (``tests/survey/pwm_reference.py``), each followed by the check's sort, counts and
cap, side by side in one run, process CPU and wall.

The level is the console benchmark's (``bench_console_paint.py``): 500 PWM lamps at
1000 + 37 i Hz, duty 0.5, one level (7 805 confusable pairs at the default ±3 %). The lamps are
ORM rows read from a SQLite database, as the check reads them.

    .venv/bin/python tests/benchmarks/bench_survey_check.py [--lamps 500] [--repeats 7]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from sqlalchemy import select  # noqa: E402
from sqlalchemy.orm import Session, selectinload  # noqa: E402

from server.db.migrate import upgrade  # noqa: E402
from server.db.models import Building, Lamp, Level  # noqa: E402
from server.db.session import make_engine  # noqa: E402
from server.services.survey import _pwm_issues, listed  # noqa: E402
from server.settings import Settings  # noqa: E402
from tests.survey.pwm_reference import pairwise_pwm_issues  # noqa: E402


def _level(session: Session, n: int) -> list[Lamp]:
    b = Building(building_id="bench", name="bench", lamp_db_version="v")
    lv = Level(building=b, ordinal=0, short_name="G", elevation_m=0.0)
    session.add(b)
    for i in range(n):
        session.add(
            Lamp(
                building=b,
                level=lv,
                lamp_id=f"L-{i:03d}",
                x=float(i % 25),
                y=float(i // 25),
                z=2.8,
                modulation_scheme="pwm",
                pwm_frequency_hz=1000.0 + 37 * i,
                pwm_duty=0.5,
            )
        )
    session.commit()
    session.expunge_all()
    return list(session.scalars(select(Lamp).options(selectinload(Lamp.level))))


def _astuple(found: Any) -> tuple[Any, Any]:
    return found.issues, found.unlisted


def _time(fn: Callable[[], Any]) -> tuple[float, float]:
    c0, w0 = time.process_time(), time.perf_counter()
    fn()
    return time.process_time() - c0, time.perf_counter() - w0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--lamps", type=int, default=500)
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        url = f"sqlite:///{tmp}/bench.sqlite3"
        engine = make_engine(url)
        upgrade(engine)
        settings = Settings(database_url=url, admin_key="b" * 32, seed_demo=False)
        with Session(engine) as session:
            lamps = _level(session, args.lamps)
            found = _pwm_issues(lamps, settings)
            pairs = len(found.issues) + sum(found.unlisted.values())
            same = listed(found.issues, found.unlisted) == listed(
                pairwise_pwm_issues(lamps, settings), {}
            )
            assert same, "findings differ"
            runs: dict[str, list[tuple[float, float]]] = {"pairwise": [], "binary search": []}
            for _ in range(args.repeats):  # interleaved, so load drifts alike on both
                # Each side with the check's sort, counts and cap, as check_survey runs it.
                runs["pairwise"].append(
                    _time(lambda: listed(pairwise_pwm_issues(lamps, settings), {}))
                )
                runs["binary search"].append(
                    _time(lambda: listed(*_astuple(_pwm_issues(lamps, settings))))
                )
        engine.dispose()
    print(f"{args.lamps} PWM lamps, {pairs} pairs, {args.repeats} runs each (median; min)")
    med = {
        k: (statistics.median(c for c, _ in v), statistics.median(w for _, w in v))
        for k, v in runs.items()
    }
    for name, (cpu, wall) in med.items():
        print(f"  {name:14s} CPU {1000 * cpu:7.1f} ms   wall {1000 * wall:7.1f} ms")
    (oc, ow), (nc, nw) = med["pairwise"], med["binary search"]
    print(f"  ratio (pairwise / binary search): CPU {oc / nc:.1f}x, wall {ow / nw:.1f}x")


if __name__ == "__main__":
    main()
