"""Runs a simulated walk (:mod:`client.sim.walk`) through the tracking filter and the two
baselines, epoch by epoch, and scores them against the truth. Shared by the tests and by
``tests/benchmarks/track_eval.py``."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from client.sim.walk import Walk, WalkConfig, simulate_walk
from server.positioning.rotations import R_from_euler_deg, euler_from_R
from server.positioning.tracking import (
    BarometerReading,
    FilterConfig,
    ImuBatch,
    LampMeasurement,
    TrackFilter,
    rts_smooth,
)
from server.positioning.types import CameraIntrinsics
from server.positioning.uncertainty import horizontal_radius

EPOCH_S = 0.5


def camera_of(walk: Walk) -> CameraIntrinsics:
    c = walk.camera
    return CameraIntrinsics(c.width, c.height, c.fx, c.fy, c.cx, c.cy)


def measurement(frame: dict[str, Any], walk: Walk, cam: CameraIntrinsics) -> LampMeasurement:
    """The library's input from one observation body (what the service converts, too)."""
    lamp = next(lp for lp in walk.lamps if lp.lamp_id == frame["lamp_id"])
    e = frame["orientation"]["euler_deg"]
    yaw, pitch, roll = euler_from_R(R_from_euler_deg(e["yaw"], e["pitch"], e["roll"]))
    ell = frame.get("ellipse")
    return LampMeasurement(
        t=frame["t"],
        lamp_id=frame["lamp_id"],
        lamp_position=np.asarray(lamp.position, dtype=float),
        lamp_normal=np.asarray(lamp.normal, dtype=float),
        diameter_m=lamp.diameter_m,
        center_px=np.asarray(frame["center_px"], dtype=float),
        mean_axis_px=None if ell is None else 0.5 * (ell["major_px"] + ell["minor_px"]),
        yaw=yaw,
        pitch=pitch,
        roll=roll,
        camera=cam,
        lamp_sigma_m=lamp.position_sigma_m or None,
    )


@dataclass
class Run:
    """Per-epoch-end times, estimates, covariances and baselines of one walk."""

    t: np.ndarray
    truth: np.ndarray  # (n, 2)
    filtered: np.ndarray
    filtered_cov: np.ndarray  # (n, 2, 2)
    smoothed: np.ndarray
    smoothed_cov: np.ndarray
    hold_last: np.ndarray
    dead_reckoning: np.ndarray
    lamps_used: int
    lamps_rejected: int
    misidentified: int
    misidentified_rejected: int
    cpu_ms_per_epoch: float


def _fix(m: LampMeasurement) -> np.ndarray:
    """Single-lamp fix (ellipse-pinhole: range from the imaged size, bearing from the IMU)."""
    cam = m.camera
    R = R_from_euler_deg(*(math.degrees(a) for a in (m.yaw, m.pitch, m.roll)))
    ray = np.array([(m.center_px[0] - cam.cx) / cam.fx, (m.center_px[1] - cam.cy) / cam.fy, 1.0])
    assert m.mean_axis_px is not None and m.diameter_m is not None
    depth = math.sqrt(cam.fx * cam.fy) * m.diameter_m / m.mean_axis_px
    out: np.ndarray = m.lamp_position - depth * (R @ ray)
    return out


def run_walk(walk: Walk, config: FilterConfig | None = None, *, barometer: bool = True) -> Run:
    """Feed ``walk`` in 0.5 s epochs to the filter, a dead-reckoning filter and hold-last-fix
    (with the walk's barometer readings unless ``barometer`` is false)."""
    import time

    cam = camera_of(walk)
    meas = [(f, measurement(f, walk, cam)) for f in walk.frames]
    filt, dr = TrackFilter(config), TrackFilter(config)
    out: dict[str, list] = {k: [] for k in ("t", "f", "fc", "h", "d")}
    nodes, node_at_end = [], []
    last_fix: np.ndarray | None = None
    used = rejected = mis = mis_rej = 0
    cpu = 0.0
    n_epochs = 0
    j = 0
    for start in np.arange(0.0, walk.t[-1], EPOCH_S):
        sel = (walk.t >= start) & (walk.t < start + EPOCH_S)
        if not sel.any():
            continue
        imu = ImuBatch(walk.t[sel], walk.accel[sel], walk.gyro[sel])
        bsel = (walk.baro_t >= start) & (walk.baro_t < start + EPOCH_S)
        baro = [
            BarometerReading(float(t), float(p))
            for t, p in zip(walk.baro_t[bsel], walk.baro_pa[bsel], strict=True)
        ] if barometer else []  # fmt: skip
        batch = []
        while j < len(meas) and meas[j][1].t < start + EPOCH_S:
            batch.append(meas[j])
            j += 1
        c0 = time.process_time()
        res = filt.process(imu, lamps=[m for _, m in batch], barometer=baro)
        cpu += time.process_time() - c0
        n_epochs += 1
        # Dead reckoning: the first lamp starts it, nothing after.
        dr.process(imu, lamps=[m for _, m in batch] if not dr.initialized else [], barometer=baro)
        by_t = {}
        for o in res.outcomes:
            if o.kind == "lamp":
                by_t[(o.t, o.lamp_id)] = o
        for f, m in batch:
            o = by_t.get((m.t, m.lamp_id))
            if o is None:
                continue
            used += o.used
            rejected += not o.used
            if f["misidentified"]:
                mis += 1
                mis_rej += not o.used
            last_fix = _fix(m)
        nodes.extend(res.nodes)
        if res.estimate is None or last_fix is None:
            continue
        node_at_end.append(len(nodes) - 1)
        est, dre = res.estimate, dr.estimate()
        assert dre is not None
        out["t"].append(float(imu.t[-1]))
        out["f"].append(est.position[:2])
        out["fc"].append(est.covariance[:2, :2])
        out["h"].append(last_fix[:2])
        out["d"].append(dre.position[:2])
    smooth = rts_smooth(nodes)
    sm = np.array([smooth[k][0][:2] for k in node_at_end])
    smc = np.array([smooth[k][1][:2, :2] for k in node_at_end])
    t = np.asarray(out["t"])
    return Run(
        t=t, truth=walk.truth_at(t)[:, :2], filtered=np.asarray(out["f"]),
        filtered_cov=np.asarray(out["fc"]), smoothed=sm, smoothed_cov=smc,
        hold_last=np.asarray(out["h"]), dead_reckoning=np.asarray(out["d"]),
        lamps_used=used, lamps_rejected=rejected, misidentified=mis,
        misidentified_rejected=mis_rej, cpu_ms_per_epoch=1e3 * cpu / max(n_epochs, 1),
    )  # fmt: skip


def errors(est: np.ndarray, truth: np.ndarray) -> np.ndarray:
    return np.hypot(*(est - truth).T)


def stats(err: np.ndarray) -> dict[str, float]:
    return {
        "mean": float(err.mean()),
        "p90": float(np.percentile(err, 90)),
        "max": float(err.max()),
        "within_0.5m": float((err <= 0.5).mean()),
    }


def coverage(est: np.ndarray, cov: np.ndarray, truth: np.ndarray) -> float:
    err = errors(est, truth)
    radius = np.array([horizontal_radius(c, 0.95) for c in cov])
    return float((err <= radius).mean())


def nees(est: np.ndarray, cov: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """Horizontal normalised estimation error squared per epoch (chi-square, 2 dof)."""
    e = est - truth
    return np.einsum("ki,ki->k", e, np.linalg.solve(cov, e[:, :, None])[:, :, 0])


def simulate(seed: int, **kw: Any) -> Walk:
    return simulate_walk(replace(WalkConfig(), **kw), seed)
