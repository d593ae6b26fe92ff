"""Small synthetic rolling-shutter frames for the vision tests, built with numpy only.

Deliberately independent of ``client/sim`` (the project's simulator): the lamp extraction is
tested against a second, minimal implementation of the same physics (docs/simulator.md#rendering):

* an elliptical lamp of uniform radiance, anti-aliased by 8x8 supersampling of its coverage;
* rolling shutter: row ``v`` integrates the lamp signal over ``[t0 + v row_time, + exposure]``
  (analytically, from the signal's cumulative on-time);
* optional beacon (a small constantly lit disc), off-level leakage, ambient level,
  Gaussian blur, Gaussian noise, 8-bit quantisation, JPEG round trip;
* a frame "stored turned by 90 degrees" is the rendered frame transposed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import cv2
import numpy as np

# docs/conventions.md#itf, copied rather than imported so the decoder is checked against the
# documented format.
ITF_PATTERNS = {
    "0": "NNWWN",
    "1": "WNNNW",
    "2": "NWNNW",
    "3": "WWNNN",
    "4": "NNWNW",
    "5": "WNWNN",
    "6": "NWWNN",
    "7": "NNNWW",
    "8": "WNNWN",
    "9": "NWNWN",
}


def itf_bits(code: str, wide: int = 3, quiet: int = 10) -> np.ndarray:
    """One packet as unit bits, written from docs/conventions.md#itf-packet-layout independently of stripes.py."""
    els = [(0, quiet), (1, 1), (0, 1), (1, 1), (0, 1)]
    for a, b in zip(code[0::2], code[1::2], strict=True):
        for pa, pb in zip(ITF_PATTERNS[a], ITF_PATTERNS[b], strict=True):
            els += [(1, wide if pa == "W" else 1), (0, wide if pb == "W" else 1)]
    els += [(1, wide), (0, 1), (1, 1)]
    return np.concatenate([np.full(n, v, np.float64) for v, n in els])


@dataclass
class Pwm:
    frequency_hz: float
    duty: float = 0.5
    phase_s: float = 0.0

    def on_time(self, t: np.ndarray) -> np.ndarray:
        """Cumulative on-time from 0 to t."""
        period = 1.0 / self.frequency_hz
        tt = t + self.phase_s
        k = np.floor(tt / period)
        return k * self.duty * period + np.minimum(tt - k * period, self.duty * period)


@dataclass
class Itf:
    code: str
    unit_hz: float = 20000.0
    wide: int = 3
    quiet: int = 10
    phase_units: float = 0.0

    def on_time(self, t: np.ndarray) -> np.ndarray:
        bits = itf_bits(self.code, self.wide, self.quiet)
        p = bits.size
        cum = np.concatenate([[0.0], np.cumsum(bits)])
        u = t * self.unit_hz + self.phase_units
        k = np.floor(u / p)
        r = u - k * p
        i = np.floor(r).astype(int)
        frac = r - i
        return (k * bits.sum() + cum[i] + frac * bits[np.minimum(i, p - 1)]) / self.unit_hz


@dataclass
class Lamp:
    center: tuple[float, float]  # (u, v) in the *sensor* frame
    major: float
    minor: float
    angle_deg: float = 0.0
    signal: Pwm | Itf | None = None
    level: float = 200.0  # grey levels at full on
    off_leak: float = 0.02
    beacon: tuple[float, float] | None = None  # (u, v) centre
    beacon_diameter: float = 0.0


@dataclass
class Frame:
    width: int
    height: int
    lamps: list[Lamp] = field(default_factory=list)
    row_time_s: float = 10e-6
    exposure_s: float = 80e-6
    t0_s: float = 0.0
    ambient: float = 6.0
    blur_sigma: float = 0.8
    noise_sigma: float = 1.5
    seed: int = 0


def _coverage(lamp: Lamp, x0: int, y0: int, x1: int, y1: int, ss: int = 8) -> np.ndarray:
    off = (np.arange(ss) + 0.5) / ss - 0.5
    ys = (np.arange(y0, y1)[:, None] + off[None, :]).ravel()
    xs = (np.arange(x0, x1)[:, None] + off[None, :]).ravel()
    t = math.radians(lamp.angle_deg)
    c, s = math.cos(t), math.sin(t)
    dx = xs[None, :] - lamp.center[0]
    dy = ys[:, None] - lamp.center[1]
    p = (dx * c + dy * s) / (lamp.major / 2.0)
    q = (-dx * s + dy * c) / (lamp.minor / 2.0)
    inside = (p * p + q * q <= 1.0).astype(np.float32)
    return inside.reshape(y1 - y0, ss, x1 - x0, ss).mean(axis=(1, 3))


def _disc(cu: float, cv: float, d: float, x0: int, y0: int, x1: int, y1: int, ss: int = 8):
    lamp = Lamp((cu, cv), d, d)
    return _coverage(lamp, x0, y0, x1, y1, ss)


def render(frame: Frame, *, turned: bool = False, jpeg_quality: int | None = None) -> np.ndarray:
    """Render to uint8 (sensor orientation, or transposed when ``turned``)."""
    h, w = frame.height, frame.width
    img = np.full((h, w), frame.ambient, np.float32)
    rows = np.arange(h, dtype=np.float64)
    t_a = frame.t0_s + rows * frame.row_time_s
    t_b = t_a + frame.exposure_s
    for lamp in frame.lamps:
        r = lamp.major / 2.0 + 3
        x0, x1 = max(0, int(lamp.center[0] - r)), min(w, int(lamp.center[0] + r) + 2)
        y0, y1 = max(0, int(lamp.center[1] - r)), min(h, int(lamp.center[1] + r) + 2)
        cov = _coverage(lamp, x0, y0, x1, y1)
        if lamp.signal is None:
            row_on = np.ones(h)
        else:
            row_on = (lamp.signal.on_time(t_b) - lamp.signal.on_time(t_a)) / frame.exposure_s
        row_level = lamp.level * (lamp.off_leak + (1 - lamp.off_leak) * row_on[y0:y1])
        img[y0:y1, x0:x1] += (cov * row_level[:, None]).astype(np.float32)
        if lamp.beacon is not None:
            rb = lamp.beacon_diameter / 2.0 + 3
            bx0, bx1 = max(0, int(lamp.beacon[0] - rb)), min(w, int(lamp.beacon[0] + rb) + 2)
            by0, by1 = max(0, int(lamp.beacon[1] - rb)), min(h, int(lamp.beacon[1] + rb) + 2)
            bc = _disc(lamp.beacon[0], lamp.beacon[1], lamp.beacon_diameter, bx0, by0, bx1, by1)
            img[by0:by1, bx0:bx1] += (bc * lamp.level).astype(np.float32)
    if frame.blur_sigma > 0:
        img = cv2.GaussianBlur(img, (0, 0), frame.blur_sigma)
    rng = np.random.default_rng(frame.seed)
    if frame.noise_sigma > 0:
        img += rng.normal(0.0, frame.noise_sigma, img.shape).astype(np.float32)
    out = np.clip(np.rint(img), 0, 255).astype(np.uint8)
    if turned:
        out = np.ascontiguousarray(out.T)
    if jpeg_quality is not None:
        ok, buf = cv2.imencode(".jpg", out, [cv2.IMWRITE_JPEG_QUALITY, jpeg_quality])
        assert ok
        out = cv2.imdecode(buf, cv2.IMREAD_GRAYSCALE)
    return out
