"""Render what a phone camera records of ceiling lamps: rolling-shutter stripes on a disc.

Physics (docs/simulator.md#rendering):

- Each lamp is a Lambertian disc of uniform radiance, so its image has uniform irradiance (no
  viewing-angle falloff; lens vignetting is not modelled). Its outline is found by casting the
  ray of every sample through the (optionally distorted) pinhole onto the lamp plane, so the
  shape is exact at any pose and with any lens distortion.
- Anti-aliasing: pixel centres are classified first; pixels within two pixels of the rim are
  re-sampled on an ``s × s`` grid inside the pixel (``supersample``, default 8), so a pixel's
  value is its covered area to 1/64. Small discs (a beacon, a point-like LED) are supersampled
  everywhere in their box.
- Rolling shutter: sensor row ``v`` (or column ``u`` when ``rolling_axis == "columns"``)
  integrates the lamp's on/off waveform over ``[t0 + v·row_time, + exposure]``. The integral is
  analytic: the cumulative on-time of the periodic piecewise-constant waveform is piecewise
  linear, evaluated exactly with :func:`numpy.interp` at both window ends.
- An off lamp still leaks ``off_level`` of its on radiance; the beacon is constantly on.
- Optics blur: a Gaussian of ``blur_sigma_px``; then shot noise (variance ``value / gain``, in DN)
  and read noise, clipping and 8-bit quantisation; then JPEG (``cv2.imencode``) or PNG.

Speed at 12 MP: only the lamps' neighbourhoods (bounding box of each projected rim plus the blur
margin, merged where they overlap) are rendered in floating point. The rest of the frame is the
ambient level plus noise taken from one small pre-generated noise tile (251 × 251 pixels, a size
that does not line up with JPEG's 8 × 8 blocks) repeated over the frame from a random offset: its
per-pixel statistics are right but it repeats every 251 pixels. ``background="full"`` draws
independent noise for every pixel instead (about 0.3 s more per 12 MP frame).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

from client.sim.geometry import (
    Pose,
    beacon_center,
    disc_boundary,
    distort_normalized,
    pixel_rays,
    undistorted_radius_limit,
)
from client.sim.models import Camera, ItfModulation, Lamp, Modulation, PwmModulation

FloatArray = NDArray[np.float64]

__all__ = [
    "ITF_DIGITS",
    "RenderSettings",
    "RenderedFrame",
    "Waveform",
    "encode_image",
    "itf_packet",
    "render_frame",
    "rolling_signal",
    "waveform_for",
]

# Standard ITF digit patterns (N narrow, W wide), docs/conventions.md#itf.
ITF_DIGITS: dict[str, str] = {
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


def itf_packet(code: str, wide_ratio: int = 3, quiet_units: int = 10) -> list[tuple[int, int]]:
    """Elements of one ITF packet as ``(level, units)`` pairs, level 1 = bar (on), 0 = off.

    Layout (docs/conventions.md#itf-packet-layout): quiet zone (off) · start = bar N, space N,
    bar N, space N · for each
    digit pair ``(a, b)`` the five elements of ``a`` as bars interleaved with the five of ``b``
    as spaces · stop = bar W, space N, bar N. Narrow = 1 unit, wide = ``wide_ratio`` units.

    Parameters
    ----------
    code : str
        Even number of decimal digits.
    wide_ratio : int
        Units of a wide element.
    quiet_units : int
        Units of the quiet zone.

    Returns
    -------
    list of (int, int)
        Alternating levels, starting with the quiet zone ``(0, quiet_units)``.
    """
    if not code.isdigit() or len(code) % 2:
        raise ValueError(f"ITF code must be an even number of digits, got {code!r}")

    def width(c: str) -> int:
        return 1 if c == "N" else wide_ratio

    els: list[tuple[int, int]] = [(0, quiet_units), (1, 1), (0, 1), (1, 1), (0, 1)]
    for i in range(0, len(code), 2):
        bars, spaces = ITF_DIGITS[code[i]], ITF_DIGITS[code[i + 1]]
        for cb, cs in zip(bars, spaces, strict=True):
            els.append((1, width(cb)))
            els.append((0, width(cs)))
    els += [(1, wide_ratio), (0, 1), (1, 1)]
    return els


@dataclass(frozen=True)
class Waveform:
    """A periodic piecewise-constant waveform.

    Parameters
    ----------
    period_s : float
        Period in seconds.
    breaks_s : tuple of float
        ``n + 1`` increasing break times from 0 to ``period_s``.
    levels : tuple of float
        The ``n`` levels between consecutive breaks (1 = on, 0 = off).
    """

    period_s: float
    breaks_s: tuple[float, ...]
    levels: tuple[float, ...]
    _cum: tuple[float, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        b = np.asarray(self.breaks_s, dtype=float)
        if len(b) != len(self.levels) + 1 or abs(b[0]) > 0 or abs(b[-1] - self.period_s) > 1e-15:
            raise ValueError("breaks must run from 0 to the period, one more than levels")
        cum = np.concatenate([[0.0], np.cumsum(np.diff(b) * np.asarray(self.levels, float))])
        object.__setattr__(self, "_cum", tuple(float(c) for c in cum))

    @classmethod
    def pwm(cls, frequency_hz: float, duty: float) -> Waveform:
        """Square wave, on during the first ``duty`` of each period."""
        T = 1.0 / frequency_hz
        return cls(T, (0.0, duty * T, T), (1.0, 0.0))

    @classmethod
    def itf(cls, mod: ItfModulation) -> Waveform:
        """One ITF packet repeated without pause."""
        els = itf_packet(mod.code, mod.wide_ratio, mod.quiet_units)
        units = np.concatenate([[0], np.cumsum([n for _, n in els])])
        T = float(units[-1]) / mod.unit_hz
        breaks = tuple(float(u) / mod.unit_hz for u in units)
        breaks = (*breaks[:-1], T)
        return cls(T, breaks, tuple(float(lv) for lv, _ in els))

    @classmethod
    def constant(cls, level: float = 1.0) -> Waveform:
        """A steady level."""
        return cls(1.0, (0.0, 1.0), (level,))

    def cumulative(self, t: ArrayLike) -> FloatArray:
        """Exact integral of the waveform from 0 to ``t`` (seconds)."""
        t = np.asarray(t, dtype=float)
        k = np.floor(t / self.period_s)
        frac = t - k * self.period_s
        return k * self._cum[-1] + np.interp(frac, self.breaks_s, self._cum)

    def mean(self, start_s: ArrayLike, duration_s: float) -> FloatArray:
        """Mean level over ``[start, start + duration]`` (the level itself at zero duration)."""
        start = np.asarray(start_s, dtype=float)
        if duration_s <= 0:
            frac = start - np.floor(start / self.period_s) * self.period_s
            idx = np.clip(np.searchsorted(self.breaks_s, frac, side="right") - 1, 0, None)
            return np.asarray(self.levels, dtype=float)[np.minimum(idx, len(self.levels) - 1)]
        return (self.cumulative(start + duration_s) - self.cumulative(start)) / duration_s


def waveform_for(mod: Modulation | None) -> Waveform:
    """The waveform of a lamp's modulation (constant on when there is none)."""
    if isinstance(mod, PwmModulation):
        return Waveform.pwm(mod.frequency_hz, mod.duty)
    if isinstance(mod, ItfModulation):
        return Waveform.itf(mod)
    return Waveform.constant(1.0)


def rolling_signal(
    waveform: Waveform, index: ArrayLike, row_time_s: float, exposure_s: float, t0_s: float = 0.0
) -> FloatArray:
    """On-fraction seen by sensor rows (or columns) ``index``.

    Row ``v`` integrates over ``[t0 + v·row_time, t0 + v·row_time + exposure]``.
    """
    idx = np.asarray(index, dtype=float)
    return waveform.mean(t0_s + idx * row_time_s, exposure_s)


@dataclass(frozen=True)
class RenderSettings:
    """Photometric and sampling parameters of the renderer (levels in 8-bit DN).

    Parameters
    ----------
    lamp_level_dn : float
        Image level of a fully-on lamp pixel (before noise).
    off_level : float
        Leakage: the radiance of an off lamp as a fraction of on.
    beacon_level_dn : float
        Image level of the (non-flickering) beacon.
    ambient_dn : float
        Uniform ambient level of the scene around the lamps.
    blur_sigma_px : float
        Standard deviation of the Gaussian optics blur (0: none).
    gain_e_per_dn : float
        Electrons per DN; shot-noise variance in DN² is ``value / gain``.
    read_noise_dn : float
        Read-noise standard deviation in DN.
    supersample : int
        Samples per pixel axis near rims (and over small discs).
    noise : bool
        Add shot and read noise.
    modulate : bool
        Apply the lamp's signal; ``False`` renders lamps constantly on (geometry tests).
    quantize : bool
        Return 8-bit ``uint8``; otherwise ``float32`` DN.
    background : {"tile", "full"}
        How the noise outside the lamps' neighbourhoods is made (see the module docstring).
    tile_px : int
        Size of the background noise tile.
    """

    lamp_level_dn: float = 235.0
    off_level: float = 0.05
    beacon_level_dn: float = 245.0
    ambient_dn: float = 8.0
    blur_sigma_px: float = 1.0
    gain_e_per_dn: float = 4.0
    read_noise_dn: float = 1.5
    supersample: int = 8
    noise: bool = True
    modulate: bool = True
    quantize: bool = True
    background: Literal["tile", "full"] = "tile"
    tile_px: int = 251

    @property
    def margin_px(self) -> int:
        """Padding around each lamp's box: the blur's reach plus two pixels."""
        return math.ceil(4.0 * self.blur_sigma_px) + 2

    @classmethod
    def ideal(cls) -> RenderSettings:
        """Noise-free, blur-free, float output: for geometry checks."""
        return cls(noise=False, quantize=False, blur_sigma_px=0.0, ambient_dn=0.0)


@dataclass(frozen=True, eq=False)
class RenderedFrame:
    """A rendered frame.

    Attributes
    ----------
    image : ndarray, shape (height, width)
        ``uint8`` (or ``float32`` DN when not quantised), sensor orientation.
    t0_s : tuple of float
        Per lamp: start time of row (or column) 0's exposure within the lamp's signal.
    rois : tuple of (u0, v0, u1, v1)
        Regions rendered in full detail (half-open pixel boxes).
    lamp_ids : tuple of str
        Lamps that contributed pixels.
    """

    image: NDArray[np.generic]
    t0_s: tuple[float, ...]
    rois: tuple[tuple[int, int, int, int], ...]
    lamp_ids: tuple[str, ...]


@dataclass(frozen=True)
class _Disc:
    lamp_index: int
    kind: Literal["lamp", "beacon"]
    center: tuple[float, float, float]
    normal: tuple[float, float, float]
    radius: float
    box: tuple[int, int, int, int]  # u0, v0, u1, v1 (half-open), clipped to the image


def _disc_box(
    center: ArrayLike,
    normal: ArrayLike,
    radius: float,
    pose: Pose,
    cam: Camera,
    rlim: float | None,
    pad: int,
) -> tuple[int, int, int, int] | None:
    """Pixel box of a disc's image, or None when it cannot be seen."""
    c = np.asarray(center, dtype=float)
    n = np.asarray(normal, dtype=float)
    if n @ (pose.C - c) <= 0:  # camera behind the emitting side
        return None
    rim = disc_boundary(c, n, 2.0 * radius, 128)
    Pc = pose.to_camera(rim)
    if np.any(Pc[:, 2] <= 1e-6):
        return None
    x, y = Pc[:, 0] / Pc[:, 2], Pc[:, 1] / Pc[:, 2]
    if rlim is not None:
        r = np.hypot(x, y)
        s = np.where(r > rlim, rlim / np.maximum(r, 1e-300), 1.0)
        x, y = distort_normalized(x * s, y * s, cam.distortion)
    u = cam.fx * x + cam.cx
    v = cam.fy * y + cam.cy
    u0 = max(0, math.floor(u.min()) - pad)
    v0 = max(0, math.floor(v.min()) - pad)
    u1 = min(cam.width, math.ceil(u.max()) + pad + 1)
    v1 = min(cam.height, math.ceil(v.max()) + pad + 1)
    if u0 >= u1 or v0 >= v1:
        return None
    return (u0, v0, u1, v1)


def _rho2(u: FloatArray, v: FloatArray, disc: _Disc, pose: Pose, cam: Camera) -> FloatArray:
    """Squared in-plane distance from the disc centre where each pixel's ray meets the plane
    (``inf`` where the ray misses the plane in front of the camera)."""
    dx, dy, dz = pixel_rays(u, v, pose, cam)
    n = disc.normal
    L = disc.center
    C = pose.position
    num = n[0] * (L[0] - C[0]) + n[1] * (L[1] - C[1]) + n[2] * (L[2] - C[2])
    den = n[0] * dx + n[1] * dy + n[2] * dz
    with np.errstate(divide="ignore", invalid="ignore"):
        t = num / den
    qx = C[0] + t * dx - L[0]
    qy = C[1] + t * dy - L[1]
    qz = C[2] + t * dz - L[2]
    r2 = qx * qx + qy * qy + qz * qz
    return np.where(t > 0, r2, np.inf)


_BAND_KERNEL = np.ones((5, 5), np.uint8)


def _coverage(disc: _Disc, pose: Pose, cam: Camera, ss: int) -> NDArray[np.float32]:
    """Fraction of each pixel of ``disc.box`` covered by the disc.

    Pixel centres are classified first; the pixels within two pixels of the rim (or all pixels
    of a box of at most 64 × 64) are then sampled on an ``ss × ss`` grid.
    """
    u0, v0, u1, v1 = disc.box
    uu, vv = np.meshgrid(np.arange(u0, u1, dtype=float), np.arange(v0, v1, dtype=float))
    r2 = disc.radius * disc.radius
    if uu.size <= 64 * 64:
        cov = np.zeros(uu.shape, dtype=np.float32)
        idx = np.arange(uu.size)
    else:
        inside = (_rho2(uu, vv, disc, pose, cam) < r2).astype(np.uint8)
        dil = np.asarray(cv2.dilate(inside, _BAND_KERNEL))
        ero = np.asarray(cv2.erode(inside, _BAND_KERNEL))
        cov = inside.astype(np.float32)
        idx = np.flatnonzero(dil > ero)
    offs = (np.arange(ss) + 0.5) / ss - 0.5
    ou, ov = (a.ravel() for a in np.meshgrid(offs, offs))
    flat = cov.reshape(-1)  # a view: writes land in cov
    uf, vf = uu.ravel(), vv.ravel()
    chunk = max(1, 400_000 // (ss * ss))  # bounded memory
    for start in range(0, idx.size, chunk):
        sel = idx[start : start + chunk]
        su = uf[sel][:, None] + ou[None, :]
        sv = vf[sel][:, None] + ov[None, :]
        flat[sel] = (_rho2(su, sv, disc, pose, cam) < r2).mean(axis=1)
    return cov


def _merge_boxes(
    boxes: list[tuple[tuple[int, int, int, int], list[int]]],
) -> list[tuple[tuple[int, int, int, int], list[int]]]:
    """Union overlapping boxes (each carrying the indices of its discs)."""
    merged = list(boxes)
    changed = True
    while changed:
        changed = False
        out: list[tuple[tuple[int, int, int, int], list[int]]] = []
        for box, items in merged:
            for k, (ob, oi) in enumerate(out):
                if box[0] < ob[2] and ob[0] < box[2] and box[1] < ob[3] and ob[1] < box[3]:
                    nb = (
                        min(box[0], ob[0]),
                        min(box[1], ob[1]),
                        max(box[2], ob[2]),
                        max(box[3], ob[3]),
                    )
                    out[k] = (nb, oi + items)
                    changed = True
                    break
            else:
                out.append((box, items))
        merged = out
    return merged


def _noise_sigma(value: ArrayLike, s: RenderSettings) -> FloatArray:
    v = np.maximum(np.asarray(value, dtype=np.float32), 0.0)
    return np.sqrt(v / s.gain_e_per_dn + s.read_noise_dn**2)


def _finish(x: NDArray[np.float32], s: RenderSettings) -> NDArray[np.generic]:
    if s.quantize:
        return np.clip(np.rint(x), 0, 255).astype(np.uint8)
    return x.astype(np.float32, copy=False)


def _background(h: int, w: int, s: RenderSettings, rng: np.random.Generator | None) -> NDArray:
    if not s.noise:
        return _finish(np.full((h, w), s.ambient_dn, dtype=np.float32), s)
    assert rng is not None
    sigma = float(_noise_sigma(s.ambient_dn, s))
    if s.background == "full":
        bg = (s.ambient_dn + sigma * rng.standard_normal((h, w), dtype=np.float32)).astype(
            np.float32
        )
        return _finish(bg, s)
    T = int(s.tile_px)
    tile = _finish(
        (s.ambient_dn + sigma * rng.standard_normal((T, T), dtype=np.float32)).astype(np.float32),
        s,
    )
    oy, ox = (int(o) for o in rng.integers(0, T, size=2))
    reps = (-(-(h + oy) // T), -(-(w + ox) // T))
    return np.ascontiguousarray(np.tile(tile, reps)[oy : oy + h, ox : ox + w])


def render_frame(
    camera: Camera,
    pose: Pose,
    lamps: Sequence[Lamp],
    settings: RenderSettings | None = None,
    rng: np.random.Generator | None = None,
    t0_s: float | Sequence[float] = 0.0,
) -> RenderedFrame:
    """Render one frame of ``lamps`` seen by ``camera`` at ``pose``.

    Parameters
    ----------
    camera : Camera
        The camera that takes the picture (the TRUE one, in a simulated data set): its
        intrinsics, distortion, ``row_time_s``, ``exposure_s`` and ``rolling_axis`` are used.
    pose : Pose
        Camera pose in the world.
    lamps : sequence of Lamp
        Lamps at their true positions; each lamp's ``modulation`` drives its stripes.
    settings : RenderSettings, optional
        Photometry and sampling; defaults to :class:`RenderSettings()`.
    rng : numpy.random.Generator, optional
        Source of the noise; required when ``settings.noise``.
    t0_s : float or sequence of float
        Time at which the exposure of row (column) 0 starts, relative to the signal's phase 0;
        one value for all lamps or one per lamp (lamps are not synchronised).

    Returns
    -------
    RenderedFrame
    """
    s = settings or RenderSettings()
    if s.noise and rng is None:
        raise ValueError("render_frame needs an rng when noise is enabled")
    H, W = camera.height, camera.width
    image = _background(H, W, s, rng)
    rlim = undistorted_radius_limit(camera, camera.width, camera.height)

    discs: list[_Disc] = []
    for i, lamp in enumerate(lamps):
        specs: list[tuple[Literal["lamp", "beacon"], FloatArray, float]] = [
            ("lamp", np.asarray(lamp.position, float), lamp.diameter_m / 2.0)
        ]
        if lamp.beacon is not None:
            bc = beacon_center(lamp.position, lamp.normal, lamp.beacon.offset_m)
            specs.append(("beacon", bc, lamp.beacon.diameter_m / 2.0))
        for kind, c, r in specs:
            if r <= 0:
                continue
            box = _disc_box(c, lamp.normal, r, pose, camera, rlim, pad=2)
            if box is None:
                continue
            discs.append(
                _Disc(i, kind, (float(c[0]), float(c[1]), float(c[2])), lamp.normal, r, box)
            )

    m = s.margin_px
    padded = [
        (
            (
                max(0, d.box[0] - m),
                max(0, d.box[1] - m),
                min(W, d.box[2] + m),
                min(H, d.box[3] + m),
            ),
            [k],
        )
        for k, d in enumerate(discs)
    ]
    rois = _merge_boxes(padded)
    waves = [waveform_for(lamp.modulation) for lamp in lamps]
    if isinstance(t0_s, int | float):
        phases = [float(t0_s)] * len(lamps)
    else:
        phases = [float(t) for t in t0_s]
        if len(phases) != len(lamps):
            raise ValueError("t0_s needs one value per lamp")
    for (u0, v0, u1, v1), items in rois:
        canvas = np.zeros((v1 - v0, u1 - u0), dtype=np.float32)
        index = np.arange(v0, v1) if camera.rolling_axis == "rows" else np.arange(u0, u1)
        for k in items:
            d = discs[k]
            cov = _coverage(d, pose, camera, s.supersample)
            bu0, bv0, bu1, bv1 = d.box
            sub = canvas[bv0 - v0 : bv1 - v0, bu0 - u0 : bu1 - u0]
            if d.kind == "beacon":
                sub += cov * np.float32(s.beacon_level_dn)
                continue
            if s.modulate:
                frac = rolling_signal(
                    waves[d.lamp_index],
                    index,
                    camera.row_time_s,
                    camera.exposure_s,
                    phases[d.lamp_index],
                )
                level = (s.lamp_level_dn * (s.off_level + (1.0 - s.off_level) * frac)).astype(
                    np.float32
                )
                if camera.rolling_axis == "rows":
                    sub += cov * level[bv0 - v0 : bv1 - v0, None]
                else:
                    sub += cov * level[None, bu0 - u0 : bu1 - u0]
            else:
                sub += cov * np.float32(s.lamp_level_dn)
        canvas += np.float32(s.ambient_dn)
        if s.blur_sigma_px > 0:
            canvas = cv2.GaussianBlur(  # type: ignore[assignment]
                canvas, (0, 0), s.blur_sigma_px, borderType=cv2.BORDER_REPLICATE
            )
        if s.noise:
            assert rng is not None
            noise = _noise_sigma(canvas, s) * rng.standard_normal(canvas.shape, dtype=np.float32)
            canvas = (canvas + noise).astype(np.float32)
        image[v0:v1, u0:u1] = _finish(canvas.astype(np.float32, copy=False), s)

    used = sorted({discs[k].lamp_index for _, items in rois for k in items})
    return RenderedFrame(
        image=image,
        t0_s=tuple(phases),
        rois=tuple(b for b, _ in rois),
        lamp_ids=tuple(lamps[i].lamp_id for i in used),
    )


def encode_image(
    image: NDArray[np.generic], fmt: Literal["jpg", "jpeg", "png"] = "jpg", jpeg_quality: int = 90
) -> bytes:
    """Encode a grey frame as JPEG (at ``jpeg_quality``) or PNG (fast compression)."""
    img = np.asarray(image)
    if img.dtype != np.uint8:
        img = np.clip(np.rint(img.astype(np.float64)), 0, 255).astype(np.uint8)
    if fmt in ("jpg", "jpeg"):
        ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, int(jpeg_quality)])
    elif fmt == "png":
        ok, buf = cv2.imencode(".png", img, [cv2.IMWRITE_PNG_COMPRESSION, 1])
    else:
        raise ValueError(f"unknown image format {fmt!r}")
    if not ok:
        raise RuntimeError("cv2.imencode failed")
    return buf.tobytes()
