"""The realism gauntlet: identification, spurious lamps and stated-radius coverage on rendered
frames that look like real ones, per camera profile and condition.

Each frame: a camera 1.0-1.7 m below a ceiling of 12 lamps (8 cm discs on a 0.9 m grid, PWM
2000-4750 Hz in 250 Hz steps, so neighbouring frequencies are 5-12 % apart), tilted up to
25 degrees, 1600 x 1200 pixels, focal length 1000 px (lamps of 45-80 px). Two camera
profiles: ``lumia`` (row time 21.035 us and exposure 60 us of the Lumia 1020: a 2 kHz lamp
spans two to four periods) and ``fast`` (10 us rows, 80 us exposure). Conditions, each on
top of ambient light, noise and 8-bit rounding:

* ``clean``;
* ``chips``: an LED array (bright chips on a dimmer diffuser) and a modulated halo;
* ``saturated``: the lamp driven into saturation, with bloom around it;
* ``driver``: rise and fall of the LED driver (duty read 0.1-0.2 high), duty 0.55-0.65;
* ``reflection``: a dimmer copy of some lamps 2-3 diameters beside them (same signal);
* ``optics``: lens blur and a JPEG round trip with 4:2:0 chroma;
* ``all``: everything at once.

Every frame goes through the service's own stages without HTTP: ``extract_lamps`` with the
registered signals, association (``server.services.association``), then the multi-lamp fit
with the service's default sigmas. Printed per profile and condition: lamps in view (wholly
inside the frame), identified right, wrong, missed; spurious (a fix input that is no true
lamp); off-centre (a fix input on its lamp's image but more than ``MATCH_PX`` from its centre:
a lamp cut by the frame's edge, a blob split by LED chips); fixes; and coverage -- the share of fixes whose horizontal error is within their
stated 95 % radius.

With ``--imu`` each request also carries the phone's orientation (:data:`IMU_SIGMAS`), as a
phone's frame meta does; the frames are the same with and without it.

    .venv/bin/python tests/benchmarks/bench_gauntlet.py [--frames 40] [--seed 0] [--imu]
        [--profiles lumia fast]
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from server.positioning.multi import multi_lamp  # noqa: E402
from server.positioning.projection import disc_ellipse, project_points  # noqa: E402
from server.positioning.types import CameraIntrinsics, InputSigmas, Lamp  # noqa: E402
from server.positioning.uncertainty import horizontal_radius  # noqa: E402
from server.services.association import associate  # noqa: E402
from server.services.cache import BuildingSnapshot, CachedLamp  # noqa: E402
from server.services.frames import _detection  # noqa: E402
from server.vision.pipeline import extract_lamps  # noqa: E402

W, H, F = 1600, 1200, 1000.0
CAMERA = CameraIntrinsics(W, H, F, F, W / 2 - 0.5, H / 2 - 0.5)
PROFILES = {"lumia": (21.035e-6, 60e-6), "fast": (10e-6, 80e-6)}
CONDITIONS = ("clean", "chips", "saturated", "driver", "reflection", "optics", "all")
CEILING_Z = 2.8
LAMP_D = 0.08
MATCH_PX = 6.0  # a detection is a true lamp's when its centre is this close to the image
#: With ``--imu``: a phone held still (gravity to half a degree) with an indoor compass (ten
#: degrees), stated as the request's sigmas.
IMU_SIGMAS = InputSigmas(tilt_rad=np.deg2rad(0.5), yaw_rad=np.deg2rad(10.0))


@dataclass(frozen=True)
class SceneLamp:
    lamp_id: str
    position: np.ndarray
    frequency_hz: float


def _building() -> tuple[list[SceneLamp], BuildingSnapshot]:
    lamps = []
    freqs = [2000.0 + 250.0 * k for k in range(12)]
    order = np.random.default_rng(12).permutation(12)
    for k, (i, j) in enumerate(np.ndindex(4, 3)):
        pos = np.array([0.9 * i - 1.35, 0.9 * j - 0.9, CEILING_Z])
        lamps.append(SceneLamp(f"L{k:02d}", pos, freqs[order[k]]))
    cached = {
        s.lamp_id: CachedLamp(
            pk=k,
            lamp_id=s.lamp_id,
            level_ordinal=0,
            level_short_name="G",
            scheme="pwm",
            pwm_frequency_hz=s.frequency_hz,
            pwm_duty=0.5,
            itf_code=None,
            model=Lamp(position=s.position, diameter_m=None),
            modulation={"scheme": "pwm", "frequency_hz": s.frequency_hz, "duty": 0.5},
        )
        for k, s in enumerate(lamps)
    }
    snap = BuildingSnapshot(1, "gauntlet", "1", cached, {}, {0: "G"})
    return lamps, snap


def _pose(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    C = np.array([rng.uniform(-1.2, 1.2), rng.uniform(-0.8, 0.8), rng.uniform(1.1, 1.8)])
    tilt = np.deg2rad(rng.uniform(0, 25))
    az = rng.uniform(0, 2 * np.pi)
    axis = np.array([np.cos(az), np.sin(az), 0.0]) * tilt
    R_tilt, _ = cv2.Rodrigues(axis)
    yaw = rng.uniform(0, 2 * np.pi)
    R_yaw = np.array([[np.cos(yaw), -np.sin(yaw), 0], [np.sin(yaw), np.cos(yaw), 0], [0, 0, 1]])
    return C, R_tilt @ R_yaw  # camera looking up (+z), turned and tilted


def _row_on(freq, duty, phase, rows, row_time, exposure, edge_s) -> np.ndarray:
    """Exposure-integrated on-fraction per row of a trapezoid square wave (1/8-row steps)."""
    sub = 8
    t = (np.arange(rows * sub * 1.0) / sub) * row_time + phase
    period = 1.0 / freq
    x = t % period
    on = duty * period
    ramp = max(edge_s, 1e-9)
    wave = np.clip(np.minimum(x / ramp, (on + ramp - x) / ramp), 0.0, 1.0)
    k = max(1, round(exposure / row_time * sub))
    blurred = np.convolve(wave, np.ones(k) / k, mode="full")[: rows * sub]
    return blurred.reshape(rows, sub).mean(axis=1)


def _lamp_image(e, level, rng, chips: bool) -> tuple[np.ndarray, tuple[int, int, int, int]]:
    """Anti-aliased disc (or LED array) coverage of one lamp's ellipse and its box."""
    r = e.major_px / 2.0 + 4
    u0, u1 = max(0, int(e.center[0] - r)), min(W, int(e.center[0] + r) + 2)
    v0, v1 = max(0, int(e.center[1] - r)), min(H, int(e.center[1] + r) + 2)
    ss = 4
    uu, vv = np.meshgrid(
        (np.arange(u0 * ss, u1 * ss) + 0.5) / ss, (np.arange(v0 * ss, v1 * ss) + 0.5) / ss
    )
    c, s = np.cos(e.angle_rad), np.sin(e.angle_rad)
    du, dv = uu - e.center[0], vv - e.center[1]
    p, q = (du * c + dv * s) / (e.major_px / 2), (-du * s + dv * c) / (e.minor_px / 2)
    inside = (p * p + q * q <= 1.0).astype(np.float32)
    if chips:  # bright chips on a dimmer diffuser, on a 4 x 4 lattice in the lamp's plane
        g = ((np.floor((p + 1) * 2.5) + np.floor((q + 1) * 2.5)) % 2).astype(np.float32)
        inside *= 0.45 + 0.9 * g * rng.uniform(0.7, 1.3)
    cov = inside.reshape(v1 - v0, ss, u1 - u0, ss).mean(axis=(1, 3))
    return level * cov, (u0, v0, u1, v1)


