"""First paint of a 500-lamp level in the console, on a quiet service and with a survey check
in flight.

A script, not a test: ``.venv/bin/python tests/benchmarks/bench_console_paint.py [--rounds N]``
(needs ``/usr/bin/chromium`` and the playwright package, as ``tests/console`` does). It starts
the live server of ``tests/reliability/live.py``, imports the 500 lamps of
``tests/console/test_console.py``'s paint test (PWM frequencies 37 Hz apart: about 7,800
ambiguous pairs, so ``survey:check`` costs the service a few hundred milliseconds of CPU, the
lamp list some tens) and measures, in one Chromium tab, navigation start to the plan on screen
(the console's ``plan-painted`` mark) under two conditions, interleaved round by round:

* ``quiet``: the previous page's survey check has finished before the reload;
* ``check in flight``: a ``survey:check`` of the building is sent just before the reload, as
  the console's own check did when it went out with the lamp list, and as a check the previous
  page left running does (a reload does not stop the service's work).

The console now sends its check after the first paint (``docs/console.md#tests``), so a page
opened on a quiet service sees the first condition. Prints each condition's times, medians and
their ratio.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import threading
from pathlib import Path

import httpx

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from tests.conftest import ADMIN_KEY
from tests.console.conftest import CHROMIUM, CHROMIUM_ARGS, DESKTOP
from tests.reliability.live import live_server

LAMPS = [
    {
        "lamp_id": f"G-{i:03d}",
        "level": 0,
        "position": {"x": 2.0 * (i % 25), "y": 2.5 * (i // 25), "z": 3.0},
        "diameter_m": 0.15,
        "modulation": {"scheme": "pwm", "frequency_hz": 1000 + 37 * i, "duty": 0.5},
    }
    for i in range(500)
]
PAINTED = "() => performance.getEntriesByName('plan-painted').length > 0"
CHECKED = "#check-summary:has-text('lamps')"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--rounds", type=int, default=8)
    args = ap.parse_args()
    from playwright.sync_api import sync_playwright

    with live_server(Path(tempfile.mkdtemp())) as live:
        admin = httpx.Client(base_url=live.url, headers={"X-API-Key": ADMIN_KEY}, timeout=60)
        admin.post("/v1/buildings", json={"building_id": "big", "name": "Big"})
        admin.post("/v1/buildings/big/levels", json={"ordinal": 0, "short_name": "G"})
        admin.post("/v1/buildings/big/lamps:import", json=LAMPS).raise_for_status()
        with sync_playwright() as p:
            browser = p.chromium.launch(
                executable_path=str(CHROMIUM), args=CHROMIUM_ARGS, headless=True
            )
            page = browser.new_context(viewport=DESKTOP).new_page()
            page.goto(f"{live.url}/console/")
            page.fill("#signin-key", ADMIN_KEY)
            page.click("#signin-form button[type=submit]")
            page.wait_for_selector("#view-buildings:not([hidden])")
            page.goto(f"{live.url}/console/#/b/big/level/0")
            page.wait_for_selector(CHECKED, timeout=60_000)
            times: dict[str, list[float]] = {"quiet": [], "check in flight": []}
            for _ in range(args.rounds):
                for condition, found in times.items():
                    page.wait_for_selector(CHECKED, timeout=60_000)
                    side = None
                    if condition == "check in flight":
                        side = threading.Thread(
                            target=admin.get, args=("/v1/buildings/big/survey:check",)
                        )
                        side.start()
                    page.reload()
                    page.wait_for_function(PAINTED, timeout=60_000)
                    found.append(
                        page.evaluate("performance.getEntriesByName('plan-painted')[0].startTime")
                    )
                    if side is not None:
                        side.join()
            browser.close()
    medians = {k: statistics.median(v) for k, v in times.items()}
    for k, v in times.items():
        print(f"{k:>16}: median {medians[k]:6.0f} ms  ({', '.join(f'{t:.0f}' for t in v)})")
    print(f"check in flight / quiet: {medians['check in flight'] / medians['quiet']:.2f}x")


if __name__ == "__main__":
    main()
