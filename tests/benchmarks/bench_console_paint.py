"""First paint of a 500-lamp level in the console, and redraws while panning and zooming a
2,000-lamp one; this tree's console against another tree's, side by side in one run.

A script, not a test: ``.venv/bin/python tests/benchmarks/bench_console_paint.py
[--baseline /work/main] [--rounds N] [--burn N]`` (needs ``/usr/bin/chromium`` and the
playwright package, as ``tests/console`` does). It starts one live server
(``tests/reliability/live.py``) per tree, ``new`` (this checkout) and with ``--baseline`` an
``old`` one (another checkout's ``server`` package, console included), imports the 500 lamps
of ``tests/console/test_console.py``'s paint test into each (PWM frequencies 37 Hz apart:
about 7,800 ambiguous pairs, so ``survey:check`` costs the service a few hundred
milliseconds of CPU, the lamp list some tens), and measures in one Chromium, one tab per
tree, navigation start to the plan on screen (the console's ``plan-painted`` mark), rounds
interleaved tree by tree and condition by condition:

* ``quiet``: the previous page's survey check has finished before the reload;
* ``check in flight``: a ``survey:check`` of the building is sent just before the reload (a
  check the previous page left running: a reload does not stop the service's work);
* ``burn N``: N processes spin on the CPU during the reload (the machine under load).

For each page it also notes how many requests started before the paint and when the lamp
list's answer ended. Then 1,500 more lamps (2,000 on the level) and, per tree, 60 frames of
panning and zooming by the plan's keys, one key a frame: each redraw's own time (the plan's
``paintMs``) and the frame intervals (``requestAnimationFrame`` to the next).
"""

from __future__ import annotations

