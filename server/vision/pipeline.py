"""Grey frame -> lamp features and decoded signals (docs/algorithms.md#frame-pipeline).

:func:`extract_lamps` is the one entry point the service calls after
:func:`server.vision.decode.decode_grey`. It takes a plain ``uint8`` array and returns frozen
dataclasses; a frame without a usable lamp is an empty :class:`FrameFeatures` (``ok`` is
``False``, ``flags`` says why), never an exception.

Cost model (docs/simulator.md#benchmark-protocols): the ROI search reads ``1/stride^2`` of the frame
(:mod:`.roi`); all later work -- thresholds, closing, contours, edges, profiles, FFTs -- runs on
small copies of the ROIs. No full-frame copy, float or otherwise, is made.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import cv2
import numpy as np

from ._util import quantiles
from .ellipse import EllipseFit
from .itf_model import ItfHypothesis, score_codes
from .pwm_model import MARGIN_MIN, MODULATION_R2_MIN, UNREGISTERED_MIN, fit_pwm, score_hypotheses
from .roi import Roi, find_rois
from .shape import LampShape, segment_roi
from .stripes import (
    ItfParams,
    ItfSignal,
    PwmSignal,
    decode_itf,
    decode_pwm,
    itf_packet_bits,
    row_profile,
    stripe_axis,
)

__all__ = [
    "FrameFeatures",
    "Identity",
    "LampFeatures",
    "RejectedBlob",
    "SignalHypothesis",
    "extract_lamps",
]

RollingAxis = Literal["rows", "columns"]
Signal = PwmSignal | ItfSignal


@dataclass(frozen=True)
class SignalHypothesis:
    """One registered signal as the explanation of a lamp's stripes.

    ``signal`` is the registered signal (``{"scheme": "pwm", "frequency_hz", "duty"}`` or
    ``{"scheme": "itf", "code"}``), ``log_likelihood`` its score (comparable between the
    hypotheses of one lamp only; :mod:`.pwm_model`), ``measured`` what the fit under this
    hypothesis measured (frequency and duty).
    """

    signal: Mapping[str, Any]
    log_likelihood: float
    measured: Mapping[str, float]

    def as_dict(self) -> dict[str, Any]:
        return {
            "signal": dict(self.signal),
            "log_likelihood": round(self.log_likelihood, 3),
            "measured": {k: round(v, 4) for k, v in self.measured.items()},
        }


@dataclass(frozen=True)
class Identity:
    """Which registered signal a lamp sends, decided over all of them (:mod:`.pwm_model`).

    Attributes
    ----------
    hypotheses : tuple of SignalHypothesis
        Best first.
    margin : float or None
        Log-likelihood of the best over the runner-up (``inf`` with one hypothesis); None
        when nothing was scored.
    unregistered_gain : float or None
        How far a free-frequency fit beats every registered signal, when its frequency lies
        outside them all.
    modulation_r2 : float
        Fraction of the profile's dome-free variance the best hypothesis explains.
    reason : str or None
        Why the lamp is not identified (``None`` when it is).
    """

    hypotheses: tuple[SignalHypothesis, ...] = ()
    margin: float | None = None
    unregistered_gain: float | None = None
    modulation_r2: float = 0.0
    reason: str | None = "not-scored"

    @property
    def identified(self) -> bool:
        return self.reason is None and bool(self.hypotheses)

    @property
    def best(self) -> SignalHypothesis | None:
        return self.hypotheses[0] if self.hypotheses else None

    def as_dict(self) -> dict[str, Any]:
        return {
            "identified": self.identified,
            "reason": self.reason,
            "margin": None if self.margin is None else round(min(self.margin, 1e6), 3),
            "unregistered_gain": self.unregistered_gain,
            "modulation_r2": round(self.modulation_r2, 4),
            "hypotheses": [h.as_dict() for h in self.hypotheses[:4]],
        }


def _pwm_identity(
    hypotheses: list[Any],
    unregistered_gain: float | None,
    rows: int,
    reading: PwmSignal | None = None,
    row_time_sigma: float = 0.01,
) -> Identity:
    """The decision rule of :mod:`.pwm_model` on scored PWM hypotheses of a ``rows``-row
    profile: a clear margin, at least ``MIN_IDENTIFYING_PERIODS`` periods in view, and a
    best hypothesis the free ``reading`` does not contradict (:func:`_reading_disagrees`)."""
    out = tuple(
        SignalHypothesis(
            {"scheme": "pwm", "frequency_hz": h.registered_hz, "duty": h.registered_duty},
            h.log_likelihood,
            {"frequency_hz": h.frequency_hz, "duty": h.duty},
        )
        for h in hypotheses
    )
    if not out:
        return Identity(reason="no-registered-signal-fits")
    margin = out[0].log_likelihood - out[1].log_likelihood if len(out) > 1 else math.inf
    r2 = hypotheses[0].fit.r2
    reason = None
    if r2 < MODULATION_R2_MIN:
        reason = "stripes-unclear"
    elif unregistered_gain is not None and unregistered_gain >= UNREGISTERED_MIN:
        reason = "unregistered-signal"
    elif margin < MARGIN_MIN or _reading_disagrees(out, reading, row_time_sigma):
        reason = "ambiguous"
    elif _periods_in_view(rows, hypotheses[0].fit.period_rows, reading) < MIN_IDENTIFYING_PERIODS:
        reason = "short-window"
    return Identity(out, margin, unregistered_gain, r2, reason)


def _periods_in_view(rows: int, best_period_rows: float, reading: PwmSignal | None) -> float:
    """Periods the window holds by the best hypothesis and by the free reading, the fewer:
    texture inside a lamp (LED chips) can make a faster signal fit a short window better
    than the slower true one, and then only the reading shows how little was in view."""
    by_best = rows / best_period_rows
    return by_best if reading is None else min(by_best, reading.n_periods)


def _reading_disagrees(
    hypotheses: Sequence[SignalHypothesis], reading: PwmSignal | None, row_time_sigma: float
) -> bool:
    """Whether a trustworthy free reading points at another registered signal than the best.

    From ``MODEL_FIT_BELOW_PERIODS`` periods on, the edge-fit (or spectral) reading is good to
    a few per cent and independent of the model fit: when it lies outside the row-time
    spread of the best hypothesis and nearer another scored signal, the two estimators
    disagree, and the margin (of a model that blur or LED-chip texture can mislead) is no
    proof. The lamp stays unidentified with its hypotheses; geometry decides.
    """
    if reading is None or reading.n_periods < MODEL_FIT_BELOW_PERIODS or not hypotheses:
        return False

    def distance(h: SignalHypothesis) -> float:
        return abs(math.log(reading.frequency_hz / float(h.signal["frequency_hz"])))

    best = distance(hypotheses[0])
    spread = 3.0 * row_time_sigma
    # Far beyond what the reading's own error allows, the best is not this lamp's signal
    # even as the only one scored (an ITF packet or an unregistered lamp that the model's
    # free pulse amplitudes bend onto a registered frequency).
    if best > spread + READING_SPREAD / reading.n_periods:
        return True
    return best > spread and any(distance(h) < best for h in hypotheses[1:])


@dataclass(frozen=True)
class LampFeatures:
    """One lamp seen in the frame (pixel conventions of docs/conventions.md#pixel-coordinates).

    Attributes
    ----------
    center_px : tuple of float
        Centre of the fitted outline ellipse ``(u, v)`` (the *ellipse* centre; the projected
        disc centre differs under perspective, see ``positioning.projected_disc_center``).
    ellipse : EllipseFit or None
        Sub-pixel outline; ``None`` when no ellipse could be fitted (then ``center_px`` is the
        blob's bounding-box centre and the lamp is flagged ``"no-ellipse"``).
    beacon_px : tuple of float or None
        Centre (intensity-weighted) of the small blob just outside the lamp's rim that was
        proven constantly lit (docs/algorithms.md#lamp-shape-and-beacon; see
        ``_beacon_lit_check``), if any.
    signal : PwmSignal or ItfSignal or None
        Decoded modulation; ``signal.as_dict()`` is the API's ``signal`` object.
    decode_score : float
        Confidence of ``signal`` in [0, 1] (0 when ``signal`` is None).
    flags : tuple of str
        ``"cut-by-edge"`` (the blob touches the frame border or its ellipse leaves the frame:
        the outline, hence size-based range, is unreliable), ``"no-ellipse"``,
        ``"irregular-outline"`` (edge residual large: a real lamp with LED chips, or glare),
        ``"no-signal"``, ``"short-window"`` (fewer than ~2 periods seen).
    bbox : tuple of int
        ``(u0, v0, u1, v1)`` half-open pixel bounds of the lamp blob.
    area_px : int
        Pixels of the gap-closed blob.
    on_level, peak_level, background : float
        Grey levels: the lamp's bright-row plateau, its 99th percentile, the local background.
    beacon_diameter_px : float or None
    identity : Identity
        The decision over the building's registered signals (empty without ``expected``).
    """

    center_px: tuple[float, float]
    ellipse: EllipseFit | None
    beacon_px: tuple[float, float] | None
    signal: Signal | None
    decode_score: float
    flags: tuple[str, ...]
    bbox: tuple[int, int, int, int]
    area_px: int
    on_level: float
    peak_level: float
    background: float
    beacon_diameter_px: float | None = None
    identity: Identity = field(default_factory=Identity)

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready, in the shape of a ``/v1/locate`` observation plus diagnostics."""
        return {
            "identity": self.identity.as_dict(),
            "center_px": [self.center_px[0], self.center_px[1]],
            "ellipse": self.ellipse.as_dict() if self.ellipse else None,
            "beacon_px": list(self.beacon_px) if self.beacon_px else None,
            "signal": self.signal.as_dict() if self.signal else None,
            "decode_score": self.decode_score,
            "flags": list(self.flags),
            "bbox": list(self.bbox),
        }


@dataclass(frozen=True)
class RejectedBlob:
    """A bright blob that is not reported as a lamp, and why (never silently dropped).

    ``reason``: ``"dim"`` (much dimmer than the brightest lamp: reflection or halo),
    ``"nested"`` (a ring around a brighter blob), ``"duplicate"``, ``"too-small"``,
    ``"over-budget"`` (beyond the ``MAX_CANDIDATES`` strongest regions).
    """

    bbox: tuple[int, int, int, int]
    center_px: tuple[float, float]
    reason: str


@dataclass(frozen=True)
class FrameFeatures:
    """Everything :func:`extract_lamps` found in one frame.

    Attributes
    ----------
    lamps : tuple of LampFeatures
        Largest first.
    rolling_axis : {"rows", "columns"} or None
        Direction along which the stripes run in the *stored* frame (``"columns"``: stored
        turned by 90 degrees; swap ``fx/fy`` and ``cx/cy``,
        docs/conventions.md#frames-stored-turned-by-90-degrees). ``None`` when there was nothing
        to decide it from and the caller gave none.
    rolling_axis_source : {"given", "detected", "default", "none"}
    rolling_axis_strength : float
        ``|ln(G_across / G_along)|`` of the stripe gradients (0: no evidence).
    width, height : int
    timings_ms : dict
        ``roi``, ``shape``, ``signal``, ``total`` in milliseconds.
    rejected : tuple of RejectedBlob
    flags : tuple of str
        ``"no-lamp"``, ``"frame-too-small"``, ``"rolling-axis-uncertain"``,
        ``"candidates-over-budget"``.
    """

    lamps: tuple[LampFeatures, ...]
    rolling_axis: RollingAxis | None
    rolling_axis_source: str
    rolling_axis_strength: float
    width: int
    height: int
    timings_ms: dict[str, float] = field(default_factory=dict)
    rejected: tuple[RejectedBlob, ...] = ()
    flags: tuple[str, ...] = ()

    @property
    def ok(self) -> bool:
        """At least one lamp was found."""
        return bool(self.lamps)

    def as_dict(self) -> dict[str, Any]:
        return {
            "lamps": [lamp.as_dict() for lamp in self.lamps],
            "rolling_axis": self.rolling_axis,
            "rolling_axis_source": self.rolling_axis_source,
            "width": self.width,
            "height": self.height,
            "timings_ms": dict(self.timings_ms),
            "rejected": [
                {"bbox": list(r.bbox), "center_px": list(r.center_px), "reason": r.reason}
                for r in self.rejected
            ],
            "flags": list(self.flags),
        }


# --------------------------------------------------------------------------- expected


@dataclass(frozen=True)
class _Expected:
    pwm_band_hz: tuple[float, float] | None
    pwm_max_gap_s: float | None
    itf_params: tuple[ItfParams, ...]
    itf_codes: tuple[tuple[str, ItfParams], ...]
    itf_max_gap_s: float | None
    schemes: frozenset[str]
    #: Registered beacons, from lamp bodies that carry ``diameter_m``: per lamp, its signal
    #: key (``("itf", code)`` or ``("pwm", frequency_hz)``) and its beacon geometry
    #: ``(beacon diameter / lamp diameter, beacon offset / lamp radius)`` or ``None`` (no
    #: beacon). ``None`` when no such body was given (bare modulation dicts).
    lamp_beacons: tuple[tuple[tuple[str, Any], tuple[float, float] | None], ...] | None = None
    #: Registered PWM signals ``(frequency_hz, duty or None)``: the hypotheses of a PWM lamp.
    pwm_signals: tuple[tuple[float, float | None], ...] = ()


def _beacon_geometry(body: Mapping[str, Any]) -> tuple[float, float] | None:
    """``(beacon diameter / lamp diameter, beacon offset / lamp radius)`` of a lamp body."""
    b = body.get("beacon")
    d = body.get("diameter_m")
    if not isinstance(b, Mapping) or not d:
        return None
    try:
        lamp_d = float(d)
        bd = float(b.get("diameter_m") or 0.0)
        off = b.get("offset_m") or {}
        if isinstance(off, Mapping):
            ox, oy = float(off.get("x", 0.0)), float(off.get("y", 0.0))
        else:
            ox, oy = (float(v) for v in off)
    except (TypeError, ValueError):
        return None
    if not (lamp_d > 0 and bd > 0 and math.isfinite(lamp_d) and math.isfinite(bd)):
        return None
    return bd / lamp_d, math.hypot(ox, oy) / (lamp_d / 2.0)


def _parse_expected(expected: Iterable[Any] | None) -> _Expected:
    freqs: list[float] = []
    pwm_signals: list[tuple[float, float | None]] = []
    pwm_gaps: list[float] = []
    params: list[ItfParams] = []
    codes: list[tuple[str, ItfParams]] = []
    itf_gaps: list[float] = []
    schemes: set[str] = set()
    lamp_beacons: list[tuple[tuple[str, Any], tuple[float, float] | None]] = []
    for item in expected or ():
        m = item if isinstance(item, Mapping) else getattr(item, "__dict__", {})
        if "modulation" in m and isinstance(m["modulation"], Mapping):
            body, m = m, m["modulation"]
            key = _signal_key(m)
            if body.get("diameter_m") and key is not None:
                lamp_beacons.append((key, _beacon_geometry(body)))
        scheme = m.get("scheme")
        if scheme == "pwm" and m.get("frequency_hz"):
            f = float(m["frequency_hz"])
            freqs.append(f)
            duty = m.get("duty")
            pwm_signals.append((f, float(duty) if duty is not None else None))
            pwm_gaps.append((1.0 - float(m.get("duty", 0.5) or 0.5)) / f)
            schemes.add("pwm")
        elif scheme == "itf":
            prm = ItfParams.from_mapping(m)
            params.append(prm)
            if m.get("code"):
                codes.append((str(m["code"]), prm))
            if prm.unit_hz:
                itf_gaps.append(prm.quiet_units / prm.unit_hz)
            schemes.add("itf")
    band = (0.8 * min(freqs), 1.25 * max(freqs)) if freqs else None
    uniq = tuple(dict.fromkeys(params)) or (ItfParams(),)
    return _Expected(
        band,
        max(pwm_gaps) if pwm_gaps else None,
        uniq,
        tuple(codes),
        max(itf_gaps) if itf_gaps else None,
        frozenset(schemes) or frozenset({"pwm", "itf"}),
        tuple(lamp_beacons) if lamp_beacons else None,
        tuple(dict.fromkeys(pwm_signals)),
    )


def _signal_key(m: Mapping[str, Any]) -> tuple[str, Any] | None:
    try:
        if m.get("scheme") == "itf" and m.get("code"):
            return ("itf", str(m["code"]))
        if m.get("scheme") == "pwm" and m.get("frequency_hz"):
            return ("pwm", float(m["frequency_hz"]))
    except (TypeError, ValueError):
        return None
    return None


def _registered_beacons(signal: Signal | None, exp: _Expected) -> list[tuple[float, float]] | None:
    """Beacon geometries registered for the lamps this signal may be (``None``: unknown).

    ITF by code, PWM by frequency within 5 %; an unread signal may be any registered lamp.
    An empty list means the building registers lamps of this signal, none with a beacon.
    """
    if exp.lamp_beacons is None:
        return None
    out: list[tuple[float, float] | None] = []
    for (kind, val), geo in exp.lamp_beacons:
        if isinstance(signal, ItfSignal):
            same = kind == "itf" and val == signal.code
        elif isinstance(signal, PwmSignal):
            same = kind == "pwm" and abs(signal.frequency_hz / val - 1.0) <= 0.05
        else:
            same = True
        if same:
            out.append(geo)
    if not out:
        return None  # the signal names no registered lamp: nothing to go by
    return [g for g in out if g is not None]


# --------------------------------------------------------------------------- helpers

#: Below this many periods in the window the free PWM period of an unidentified lamp comes
#: from the parametric model (:func:`.fit_pwm`): there the FFT peak and the edge numbering
#: are biased by 5-8 %; above it they are the better free estimates (bench_pwm_periods.py).
MODEL_FIT_BELOW_PERIODS = 2.5
#: Fewer periods than this name no lamp on the stripes alone, whatever the margin: with each
#: pulse's brightness free, 1.5 periods fit a neighbouring frequency almost as well, and the
#: likelihood overstates the margin (bench_pwm_periods.py: 23 % wrong at 1.5 periods, a few
#: per cent at 2). Such a lamp keeps its hypotheses, and the frame's geometry decides
#: (server.services.association).
MIN_IDENTIFYING_PERIODS = 2.0
#: Registered PWM signals scored per lamp: the nearest to its reading (``_pwm_identity_of``).
#: Three, so the runner-up on either side of the best is always among them.
HYPOTHESES_SCORED = 3
#: A reading from fewer than ``MODEL_FIT_BELOW_PERIODS`` periods can be off by up to this
#: log-ratio times the periods in view (bench_gauntlet.py's ``fast`` profile: readings of
#: 3000 Hz for a 2000 Hz lamp at one period), so every registered signal that close is
#: scored, up to ``SHORT_WINDOW_HYPOTHESES`` of them: the nearest three would leave the
#: true signal out, and geometry could then only pick a wrong lamp.
SHORT_WINDOW_SPREAD = 0.5
#: From ``MODEL_FIT_BELOW_PERIODS`` periods on, the free reading is off by less than this
#: log-ratio over the periods in view (bench_pwm_periods.py: p95 8-12 % at 2.5 periods,
#: 3 % at four), beyond the row-time spread.
READING_SPREAD = 0.3
SHORT_WINDOW_HYPOTHESES = 12
#: Candidate regions measured per frame, the strongest first: a ceiling full of lamps shows
#: a dozen, and positioning needs three; beyond this a frame of glints and reflections would
#: cost seconds (flag ``candidates-over-budget``, regions rejected as ``"over-budget"``).
MAX_CANDIDATES = 24


def _to_frame(x: float, y: float, transposed: bool, u0: int, v0: int) -> tuple[float, float]:
    return (y + u0, x + v0) if transposed else (x + u0, y + v0)


@dataclass(frozen=True)
class _Decoded:
    """The stripe stage's result for one lamp: its signal, score, profile and identity."""

    signal: Signal | None
    score: float
    ys: np.ndarray
    s_norm: np.ndarray
    identity: Identity


def _refine_pwm(
    prof: np.ndarray, sig: PwmSignal, row_time_s: float, exposure_rows: float | None
) -> PwmSignal:
    """The parametric fit's period and duty where the FFT and the edges are biased: windows
    of fewer than ``MODEL_FIT_BELOW_PERIODS`` periods (:mod:`.pwm_model`)."""
    if sig.n_periods >= MODEL_FIT_BELOW_PERIODS:
        return sig
    fit = fit_pwm(
        prof, sig.period_rows, exposure_rows=exposure_rows, search_rel=min(0.2, 0.5 / sig.n_periods)
    )
    if fit is None or fit.r2 < MODULATION_R2_MIN:
        return sig
    period = fit.period_rows
    return PwmSignal(1.0 / (period * row_time_s), fit.duty, period, prof.size / period, "model")


def _signals_to_score(
    sig: PwmSignal, registered: Sequence[tuple[float, float | None]]
) -> list[tuple[float, float | None]]:
    """The registered signals a reading could be: the ``HYPOTHESES_SCORED`` nearest, and on a
    short window every one within its reading's spread (``SHORT_WINDOW_SPREAD``)."""
    distance = [abs(math.log(sig.frequency_hz / f)) for f, _ in registered]
    order = sorted(range(len(registered)), key=distance.__getitem__)
    count = HYPOTHESES_SCORED
    if sig.n_periods < MODEL_FIT_BELOW_PERIODS:
        spread = min(math.log(2.0), SHORT_WINDOW_SPREAD / max(sig.n_periods, 0.5))
        close = sum(1 for d in distance if d <= spread)
        count = max(count, min(close, SHORT_WINDOW_HYPOTHESES))
    return [registered[k] for k in order[:count]]


def _pwm_identity_of(
    prof: np.ndarray,
    sig: PwmSignal,
    exp: _Expected,
    row_time_s: float,
    row_time_sigma: float,
    exposure_rows: float | None,
) -> Identity:
    """Score the registered PWM signals nearest the reading against the profile
    (:func:`.score_hypotheses`): the ``HYPOTHESES_SCORED`` nearest in frequency ratio. A
    reading is off by a few per cent at worst (two periods in view) while registered
    frequencies are further apart, so farther signals cannot win, and a building with dozens
    of frequencies costs no more per lamp than one with three."""
    spread = 3.0 * row_time_sigma
    outside = all(abs(sig.frequency_hz / f - 1.0) > spread for f, _ in exp.pwm_signals)
    # Only a reading outside every registered range can be an unregistered lamp: only then
    # is the free fit needed.
    free = (
        fit_pwm(prof, sig.period_rows, exposure_rows=exposure_rows, search_rel=0.05)
        if outside
        else None
    )
    hypotheses, gain = score_hypotheses(
        prof,
        _signals_to_score(sig, exp.pwm_signals),
        row_time_s=row_time_s,
        period_hint_rows=sig.period_rows,
        row_time_sigma=row_time_sigma,
        exposure_rows=exposure_rows,
        free=free,
    )
    return _pwm_identity(hypotheses, gain, prof.size, sig, row_time_sigma)


def _itf_identity(
    sig: ItfSignal,
    prof: np.ndarray,
    exp: _Expected,
    row_time_s: float,
    exposure_rows: float | None,
    row_time_sigma: float,
) -> Identity:
    """The decision over the building's ITF codes (:mod:`.itf_model`): named when the best
    code's margin over the runner-up is clear and the decoder read the same code; with one
    registered code (or none) the decoder's structure checks (start, digits, stop, quiet
    zone) decide alone."""
    if len({code for code, _ in exp.itf_codes}) < 2:
        hyp = SignalHypothesis({"scheme": "itf", "code": sig.code}, 0.0, {})
        return Identity((hyp,), math.inf, None, 1.0, None)
    scored = score_codes(
        prof,
        exp.itf_codes,
        row_time_s=row_time_s,
        unit_hint_rows=float(sig.unit_rows),
        row_time_sigma=row_time_sigma,
        exposure_rows=exposure_rows,
    )
    if not scored:
        return Identity(reason="no-registered-signal-fits")
    return _itf_decision(scored, sig.code, row_time_s)


def _itf_decision(scored: Sequence[ItfHypothesis], decoded: str, row_time_s: float) -> Identity:
    """The rule of :func:`_pwm_identity` on scored ITF codes: the stripes explained, a clear
    margin, and the decoder's own reading the same code."""
    out = tuple(
        SignalHypothesis(
            {"scheme": "itf", "code": h.code},
            h.log_likelihood,
            {"unit_hz": 1.0 / (h.unit_rows * row_time_s)},
        )
        for h in scored
    )
    margin = out[0].log_likelihood - out[1].log_likelihood if len(out) > 1 else math.inf
    reason = None
    if scored[0].r2 < MODULATION_R2_MIN:
        reason = "stripes-unclear"
    elif margin < MARGIN_MIN or scored[0].code != decoded:
        reason = "ambiguous"
    return Identity(out, margin, None, scored[0].r2, reason)


def _decode_signal(
    a: np.ndarray,
    integral: np.ndarray | None,
    shape: LampShape,
    exp: _Expected,
    row_time_s: float,
    exposure_s: float | None,
    row_time_sigma: float,
) -> _Decoded:
    assert shape.ellipse is not None
    ys, prof = row_profile(a, shape.ellipse, integral=integral)
    if prof.size < 8:
        return _Decoded(None, 0.0, ys, np.zeros(0), Identity(reason="no-signal"))
    exposure_rows = exposure_s / row_time_s if exposure_s else None
    best: tuple[float, Signal | None] = (0.0, None)
    s_norm = np.zeros(0)
    if "pwm" in exp.schemes:
        sig, score, s_norm = decode_pwm(prof, row_time_s=row_time_s, band_hz=exp.pwm_band_hz)
        if sig is not None and score > best[0]:
            best = (score, sig)
    clean_pwm = isinstance(best[1], PwmSignal) and best[1].method == "crossings" and best[0] >= 0.8
    # Regular edges at one period are a square wave: an ITF packet has 1- and 3-unit
    # elements and a 10-unit quiet zone, so it cannot fit one period (saves the ITF search).
    if "itf" in exp.schemes and not (clean_pwm and "pwm" in exp.schemes):
        isig, iscore = decode_itf(
            prof,
            row_time_s=row_time_s,
            params=exp.itf_params,
            codes=exp.itf_codes,
            exposure_s=exposure_s,
        )
        # A parsed packet (start, digits, stop and quiet zone all in place) is not produced
        # by a square wave by chance: it beats a PWM reading of the same stripes.
        if isig is not None and (isig.method == "parse" or iscore >= best[0]):
            best = (iscore, isig)
    if isinstance(best[1], ItfSignal) or s_norm.size == 0:
        lo, hi = quantiles(prof, (0.03, 0.97))
        s_norm = (prof - lo) / max(hi - lo, 1e-6)
    signal = best[1]
    if isinstance(signal, ItfSignal):
        identity = _itf_identity(signal, prof, exp, row_time_s, exposure_rows, row_time_sigma)
    elif isinstance(signal, PwmSignal) and exp.pwm_signals:
        # The signal stays the free measurement (the row-time calibration divides it by the
        # registered frequency); the identity holds the fit under each hypothesis.
        signal = _refine_pwm(prof, signal, row_time_s, exposure_rows)
        identity = _pwm_identity_of(prof, signal, exp, row_time_s, row_time_sigma, exposure_rows)
    elif isinstance(signal, PwmSignal):
        identity = Identity(reason="not-scored")
        signal = _refine_pwm(prof, signal, row_time_s, exposure_rows)
    else:
        identity = Identity(reason="no-signal")
    return _Decoded(signal, best[0], ys, s_norm, identity)


@dataclass(frozen=True)
class _BeaconProfile:
    """The beacon candidate's brightness down its central columns (oriented ROI rows).

    ``length`` is its lit extent between the sub-row crossings of half its plateau; ``core``
    the rows ``[c0, c1)`` of that extent without its rounded ends, ``level`` the candidate's
    brightness there relative to the plateau.
    """

    length: float
    c0: int
    c1: int
    level: np.ndarray

    @property
    def flat(self) -> bool:
        """Lit in every core row, evenly: what a constantly lit disc looks like (a stripe
        fragment or an LED chip of a modulated lamp rises and falls within its rows)."""
        lv = self.level
        return lv.size >= 3 and float(lv.min()) >= 0.8 and float(lv.max()) <= 1.25


def _beacon_profile(a: np.ndarray, shape: LampShape) -> _BeaconProfile | None:
    if shape.beacon is None or shape.beacon_rows is None:
        return None
    bx = shape.beacon[0]
    rad = max(2.0, (shape.beacon_diameter_px or 4.0) / 2.0)
    # Central columns only (within 0.3 radius of the centre): every row of a disc crosses
    # them at full brightness except its first and last few.
    half_w = max(1, round(0.3 * rad))
    xc = round(bx)
    x0, x1 = max(0, xc - half_w), min(a.shape[1], xc + half_w + 1)
    r0, r1 = shape.beacon_rows
    y0, y1 = max(0, r0 - 3), min(a.shape[0], r1 + 3)
    if x1 <= x0 or y1 - y0 < 5:
        return None
    col = cv2.reduce(a[y0:y1, x0:x1], 1, cv2.REDUCE_AVG, dtype=cv2.CV_64F).ravel()
    col = col - shape.background
    k = int(np.argmax(col))
    top = float(col[k])
    if top <= 0:
        return None
    plateau = quantiles(col[col >= 0.5 * top], (0.75,))[0]
    half = 0.5 * plateau
    below = np.flatnonzero(col < half)
    before, after = below[below < k], below[below > k]
    if before.size == 0 or after.size == 0:
        return None  # not closed inside the window: its extent is unknown
    i, j = int(before[-1]) + 1, int(after[0]) - 1  # first and last row above half
    lo = (i - 1) + (half - col[i - 1]) / max(col[i] - col[i - 1], 1e-9)
    hi = j + (col[j] - half) / max(col[j] - col[j + 1], 1e-9)
    length = float(hi - lo)
    trim = max(2, int(0.2 * length))
    c0, c1 = i + trim, j + 1 - trim
    if c1 - c0 < 3:
        return None
    return _BeaconProfile(length, y0 + c0, y0 + c1, col[c0:c1] / plateau)


def _signal_template(signal: Signal, exp: _Expected) -> tuple[float, np.ndarray, float] | None:
    """One period of the decoded signal in rows: ``(period, on-intervals (n, 2), longest on)``.

    The ITF packet is rebuilt from the decoded code and its registered layout, so it holds
    the quiet zone and spaces in the order the rows are read.
    """
    if isinstance(signal, ItfSignal):
        prm = next((p for c, p in exp.itf_codes if c == signal.code), exp.itf_params[0])
        try:
            bits = itf_packet_bits(signal.code, prm)
        except ValueError:
            return None
        u = float(signal.unit_rows)
        edges = np.flatnonzero(np.diff(np.concatenate([[0], bits, [0]]).astype(np.int8)))
        iv = edges.reshape(-1, 2).astype(float) * u
        return bits.size * u, iv, float(prm.wide_ratio) * u
    period = float(signal.period_rows)
    on = float(np.clip(signal.duty, 0.0, 1.0)) * period
    return period, np.array([[0.0, on]]), on


def _predicted_lamp_level(
    signal: Signal,
    exp: _Expected,
    ys: np.ndarray,
    s_norm: np.ndarray,
    rows: np.ndarray,
    exposure_rows: float,
) -> np.ndarray | None:
    """The lamp's own 0..1 level extrapolated to ``rows`` from its decoded signal.

    The signal's period, seen through the exposure box, is fitted in phase to the lamp's
    normalised profile (steps of 0.25-0.5 row over one period, at most 1000); a fit that
    does not explain the profile (correlation < 0.9 or rms > 0.15) returns None. The value
    per row is the *highest* prediction within +-1 row of phase, so a row is predicted dark
    only when it is dark whatever the phase error.
    """
    tpl = _signal_template(signal, exp)
    if tpl is None or s_norm.size < 8:
        return None
    period, iv, _ = tpl
    if not (period >= 2.0 and math.isfinite(period)):
        return None
    e = max(exposure_rows, 0.5)
    n = math.ceil(period / min(0.5, max(0.25, period / 1000.0)))  # <= 1000 phases
    step = period / n  # exactly n steps per period, so indices wrap with the signal
    t = np.arange(n) * step

    def cum(x: np.ndarray) -> np.ndarray:  # on-time in [0, x), the signal repeating
        k = np.floor(x / period)
        r = x - k * period
        inner = np.clip(r[..., None] - iv[:, 0], 0.0, (iv[:, 1] - iv[:, 0])).sum(axis=-1)
        return k * float((iv[:, 1] - iv[:, 0]).sum()) + inner

    g = (cum(t + e) - cum(t)) / e  # mean on-fraction over [t, t + e), one period
    gi = np.rint(ys.astype(float) / step).astype(np.int64)
    idx = (gi[None, :] + np.arange(n)[:, None]) % n
    m = g[idx]  # (phase, row)
    mc = m - m.mean(axis=1, keepdims=True)
    sc = s_norm - s_norm.mean()
    den = np.sqrt((mc * mc).sum(axis=1) * float((sc * sc).sum()))
    corr = (mc @ sc) / np.maximum(den, 1e-12)
    k = int(np.argmax(corr))
    if corr[k] < 0.9:
        return None
    a1, b1 = np.polyfit(m[k], s_norm, 1)
    rms = float(np.sqrt(np.mean((s_norm - (a1 * m[k] + b1)) ** 2)))
    if rms > 0.15 or not 0.6 < a1 < 1.5:
        return None
    reach = round(1.0 / step)
    shifts = np.arange(-reach, reach + 1)
    ri = np.rint(rows.astype(float) / step).astype(np.int64)
    pred = g[(ri[None, :] + k + shifts[:, None]) % n]
    return pred.max(axis=0)


def _geometry_matches(shape: LampShape, bp: _BeaconProfile, geo: tuple[float, float]) -> bool:
    """Candidate size and place against a registered beacon (both discs lie in the lamp's
    plane, so their image extents scale alike: ratios survive perspective to first order).

    Size: the candidate's lit extent down the rows over the lamp ellipse's extent down the
    rows, within 30 % of ``beacon diameter / lamp diameter``. Place: its centre's normalised
    radius in the ellipse's frame within 0.15 of ``offset / lamp radius``.
    """
    e = shape.ellipse
    if e is None or shape.beacon is None:
        return False
    size_ratio, offset_ratio = geo
    t = math.radians(e.angle_deg)
    a2, b2 = e.major_px / 2.0, e.minor_px / 2.0
    extent = 2.0 * math.hypot(a2 * math.sin(t), b2 * math.cos(t))
    du, dv = shape.beacon[0] - e.center[0], shape.beacon[1] - e.center[1]
    p = (du * math.cos(t) + dv * math.sin(t)) / a2
    q = (-du * math.sin(t) + dv * math.cos(t)) / b2
    size_ok = abs(bp.length / extent / size_ratio - 1.0) <= 0.3
    return size_ok and abs(math.hypot(p, q) - offset_ratio) <= 0.15


def _beacon_lit_check(
    a: np.ndarray,
    shape: LampShape,
    ys: np.ndarray,
    s_norm: np.ndarray,
    signal: Signal | None,
    exp: _Expected,
    exposure_rows: float | None,
) -> bool:
    """Is the beacon candidate constantly lit (docs/algorithms.md#lamp-shape-and-beacon)?

    First it must be lit evenly in every core row (:attr:`_BeaconProfile.flat`). When lamp
    bodies were passed as ``expected``, it must also be where the lamps of its signal have
    a registered beacon, of that beacon's size (:func:`_geometry_matches`; no registered
    beacon: none is reported), and that is proof enough (d). Otherwise one proof that its
    light is not the lamp's modulated light:

    (a) over the candidate's core rows that the lamp's profile also holds (at least three),
        the lamp is dark (its 0..1 level <= 0.3), or its min/max ratio there is lower than
        the candidate's by 0.4 or more: the lamp dims and the candidate does not, while a
        blob lit by the same LED would dim in proportion (whatever its own brightness);
    (b) it is lit over more rows than the longest bright run of the lamp's signal (measured
        in the profile, and from the decoded signal) by 20 %: a blob lit by the modulated LED
        is at most one bright run tall, however it is cut;
    (c) the decoded signal (an edge-fitted PWM period seen twice, or an ITF packet), fitted in
        phase to the lamp's profile and extrapolated to the candidate's rows (beyond the
        lamp's top or bottom, by at most 30 % of the profile's rows), is dark in at least two
        of them -- in the quiet zone, a wide space or an off half-period -- while the
        candidate is lit.

    Glare and stripe fragments near real lamps are uneven or one bright run tall and fail.
    """
    bp = _beacon_profile(a, shape)
    if bp is None or not bp.flat:
        return False
    registered = _registered_beacons(signal, exp)
    if registered is not None:
        # (d) the building says where this lamp's beacon is and how large
        return any(_geometry_matches(shape, bp, geo) for geo in registered)
    if s_norm.size == 0:
        return False
    # (b) taller than any bright run of the lamp
    on_max = 0.0
    bright = s_norm > 0.5
    if bright.any():
        change = np.flatnonzero(np.diff(bright.astype(np.int8))) + 1
        starts = np.concatenate([[0], change])
        lengths = np.diff(np.concatenate([starts, [bright.size]]))
        on_max = float(lengths[bright[starts]].max())
    tpl = _signal_template(signal, exp) if signal is not None else None
    if tpl is not None:
        on_max = max(on_max, tpl[2])
    if on_max > 0 and bp.length > 1.2 * on_max:
        return True
    # (a) the rows it shares with the lamp: the lamp is dark there, or dims by much more
    shared = (ys >= bp.c0) & (ys < bp.c1)
    if shared.sum() >= 3:
        lamp_lv = s_norm[shared]
        own = bp.level[ys[shared] - bp.c0]
        top = float(lamp_lv.max())
        if top <= 0.3:
            return True
        lamp_ratio = max(float(lamp_lv.min()), 0.0) / top
        if float(own.min() / own.max()) - lamp_ratio >= 0.4:
            return True
    # (c) the lamp's signal extrapolated to the candidate's rows: only from a signal seen
    # over two periods (one ITF packet), and not far beyond the rows it was seen in
    if signal is None or exposure_rows is None:
        return False
    if isinstance(signal, PwmSignal) and (signal.n_periods < 2.0 or signal.method != "crossings"):
        return False  # only an edge-fitted period is exact enough to extrapolate
    if isinstance(signal, ItfSignal) and signal.packets < 1.0:
        return False
    reach = max(10.0, 0.3 * ys.size)
    if bp.c0 < ys[0] - reach or bp.c1 > ys[-1] + 1 + reach:
        return False
    rows = np.arange(bp.c0, bp.c1)
    pred = _predicted_lamp_level(signal, exp, ys, s_norm, rows, exposure_rows)
    return pred is not None and int((pred <= 0.35).sum()) >= 2


# --------------------------------------------------------------------------- stages


def _rolling_axis(
    grey: np.ndarray, rois: Sequence[Roi], given: RollingAxis | None
) -> tuple[RollingAxis, str, float, list[str]]:
    """The stripe direction: the caller's, or voted by the regions' stripe gradients
    (weighted by their size); ``"rows"`` with ``rolling-axis-uncertain`` when the vote is weak."""
    if given is not None:
        return given, "given", float("nan"), []
    vote = weight = 0.0
    for roi in rois:
        ax, st = stripe_axis(grey[roi.slices])
        vote += (st if ax == "rows" else -st) * roi.n_cells
        weight += roi.n_cells
    strength = abs(vote) / max(weight, 1e-9)
    if strength < 0.1:
        return "rows", "default", strength, ["rolling-axis-uncertain"]
    return ("rows" if vote >= 0 else "columns"), "detected", strength, []


def _dark_gap_rows(exp: _Expected, row_time_s: float) -> int | None:
    """The longest dark gap between one lamp's stripes, when every scheme tried fixes one."""
    gaps = {"pwm": exp.pwm_max_gap_s, "itf": exp.itf_max_gap_s}
    known = [g for sc in exp.schemes if (g := gaps[sc]) is not None]
    if len(known) != len(exp.schemes):
        return None
    return math.ceil(max(known) / row_time_s) + 2


def _within_budget(rois: Sequence[Roi]) -> tuple[list[Roi], list[RejectedBlob]]:
    """Regions by evidence (bright area, then peak): the first ``MAX_CANDIDATES`` to measure,
    the rest reported as ``over-budget`` (bounded cost on a frame of glints)."""
    ranked = sorted(rois, key=lambda r: (-r.n_cells, -r.peak))
    over = [
        RejectedBlob(
            (r.u0, r.v0, r.u1, r.v1), ((r.u0 + r.u1) / 2.0, (r.v0 + r.v1) / 2.0), "over-budget"
        )
        for r in ranked[MAX_CANDIDATES:]
    ]
    return ranked[:MAX_CANDIDATES], over


class _RoiView:
    """One region, oriented so that its stripes run along rows, and the way back to the
    frame's pixel grid."""

    def __init__(self, grey: np.ndarray, roi: Roi, transposed: bool) -> None:
        crop = grey[roi.slices]
        self.a = np.ascontiguousarray(crop.T if transposed else crop)
        self.roi = roi
        self.transposed = transposed

    def point(self, x: float, y: float) -> tuple[float, float]:
        return _to_frame(x, y, self.transposed, self.roi.u0, self.roi.v0)

    def box(self, x0: float, y0: float, x1: float, y1: float) -> tuple[int, int, int, int]:
        bu0, bv0 = self.point(x0, y0)
        bu1, bv1 = self.point(x1, y1)
        return int(bu0), int(bv0), int(bu1), int(bv1)

    def rejected(self, bbox: tuple[int, int, int, int], reason: str) -> RejectedBlob:
        box = self.box(*bbox)
        return RejectedBlob(box, ((box[0] + box[2]) / 2.0, (box[1] + box[3]) / 2.0), reason)


def _find_shapes(view: _RoiView, gap: int | None) -> tuple[list[LampShape], list[RejectedBlob]]:
    """The lamp outlines in one region (:func:`.segment_roi`) and the blobs it rejected."""
    shapes, _levels, rej = segment_roi(view.a, max_gap_px=gap)
    return list(shapes), [view.rejected((b[0], b[1], b[2], b[3]), reason) for b, reason in rej]


@dataclass(frozen=True)
class _StripeContext:
    """What decoding a lamp's stripes needs beyond the lamp: the registered signals, the
    camera's row time (and its uncertainty) and exposure, the frame's size."""

    exp: _Expected
    row_time_s: float
    exposure_s: float | None
    row_time_sigma: float
    frame_size: tuple[int, int]

    @property
    def exposure_rows(self) -> float | None:
        return self.exposure_s / self.row_time_s if self.exposure_s else None


def _cut_by_edge(bbox: tuple[int, int, int, int], ell: EllipseFit | None, w: int, h: int) -> bool:
    """The blob touches the frame's border, or its fitted outline leaves the frame (a dark
    stripe can hide the cut rows from the mask)."""
    if bbox[0] <= 0 or bbox[1] <= 0 or bbox[2] >= w or bbox[3] >= h:
        return True
    if ell is None:
        return False
    t = math.radians(ell.angle_deg)
    a2, b2 = ell.major_px / 2.0, ell.minor_px / 2.0
    ex = math.hypot(a2 * math.cos(t), b2 * math.sin(t))
    ey = math.hypot(a2 * math.sin(t), b2 * math.cos(t))
    cu, cv = ell.center
    return cu - ex < -0.5 or cv - ey < -0.5 or cu + ex > w - 0.5 or cv + ey > h - 0.5


def _measure_lamp(
    view: _RoiView, sh: LampShape, ii: np.ndarray | None, ctx: _StripeContext
) -> LampFeatures:
    """One outline's signal, identity and beacon, in the frame's pixel grid."""
    lamp_flags = list(sh.flags)
    signal: Signal | None = None
    score = 0.0
    beacon = sh.beacon
    identity = Identity(reason="no-ellipse")
    if sh.ellipse is not None:
        dec = _decode_signal(
            view.a, ii, sh, ctx.exp, ctx.row_time_s, ctx.exposure_s, ctx.row_time_sigma
        )
        signal, score, identity = dec.signal, dec.score, dec.identity
        if beacon is not None and not _beacon_lit_check(
            view.a, sh, dec.ys, dec.s_norm, signal, ctx.exp, ctx.exposure_rows
        ):
            beacon = None
        if isinstance(signal, PwmSignal) and signal.n_periods < 2.0:
            lamp_flags.append("short-window")
    if signal is None:
        lamp_flags.append("no-signal")
        score = 0.0
    bbox = view.box(*sh.bbox)
    ell = None
    if sh.ellipse is not None:
        ell = (sh.ellipse.transposed() if view.transposed else sh.ellipse).shifted(
            view.roi.u0, view.roi.v0
        )
        center = ell.center
    else:
        center = ((bbox[0] + bbox[2] - 1) / 2.0, (bbox[1] + bbox[3] - 1) / 2.0)
    if _cut_by_edge(bbox, ell, *ctx.frame_size):
        lamp_flags.append("cut-by-edge")
    beacon_px = view.point(beacon[0], beacon[1]) if beacon is not None else None
    return LampFeatures(
        (float(center[0]), float(center[1])),
        ell,
        (float(beacon_px[0]), float(beacon_px[1])) if beacon_px is not None else None,
        signal,
        float(score),
        tuple(dict.fromkeys(lamp_flags)),
        bbox,
        sh.area_px,
        sh.on_level,
        sh.peak_level,
        sh.background,
        sh.beacon_diameter_px if beacon is not None else None,
        identity,
    )


def _clean_up(
    lamps: list[LampFeatures], min_lamp_px: float, dim_ratio: float
) -> tuple[list[LampFeatures], list[RejectedBlob]]:
    """Frame-level clean-up, largest first: a blob inside a kept lamp's half minor axis is a
    duplicate, one smaller than ``min_lamp_px`` too small, one much dimmer than the
    brightest lamp (``dim_ratio`` of its peak contrast) a reflection or halo."""
    rejected: list[RejectedBlob] = []
    kept: list[LampFeatures] = []
    for lp in sorted(lamps, key=lambda lp: -lp.area_px):
        size = (
            lp.ellipse.minor_px
            if lp.ellipse
            else min(lp.bbox[2] - lp.bbox[0], lp.bbox[3] - lp.bbox[1])
        )
        dup = any(
            math.dist(lp.center_px, k.center_px)
            < 0.5 * (k.ellipse.minor_px if k.ellipse else 1.0 + k.bbox[2] - k.bbox[0])
            for k in kept
        )
        if dup:
            rejected.append(RejectedBlob(lp.bbox, lp.center_px, "duplicate"))
        elif size < min_lamp_px:
            rejected.append(RejectedBlob(lp.bbox, lp.center_px, "too-small"))
        else:
            kept.append(lp)
    if not kept:
        return kept, rejected
    # Peak (99th percentile) rather than plateau: real lamps are bright LED chips on a
    # dimmer diffuser, and the chips saturate in every real lamp of a frame.
    ref = max(lp.peak_level - lp.background for lp in kept)
    bright = []
    for lp in kept:
        if lp.peak_level - lp.background < dim_ratio * ref:
            rejected.append(RejectedBlob(lp.bbox, lp.center_px, "dim"))
        else:
            bright.append(lp)
    return bright, rejected


def _go_on() -> None:
    """The checkpoint of a caller that never drops a frame."""


# --------------------------------------------------------------------------- entry point


def extract_lamps(
    grey: np.ndarray,
    *,
    row_time_s: float,
    exposure_s: float | None = None,
    rolling_axis: RollingAxis | None = None,
    expected: Iterable[Any] | None = None,
    max_gap_px: int | None = None,
    min_lamp_px: float = 8.0,
    dim_ratio: float = 0.25,
    roi_stride: int | None = None,
    row_time_sigma: float = 0.01,
    checkpoint: Callable[[], None] | None = None,
) -> FrameFeatures:
    """Find the lamps in a grey frame, fit their outlines and decode their signals.

    Parameters
    ----------
    grey : (H, W) uint8 array
        The decoded frame (:func:`~server.vision.decode.decode_grey`), any strides.
    row_time_s : float
        Sensor row readout time (camera profile, docs/conventions.md#rolling-shutter).
    exposure_s : float, optional
        Row exposure; used to qualify ITF decodes (widths are exact only below two units).
    rolling_axis : {"rows", "columns"}, optional
        Stripe direction in the stored frame if the caller knows it; otherwise it is detected
        from the stripes (gradient energy across vs along, summed over the lamp ROIs).
    expected : iterable of mappings, optional
        The building's registered signals (``{"scheme": "pwm", "frequency_hz", "duty"}``,
        ``{"scheme": "itf", "code", "unit_hz", "wide_ratio", "quiet_units"}``, or lamp bodies
        with a ``modulation``). Restricts the schemes tried, the PWM search band
        (0.8 x lowest .. 1.25 x highest frequency), the ITF layout and unit, and lets a
        window shorter than a packet be matched against the registered codes. Lamp bodies
        that carry ``diameter_m`` also register their ``beacon`` (``offset_m``,
        ``diameter_m``) or its absence: a beacon is then reported only where the lamps of
        the decoded signal have one, at its registered size and place.
    max_gap_px : int, optional
        Longest dark gap between stripes of one lamp in rows (default: from ``expected`` when
        it fixes it, else measured per ROI).
    min_lamp_px : float
        Lamps whose ellipse minor axis is smaller are rejected as ``"too-small"``.
    dim_ratio : float
        Lamps whose peak contrast (99th percentile minus background) is below this fraction
        of the brightest lamp's are rejected as ``"dim"`` (reflections, halos).
    roi_stride : int, optional
        Sampling pitch of the ROI search (default: ~0.3 M samples per frame).
    row_time_sigma : float
        Relative uncertainty of ``row_time_s``: the nuisance range (three sigmas) within which
        each registered PWM frequency is fitted when a lamp is identified (:mod:`.pwm_model`).
    checkpoint : callable, optional
        Called before each candidate region is segmented and before each outline is
        measured; whatever it raises ends the call (the caller's way to drop a frame whose
        client has left, between candidates rather than after all of them).

    Returns
    -------
    FrameFeatures
        Never raises for a frame's content; ``ValueError`` only for a non-2-D/non-uint8
        argument or a non-positive ``row_time_s``.
    """
    t_start = time.perf_counter()
    if not isinstance(grey, np.ndarray) or grey.ndim != 2 or grey.dtype != np.uint8:
        raise ValueError("grey must be a 2-D uint8 array (use decode_grey)")
    if not (row_time_s > 0 and math.isfinite(row_time_s)):
        raise ValueError("row_time_s must be a positive number of seconds")
    if rolling_axis not in (None, "rows", "columns"):
        raise ValueError('rolling_axis must be None, "rows" or "columns"')
    h, w = grey.shape
    exp = _parse_expected(expected)

    def done(lamps, axis, source, strength, timings, rejected, flags) -> FrameFeatures:
        for stage in ("roi", "axis", "shape", "signal"):
            timings.setdefault(stage, 0.0)
        timings["total"] = (time.perf_counter() - t_start) * 1e3
        if not lamps and "no-lamp" not in flags:
            flags = (*flags, "no-lamp")
        return FrameFeatures(
            tuple(lamps), axis, source, strength, w, h, timings, tuple(rejected), tuple(flags)
        )

    if min(h, w) < 8:
        return done(
            [], rolling_axis, "given" if rolling_axis else "none", 0.0, {}, [], ("frame-too-small",)
        )

    # ---- 1. candidate regions, on a sparse sample
    t0 = time.perf_counter()
    search = find_rois(grey, stride=roi_stride)
    timings = {"roi": (time.perf_counter() - t0) * 1e3}
    if not search.rois:
        timings.update(shape=0.0, signal=0.0)
        return done([], rolling_axis, "given" if rolling_axis else "none", 0.0, timings, [], ())

    # ---- 2. stripe direction (the rolling axis is a sensor property: one per frame)
    t1 = time.perf_counter()
    axis, source, strength, flags = _rolling_axis(grey, search.rois, rolling_axis)
    gap = max_gap_px if max_gap_px is not None else _dark_gap_rows(exp, row_time_s)
    timings["axis"] = (time.perf_counter() - t1) * 1e3

    # ---- 3/4. per region, strongest first and within budget: outlines, then signals
    ranked, over = _within_budget(search.rois)
    rejected = over
    if over:
        flags.append("candidates-over-budget")
    stripes = _StripeContext(exp, row_time_s, exposure_s, row_time_sigma, (w, h))
    lamps: list[LampFeatures] = []
    shape_ms = signal_ms = 0.0
    step = checkpoint or _go_on
    for roi in ranked:
        step()
        ts = time.perf_counter()
        view = _RoiView(grey, roi, axis == "columns")
        shapes, rej = _find_shapes(view, gap)
        rejected += rej
        shape_ms += (time.perf_counter() - ts) * 1e3
        ts = time.perf_counter()
        ii = cv2.integral(view.a) if shapes else None
        for sh in shapes:
            if len(lamps) >= MAX_CANDIDATES:
                rejected.append(view.rejected(sh.bbox, "over-budget"))
                if "candidates-over-budget" not in flags:
                    flags.append("candidates-over-budget")
                continue
            step()
            lamps.append(_measure_lamp(view, sh, ii, stripes))
        signal_ms += (time.perf_counter() - ts) * 1e3

    # ---- 5. frame-level clean-up: duplicates, too small, much dimmer than the brightest
    kept, dropped = _clean_up(lamps, min_lamp_px, dim_ratio)
    timings.update(shape=shape_ms, signal=signal_ms)
    return done(kept, axis, source, strength, timings, rejected + dropped, tuple(flags))