def render(lamps, C, R, profile, condition, rng):
    row_time, exposure = PROFILES[profile]
    every = condition == "all"
    img = np.full((H, W), rng.uniform(8, 30), np.float32)
    truth = []
    for lamp in lamps:
        try:
            e = disc_ellipse(lamp.position, [0, 0, -1], LAMP_D, C, R, CAMERA)
        except Exception:
            continue
        uv = project_points(lamp.position, C, R, CAMERA)
        if not np.all(np.isfinite(uv)) or not (0 < e.center[0] < W and 0 < e.center[1] < H):
            continue
        level = rng.uniform(90, 200)
        if condition == "saturated" or every:
            level *= 2.5
        cov, (u0, v0, u1, v1) = _lamp_image(e, level, rng, condition in ("chips", "all"))
        driver = condition in ("driver", "all")
        duty = rng.uniform(0.55, 0.65) if driver else 0.5
        edge = rng.uniform(10e-6, 30e-6) if driver else 0.0
        row_on = _row_on(lamp.frequency_hz, duty, rng.uniform(0, 1e-3), H, row_time, exposure, edge)
        lit = cov * (0.02 + 0.98 * row_on[v0:v1, None])
        img[v0:v1, u0:u1] += lit
        if condition in ("chips", "all"):  # a modulated halo around the diffuser
            halo = cv2.GaussianBlur(lit, (0, 0), e.minor_px / 4) * 0.35
            img[v0:v1, u0:u1] += halo
        if (condition in ("reflection", "all")) and rng.random() < 0.5:
            off = (
                rng.uniform(2, 3)
                * e.major_px
                * np.array([np.cos(a := rng.uniform(0, 6.3)), np.sin(a)])
            ).astype(int)
            ru0, rv0 = u0 + off[0], v0 + off[1]
            if min(ru0, rv0) >= 0 and ru0 + (u1 - u0) <= W and rv0 + (v1 - v0) <= H:
                img[rv0 : rv0 + (v1 - v0), ru0 : ru0 + (u1 - u0)] += 0.4 * cv2.GaussianBlur(
                    cov * (0.02 + 0.98 * row_on[rv0 : rv0 + (v1 - v0), None]), (0, 0), 1.5
                )
        whole = e.center[0] - e.major_px / 2 > 2 and e.center[0] + e.major_px / 2 < W - 2
        whole &= e.center[1] - e.major_px / 2 > 2 and e.center[1] + e.major_px / 2 < H - 2
        truth.append((lamp.lamp_id, np.asarray(e.center), bool(whole), e.major_px / 2))
    if condition in ("saturated", "all"):  # bloom of what saturates
        over = np.clip(img - 255.0, 0, None)
        img += cv2.GaussianBlur(over, (0, 0), 6.0) * 0.5
    if condition in ("optics", "all"):
        img = cv2.GaussianBlur(img, (0, 0), rng.uniform(0.8, 1.6))
    img += rng.normal(0, rng.uniform(1.0, 3.0), img.shape).astype(np.float32)
    grey = np.clip(np.rint(img), 0, 255).astype(np.uint8)
    if condition in ("optics", "all"):
        _, buf = cv2.imencode(".jpg", cv2.merge([grey, grey, grey]), [cv2.IMWRITE_JPEG_QUALITY, 85])
        grey = cv2.imdecode(buf, cv2.IMREAD_GRAYSCALE)
    return grey, truth


