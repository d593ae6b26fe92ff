"""The bounded 10,000-body run of ``tests/fuzz/test_locate_properties.py`` as a script that
does not stop at the first 5xx: it tallies every 5xx by the exception the server logged and
where it was raised, and prints one example body of each kind.

    .venv/bin/python tests/fuzz/locate_sweep.py [BODIES=10000] [SEED=0]
"""

from __future__ import annotations

import collections
import json
import logging
import sys
import tempfile
import time
import traceback
from pathlib import Path
from typing import Any

from hypothesis import HealthCheck, given, seed, settings

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from tests.fuzz.test_locate_properties import calibrated_lab, locate_bodies


class _Errors(logging.Handler):
    def __init__(self) -> None:
        super().__init__()
        self.last: str | None = None

    def emit(self, record: logging.LogRecord) -> None:
        if record.exc_info and record.exc_info[1] is not None:
            exc = record.exc_info[1]
            frames = traceback.extract_tb(exc.__traceback__)
            ours = [f for f in frames if "/server/" in f.filename] or frames
            where = f"{Path(ours[-1].filename).name}:{ours[-1].lineno} ({ours[-1].name})"
            self.last = f"{type(exc).__name__} at {where}: {str(exc)[:60]}"


def main(n: int, rng_seed: int) -> int:
    handler = _Errors()
    logging.getLogger("onelamp.errors").addHandler(handler)
    statuses: collections.Counter[int] = collections.Counter()
    kinds: collections.Counter[str] = collections.Counter()
    examples: dict[str, dict[str, Any]] = {}
    with (
        tempfile.TemporaryDirectory() as tmp,
        calibrated_lab(f"sqlite:///{tmp}/onelamp.sqlite3") as c,
    ):

        @seed(rng_seed)
        @settings(
            max_examples=n,
            deadline=None,
            database=None,
            suppress_health_check=list(HealthCheck),
        )
        @given(body=locate_bodies())
        def run(body: dict[str, Any]) -> None:
            handler.last = None
            r = c.post("/v1/locate", json=body)
            statuses[r.status_code] += 1
            if r.status_code >= 500:
                kind = handler.last or f"{r.status_code} {r.text[:80]}"
                kinds[kind] += 1
                examples.setdefault(kind, body)

        t0 = time.perf_counter()
        run()
        took = time.perf_counter() - t0
    total = sum(statuses.values())
    print(f"{total} bodies in {took:.0f} s; statuses: {dict(sorted(statuses.items()))}")
    for kind, count in kinds.most_common():
        print(f"{count:6d} x {kind}\n         e.g. {json.dumps(examples[kind])[:600]}")
    return 1 if kinds else 0


if __name__ == "__main__":
    args = [int(a) for a in sys.argv[1:]]
    sys.exit(main(args[0] if args else 10_000, args[1] if len(args) > 1 else 0))