import argparse
import contextlib
import statistics
import subprocess
import sys
import tempfile
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from tests.conftest import ADMIN_KEY
from tests.console.conftest import CHROMIUM, CHROMIUM_ARGS, DESKTOP
from tests.reliability.live import ROOT, Live, live_server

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
MORE = [
    {
        **row,
        "lamp_id": f"H-{i:04d}",
        "position": {"x": 0.5 + 2.0 * (i % 50), "y": 60 + 2.5 * (i // 50), "z": 3.0},
    }
    for i, row in enumerate(LAMPS * 3)
]
PAINTED = "() => performance.getEntriesByName('plan-painted').length > 0"
CHECKED = "#check-summary:has-text('lamps')"
# The paint, the requests started before it, and when the lamp list was asked and answered.
PAGE_JS = """() => {
  const painted = performance.getEntriesByName('plan-painted')[0].startTime;
  const res = performance.getEntriesByType('resource');
  const lamps = res.find((e) => e.name.includes('/lamps?'));
  return { painted, before: res.filter((e) => e.startTime < painted).length,
    asked: lamps ? lamps.startTime : null, lamps: lamps ? lamps.responseEnd : null };
}"""
PAN_ZOOM_JS = """async ([frames, keyed]) => {
  // One key a frame, dispatched in the frame's own callback: the plan's redraw is then due
  // in the next frame, before this loop's next callback, so every interval holds one redraw.
  // keyed false: the same loop with no key (the frame rate the machine gives an idle page).
  const c = document.querySelector('#level-plan');
  const keys = ['+', 'ArrowLeft', '+', 'ArrowUp', '-', 'ArrowRight', '-', 'ArrowDown'];
  const paint = [], stamps = [];
  c.addEventListener('plan-drawn', () => paint.push(Number(c.dataset.paintMs)));
  await new Promise((done) => {
    const step = (t) => {
      stamps.push(t);
      if (stamps.length > frames) return done();
      if (keyed) c.dispatchEvent(new KeyboardEvent('keydown', { key: keys[stamps.length % keys.length], bubbles: true }));
      requestAnimationFrame(step);
    };
    requestAnimationFrame(step);
  });
  return { paint, gaps: stamps.slice(1).map((t, i) => t - stamps[i]) };
}"""


@contextlib.contextmanager
def burning(n: int) -> Iterator[None]:
    """N processes that spin on the CPU while the block runs (ended by their own ids)."""
    procs = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(n)]
    try:
        yield
    finally:
        for p in procs:
            p.kill()
            p.wait()


def seed(live: Live, lamps: list[dict[str, Any]], first: bool) -> None:
    with httpx.Client(base_url=live.url, headers={"X-API-Key": ADMIN_KEY}, timeout=60) as admin:
        if first:
            admin.post("/v1/buildings", json={"building_id": "big", "name": "Big"})
            admin.post("/v1/buildings/big/levels", json={"ordinal": 0, "short_name": "G"})
        admin.post("/v1/buildings/big/lamps:import", json=lamps).raise_for_status()


def one_load(page: Any, live: Live, condition: str, burn: int) -> dict[str, float]:
    page.wait_for_selector(CHECKED, timeout=60_000)
    side = None
    if condition == "check in flight":
        client = httpx.Client(base_url=live.url, headers={"X-API-Key": ADMIN_KEY}, timeout=60)
        side = threading.Thread(target=client.get, args=("/v1/buildings/big/survey:check",))
        side.start()
    with burning(burn if condition.startswith("burn") else 0):
        page.reload()
        page.wait_for_function(PAINTED, timeout=60_000)
    found = dict(page.evaluate(PAGE_JS))
    if side is not None:
        side.join()
    return found


def q(values: list[float], f: float) -> float:
    """The f-quantile of sorted values (nearest rank)."""
    return values[min(int(f * len(values)), len(values) - 1)]


def fmt(values: list[float]) -> str:
    return f"median {statistics.median(values):6.0f} ms  ({', '.join(f'{t:.0f}' for t in values)})"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--baseline", type=Path, help="another tree to serve the old console from")
    ap.add_argument("--rounds", type=int, default=8)
    ap.add_argument("--burn", type=int, default=4, help="CPU spinners in the 'burn' condition")
    ap.add_argument("--frames", type=int, default=60)
    args = ap.parse_args()
    from playwright.sync_api import sync_playwright

    trees = {"new": ROOT} | ({"old": args.baseline.resolve()} if args.baseline else {})
    conditions = ["quiet", "check in flight", f"burn {args.burn}"]
    with contextlib.ExitStack() as stack:
        lives = {
            name: stack.enter_context(live_server(Path(tempfile.mkdtemp()), root=root))
            for name, root in trees.items()
        }
        for live in lives.values():
            seed(live, LAMPS, first=True)
        p = stack.enter_context(sync_playwright())
        browser = p.chromium.launch(
            executable_path=str(CHROMIUM), args=CHROMIUM_ARGS, headless=True
        )
        pages = {}
        for name, live in lives.items():
            page = browser.new_context(viewport=DESKTOP).new_page()
            page.goto(f"{live.url}/console/")
            page.fill("#signin-key", ADMIN_KEY)
            page.click("#signin-form button[type=submit]")
            page.wait_for_selector("#view-buildings:not([hidden])")
            page.goto(f"{live.url}/console/#/b/big/level/0")
            pages[name] = page
        runs: dict[tuple[str, str], list[dict[str, float]]] = {
            (t, c): [] for t in trees for c in conditions
        }
        for _ in range(args.rounds):
            for condition in conditions:
                for name in trees:
                    runs[name, condition].append(
                        one_load(pages[name], lives[name], condition, args.burn)
                    )
        print(
            f"first paint of a 500-lamp level, {args.rounds} rounds (navigation start -> plan on screen)"
        )
        for condition in conditions:
            medians = {}
            for name in trees:
                got = runs[name, condition]
                medians[name] = statistics.median(g["painted"] for g in got)
                lamps = statistics.median(g["lamps"] or 0 for g in got)
                asked = statistics.median(g["asked"] or 0 for g in got)
                before = statistics.median(g["before"] for g in got)
                print(
                    f"  {name:>3} {condition:>16}: {fmt([g['painted'] for g in got])}; "
                    f"lamp list asked at {asked:.0f}, answered at {lamps:.0f} ms; "
                    f"{before:.0f} requests before the paint"
                )
            if "old" in medians:
                print(
                    f"  {'':>3} {condition:>16}: old / new {medians['old'] / medians['new']:.2f}x"
                )
        for live in lives.values():
            seed(live, MORE, first=False)
        print(f"pan and zoom, 2000 lamps, {args.frames} frames, one key a frame")
        for name, page in pages.items():
            page.wait_for_selector(CHECKED, timeout=60_000)
            page.reload()
            page.wait_for_function(
                "() => document.querySelector('#level-plan').dataset.lamps === '2000'"
            )
            page.wait_for_selector(CHECKED, timeout=60_000)
            idle = sorted(page.evaluate(PAN_ZOOM_JS, [args.frames, False])["gaps"])
            got = page.evaluate(PAN_ZOOM_JS, [args.frames, True])
            paint, gaps = sorted(got["paint"]), sorted(got["gaps"])
            print(
                f"  {name:>3}: {len(paint)} redraws, each median {q(paint, 0.5):.1f} ms, "
                f"p95 {q(paint, 0.95):.1f} ms; frame interval median {q(gaps, 0.5):.1f} ms, "
                f"p95 {q(gaps, 0.95):.1f} ms, max {gaps[-1]:.1f} ms (idle page: median "
                f"{q(idle, 0.5):.1f} ms, p95 {q(idle, 0.95):.1f} ms; 60 Hz: 16.7 ms)"
            )
        browser.close()


if __name__ == "__main__":
    main()
