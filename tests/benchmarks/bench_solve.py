"""Pure-solve and covariance-propagation time per call, per algorithm (docs/simulator.md#benchmark-protocols).

A script, not a test: ``.venv/bin/python tests/benchmarks/bench_solve.py [--repeat N]``.
Each figure is the median over ``repeat`` timeit runs of ``number`` calls each, all measured in
this one run so the columns compare like with like. Target: pure solve <= 100 us per call for the
single-lamp solvers. The frame solves (``multi-lamp``: every lamp of a frame in one
Levenberg-Marquardt fit) are listed apart, per call and per lamp; the protocol sets no target for them
beyond "a small fraction of the frame's decode".
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import timeit
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from server.positioning import (
    CameraIntrinsics,
    ChenReference,
    InputSigmas,
    Lamp,
    R_from_euler_deg,
    RssModel,
    beacon_linear,
    calibrate_chen,
    conic_pose,
    disc_ellipse,
    ellipse_pinhole,
    fused_range,
    horizontal_radius,
    multi_lamp,
    project_point,
    rss_aoa,
    rss_forward,
)
from server.positioning.types import Observation

TARGET_US = 100.0


def _obs(lamp: Lamp, cam: CameraIntrinsics, C: np.ndarray, R: np.ndarray) -> Observation:
    b = np.asarray(lamp.beacon_offset, dtype=float)
    return Observation(
        center_px=project_point(lamp.position, C, R, cam),
        ellipse=disc_ellipse(lamp.position, lamp.normal, lamp.diameter_m, C, R, cam),
        beacon_px=project_point(lamp.position + np.array([b[0], b[1], 0.0]), C, R, cam),
    )


def _cases():
    # chen2024 scenario (docs/simulator.md#chen2024)
    cam = CameraIntrinsics(4160, 3120, 3571.0, 3571.0, 2079.5, 1559.5)
    lamp = Lamp(np.array([0.5, 0.5, 2.0]), 0.14, beacon_offset=np.array([0.085, 0.0]))
    refs = []
    for (x, y), yaw in (((0.2, 0.3), 0.0), ((0.8, 0.7), 0.0), ((0.8, 0.7), 90.0)):
        C = np.array([x, y, 0.0])
        o = _obs(lamp, cam, C, R_from_euler_deg(yaw, 0, 0))
        refs.append(ChenReference(C, o.center_px, o.beacon_px))
    cal = calibrate_chen(refs, cam, lamp)
    C = np.array([0.3, 0.7, 0.0])
    R_level = R_from_euler_deg(37.0, 0.0, 0.0)
    R_tilt = R_from_euler_deg(37.0, 12.0, -8.0)
    o_level, o_tilt = _obs(lamp, cam, C, R_level), _obs(lamp, cam, C, R_tilt)
    # hou2016 scenario
    hcam = CameraIntrinsics(1280, 960, 1230.0, 1230.0, 639.5, 479.5, pd_offset_c=(-0.1, 0, 0))
    hlamp = Lamp(np.array([0.0, 0.0, 3.0]), rss_model=RssModel("electrical", 0.897, c=0.76e-4))
    Ch, Rh = np.array([0.6, 0.4, 1.0]), R_from_euler_deg(-91.0, 0.0, 0.0)
    pd = Ch + Rh @ np.array(hcam.pd_offset_c)
    oh = Observation(
        center_px=project_point(hlamp.position, Ch, Rh, hcam),
        rss=float(rss_forward(hlamp.rss_model, hlamp.position, hlamp.normal, pd, Rh[:, 2])),
    )
    # fused-range: the chen2024 lamp with the example RSS model of docs/api.md#data-model, photodiode beside the lens
    flamp = Lamp(
        lamp.position,
        0.14,
        beacon_offset=lamp.beacon_offset,
        rss_model=RssModel("electrical", 1.0, c=7.6e-5),
    )
    fcam = CameraIntrinsics(4160, 3120, 3571.0, 3571.0, 2079.5, 1559.5, pd_offset_c=(-0.1, 0, 0))
    pdf = C + R_tilt @ np.array(fcam.pd_offset_c)
    o_fused = Observation(
        center_px=o_tilt.center_px,
        ellipse=o_tilt.ellipse,
        beacon_px=o_tilt.beacon_px,
        rss=float(rss_forward(flamp.rss_model, flamp.position, flamp.normal, pdf, R_tilt[:, 2])),
    )
    return {
        "beacon-linear (paper)": lambda s: beacon_linear(o_level, lamp, cal, sigmas=s),
        "beacon-linear (best, tilted)": lambda s: beacon_linear(
            o_tilt, lamp, cal, R_wc=R_tilt, imu_derotation=True, scale_with_height=True, sigmas=s
        ),
        "ellipse-pinhole (paper)": lambda s: ellipse_pinhole(o_tilt, lamp, cam, R_tilt, sigmas=s),
        "conic-pose (IMU + beacon yaw)": lambda s: conic_pose(o_tilt, lamp, cam, R_tilt, sigmas=s),
        "conic-pose (6-DoF, no IMU)": lambda s: conic_pose(o_tilt, lamp, cam, None, sigmas=s),
        "rss-aoa (paper)": lambda s: rss_aoa(oh, hlamp, hcam, Rh, sigmas=s),
        "rss-aoa (best)": lambda s: rss_aoa(oh, hlamp, hcam, Rh, mode="best", sigmas=s),
        "fused-range (IMU + beacon + RSS)": lambda s: fused_range(
            o_fused, flamp, fcam, R_tilt, sigmas=s
        ),
        "_cal": lambda: calibrate_chen(refs, cam, lamp),
    }


def _frame_cases():
    """multi-lamp on a Luxapose-like ceiling (five 15 cm lamps, 1.0 m x 0.8 m + centre, 2.6 m)
    seen by a 4000x3000 phone camera 1.5 m below, tilted 15 deg (test_multi.py's set-up)."""
    cam = CameraIntrinsics(4000, 3000, 2800.0, 2800.0, 1999.5, 1499.5)
    xy = [(-0.5, -0.4), (0.5, -0.4), (0.5, 0.4), (-0.5, 0.4), (0.0, 0.0)]
    lamps = [Lamp(np.array([x, y, 2.6]), 0.15) for x, y in xy]
    C = np.array([0.3, -0.2, 1.1])
    R = R_from_euler_deg(40.0, 10.0, -11.0)
    rng = np.random.default_rng(0)
    obs = []
    for lp in lamps:  # 0.5 px noise, so the solver iterates as it would on real features
        e = disc_ellipse(lp.position, lp.normal, lp.diameter_m, C, R, cam)
        e = replace(e, center=e.center + rng.normal(0, 0.5, 2), major_px=e.major_px + 0.3)
        obs.append(Observation(center_px=project_point(lp.position, C, R, cam) + 0.3, ellipse=e))
    centres = [Observation(center_px=o.center_px) for o in obs]
    three = [0, 1, 3]
    cases = {}
    for n, idx in ((3, three), (5, range(5))):
        for kind, ob in (("outlines", obs), ("centres", centres)):
            pairs = [(ob[i], lamps[i]) for i in idx]
            for imu in (True, False):
                name = f"multi-lamp ({n} {kind}, {'IMU' if imu else 'no IMU'})"
                cases[name] = (n, lambda s, p=pairs, r=(R if imu else None): multi_lamp(
                    p, cam, r, sigmas=s
                ))  # fmt: skip
    return cases


def _time(fn, repeat: int, target_s: float = 0.05) -> float:
    number = 1
    while True:  # grow the batch until one run takes target_s
        t = timeit.timeit(fn, number=number)
        if t >= target_s or number >= 1 << 20:
            break
        number *= 2
    runs = timeit.repeat(fn, number=number, repeat=repeat)
    return statistics.median(runs) / number


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    cases = _cases()
    sig = InputSigmas()
    cal_fn = cases.pop("_cal")
    print(f"pure solve vs solve + covariance, median of {args.repeat} timeit runs")
    print(f"{'algorithm':34s} {'solve us':>9s} {'+cov us':>9s} {'ratio':>6s}  target")
    worst = 0.0
    for name, fn in cases.items():
        est = fn(None)
        assert est.ok, (name, est.reason)
        assert fn(sig).covariance is not None, name
        t0 = _time(lambda fn=fn: fn(None), args.repeat) * 1e6
        t1 = _time(lambda fn=fn: fn(sig), args.repeat) * 1e6
        worst = max(worst, t0)
        ok = "ok" if t0 <= TARGET_US else "SLOW"
        print(f"{name:34s} {t0:9.1f} {t1:9.1f} {t1 / t0:6.1f}  {ok}")
    print()
    print(f"{'frame solve':34s} {'solve us':>9s} {'+cov us':>9s} {'us/lamp':>8s}")
    for name, (n, fn) in _frame_cases().items():
        est = fn(None)
        assert est.ok, (name, est.reason)
        assert fn(sig).covariance is not None, name
        t0 = _time(lambda fn=fn: fn(None), args.repeat) * 1e6
        t1 = _time(lambda fn=fn: fn(sig), args.repeat) * 1e6
        print(f"{name:34s} {t0:9.1f} {t1:9.1f} {t0 / n:8.1f}")
    print()
    cov = np.array([[4e-4, 1e-4, 0.0], [1e-4, 1e-4, 0.0], [0.0, 0.0, 1e-4]])
    t_r = _time(lambda: horizontal_radius(cov), args.repeat) * 1e6
    t_c = _time(cal_fn, args.repeat) * 1e6
    print(f"{'horizontal_radius (elliptical)':34s} {t_r:9.1f}")
    print(f"{'calibrate_chen (3 references)':34s} {t_c:9.1f}")
    print(f"worst pure solve {worst:.1f} us (target {TARGET_US:.0f} us): "
          f"{'met' if worst <= TARGET_US else 'NOT met'}; {math.floor(1e6 / worst)} fixes/s/core")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
