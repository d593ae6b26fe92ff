"""Two versions of ``server/vision`` side by side in one run (docs/simulator.md#benchmark-protocols): not
a test, a script that prints ratios measured in one process, interleaved.

``--before`` is another checkout's ``server/vision`` (e.g. ``git worktree add /tmp/base main``);
the version under test is this tree's. Both are loaded as separate packages (the vision
package imports only itself), and for every frame of ``--sets`` (the frames of
``tests/benchmarks/bench_frame.py``: ``real`` with the rig's registered signals,
``synthetic``, and ``--frames`` rendered ``chen2024`` / ``cheng2024`` frames) it times, in
alternating order, ``--repeat`` times: ``cv2.imdecode(..., IMREAD_GRAYSCALE)`` (the floor),
and ``extract_lamps`` of each version on the same grey frame (process CPU of this thread,
``time.thread_time``; OpenCV single-threaded). It prints per frame and per set the medians,
after / before, and (decode + vision) / decode of each; and whether the two versions'
answers (``FrameFeatures.as_dict()`` less timings) are equal.

Run: ``OPENBLAS_NUM_THREADS=1 .venv/bin/python tests/benchmarks/bench_vision_compare.py
--before /tmp/base/server/vision [--sets real,synthetic,chen2024,cheng2024] [--repeat 5]``.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path
from types import ModuleType
from typing import Any

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests" / "benchmarks"))

import bench_frame as bf  # noqa: E402


def _load(path: Path, name: str) -> ModuleType:
    spec = importlib.util.spec_from_file_location(
        name, path / "__init__.py", submodule_search_locations=[str(path)]
    )
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return importlib.import_module(f"{name}.pipeline")


def _cases(sets: list[str], data: Path, seed: int, n: int) -> list[Any]:
    cases: list[Any] = []
    if "real" in sets:
        rig = json.loads((bf.LUXAPOSE / "rig.json").read_text())
        real = bf.real_cases()
        for c in real:
            c.expected = [lp["modulation"] for lp in rig["lamps"]]
        cases += real
    if "synthetic" in sets:
        cases += bf.synthetic_cases()
    for name in ("chen2024", "cheng2024"):
        if name in sets:
            cases += bf.scenario_cases(name, data, seed, n)
    return cases


def _answer(features: Any) -> dict[str, Any]:
    d = features.as_dict()
    d.pop("timings_ms", None)
    return d


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--before", type=Path, required=True, help="the other server/vision")
    ap.add_argument("--sets", default="real,synthetic,chen2024,cheng2024")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--frames", type=int, default=6, help="rendered frames per scenario")
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--data", type=Path, help="keep rendered frames here (reused)")
    args = ap.parse_args()
    cv2.setNumThreads(1)
    before = _load(args.before.resolve(), "vision_before")
    after = _load(ROOT / "server" / "vision", "vision_after")
    from server.vision.decode import decode_grey

    data = args.data or Path(tempfile.mkdtemp(prefix="onelamp-vision-"))
    per_set: dict[str, list[dict[str, float]]] = {}
    differ = 0
    for c in _cases(args.sets.split(","), data, args.seed, args.frames):
        grey = decode_grey(c.data)
        buf = np.frombuffer(c.data, np.uint8)
        kw = dict(
            row_time_s=c.row_time_s,
            exposure_s=c.exposure_s,
            rolling_axis=c.rolling_axis,
            expected=c.expected,
        )
        times: dict[str, list[float]] = {"decode": [], "before": [], "after": []}
        answers = {}
        for i in range(args.repeat + 1):
            order = ("decode", "before", "after") if i % 2 else ("after", "before", "decode")
            for k in order:
                t0 = time.thread_time()
                if k == "decode":
                    cv2.imdecode(buf, cv2.IMREAD_GRAYSCALE)
                else:
                    answers[k] = (before if k == "before" else after).extract_lamps(grey, **kw)
                if i:  # the first round warms up
                    times[k].append((time.thread_time() - t0) * 1e3)
        same = _answer(answers["before"]) == _answer(answers["after"])
        differ += not same
        m = {k: statistics.median(v) for k, v in times.items()}
        per_set.setdefault(c.group, []).append(m)
        print(
            f"{c.name[-36:]:36s} decode {m['decode']:7.2f} ms  vision before {m['before']:7.2f}"
            f"  after {m['after']:7.2f}  after/before {m['after'] / m['before']:.2f}"
            f"  answers {'equal' if same else 'DIFFER'}",
            flush=True,
        )
    print(
        "\nset         decode ms  vision before  after  after/before  (dec+vis)/dec before  after"
    )
    for name, rows in per_set.items():

        def med(f: Any, rows: list[dict[str, float]] = rows) -> float:
            return statistics.median(f(r) for r in rows)

        print(
            f"{name:10s} {med(lambda r: r['decode']):10.2f} {med(lambda r: r['before']):14.2f}"
            f" {med(lambda r: r['after']):6.2f} {med(lambda r: r['after'] / r['before']):13.2f}"
            f" {med(lambda r: (r['before'] + r['decode']) / r['decode']):21.2f}"
            f" {med(lambda r: (r['after'] + r['decode']) / r['decode']):6.2f}"
        )
    print(f"frames whose answers differ: {differ}; load average {os.getloadavg()}")


if __name__ == "__main__":
    main()
