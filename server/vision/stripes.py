"""Rolling-shutter stripes: direction, row profile, PWM and ITF decoding
(docs/conventions.md#lamp-signals, docs/algorithms.md#rolling-shutter-stripes).

Everything here works on an *oriented* ROI ``a`` whose stripes run along rows (the rolling
axis is vertical); :func:`stripe_axis` decides the orientation from the image itself.

Row profile
    For each row crossing the fitted lamp ellipse, the mean of the inner 70 % of that row's
    chord (the "central columns", but following the outline so rows near the top and bottom
    still count: a packet needs as many rows as possible). Rows whose chord is shorter than a
    quarter of the lamp width are not used. PWM normalises it by running on/off envelopes
    (real lamps are unevenly lit: LED chips, vignetting), ITF by its quiet-zone and wide-bar
    plateaus, to a 0 (off) .. 1 (on) signal.

PWM (docs/conventions.md#pwm)
    After removing a quadratic brightness dome, a Hann-windowed, 16x zero-padded FFT gives
    the period (Gaussian interpolation of the log magnitude around the peak; for an ideal
    square wave the fundamental is always the strongest line, ``|a_k| ~ |sin(pi k d)| / k``,
    and the exposure box only attenuates harmonics further). The period is also fitted to
    the half-level crossings (rising and falling edges share one period, each its own phase):
    the exposure box and a symmetric blur shift both edges alike, so that period is exact and
    its precision improves as N^-1.5 with the number of periods. The edge fit replaces the
    spectral period only when it is very regular (rms < 3 % of a period) and agrees within
    1 %: on real, blurred, unevenly lit lamps edges get lost and the spectrum is the robust
    estimate. ``frequency_hz = 1 / (period_rows * row_time_s)``. Duty is the on-run over the
    period at the half level, which the exposure smear preserves while the exposure is
    shorter than both the on and the off time.

ITF (docs/conventions.md#itf-packet-layout)
    Threshold at half the on/off amplitude, runs between crossings, the unit from the narrow
    width (or the registered ``unit_hz``) refined on the lattice where all crossings are most
    coherent and then by least squares, unit values sampled at unit centres -- and, when the
    exposure is known, also recovered by least squares through the exposure box and blur
    (narrow elements fade as the exposure nears two units). The window is folded onto one
    packet period (majority vote; the units beyond one packet must repeat its start, which
    rejects shorter packets embedded in a longer code), rotated cyclically so it starts with
    the quiet zone and parsed: start N N N N, digit pairs (bars = first digit, spaces =
    second), stop W N N. With registered codes, a window shorter than a packet is matched
    against each code's packet in every rotation instead, and an unregistered reading gives
    way to a registered match. At the half level an element keeps its width while the
    exposure is shorter than two units (a narrow bar peaks at ``unit / exposure`` >= 0.5 and
    crosses the half level exactly ``unit`` apart); beyond that widths are not recoverable
    and the decode fails cleanly (or is scored down).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import cv2
import numpy as np
from scipy import ndimage

from ._util import quantiles
from .ellipse import EllipseFit

__all__ = [
    "ITF_PATTERNS",
    "ItfParams",
    "ItfSignal",
    "PwmSignal",
    "decode_itf",
    "decode_pwm",
    "itf_packet_bits",
    "normalise_profile",
    "row_profile",
    "stripe_axis",
]

#: Digit patterns of Interleaved 2 of 5 (N = narrow, W = wide), docs/conventions.md#itf.
ITF_PATTERNS: dict[str, str] = {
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
_PATTERN_DIGIT = {v: k for k, v in ITF_PATTERNS.items()}


@dataclass(frozen=True)
class PwmSignal:
    """A decoded square wave (docs/conventions.md#pwm).

    Attributes
    ----------
    frequency_hz, duty : float
    period_rows : float
        Stripe period in rows; ``frequency_hz = 1 / (period_rows * row_time_s)``.
    n_periods : float
        Periods spanned by the measured profile.
    method : str
        ``"crossings"`` (edge fit) or ``"spectrum"`` (interpolated FFT peak).
    """

    frequency_hz: float
    duty: float
    period_rows: float
    n_periods: float
    method: str = "crossings"
    scheme: str = "pwm"

    def as_dict(self) -> dict[str, object]:
        return {"scheme": "pwm", "frequency_hz": self.frequency_hz, "duty": self.duty}


@dataclass(frozen=True)
class ItfSignal:
    """A decoded Interleaved-2-of-5 code (docs/conventions.md#itf).

    Attributes
    ----------
    code : str
    unit_rows : float
        Elementary unit in rows (``1 / (unit_hz * row_time_s)``).
    packets : float
        Packet lengths spanned by the profile.
    method : str
        ``"parse"`` (read from the frame alone) or ``"match"`` (best of the registered codes).
    """

    code: str
    unit_rows: float
    packets: float
    method: str = "parse"
    scheme: str = "itf"

    def as_dict(self) -> dict[str, object]:
        return {"scheme": "itf", "code": self.code}


@dataclass(frozen=True)
class ItfParams:
    """Packet layout parameters, docs/conventions.md#itf-packet-layout (``unit_hz`` may be
    unknown)."""

    unit_hz: float | None = None
    wide_ratio: int = 3
    quiet_units: int = 10

    @staticmethod
    def from_mapping(m: Mapping[str, object]) -> ItfParams:
        u = m.get("unit_hz")
        return ItfParams(
            float(u) if u is not None else None,  # type: ignore[arg-type]
            int(m.get("wide_ratio", 3) or 3),  # type: ignore[call-overload]
            int(m.get("quiet_units", 10) or 10),  # type: ignore[call-overload]
        )


# --------------------------------------------------------------------------- direction


def stripe_axis(a: np.ndarray) -> tuple[str, float]:
    """Stripe direction of a (non-oriented) ROI from its gradient energy.

    A lamp outline has as much horizontal as vertical gradient; rolling-shutter stripes add
    gradient across the stripes only. Returns ``("rows" | "columns", strength)`` where
    ``strength = |ln(G_v / G_u)|`` (0: no preference).
    """
    if a.shape[0] < 2 or a.shape[1] < 2:
        return "rows", 0.0
    # L1 norms of the neighbour differences, in C on the uint8 views (no copies).
    gv = float(cv2.norm(a[1:, :], a[:-1, :], cv2.NORM_L1))
    gu = float(cv2.norm(a[:, 1:], a[:, :-1], cv2.NORM_L1))
    if gv <= 0 and gu <= 0:
        return "rows", 0.0
    r = math.log(max(gv, 1.0) / max(gu, 1.0))
    return ("rows" if r >= 0 else "columns"), abs(r)


# --------------------------------------------------------------------------- profile


def row_profile(
    a: np.ndarray,
    ellipse: EllipseFit,
    *,
    inner: float = 0.7,
    min_chord_frac: float = 0.25,
    integral: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Mean level of the central part of each row chord of the lamp ellipse.

    Parameters
    ----------
    a : (h, w) array
        Oriented ROI (stripes along rows).
    ellipse : EllipseFit
        Lamp outline in ``a``'s coordinates.
    inner : float
        Fraction of each chord averaged (its centre part).
    min_chord_frac : float
        Rows whose chord is shorter than this fraction of the widest chord are skipped.
    integral : array, optional
        ``cv2.integral(a)``, when the caller already has it.

    Returns
    -------
    rows : int array
        Row indices (consecutive).
    profile : float array
    """
    h, w = a.shape
    r = ellipse.major_px / 2.0 + 1.0
    y0 = max(0, math.floor(ellipse.center[1] - r))
    y1 = min(h, math.ceil(ellipse.center[1] + r) + 1)
    ys = np.arange(y0, y1)
    xl, xr = ellipse.chord(ys.astype(float))
    chord = xr - xl
    ok = np.isfinite(chord)
    if not ok.any():
        return np.zeros(0, int), np.zeros(0)
    ok &= chord >= max(3.0, min_chord_frac * np.nanmax(chord))
    idx = np.flatnonzero(ok)
    if idx.size == 0:
        return np.zeros(0, int), np.zeros(0)
    ys, xl, xr = ys[idx[0] : idx[-1] + 1], xl[idx[0] : idx[-1] + 1], xr[idx[0] : idx[-1] + 1]
    mid, half = 0.5 * (xl + xr), 0.5 * inner * (xr - xl)
    lo = np.clip(np.round(mid - half).astype(int), 0, w - 1)
    hi = np.clip(np.round(mid + half).astype(int), 0, w - 1)
    hi = np.maximum(hi, lo) + 1
    ii = cv2.integral(a) if integral is None else integral
    tot = (ii[ys + 1, hi] - ii[ys + 1, lo]) - (ii[ys, hi] - ii[ys, lo])
    return ys, tot / (hi - lo)


def normalise_profile(p: np.ndarray, window: int) -> np.ndarray:
    """Map a profile to 0 (off) .. 1 (on) with running min/max envelopes of ``window`` rows."""
    n = p.size
    window = int(max(3, min(window, n)))
    hi = ndimage.maximum_filter1d(p, window, mode="nearest")
    lo = ndimage.minimum_filter1d(p, window, mode="nearest")
    sm = max(3, window // 2)
    hi = ndimage.uniform_filter1d(hi, sm, mode="nearest")
    lo = ndimage.uniform_filter1d(lo, sm, mode="nearest")
    amp = np.maximum(hi - lo, 1e-6)
    return (p - lo) / amp


def _crossings(s: np.ndarray, lo: float = 0.35, hi: float = 0.65) -> tuple[np.ndarray, np.ndarray]:
    """Half-level crossings with hysteresis: positions (sub-row) and directions (+1 rise).

    A transition is declared when the signal, last beyond one hysteresis level, reaches the
    other; its position is the 0.5 crossing just before (linear interpolation between the
    last sample on the old side of 0.5 and the next one). Vectorised: no Python loop.
    """
    st = np.where(s >= hi, 1, np.where(s <= lo, -1, 0))
    nz = np.flatnonzero(st)
    if nz.size < 2:
        return np.zeros(0), np.zeros(0, dtype=int)
    vals = st[nz]
    t = np.flatnonzero(vals[1:] != vals[:-1]) + 1
    at = nz[t]  # first sample of each new state
    sign = vals[t]
    below = np.flatnonzero(s < 0.5)
    above = np.flatnonzero(s >= 0.5)
    # last sample on the old side of 0.5 before the switch
    k = np.where(
        sign > 0,
        below[np.clip(np.searchsorted(below, at) - 1, 0, max(0, below.size - 1))]
        if below.size
        else 0,
        above[np.clip(np.searchsorted(above, at) - 1, 0, max(0, above.size - 1))]
        if above.size
        else 0,
    )
    k = np.minimum(k, s.size - 2)
    a0, a1 = s[k], s[k + 1]
    den = np.where(a1 != a0, a1 - a0, 1.0)
    frac = np.clip(np.where(a1 != a0, (0.5 - a0) / den, 0.5), 0.0, 1.0)
    return (k + frac).astype(float), sign.astype(int)


# --------------------------------------------------------------------------- PWM


def _spectrum_peak(
    x: np.ndarray, f_lo: float, f_hi: float
) -> tuple[float, float, np.ndarray, np.ndarray]:
    """Peak frequency (cycles/row) of a Hann-windowed, 16x zero-padded FFT in a band."""
    n = x.size
    nfft = 1 << math.ceil(math.log2(16 * n))
    win = np.hanning(n)
    mag = np.abs(np.fft.rfft((x - x.mean()) * win, nfft))
    freqs = np.fft.rfftfreq(nfft)
    band = (freqs >= f_lo) & (freqs <= f_hi)
    if not band.any():
        return float("nan"), 0.0, freqs, mag
    k = int(np.flatnonzero(band)[np.argmax(mag[band])])
    # Gaussian (log-parabolic) interpolation: exact for the Hann main lobe's shape near the top.
    if 0 < k < mag.size - 1 and min(mag[k - 1], mag[k], mag[k + 1]) > 0:
        la, lb, lc = np.log(mag[k - 1 : k + 2])
        den = la - 2 * lb + lc
        d = 0.5 * (la - lc) / den if den != 0 else 0.0
    else:
        d = 0.0
    return float(freqs[k] + d * (freqs[1] - freqs[0])), float(mag[k]), freqs, mag


def decode_pwm(
    profile: np.ndarray,
    *,
    row_time_s: float,
    band_hz: tuple[float, float] | None = None,
) -> tuple[PwmSignal | None, float, np.ndarray]:
    """Frequency and duty of a square wave from a row profile.

    Parameters
    ----------
    profile : float array
        Raw row profile (consecutive rows).
    row_time_s : float
        Sensor row time.
    band_hz : (float, float), optional
        Search band (e.g. from the registered lamps); default: 1.5 periods in the profile
        up to the Nyquist rate (2 rows per period).

    Returns
    -------
    signal : PwmSignal or None
    score : float
        Decode score in [0, 1] (periods seen x edge regularity x contrast).
    normalised : float array
        The 0..1 profile used.
    """
    n = profile.size
    if n < 8:
        return None, 0.0, np.zeros(0)
    f_lo, f_hi = 1.5 / n, 0.5
    if band_hz is not None:
        f_lo = max(f_lo, band_hz[0] * row_time_s)
        f_hi = min(f_hi, band_hz[1] * row_time_s)
    if f_hi <= f_lo:
        return None, 0.0, np.zeros(0)
    # A lamp is brighter in the middle (real LED chips, vignetting): remove a quadratic dome
    # so it does not masquerade as a low frequency.
    t = np.arange(n, dtype=float)
    detrended = profile - np.polyval(np.polyfit(t, profile, 2), t)
    f0, _m0, _freqs, _mag = _spectrum_peak(detrended, f_lo, f_hi)
    if not np.isfinite(f0):
        return None, 0.0, np.zeros(0)
    period0 = 1.0 / f0
    s = normalise_profile(profile, math.ceil(1.3 * period0))
    p5, p95 = quantiles(profile, (0.05, 0.95))
    contrast = float((p95 - p5) / max(p95, 1e-6))
    pos, sign = _crossings(s)
    rises, falls = pos[sign > 0], pos[sign < 0]
    method = "spectrum"
    period = period0
    rms = a_r = a_f = float("nan")
    fit = _fit_edges(rises, falls, period0)
    if fit is not None:
        p_fit, rms, a_r, a_f = fit
        # Edges are the sharper estimator on clean stripes; the spectrum is the robust one
        # on real, blurred, unevenly lit lamps. Use the edges only when they agree.
        if rms < 0.03 * p_fit and abs(p_fit / period0 - 1.0) < 0.01:
            period, method = p_fit, "crossings"
    if method == "crossings" and np.isfinite(a_r) and np.isfinite(a_f):
        duty = float(np.clip(((a_f - a_r) % period) / period, 0.0, 1.0))
    else:
        # Fraction of rows above the half level over whole periods.
        whole = max(1, int(math.floor(n / period) * period))
        duty = float(np.mean(s[: min(n, whole)] > 0.5))
    n_periods = n / period
    regular = math.exp(-((rms / (0.1 * period)) ** 2)) if np.isfinite(rms) else 0.3
    regular = max(regular, 0.3)
    score = min(1.0, n_periods / 3.0) * regular * float(np.clip((contrast - 0.05) / 0.25, 0.0, 1.0))
    freq = 1.0 / (period * row_time_s)
    return PwmSignal(freq, duty, period, n_periods, method), float(score), s


def _fit_edges(
    rises: np.ndarray, falls: np.ndarray, p0: float
) -> tuple[float, float, float, float] | None:
    """Joint LS fit ``c = a_rise + P k`` and ``c = a_fall + P k`` (integer ``k``).

    Returns the period ``P``, the rms residual and the two phases (NaN when one kind of edge
    is missing), or None with too few edges.
    """
    if rises.size + falls.size < 3 or (rises.size < 2 and falls.size < 2):
        return None
    rows: list[list[float]] = []
    rhs: list[float] = []
    for c, which in ((rises, 0), (falls, 1)):
        if c.size == 0:
            continue
        # Number each kind of edge from its own first one (falls sit half a period off).
        k = np.round((c - c[0]) / p0)
        for ci, ki in zip(c, k, strict=True):
            rows.append([ki, 1.0 if which == 0 else 0.0, 1.0 if which == 1 else 0.0])
            rhs.append(ci)
    m = np.asarray(rows)
    y = np.asarray(rhs)
    use = np.any(m[:, 1:] != 0, axis=0)
    m = np.column_stack([m[:, 0], m[:, 1:][:, use]])
    sol, *_ = np.linalg.lstsq(m, y, rcond=None)
    resid = y - m @ sol
    dof = max(1, y.size - m.shape[1])
    rms = float(np.sqrt((resid**2).sum() / dof))
    p = float(sol[0])
    coefs = list(sol[1:])
    a_r = coefs.pop(0) if use[0] else float("nan")
    a_f = coefs.pop(0) if use[1] else float("nan")
    return p, rms, float(a_r), float(a_f)


# --------------------------------------------------------------------------- ITF


def itf_packet_bits(code: str, params: ItfParams = ItfParams()) -> np.ndarray:
    """One packet of ``code`` as unit bits (1 = on), starting with the quiet zone."""
    if len(code) % 2 or not code.isdigit():
        raise ValueError("ITF codes are an even number of decimal digits")
    w = params.wide_ratio
    els: list[tuple[int, int]] = [(0, params.quiet_units)]
    els += [(1, 1), (0, 1), (1, 1), (0, 1)]
    for a, b in zip(code[0::2], code[1::2], strict=True):
        for pa, pb in zip(ITF_PATTERNS[a], ITF_PATTERNS[b], strict=True):
            els.append((1, w if pa == "W" else 1))
            els.append((0, w if pb == "W" else 1))
    els += [(1, w), (0, 1), (1, 1)]
    return np.concatenate([np.full(n, v, dtype=np.uint8) for v, n in els])


def _packet_units(n_digits: int, params: ItfParams) -> int:
    w = params.wide_ratio
    return params.quiet_units + 4 + (w + 2) + n_digits * (2 * w + 3)


def _parse_packet(bits: np.ndarray, params: ItfParams) -> str | None:
    """Parse one cyclic packet period (any rotation) into a code, or None."""
    q, w = params.quiet_units, params.wide_ratio
    # Rotate so the packet starts with the quiet zone: the (cyclically) longest off run.
    if bits.all() or not bits.any():
        return None
    # Start at an off -> on step, so the first run is on and the last (cyclically
    # preceding) run is off: no run is split across the ends.
    rises = np.flatnonzero((bits == 1) & (np.roll(bits, 1) == 0))
    rot = np.roll(bits, -int(rises[0]))
    _, lengths, vals = _runs(rot.astype(bool))
    off_idx = np.flatnonzero(~vals)
    quiet = off_idx[np.argmax(lengths[off_idx])]
    if abs(lengths[quiet] - q) > 1:
        return None
    seq = list(zip(vals.tolist(), lengths.tolist(), strict=True))
    seq = seq[quiet + 1 :] + seq[:quiet]  # elements after the quiet zone, in order
    widths = [ln for _, ln in seq]
    if len(widths) < 7 or (len(widths) - 7) % 10:
        return None
    if widths[:4] != [1, 1, 1, 1] or widths[-3:] != [w, 1, 1]:
        return None
    body = widths[4:-3]
    code = []
    for i in range(0, len(body), 10):
        pair = body[i : i + 10]
        sym = ["W" if x == w else "N" if x == 1 else "?" for x in pair]
        a, b = "".join(sym[0::2]), "".join(sym[1::2])
        if a not in _PATTERN_DIGIT or b not in _PATTERN_DIGIT:
            return None
        code.append(_PATTERN_DIGIT[a] + _PATTERN_DIGIT[b])
    return "".join(code) if code else None


def _runs(b: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    change = np.flatnonzero(np.diff(b.astype(np.int8))) + 1
    starts = np.concatenate([[0], change])
    lengths = np.diff(np.concatenate([starts, [b.size]]))
    return starts, lengths, b[starts]


def _unit_lattice(pos: np.ndarray, u0: float) -> tuple[float, float, float, int]:
    """Fit crossings to ``phase + unit * m`` (integer m), dropping outliers.

    Returns unit, phase, rms residual and the number of crossings kept.
    """
    # Coarse unit: the lattice pitch on which the crossings are most coherent (a 2-3 %
    # error in the start value would mis-number crossings 20 units away).
    unit = _most_coherent(pos, u0 * 0.9, u0 * 1.1)
    phase = float(pos[0])
    rms = float("inf")
    keep = np.ones(pos.size, dtype=bool)
    for _ in range(4):
        m = np.round((pos - pos[0]) / unit)
        if np.unique(m[keep]).size < 2:
            break
        a = np.column_stack([m[keep], np.ones(int(keep.sum()))])
        (unit, phase), *_ = np.linalg.lstsq(a, pos[keep], rcond=None)
        resid = pos - (phase + unit * m)
        rms = float(np.sqrt(np.mean(resid[keep] ** 2)))
        new = np.abs(resid) <= max(0.3 * unit, 3.0 * rms)
        if np.array_equal(new, keep) or new.sum() < 3:
            break
        keep = new
    return float(unit), float(phase), rms, int(keep.sum())


def _ls_bits(
    s: np.ndarray, unit: float, phase: float, j0: int, j1: int, e_rows: float, sigma: float
) -> np.ndarray:
    """Unit values on the lattice by least squares through the exposure box and blur.

    Row ``y`` sees the mean of the signal over ``[y - e/2, y + e/2]`` (rows), blurred by a
    Gaussian of ``sigma`` rows; unit ``j`` covers ``[phase + j unit, phase + (j+1) unit]``. A
    small ridge toward 0.5 keeps near-null directions (alternating units when ``e`` nears
    two units) from blowing up. Units ``j0 .. j1-1`` are returned; one extra unit on each side
    absorbs the window edges.
    """
    n = s.size
    y = np.arange(n, dtype=float)[:, None]
    js = np.arange(j0 - 1, j1 + 1)
    lo = phase + js * unit
    hi = lo + unit
    e = max(e_rows, 1.0)
    ov = (
        np.clip(np.minimum(y + e / 2, hi[None, :]) - np.maximum(y - e / 2, lo[None, :]), 0, None)
        / e
    )
    if sigma > 0:
        ov = ndimage.gaussian_filter1d(ov, sigma, axis=0, mode="nearest")
    ata = ov.T @ ov
    lam = 1e-3 * float(np.trace(ata)) / max(1, ata.shape[0])
    b = np.linalg.solve(ata + lam * np.eye(ata.shape[0]), ov.T @ s + lam * 0.5)
    return b[1:-1]


def decode_itf(
    profile: np.ndarray,
    *,
    row_time_s: float,
    params: Sequence[ItfParams] = (ItfParams(),),
    codes: Sequence[tuple[str, ItfParams]] = (),
    exposure_s: float | None = None,
    blur_rows: float = 1.0,
) -> tuple[ItfSignal | None, float]:
    """Read an Interleaved-2-of-5 code from a row profile (docs/conventions.md#itf-packet-layout).

    Parameters
    ----------
    profile : float array
        Raw row profile (consecutive rows).
    row_time_s : float
    params : sequence of ItfParams
        Candidate packet layouts (from the registered lamps; default the documented defaults with
        the unit estimated from the data).
    codes : sequence of (code, ItfParams)
        Registered codes: used when the window is too short to parse a packet alone.
    exposure_s : float, optional
        Row exposure. When given, unit values are also recovered by least squares through
        the exposure box and a ``blur_rows`` Gaussian (:func:`_ls_bits`), which keeps narrow
        elements readable when the exposure approaches two units and the optics blur the
        half-level crossings away.
    blur_rows : float
        Optical blur assumed by that model (Gaussian sigma, rows).

    Returns
    -------
    signal : ItfSignal or None
    score : float
        Near 1 for a clean parse of a repeated packet, lower for a single packet, a
        registered-code match or a noisy lattice; 0 when nothing was read.
    """
    n = profile.size
    if n < 12:
        return None, 0.0
    # Uniform lamp radiance: the quiet zone and the wide bars give the off and on plateaus.
    lo, hi = quantiles(profile, (0.03, 0.97))
    if hi - lo <= 1e-6:
        return None, 0.0
    s = (profile - lo) / (hi - lo)
    pos, sign = _crossings(s, 0.45, 0.55)
    if pos.size < 4:
        return None, 0.0
    runs = np.diff(pos)
    # Cheap rejection: a packet has a quiet zone (10 units) among mostly 1- and 3-unit runs;
    # a square wave's off runs are all alike.
    off = runs[sign[:-1] < 0]
    if off.size == 0 or off.max() < 2.0 * float(np.median(runs)):
        return None, 0.0
    best: tuple[float, ItfSignal] | None = None
    tried: set[tuple[float | None, int, int]] = set()
    for prm in params:
        key = (prm.unit_hz, prm.wide_ratio, prm.quiet_units)
        if key in tried:
            continue
        tried.add(key)
        if prm.unit_hz:
            starts = [1.0 / (prm.unit_hz * row_time_s)]
        else:
            # Narrow elements dominate a packet: the median of the short runs; and, for
            # exposures near two units where narrow elements fade, the largest pitch on which
            # all crossings are coherent.
            short = runs[runs <= 1.6 * quantiles(runs, (0.2,))[0]]
            starts = [float(np.median(short)) if short.size else float(np.min(runs))]
            starts.append(_coherent_pitch(pos, float(np.min(runs))))
        for u0 in dict.fromkeys(round(u, 6) for u in starts):
            best = _decode_itf_unit(s, pos, u0, prm, codes, row_time_s, exposure_s, blur_rows, best)
    if best is None:
        return None, 0.0
    score, sig = best
    if exposure_s is not None and exposure_s > 2.0 * sig.unit_rows * row_time_s:
        # Widths not guaranteed (docs/conventions.md#itf-packet-layout); whatever parsed is suspect.
        score *= 0.5
    return sig, float(np.clip(score, 0.0, 1.0))


def _coherence(pos: np.ndarray, pitches: np.ndarray) -> np.ndarray:
    """``|mean exp(2 pi i pos / pitch)|``: 1 when every crossing sits on the pitch's lattice."""
    return np.abs(np.exp(2j * np.pi * pos[None, :] / pitches[:, None]).mean(axis=1))


def _most_coherent(pos: np.ndarray, lo: float, hi: float) -> float:
    """Pitch in ``[lo, hi]`` with the most coherent crossings (coarse grid, then fine)."""
    cands = np.linspace(lo, hi, 41)
    best = float(cands[int(np.argmax(_coherence(pos, cands)))])
    step = (hi - lo) / 40.0
    fine = np.linspace(best - step, best + step, 21)
    return float(fine[int(np.argmax(_coherence(pos, fine)))])


def _coherent_pitch(pos: np.ndarray, max_pitch: float) -> float:
    """Largest lattice pitch (rows, below ``1.1 max_pitch``) on which all crossings fall."""
    cands = np.linspace(1.5, max(1.6, 1.1 * max_pitch), 120)
    coh = _coherence(pos, cands)
    good = np.flatnonzero(coh >= 0.9 * coh.max())
    top = float(cands[good[-1]])
    return _most_coherent(pos, 0.97 * top, 1.03 * top)


def _decode_itf_unit(
    s: np.ndarray,
    pos: np.ndarray,
    u0: float,
    prm: ItfParams,
    codes: Sequence[tuple[str, ItfParams]],
    row_time_s: float,
    exposure_s: float | None,
    blur_rows: float,
    best: tuple[float, ItfSignal] | None,
) -> tuple[float, ItfSignal] | None:
    """Lattice, bits and packet parse (or registered-code match) from one starting unit."""
    n = s.size
    if u0 < 1.0:
        return best
    unit, phase, rms, kept = _unit_lattice(pos, u0)
    if not (0.9 * u0 < unit < 1.1 * u0) or rms > 0.25 * unit or kept < 4:
        return best
    j0 = math.ceil(-phase / unit)
    j1 = math.floor((n - 1 - phase) / unit)  # units fully inside the window
    if j1 - j0 < 8:
        return best
    centres = phase + (np.arange(j0, j1) + 0.5) * unit
    candidates = [(np.interp(centres, np.arange(n), s) > 0.5).astype(np.uint8)]
    if exposure_s is not None:
        vals = _ls_bits(s, unit, phase, j0, j1, exposure_s / row_time_s, blur_rows)
        candidates.append((vals > 0.5).astype(np.uint8))
    lattice_q = math.exp(-((rms / (0.15 * unit)) ** 2))
    registered = {c for c, _ in codes}
    for bits in candidates:
        m = bits.size
        parsed = False
        for nd in (2, 4, 6, 8):
            p_units = _packet_units(nd, prm)
            if p_units > m:
                break
            reps = m / p_units
            folded, mism = _fold(bits, p_units)
            # The units beyond one packet must repeat its start: a longer code's packet holds
            # stretches that read as a shorter valid packet ("66" inside "5566"), which the
            # repetition contradicts.
            if mism * m > 1.0:
                continue
            code = _parse_packet(folded, prm)
            if code is None or (registered and code not in registered):
                # An unregistered reading when codes are registered: let the match decide.
                continue
            # Full confidence once the quiet zone and start have been seen twice.
            overlap = (m - p_units) / (prm.quiet_units + 4.0)
            score = lattice_q * (0.4 + 0.6 * min(1.0, overlap)) * (1.0 - 4.0 * mism)
            if best is None or score > best[0]:
                best = (max(score, 0.05), ItfSignal(code, unit, reps, "parse"))
            parsed = True
            break
        if not parsed and codes:
            cand = [
                (c, p)
                for c, p in codes
                if (p.wide_ratio, p.quiet_units) == (prm.wide_ratio, prm.quiet_units)
            ]
            res = _match_codes(bits, cand)
            if res is not None:
                code, sc = res
                sig = ItfSignal(code, unit, m / _packet_units(len(code), prm), "match")
                if best is None or sc * lattice_q > best[0]:
                    best = (sc * lattice_q, sig)
    return best


def _fold(bits: np.ndarray, period: int) -> tuple[np.ndarray, float]:
    """Majority vote of ``bits`` folded onto ``period``; fraction of disagreeing samples."""
    m = bits.size
    reps = -(-m // period)
    pad = np.full(reps * period, -1, dtype=np.int8)
    pad[:m] = bits
    grid = pad.reshape(reps, period)
    valid = grid >= 0
    ones = (grid == 1).sum(axis=0)
    count = valid.sum(axis=0)
    folded = (2 * ones > count).astype(np.uint8)
    disagree = int(((grid != folded[None, :]) & valid).sum())
    return folded, disagree / max(1, m)


def _match_codes(
    bits: np.ndarray, codes: Sequence[tuple[str, ItfParams]]
) -> tuple[str, float] | None:
    """Best registered code for a window shorter than a packet (cyclic correlation)."""
    m = bits.size
    results: list[tuple[int, str]] = []
    for code, prm in codes:
        try:
            t = itf_packet_bits(code, prm)
        except ValueError:
            continue
        p = t.size
        reps = -(-(m + p) // p)
        tt = np.tile(t, reps)
        # Every rotation r: mismatches of bits against tt[r : r + m].
        win = np.lib.stride_tricks.sliding_window_view(tt, m)[:p]
        mism = (win != bits[None, :]).sum(axis=1)
        results.append((int(mism.min()), code))
    if not results:
        return None
    results.sort()
    best_m, best_code = results[0]
    if best_m > max(1, int(0.03 * m)):
        return None
    second = results[1][0] if len(results) > 1 else m
    margin = second - best_m
    if margin < 3:
        return None
    # A match is weaker evidence than a parse: it assumes the code is registered.
    score = 0.8 * (1.0 - best_m / m) * min(1.0, margin / 8.0)
    return best_code, float(score)
