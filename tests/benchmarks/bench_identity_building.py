"""Identification on the ``building`` scenario's rendered frames (docs/simulator.md#benchmark-protocols):
not a test, a script that prints what the frame pipeline names each lamp.

The ``building`` scenario is the one whose lamps the others do not exercise: a corridor of ten
ITF lamps with distinct two-digit codes, and an office that registers each of eight PWM
frequencies with three duties (0.3, 0.5, 0.7). Its frames are rendered by
``client.sim.dataset.simulate("building", DIR, seed=--seed, frames=True, limit=--frames)``
(``--data`` keeps and reuses them), each goes through ``decode_grey`` and ``extract_lamps``
with the building's modulations as ``expected`` (what the frame service passes), and every
lamp of the frame's truth is matched to the nearest detection with an outline (within a
quarter of its minor axis). Printed per scheme (``itf``, ``pwm``): right (identified as that
lamp's registered signal), wrong (identified as another), unidentified by reason, missed; and
the vision CPU time per frame (median, p90; ``time.process_time``).

A lamp named wrong is the failure that matters: the frame path keeps a confident reading, so
it becomes a wrong fix. Unidentified lamps are left to the frame's geometry
(``server.services.association``).

    .venv/bin/python tests/benchmarks/bench_identity_building.py [--frames 150] [--seed 7]
        [--data DIR]
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from client.sim.dataset import simulate  # noqa: E402
from server.vision.decode import decode_grey  # noqa: E402
from server.vision.pipeline import LampFeatures, extract_lamps  # noqa: E402


def _same_signal(signal: dict[str, Any], modulation: dict[str, Any]) -> bool:
    if modulation["scheme"] == "itf":
        return signal.get("code") == modulation.get("code")
    duty = signal.get("duty")
    return math.isclose(signal.get("frequency_hz") or 0.0, modulation["frequency_hz"]) and (
        duty is None or math.isclose(duty, modulation.get("duty", 0.5))
    )


def _outcome(lamp: LampFeatures | None, modulation: dict[str, Any]) -> str:
    if lamp is None:
        return "missed"
    identity = lamp.identity
    if not identity.identified or identity.best is None:
        return f"unidentified ({identity.reason})"
    return "right" if _same_signal(dict(identity.best.signal), modulation) else "WRONG"


def _nearest(found: list[LampFeatures], feature: dict[str, Any]) -> LampFeatures | None:
    centre = feature["ellipse"]["center_px"]
    outlined = [lp for lp in found if lp.ellipse is not None]
    lamp = min(outlined, key=lambda lp: math.dist(lp.center_px, centre), default=None)
    if lamp is None or math.dist(lamp.center_px, centre) > 0.25 * feature["ellipse"]["minor_px"]:
        return None
    return lamp


def run(root: Path) -> tuple[Counter[tuple[str, str]], list[float]]:
    scenario = json.loads((root / "scenario.json").read_text())
    camera = scenario["camera"]
    modulation = {lamp["lamp_id"]: lamp["modulation"] for lamp in scenario["lamps"]}
    expected = list(modulation.values())
    counts: Counter[tuple[str, str]] = Counter()
    times: list[float] = []
    for raw in (root / "truth.jsonl").read_text().splitlines():
        line = json.loads(raw) if raw.strip() else {}
        if not line.get("file"):
            continue
        grey = decode_grey((root / line["file"]).read_bytes())
        t0 = time.process_time()
        found = extract_lamps(
            grey,
            row_time_s=camera["row_time_s"],
            exposure_s=camera.get("exposure_s"),
            rolling_axis=line["meta"].get("rolling_axis"),
            expected=expected,
        )
        times.append(time.process_time() - t0)
        for feature in line["truth"]["features"]:
            mod = modulation[feature["lamp_id"]]
            counts[(mod["scheme"], _outcome(_nearest(list(found.lamps), feature), mod))] += 1
    return counts, times


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=150)
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--data", type=Path, help="keep the rendered frames here (reused)")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        root = args.data or Path(tmp) / "building"
        if not (root / "truth.jsonl").exists():
            simulate("building", root, seed=args.seed, frames=True, limit=args.frames)
        counts, times = run(root)
    print(f"building scenario, seed {args.seed}, {len(times)} frames")
    for scheme in ("itf", "pwm"):
        rows = {k[1]: v for k, v in counts.items() if k[0] == scheme}
        total = sum(rows.values())
        print(f"{scheme}: {total} lamps in view")
        for outcome in sorted(rows, key=lambda o: (o != "right", o != "WRONG", o)):
            print(f"  {outcome:32s} {rows[outcome]:5d}")
    ms = 1e3 * np.asarray(times)
    print(
        f"vision CPU per frame: median {np.median(ms):.1f} ms, p90 {np.percentile(ms, 90):.1f} ms"
    )


if __name__ == "__main__":
    main()
