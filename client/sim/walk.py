"""A walking scenario for tracking: a phone carried through the ``building`` corridor or office.

Truth: a walker visits random waypoints at 0.8-1.5 m/s, turning smoothly at each and sometimes
stopping for 2-5 s; the phone is held in front, camera up (front camera facing the ceiling),
its yaw the walking direction plus a slowly wandering offset (sigma 3 deg, 30 s), its tilt wandering
(sigma 5 deg) plus a step-synchronous sway, at 1.2-1.4 m above the floor with a 2 cm bob.

IMU at 200 Hz in the camera's axes: specific force (a heel-strike pulse per step, 1.5-3 m/s^2;
2 % of steps too weak to detect; jolts at 1/min that look like steps), accelerometer bias
sigma 0.05 m/s^2 and noise 0.05 m/s^2; gyro bias sigma 0.3 deg/s (constant) plus a random walk,
white noise 0.005 rad/sqrt(s), scale error 1 %.

Frames: the app's camera runs in sessions (on for ~4 s, off for a while), at 2-10 Hz per
session; a frame sees the lamps whose whole disc is in the TRUE camera's view (the true camera
of :class:`~client.sim.nuisance.Nuisance`: principal point, focal error), with the single-fix
scenarios' pixel, outline and IMU orientation noise and the lamp survey error. The off time is
chosen so lamps are seen about ``seen_fraction`` of the time. ``misid_rate`` of the lamp
observations name a wrong lamp of the level (a misdecoded identity).
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from client.sim.geometry import Pose, disc_visibility, euler_to_matrix, image_ellipse
from client.sim.models import Camera, Lamp
from client.sim.nuisance import Nuisance
from client.sim.scenarios import building

__all__ = ["WALK_FORMAT", "Walk", "WalkConfig", "load_walk", "save_walk", "simulate_walk"]

G = 9.80665
FloatArray = np.ndarray


@dataclass(frozen=True)
class WalkConfig:
    """Parameters of one simulated walk (defaults: the issue's scenario)."""

    area: str = "corridor"  # or "office"
    duration_s: float = 240.0
    imu_hz: float = 200.0
    seen_fraction: float = 0.2
    misid_rate: float = 0.0
    speed_range: tuple[float, float] = (0.8, 1.5)
    stop_probability: float = 0.3
    weak_step_rate: float = 0.02
    jolt_rate_per_s: float = 1.0 / 60.0
    gyro_bias_sigma: float = math.radians(0.3)
    gyro_bias_walk: float = 1e-4
    gyro_arw: float = 0.005
    gyro_scale_rel: float = 0.01
    accel_bias_sigma: float = 0.05
    accel_noise: float = 0.05
    session_on_s: float = 4.0
    baro_hz: float = 10.0  # 0: no barometer
    baro_noise_pa: float = 1.5
    baro_drift_pa_per_h: float = 100.0  # weather: a linear trend drawn within +-this
    baro_wander_pa: float = 2.0  # ventilation: Ornstein-Uhlenbeck, 60 s
    ground_altitude_m: float = 50.0  # the building's floor 0 above the reference surface
    air_temperature_k: float = 296.0


@dataclass(frozen=True)
class Walk:
    """A simulated walk: truth, IMU samples and lamp observations."""

    t: FloatArray  # (n,) IMU sample times
    position: FloatArray  # (n, 3) true camera centre
    R_wc: FloatArray  # (n, 3, 3) true orientation
    accel: FloatArray  # (n, 3) measured specific force, camera axes
    gyro: FloatArray  # (n, 3) measured rate, camera axes
    frames: tuple[dict[str, Any], ...]  # lamp observations (see _observe)
    lamps: tuple[Lamp, ...]  # as surveyed (the database's records)
    camera: Camera  # the nominal profile the phone reports
    level: int
    true_steps: FloatArray
    seen_fraction: float
    baro_t: FloatArray = field(default_factory=lambda: np.empty(0))  # barometer reading times
    baro_pa: FloatArray = field(default_factory=lambda: np.empty(0))  # and pressures, Pa

    def truth_at(self, t: float | FloatArray) -> FloatArray:
        """True camera centre at time(s) ``t`` (linear between samples)."""
        ts = np.atleast_1d(np.asarray(t, dtype=float))
        out = np.stack([np.interp(ts, self.t, self.position[:, i]) for i in range(3)], axis=1)
        return out


def _ou(rng: np.random.Generator, n: int, dt: float, tau: float, sigma: float) -> FloatArray:
    """Ornstein-Uhlenbeck path (stationary sigma, correlation time tau)."""
    a = math.exp(-dt / tau)
    w = rng.normal(0.0, sigma * math.sqrt(1.0 - a * a), n)
    out = np.empty(n)
    x = rng.normal(0.0, sigma)
    for i in range(n):
        x = a * x + w[i]
        out[i] = x
    return out


def _waypoints(cfg: WalkConfig, rng: np.random.Generator, bounds: Sequence[float]) -> list:
    """Random waypoints at least 3 m apart, each with a speed to reach it and a stop after."""
    x0, x1, y0, y1 = bounds
    p = np.array([rng.uniform(x0, x1), rng.uniform(y0, y1)])
    out: list[tuple[np.ndarray, float, float]] = []
    length = 0.0
    while length < cfg.duration_s * max(cfg.speed_range):
        q = np.array([rng.uniform(x0, x1), rng.uniform(y0, y1)])
        if float(np.hypot(*(q - p))) < 3.0:
            continue
        stop = float(rng.uniform(2.0, 5.0)) if rng.uniform() < cfg.stop_probability else 0.0
        out.append((q, float(rng.uniform(*cfg.speed_range)), stop))
        length += float(np.hypot(*(q - p)))
        p = q
    return out


def _plan(cfg: WalkConfig, rng: np.random.Generator, bounds: Sequence[float]) -> tuple:
    """Walk the waypoints: steer toward the next (at most 180 deg/s, slowing for sharp turns),
    accelerate at most 1.5 m/s^2, brake to stop where a stop is planned. Returns speed, walking
    direction and the 2-D position per sample."""
    dt = 1.0 / cfg.imu_hz
    n = int(cfg.duration_s / dt)
    wps = _waypoints(cfg, rng, bounds)
    x0, x1, y0, y1 = bounds
    p = np.array([rng.uniform(x0, x1), rng.uniform(y0, y1)])
    first = wps[0][0] - p
    h, v = math.atan2(first[1], first[0]), 0.0
    speed, head, pos = np.empty(n), np.empty(n), np.empty((n, 2))
    i, wait = 0, 2.0  # stand still for 2 s first
    for k in range(n):
        target, v_leg, stop = wps[min(i, len(wps) - 1)]
        d = target - p
        dist = float(np.hypot(*d))
        if wait > 0:
            wait -= dt
            v_goal = 0.0
        else:
            # Brake so as to stop on a planned stop; otherwise walk through the waypoint.
            v_goal = min(v_leg, math.sqrt(2.0 * 1.0 * dist)) if stop > 0 else v_leg
            err = math.remainder(math.atan2(d[1], d[0]) - h, 2.0 * math.pi)
            # Slow down to turn sharply (a walker does not swing wide in a corridor).
            v_goal *= max(0.25, math.cos(err))
            h += max(-math.radians(180) * dt, min(math.radians(180) * dt, 6.0 * err * dt))
        v += max(-1.5 * dt, min(1.5 * dt, v_goal - v))
        p = p + v * dt * np.array([math.cos(h), math.sin(h)])
        if dist < (0.05 if stop > 0 else 0.4) and wait <= 0:
            i += 1
            wait = stop
        speed[k], head[k], pos[k] = v, h, p
    return speed, head, pos


def _steps(cfg: WalkConfig, rng: np.random.Generator, speed: FloatArray) -> tuple:
    """Step phase (length 0.35 + 0.3 v, cadence at least 1.4 Hz), step times, vertical
    acceleration."""
    dt = 1.0 / cfg.imu_hz
    walking = speed > 0.15
    # Cadence from the comfortable step length 0.35 + 0.3 v, but never below 1.4 Hz: a walker
    # starting or stopping takes short steps, not slow ones.
    cadence = np.where(walking, np.maximum(speed / (0.35 + 0.3 * speed), 1.4), 0.0)
    phase = np.cumsum(cadence * dt)
    k = np.floor(phase).astype(int)
    idx = np.flatnonzero(np.diff(k) > 0) + 1
    step_t = idx * dt
    amp = rng.uniform(1.5, 3.0, size=k.max() + 2)
    amp[rng.uniform(size=amp.size) < cfg.weak_step_rate] = 0.4  # a step too soft to detect
    frac = phase - k
    # A heel-strike pulse centred on each step time (phase crossing), ~0.15 s wide.
    pulse = np.exp(-0.5 * (np.minimum(frac, 1.0 - frac) / 0.12) ** 2) - 0.3
    az = np.where(walking, amp[k] * pulse, 0.0)
    for tj in rng.uniform(0, speed.size * dt, rng.poisson(cfg.jolt_rate_per_s * speed.size * dt)):
        az += 2.5 * np.exp(-0.5 * ((np.arange(speed.size) * dt - tj) / 0.05) ** 2)
    return step_t, az, phase


def _orientation(
    cfg: WalkConfig, rng: np.random.Generator, heading: FloatArray, phase: FloatArray
) -> FloatArray:
    dt = 1.0 / cfg.imu_hz
    n = heading.size
    yaw = heading + _ou(rng, n, dt, 30.0, math.radians(3.0))
    sway = math.radians(1.5) * np.sin(math.pi * phase)
    pitch = _ou(rng, n, dt, 3.0, math.radians(5.0)) + sway
    roll = _ou(rng, n, dt, 3.0, math.radians(5.0)) - sway
    cy, sy = np.cos(yaw), np.sin(yaw)
    cp, sp = np.cos(pitch), np.sin(pitch)
    cr, sr = np.cos(roll), np.sin(roll)
    R = np.empty((n, 3, 3))
    R[:, 0] = np.stack([cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr], axis=1)
    R[:, 1] = np.stack([sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr], axis=1)
    R[:, 2] = np.stack([-sp, cp * sr, cp * cr], axis=1)
    return R


def _imu(cfg: WalkConfig, rng: np.random.Generator, R: FloatArray, acc_w: FloatArray) -> tuple:
    dt = 1.0 / cfg.imu_hz
    n = R.shape[0]
    # World-frame rate from consecutive rotations: skew part of R_{k+1} R_k^T.
    M = R[1:] @ np.transpose(R[:-1], (0, 2, 1))
    w = 0.5 * np.stack(
        [M[:, 2, 1] - M[:, 1, 2], M[:, 0, 2] - M[:, 2, 0], M[:, 1, 0] - M[:, 0, 1]], 1
    )
    w = np.vstack([w, w[-1:]]) / dt
    w[:, 2] *= 1.0 + cfg.gyro_scale_rel * rng.choice([-1.0, 1.0])
    gyro = np.einsum("kji,kj->ki", R, w)
    bias = rng.normal(0.0, cfg.gyro_bias_sigma, 3) + np.cumsum(
        rng.normal(0.0, cfg.gyro_bias_walk * math.sqrt(dt), (n, 3)), axis=0
    )
    gyro = gyro + bias + rng.normal(0.0, cfg.gyro_arw / math.sqrt(dt), (n, 3))
    f_w = acc_w + np.array([0.0, 0.0, G])
    accel = np.einsum("kji,kj->ki", R, f_w)
    accel += rng.normal(0.0, cfg.accel_bias_sigma, 3) + rng.normal(0.0, cfg.accel_noise, (n, 3))
    return accel, gyro


def _sessions(cfg: WalkConfig, rng: np.random.Generator, end: float, off_mean: float) -> list:
    """Camera sessions ``(start, stop, frame rate)``: on and off times jittered by +-50 %."""
    out, t = [], float(rng.uniform(0.0, off_mean))
    while t < end:
        on = cfg.session_on_s * float(rng.uniform(0.5, 1.5))
        out.append((t, t + on, float(rng.uniform(2.0, 10.0))))
        t += on + off_mean * float(rng.uniform(0.5, 1.5))
    return out


def _observe(
    pose: Pose,
    lamp_true: Lamp,
    lamp_id: str,
    true_cam: Camera,
    nuis: Nuisance,
    rng: np.random.Generator,
) -> dict[str, Any]:
    e = image_ellipse(lamp_true.position, lamp_true.normal, lamp_true.diameter_m, pose, true_cam)
    center = nuis.measure_point(e.center_px, rng)
    ell = nuis.measure_ellipse(e, center, rng)
    return {
        "lamp_id": lamp_id,
        "center_px": center,
        "ellipse": ell.to_body(),
        "orientation": {"euler_deg": {k: float(v) for k, v in nuis.imu_euler(pose, rng).items()}},
    }


def simulate_walk(cfg: WalkConfig, seed: int) -> Walk:
    """Simulate one walk.

    Parameters
    ----------
    cfg : WalkConfig
    seed : int
        Everything random (layout nuisance, route, IMU, frames) comes from this seed.

    Returns
    -------
    Walk
    """
    rng = np.random.default_rng(seed)
    # The barometer's stream is spawned last, so walks without it draw the same numbers.
    r_route, r_imu, r_cam, r_obs, r_baro = rng.spawn(5)
    scen = building(np.random.default_rng(seed), n_poses=0)
    nuis = scen.nuisance
    true_cam = nuis.true_camera(scen.camera, r_cam)
    level = 0 if cfg.area == "corridor" else 1
    elev = 0.0 if level == 0 else 3.5
    bounds = (0.5, 29.5, 0.5, 1.9) if level == 0 else (0.5, 11.5, 0.5, 8.5)
    lamps_true = scen.lamps_on_level(level)
    surveyed = tuple(nuis.surveyed_lamp(lp, r_cam) for lp in lamps_true)
    speed, heading, xy = _plan(cfg, r_route, bounds)
    dt = 1.0 / cfg.imu_hz
    n = speed.size
    t = np.arange(n) * dt
    step_t, az, phase = _steps(cfg, r_route, speed)
    vel = np.stack([speed * np.cos(heading), speed * np.sin(heading)], axis=1)
    height = elev + r_route.uniform(1.2, 1.4) + 0.02 * np.cos(2 * math.pi * phase)
    position = np.column_stack([xy, height])
    acc_w = np.column_stack([np.gradient(vel[:, 0], dt), np.gradient(vel[:, 1], dt), az])
    R = _orientation(cfg, r_route, heading, phase)
    accel, gyro = _imu(cfg, r_imu, R, acc_w)
    frames, seen = _frames(cfg, r_obs, t, position, R, lamps_true, surveyed, true_cam, nuis)
    baro_t, baro_pa = _barometer(cfg, r_baro, t, position[:, 2])
    return Walk(
        t=t, position=position, R_wc=R, accel=accel, gyro=gyro, frames=tuple(frames),
        lamps=surveyed, camera=scen.camera, level=level, true_steps=step_t, seen_fraction=seen,
        baro_t=baro_t, baro_pa=baro_pa,
    )  # fmt: skip


def _barometer(
    cfg: WalkConfig, rng: np.random.Generator, t: FloatArray, height: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Pressure readings at ``baro_hz`` of the camera at ``height`` (world z, m)."""
    if cfg.baro_hz <= 0:
        return np.empty(0), np.empty(0)
    tb = np.arange(0.0, float(t[-1]), 1.0 / cfg.baro_hz)
    trend = rng.uniform(-1.0, 1.0) * cfg.baro_drift_pa_per_h / 3600.0
    sea = (
        101_325.0
        + rng.normal(0.0, 1000.0)
        + trend * tb
        + _ou(rng, tb.size, 1.0 / cfg.baro_hz, 60.0, cfg.baro_wander_pa)
    )
    z = cfg.ground_altitude_m + np.interp(tb, t, height)
    # R T / (g M) at the building's air temperature, which the phone does not know.
    scale = 8.314462618 * cfg.air_temperature_k / (G * 0.0289644)
    pa = sea * np.exp(-z / scale) + rng.normal(0.0, cfg.baro_noise_pa, tb.size)
    return tb, pa


def _frames(
    cfg: WalkConfig,
    rng: np.random.Generator,
    t: FloatArray,
    position: FloatArray,
    R: FloatArray,
    lamps_true: Sequence[Lamp],
    surveyed: Sequence[Lamp],
    true_cam: Camera,
    nuis: Nuisance,
) -> tuple[list[dict[str, Any]], float]:
    """Frames during camera sessions; the off time is tuned to ``seen_fraction``."""
    end = float(t[-1])
    dt = float(t[1] - t[0])
    # Which instants have a lamp in view (at 10 Hz), to size the sessions' off time.
    grid = np.arange(0.0, end, 0.1)
    in_view = np.zeros(grid.size, bool)
    for i, tg in enumerate(grid):
        k = int(tg / dt)
        pose = Pose.from_matrix(position[k], R[k])
        in_view[i] = any(
            disc_visibility(lp.position, lp.normal, lp.diameter_m, pose, true_cam,
                            true_cam.width, true_cam.height) == "full"
            for lp in lamps_true
        )  # fmt: skip
    geo = max(float(in_view.mean()), 1e-6)
    duty = min(cfg.seen_fraction / geo, 1.0)
    off_mean = cfg.session_on_s * (1.0 - duty) / max(duty, 1e-6)
    frames: list[dict[str, Any]] = []
    seen_time = 0.0
    ids = [lp.lamp_id for lp in surveyed]
    for a, b, hz in _sessions(cfg, rng, end, max(off_mean, 1e-3)):
        mask = (grid >= a) & (grid < b)
        seen_time += 0.1 * float(in_view[mask].sum())
        for tf in np.arange(a, min(b, end), 1.0 / hz):
            k = int(tf / dt)
            pose = Pose.from_matrix(position[k], R[k])
            for j, lp in enumerate(lamps_true):
                vis = disc_visibility(lp.position, lp.normal, lp.diameter_m, pose, true_cam,
                                      true_cam.width, true_cam.height)  # fmt: skip
                if vis != "full":
                    continue
                # Both draws are made for every observation, so runs that differ only in
                # misid_rate see the same noise and differ only in the identities.
                wrong = bool(rng.uniform() < cfg.misid_rate)
                other = str(rng.choice([i for i in ids if i != ids[j]]))
                lamp_id = other if wrong else ids[j]
                obs = _observe(pose, lp, lamp_id, true_cam, nuis, rng)
                frames.append({"t": float(k * dt), "misidentified": wrong, **obs})
    return frames, seen_time / end


def euler_matrix(yaw: float, pitch: float, roll: float) -> FloatArray:
    """``R_wc`` of Euler angles in degrees (re-exported for callers of this module)."""
    return euler_to_matrix(yaw, pitch, roll)


WALK_FORMAT = "onelamp-walk/1"
_ARRAYS = ("t", "position", "R_wc", "accel", "gyro", "true_steps", "baro_t", "baro_pa")


def save_walk(
    walk: Walk, out: Path, *, seed: int | None = None, config: WalkConfig | None = None
) -> Path:
    """Write ``walk`` to the directory ``out`` so it can be replayed without simulating.

    Two files: ``walk.json`` (format :data:`WALK_FORMAT`, the seed and configuration it was
    simulated with, the level, the camera profile and surveyed lamps as API bodies, the lamp
    observations as ``POST /v1/tracks/{id}/epochs`` observations with their time ``t`` and a
    ``misidentified`` truth flag) and ``samples.npz`` (numpy, exact): ``t`` (n,) IMU times,
    ``position`` (n, 3) true camera centre, ``R_wc`` (n, 3, 3) true orientation, ``accel`` and
    ``gyro`` (n, 3) the IMU in camera axes (m/s^2 specific force, rad/s), ``true_steps`` the
    true heel strikes, ``baro_t`` and ``baro_pa`` the barometer readings.

    Returns
    -------
    Path
        ``out``.
    """
    out.mkdir(parents=True, exist_ok=True)
    meta = {
        "format": WALK_FORMAT,
        "seed": seed,
        "config": None if config is None else asdict(config),
        "level": walk.level,
        "seen_fraction": walk.seen_fraction,
        "camera": walk.camera.to_body(),
        "lamps": [lamp.to_body() for lamp in walk.lamps],
        "observations": list(walk.frames),
    }
    (out / "walk.json").write_text(json.dumps(meta, indent=1) + "\n")
    np.savez_compressed(out / "samples.npz", **{k: getattr(walk, k) for k in _ARRAYS})
    return out


def load_walk(path: Path) -> Walk:
    """Read a walk written by :func:`save_walk` (the directory or its ``walk.json``).

    Raises
    ------
    ValueError
        When the directory does not hold a walk of this format.
    """
    root = path.parent if path.name == "walk.json" else path
    try:
        meta = json.loads((root / "walk.json").read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise ValueError(f"{root} holds no readable walk.json: {exc}") from exc
    if meta.get("format") != WALK_FORMAT:
        raise ValueError(f"{root}/walk.json is not a {WALK_FORMAT} walk: {meta.get('format')!r}")
    with np.load(root / "samples.npz") as npz:
        arrays = {k: np.asarray(npz[k], dtype=float) for k in _ARRAYS}
    return Walk(
        frames=tuple(meta["observations"]),
        lamps=tuple(Lamp.from_body(b) for b in meta["lamps"]),
        camera=Camera.from_body(meta["camera"]),
        level=int(meta["level"]),
        seen_fraction=float(meta["seen_fraction"]),
        **arrays,
    )
