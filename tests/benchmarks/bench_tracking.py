"""CPU per tracking epoch: one lamp observation plus 0.5 s of 200 Hz IMU through the filter.

A script, not a test: ``.venv/bin/python tests/benchmarks/bench_tracking.py [--epochs N]``.
The epochs are a simulated walk's (``client.sim.walk``, seed 7); those in which a lamp was
seen are timed, each with exactly one lamp observation (the others of the epoch dropped). Measured with ``time.process_time`` (this process's CPU, all threads) around
``TrackFilter.process`` only; the state's JSON round trip, which a service pays per epoch to
keep the track in the database, is measured apart. Target: <= 2 ms per epoch in the filter.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from server.native import size_native_pools
from server.positioning.tracking import ImuBatch, TrackFilter
from tests.tracking.walk_driver import camera_of, measurement, simulate


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--epochs", type=int, default=480)
    ap.add_argument("--seed", type=int, default=7)
    args = ap.parse_args()
    size_native_pools(1, 1)  # one BLAS thread, as a service worker runs
    walk = simulate(args.seed, duration_s=args.epochs * 0.5 + 1.0)
    cam = camera_of(walk)
    meas = [measurement(f, walk, cam) for f in walk.frames]
    filt = TrackFilter()
    per_epoch, serial = [], []
    used = 0
    for i in range(args.epochs):
        start = 0.5 * i
        sel = (walk.t >= start) & (walk.t < start + 0.5)
        imu = ImuBatch(walk.t[sel], walk.accel[sel], walk.gyro[sel])
        lamps = [m for m in meas if start <= m.t < start + 0.5][:1]
        c0 = time.process_time()
        res = filt.process(imu, lamps=lamps)
        spent = time.process_time() - c0
        if lamps and i >= 10:  # the first epochs pay imports and caches
            per_epoch.append(spent)
            used += sum(o.used for o in res.outcomes if o.kind == "lamp")
        c0 = time.process_time()
        filt = TrackFilter.from_dict(json.loads(json.dumps(filt.to_dict())))
        serial.append(time.process_time() - c0)
    body = np.asarray(per_epoch) * 1e3
    ser = np.asarray(serial[10:]) * 1e3
    print(
        f"epochs measured: {body.size} of {args.epochs} (seed {args.seed}; the epochs with a "
        f"lamp in view, 100 IMU samples + 1 lamp each; {used} lamps used, the rest gated)"
    )
    print(
        f"filter CPU per epoch: median {statistics.median(body):.3f} ms, "
        f"mean {body.mean():.3f} ms, p90 {np.percentile(body, 90):.3f} ms (target <= 2 ms)"
    )
    print(f"state JSON round trip per epoch: median {statistics.median(ser):.3f} ms")


if __name__ == "__main__":
    main()