def imu_reading(R: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """The phone's orientation as its IMU reports it: gravity good to ``IMU_SIGMAS.tilt_rad``
    per axis, the compass heading to ``IMU_SIGMAS.yaw_rad`` (world-frame errors on the left,
    as :class:`InputSigmas` defines them)."""
    w = rng.normal(0.0, [IMU_SIGMAS.tilt_rad, IMU_SIGMAS.tilt_rad, IMU_SIGMAS.yaw_rad])
    dR, _ = cv2.Rodrigues(w)
    return dR @ R


def run_frame(
    lamps, snap, profile, condition, rng, imu_rng: np.random.Generator | None = None
) -> dict[str, float]:
    """One frame's counts; with ``imu_rng`` the request carries the IMU's orientation (drawn
    from its own generator, so that a seed gives the same frames with and without it)."""
    C, R = _pose(rng)
    grey, truth = render(lamps, C, R, profile, condition, rng)
    R_imu = None if imu_rng is None else imu_reading(R, imu_rng)
    sigmas = InputSigmas() if imu_rng is None else IMU_SIGMAS
    row_time, exposure = PROFILES[profile]
    found = extract_lamps(
        grey,
        row_time_s=row_time,
        exposure_s=exposure,
        rolling_axis="rows",
        expected=[lamp.modulation for lamp in snap.lamps.values()],
        row_time_sigma=0.01,
    )
    dets = [_detection(i, lp, snap, CAMERA, None) for i, lp in enumerate(found.lamps)]
    assoc = associate(dets, snap, CAMERA, R_imu, sigmas)
    out = dict.fromkeys(
        ("in_view", "right", "wrong", "missed", "spurious", "off_centre", "fix", "covered"), 0
    )
    assigned = {i: lid for i, lid in assoc.assigned}
    for lamp_id, centre, whole, _ in truth:
        if not whole:
            continue
        out["in_view"] += 1
        near = [
            i
            for i, lp in enumerate(found.lamps)
            if np.hypot(*(np.asarray(lp.center_px) - centre)) < MATCH_PX
        ]
        names = {assigned[i] for i in near if i in assigned}
        if lamp_id in names:
            out["right"] += 1
        elif names:
            out["wrong"] += 1
        else:
            out["missed"] += 1
    for i in assigned:
        c = np.asarray(found.lamps[i].center_px)
        mine = [t for t in truth if t[0] == assigned[i]]
        off, radius = (np.hypot(*(c - mine[0][1])), mine[0][3]) if mine else (np.inf, 0.0)
        if off >= MATCH_PX:
            # On the named lamp's image but off its centre (a lamp cut by the frame's edge,
            # a blob split by LED chips) is that lamp, not a spurious one.
            out["off_centre" if off < max(radius, MATCH_PX) else "spurious"] += 1
    if len(assigned) >= 3:
        pairs = [(dets[i].observation, snap.lamps[lid].model) for i, lid in assoc.assigned]
        est = multi_lamp(pairs, CAMERA, R_imu, sigmas=sigmas)
        if est.ok and est.covariance is not None:
            out["fix"] = 1
            err = float(np.hypot(*(est.position[:2] - C[:2])))
            out["covered"] = int(err <= horizontal_radius(est.covariance, 0.95))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=40, help="per profile and condition")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--imu", action="store_true", help="send the IMU orientation (IMU_SIGMAS)")
    ap.add_argument("--profiles", nargs="+", choices=list(PROFILES), default=list(PROFILES))
    args = ap.parse_args()
    lamps, snap = _building()
    print(f"seed {args.seed}, {args.frames} frames per row, IMU {'on' if args.imu else 'off'}")
    head = (
        "profile condition   | in view  right%  wrong  missed%  spurious off-centre"
        " | fixes covered%"
    )
    print(head)
    print("-" * len(head))
    total: dict[str, float] = {}
    for profile in args.profiles:
        for condition in CONDITIONS:
            key = [args.seed, list(PROFILES).index(profile), CONDITIONS.index(condition)]
            rng = np.random.default_rng(key)
            imu_rng = np.random.default_rng([*key, 1]) if args.imu else None
            acc: dict[str, float] = {}
            for _ in range(args.frames):
                for k, v in run_frame(lamps, snap, profile, condition, rng, imu_rng).items():
                    acc[k] = acc.get(k, 0) + v
                    total[k] = total.get(k, 0) + v
            _print_row(f"{profile:7s} {condition:11s}", acc)
    print("-" * len(head))
    _print_row(f"{'all':19s}", total)


def _print_row(label: str, a: dict[str, float]) -> None:
    n = max(a["in_view"], 1)
    print(
        f"{label} | {a['in_view']:7.0f} {100 * a['right'] / n:6.1f} {a['wrong']:6.0f}"
        f" {100 * a['missed'] / n:7.1f} {a['spurious']:9.0f} {a['off_centre']:10.0f}"
        f" | {a['fix']:5.0f}"
        f" {100 * a['covered'] / max(a['fix'], 1):8.1f}"
    )


if __name__ == "__main__":
    main()
