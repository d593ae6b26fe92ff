"""``POST /v1/cameras/{camera_id}/row-time:calibrate``: a camera's rolling-shutter row time
from frames of PWM lamps whose frequencies are known.

Method
------
A PWM lamp of frequency ``f`` draws stripes ``P = 1 / (f · row_time)`` rows apart, so the
pipeline's frequency ``f_m = 1 / (P · row_time_nominal)`` measured at a *nominal* row time is
off by exactly the row time's ratio: ``f_m / f = row_time / row_time_nominal``. Each frame is
decoded once at the nominal (initial) row time; each decoded PWM lamp's ``f_m`` is matched to
the registered frequency ``f_r`` nearest to it *in ratio* (``|ln(f_m / f_r)|`` smallest) and
gives ``row_time = nominal · f_m / f_r``. A lamp whose nearest ``f_r`` is still more than
``max_error`` away is left out (``out-of-range``); so is one whose ratio strays more than
``outlier_tolerance`` from the median ratio of its frame (every lamp of a frame shares one row
time), then from the median of all frames (one camera). The rest are combined with weights
``decode_score × periods spanned`` (more stripe periods, better period).

Uncertainty: the weighted standard error of the per-lamp row times (their spread), but never
less than the frequency resolution: a stripe edge is located to about half a row, so a
period measured across ``L`` rows is known to ``0.5 / L`` relative per lamp, combined by
inverse variance over the lamps used (``resolution_floor_s``). With one lamp there is no
spread and the floor is the uncertainty.

Ambiguity
---------
A measurement only says ``f_r · ratio``: it cannot tell a lamp of ``f_a`` seen at one row-time
error from a lamp of ``f_b`` seen at another. Matching by nearest ratio is right only while
the row-time error (plus the decode's own ~1 %) is less than half the gap, in ratio, between
neighbouring registered frequencies: two frequencies ``a < b`` with
``b / a ≤ ((1 + max_error) · 1.01)²`` make the result depend on a guess, and the calibration is
refused rather than made. The sharpest case is a 2:1 pair (2000 and 4000 Hz): if the row time
may be off by a factor of two (a sensor mode that bins rows doubles it), a 4000 Hz lamp read
at the doubled row time measures exactly 2000 Hz, and a frame of it is indistinguishable from
a correct frame of the 2000 Hz lamp, so ``max_error`` ≥ √2 − 1 ≈ 0.41 with such a pair is
refused. By default ``max_error`` is the largest the registered set allows (at most 0.2); a
set whose neighbours are closer than about ±2 % apart is refused unless ``max_error`` is given
explicitly and small enough.

Frames must have the profile's size; a frame stored turned by 90° (its size transposed) is
turned back to the sensor grid first, as on the frame path. Each upload is decoded, measured
and dropped before the next, so memory holds one frame at a time.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, BinaryIO

import numpy as np
from sqlalchemy.orm import Session

from server.buildings import service as buildings
from server.calibrations.domain import (
    CalibrationRejected,
    RowTimeFrame,
    RowTimeLamp,
    RowTimeRequest,
    RowTimeResult,
)
from server.db.base import utcnow
from server.db.models import CameraProfile
from server.db.repositories import LampRepository
from server.errors import PayloadTooLarge, UnsupportedMediaType, ValidationFailed
from server.services.abandon import ClientPresent, abandon_if_gone, always_present
from server.settings import Settings
from server.vision import (
    ImageError,
    ImageInfo,
    ImageTooLarge,
    NotAnImage,
    PwmSignal,
    TooManyPixels,
    UnsupportedImageType,
    decode_grey,
    extract_lamps,
    sensor_views,
)

__all__ = [
    "DECODE_REL",
    "LampReading",
    "RowTimeEstimate",
    "calibrate_row_time",
    "estimate_row_time",
    "measure_frame",
    "search_range",
]

#: The decode's own relative frequency error allowed for on top of the row-time error.
DECODE_REL = 0.01
#: Default and smallest default search range of the initial row time's relative error.
DEFAULT_MAX_ERROR = 0.2
MIN_DEFAULT_MAX_ERROR = 0.02
#: A stripe edge is located to about this many rows (the frequency-resolution floor).
EDGE_ROWS = 0.5
#: The pipeline searches PWM frequencies in 0.8 x lowest .. 1.25 x highest expected one
#: (server.vision.extract_lamps, ``expected``).
_BAND_LO, _BAND_HI = 0.8, 1.25


@dataclass
class LampReading:
    """One lamp of one frame, as measured at the nominal row time, and what became of it."""

    frame: int
    center_px: tuple[float, float]
    decode_score: float
    frequency_hz: float | None = None
    period_rows: float | None = None
    periods: float | None = None
    registered_hz: float | None = None
    ratio: float | None = None
    row_time_s: float | None = None
    weight: float = 0.0
    reason: str | None = None

    @property
    def used(self) -> bool:
        return self.reason is None and self.row_time_s is not None

    @property
    def span_rows(self) -> float | None:
        if self.period_rows is None or self.periods is None:
            return None
        return self.period_rows * self.periods

    def report(self) -> RowTimeLamp:
        """The reading as answered (the decode score to 4 places)."""
        return RowTimeLamp(
            frame=self.frame,
            center_px=[float(self.center_px[0]), float(self.center_px[1])],
            decode_score=round(float(self.decode_score), 4),
            measured_frequency_hz=self.frequency_hz,
            registered_frequency_hz=self.registered_hz,
            ratio=self.ratio,
            row_time_s=self.row_time_s,
            periods=self.periods,
            span_rows=self.span_rows,
            weight=self.weight,
            used=self.used,
            reason=self.reason,
        )


@dataclass(frozen=True)
class RowTimeEstimate:
    row_time_s: float
    standard_error_s: float
    spread_standard_error_s: float | None
    resolution_floor_s: float
    lamps_used: int


def search_range(frequencies: Sequence[float], max_error: float | None) -> float:
    """The relative row-time error the search allows for; refuses ambiguous sets (see the
    module docstring)."""
    freqs = sorted(set(frequencies))
    gaps = [(math.log(b / a), a, b) for a, b in itertools.pairwise(freqs)]
    if not gaps:
        limit = math.inf
        pair = None
    else:
        gap, a, b = min(gaps)
        # Nearest-ratio matching holds while ln(1 + r) + ln(1 + DECODE_REL) < gap / 2.
        limit = math.exp(gap / 2.0 - math.log1p(DECODE_REL)) - 1.0
        pair = (a, b)
    if max_error is not None:
        if max_error >= limit:
            assert pair is not None
            a, b = pair
            raise CalibrationRejected(
                f"The registered frequencies {a:g} Hz and {b:g} Hz are in the ratio "
                f"{b / a:.3f}: with the row time off by up to {max_error:.0%}, one can be read "
                f"as the other, so the lamps cannot be told apart. Allow at most "
                f"max_error {max(limit, 0.0):.3f}, or use lamps further apart in frequency.",
                reasons=["ambiguous-frequencies"],
                frequencies_hz=freqs,
            )
        return max_error
    if limit < MIN_DEFAULT_MAX_ERROR:
        assert pair is not None
        a, b = pair
        raise CalibrationRejected(
            f"The registered frequencies {a:g} Hz and {b:g} Hz are only "
            f"{(b / a - 1):.1%} apart: a row-time error of more than {max(limit, 0.0):.2%} would "
            "match lamps to the wrong frequency. Give max_error (the largest error the initial "
            "row time may have) if it is that good, or use frequencies_hz further apart.",
            reasons=["ambiguous-frequencies"],
            frequencies_hz=freqs,
        )
    return min(DEFAULT_MAX_ERROR, limit)


def _median(values: Sequence[float]) -> float:
    return float(np.median(np.asarray(values, dtype=float)))


def estimate_row_time(
    readings: Sequence[LampReading],
    frequencies: Sequence[float],
    initial_row_time_s: float,
    max_error: float,
    outlier_tolerance: float,
) -> RowTimeEstimate | None:
    """Match, filter and combine ``readings`` in place (their ``reason`` says what became of
    each); ``None`` when no lamp is left."""
    freqs = np.asarray(sorted(set(frequencies)), dtype=float)
    limit = math.log1p(max_error) + math.log1p(DECODE_REL)
    for r in readings:
        if r.frequency_hz is None or r.reason is not None:
            r.reason = r.reason or "no-signal"
            continue
        logs = np.abs(np.log(r.frequency_hz / freqs))
        k = int(np.argmin(logs))
        r.registered_hz = float(freqs[k])
        r.ratio = r.frequency_hz / r.registered_hz
        r.row_time_s = initial_row_time_s * r.ratio
        if logs[k] > limit:
            r.reason = "out-of-range"
    # Every lamp of a frame shares its row time, then every frame the camera's.
    frames = sorted({r.frame for r in readings})
    for f in frames:
        mine = [r for r in readings if r.frame == f and r.reason is None]
        if len(mine) >= 2:
            med = _median([r.ratio for r in mine if r.ratio is not None])
            for r in mine:
                assert r.ratio is not None
                if abs(r.ratio / med - 1.0) > outlier_tolerance:
                    r.reason = "frame-outlier"
    live = [r for r in readings if r.reason is None]
    if len(live) >= 2:
        med = _median([r.ratio for r in live if r.ratio is not None])
        for r in live:
            assert r.ratio is not None
            if abs(r.ratio / med - 1.0) > outlier_tolerance:
                r.reason = "outlier"
    used = [r for r in readings if r.used]
    if not used:
        return None
    for r in used:
        r.weight = max(float(r.decode_score), 1e-3) * float(r.periods or 1.0)
    x = np.asarray([r.row_time_s for r in used], dtype=float)
    w = np.asarray([r.weight for r in used], dtype=float)
    mean = float(np.sum(w * x) / np.sum(w))
    n_eff = float(np.sum(w) ** 2 / np.sum(w * w))
    spread = None
    if len(used) >= 2 and n_eff > 1.0 + 1e-9:
        var = float(np.sum(w * (x - mean) ** 2) / np.sum(w))
        spread = math.sqrt(var / (n_eff - 1.0))
    # Each lamp's resolution: its span of rows located to about EDGE_ROWS at either end.
    inv_var = sum(
        (max(r.span_rows or 1.0, 1.0) / (float(rt) * EDGE_ROWS)) ** 2
        for rt, r in zip(x, used, strict=True)
    )
    floor = 1.0 / math.sqrt(float(inv_var))
    se = max(floor, spread or 0.0)
    return RowTimeEstimate(mean, se, spread, floor, len(used))


# --------------------------------------------------------------------------- the service


def _size_check(cam: CameraProfile, index: int) -> Callable[[ImageInfo], None]:
    """Refuses, from the header, a frame that is neither the profile's size nor that turned."""

    def check(info: ImageInfo) -> None:
        w, h = info.width, info.height
        if (w, h) not in ((cam.width, cam.height), (cam.height, cam.width)):
            raise _wrong_size(w, h, cam, index)

    return check


def _wrong_size(w: int, h: int, cam: CameraProfile, index: int) -> ValidationFailed:
    return ValidationFailed(
        f"image {index} is {w}x{h}; camera '{cam.camera_id}' is {cam.width}x{cam.height} "
        "(or that turned by 90°).",
        errors=[{"loc": ["body", "image", index], "msg": "wrong size", "type": "image_size"}],
    )


def _decode(
    data: bytes, index: int, filename: str | None, settings: Settings, cam: CameraProfile
) -> np.ndarray:
    name = f"image {index}" + (f" ({filename})" if filename else "")
    try:
        return decode_grey(
            data,
            max_bytes=settings.max_image_bytes,
            max_pixels=settings.max_image_pixels,
            max_scans=settings.max_jpeg_scans,
            check=_size_check(cam, index),
        )
    except (ImageTooLarge, TooManyPixels) as exc:
        raise PayloadTooLarge(f"{name}: {exc}") from None
    except (UnsupportedImageType, NotAnImage) as exc:
        raise UnsupportedMediaType(f"{name}: {exc}; send JPEG, PNG or WebP.") from None
    except ImageError as exc:
        raise ValidationFailed(
            f"{name} cannot be decoded: {exc}",
            errors=[{"loc": ["body", "image", index], "msg": str(exc), "type": "image"}],
        ) from None


def _registered(
    session: Session, request: RowTimeRequest
) -> tuple[list[float], list[dict[str, Any]]]:
    """The known frequencies and the ``expected`` signals for the pipeline."""
    if request.frequencies_hz is not None:
        freqs = sorted(set(request.frequencies_hz))
        return freqs, [{"scheme": "pwm", "frequency_hz": f, "duty": 0.5} for f in freqs]
    assert request.building_id is not None
    building = buildings.get_building(session, request.building_id)
    signals: dict[float, dict[str, Any]] = {}
    for lamp in LampRepository(session).all_for_building(building.id):
        if lamp.modulation_scheme == "pwm" and lamp.pwm_frequency_hz:
            f = float(lamp.pwm_frequency_hz)
            duty = float(lamp.pwm_duty) if lamp.pwm_duty is not None else 0.5
            signals.setdefault(f, {"scheme": "pwm", "frequency_hz": f, "duty": duty})
    if not signals:
        raise ValidationFailed(
            f"Building '{request.building_id}' has no PWM lamps: their registered frequencies are "
            "what the row time is measured against (or give frequencies_hz).",
            errors=[
                {
                    "loc": ["body", "meta", "building_id"],
                    "msg": "no PWM lamps",
                    "type": "no_pwm_lamps",
                }
            ],
        )
    return sorted(signals), list(signals.values())


def _expected(signals: list[dict[str, Any]], freqs: list[float], r: float) -> list[dict]:
    """The registered signals, plus band markers when the search range is wider than the
    pipeline's default PWM band (only the band's ends are taken from the markers)."""
    out = list(signals)
    spread = (1.0 + r) * (1.0 + DECODE_REL)
    lo, hi = min(freqs) / spread, max(freqs) * spread
    if lo < _BAND_LO * min(freqs):
        out.append({"scheme": "pwm", "frequency_hz": lo / _BAND_LO, "duty": 0.5})
    if hi > _BAND_HI * max(freqs):
        out.append({"scheme": "pwm", "frequency_hz": hi / _BAND_HI, "duty": 0.5})
    return out


def measure_frame(
    grey: np.ndarray,
    cam: CameraProfile,
    index: int,
    row_time_s: float,
    expected: list[dict[str, Any]],
) -> tuple[list[LampReading], bool]:
    """The frame's lamps at the nominal row time, in the sensor grid (frame path rules)."""
    h, w = grey.shape
    turned = (w, h) == (cam.height, cam.width) and cam.width != cam.height
    if not turned and (w, h) != (cam.width, cam.height):
        raise _wrong_size(w, h, cam, index)
    for _turn, sensor in sensor_views(grey, turned):
        found = extract_lamps(
            sensor, row_time_s=row_time_s, exposure_s=cam.exposure_s, expected=expected
        )
        del sensor
        if any(isinstance(lamp.signal, PwmSignal) for lamp in found.lamps):
            break
    readings = []
    for lamp in found.lamps:
        sig = lamp.signal
        r = LampReading(index, lamp.center_px, float(lamp.decode_score))
        if isinstance(sig, PwmSignal) and sig.frequency_hz > 0 and lamp.decode_score > 0:
            r.frequency_hz = float(sig.frequency_hz)
            r.period_rows = float(sig.period_rows)
            r.periods = float(sig.n_periods)
        else:
            r.reason = "no-signal"
        readings.append(r)
    return readings, turned


def _reasons(readings: Sequence[LampReading], max_error: float) -> list[str]:
    if not readings:
        return ["no lamp was found in any frame"]
    out = []
    kinds = {r.reason for r in readings}
    if kinds == {"no-signal"}:
        out.append("no lamp's PWM signal could be read")
    if "out-of-range" in kinds:
        out.append(
            f"some decoded frequencies are more than {max_error:.1%} from every registered one: "
            "the initial row time may be further off (raise max_error), or these are not the "
            "registered lamps"
        )
    if kinds & {"frame-outlier", "outlier"}:
        out.append("the decoded lamps disagree on the row time by more than outlier_tolerance")
    return out or ["no lamp could be used"]


def _initial_row_time(cam: CameraProfile, request: RowTimeRequest) -> float:
    """The nominal row time the frames are decoded at: the request's, else the profile's."""
    initial = (
        request.initial_row_time_s if request.initial_row_time_s is not None else cam.row_time_s
    )
    if initial is None:
        why = "has no row_time_s"
    elif not 1e-8 <= initial <= 0.01:
        why = f"has row_time_s {initial:g} s, outside 1e-8..0.01 s"
    else:
        return initial
    raise ValidationFailed(
        f"Camera '{cam.camera_id}' {why}: give initial_row_time_s, the nominal row time the "
        "frames are decoded at.",
        errors=[
            {
                "loc": ["body", "meta", "initial_row_time_s"],
                "msg": "required",
                "type": "missing",
            }
        ],
    )


def _measure_all(
    settings: Settings,
    cam: CameraProfile,
    images: Sequence[tuple[str | None, BinaryIO]],
    initial: float,
    expected: list[dict[str, Any]],
    client_present: ClientPresent,
) -> tuple[list[LampReading], list[RowTimeFrame]]:
    """Every upload's lamps at the nominal row time, read, decoded and dropped one at a time."""
    readings: list[LampReading] = []
    frames: list[RowTimeFrame] = []
    for i, (filename, file) in enumerate(images):
        abandon_if_gone(client_present, "row-time", "before-image")
        data = file.read(settings.max_image_bytes + 1)
        if len(data) > settings.max_image_bytes:
            raise PayloadTooLarge(f"image {i} exceeds {settings.max_image_bytes} bytes.")
        grey = _decode(data, i, filename, settings, cam)
        del data
        h, w = grey.shape
        mine, turned = measure_frame(grey, cam, i, initial, expected)
        del grey
        readings.extend(mine)
        frames.append(
            RowTimeFrame(
                index=i,
                filename=filename,
                width=w,
                height=h,
                turned=turned,
                lamps_found=len(mine),
                lamps_decoded=sum(r.frequency_hz is not None for r in mine),
            )
        )
    return readings, frames


def _count_used(frames: Sequence[RowTimeFrame], readings: Sequence[LampReading]) -> None:
    """Each frame's lamps used by the estimate, and their median ratio."""
    for fr in frames:
        used = [r.ratio for r in readings if r.frame == fr.index and r.used]
        fr.lamps_used = len(used)
        fr.median_ratio = _median(used) if used else None  # type: ignore[arg-type]


def calibrate_row_time(
    session: Session,
    settings: Settings,
    cam: CameraProfile,
    request: RowTimeRequest,
    images: Sequence[tuple[str | None, BinaryIO]],
    *,
    client_present: ClientPresent = always_present,
) -> RowTimeResult:
    """Estimate ``cam``'s row time from ``(filename, file)`` uploads, read one at a time; store
    it unless ``request.apply`` is false. A client that has left (``client_present``,
    :mod:`server.services.abandon`) gets no further image read."""
    initial = _initial_row_time(cam, request)
    freqs, signals = _registered(session, request)
    max_error = search_range(freqs, request.max_error)
    expected = _expected(signals, freqs, max_error)
    readings, frames = _measure_all(settings, cam, images, initial, expected, client_present)
    est = estimate_row_time(readings, freqs, initial, max_error, request.outlier_tolerance)
    _count_used(frames, readings)
    lamps = [r.report() for r in readings]
    if est is None:
        reasons = _reasons(readings, max_error)
        raise CalibrationRejected(
            "No lamp could measure the row time: " + "; ".join(reasons) + ".",
            reasons=reasons,
            lamps=[dataclasses.asdict(r) for r in lamps],
            frames=[dataclasses.asdict(fr) for fr in frames],
            frequencies_hz=freqs,
        )
    if not (math.isfinite(est.row_time_s) and math.isfinite(est.standard_error_s)):
        raise CalibrationRejected(
            "The lamps gave no finite row time.",
            reasons=["not-finite"],
            frames=[dataclasses.asdict(fr) for fr in frames],
        )
    previous = {"row_time_s": cam.row_time_s}
    if request.apply:
        cam.row_time_s = est.row_time_s
        session.flush()
    return RowTimeResult(
        camera_id=cam.camera_id,
        row_time_s=est.row_time_s,
        standard_error_s=est.standard_error_s,
        relative_standard_error=est.standard_error_s / est.row_time_s,
        spread_standard_error_s=est.spread_standard_error_s,
        resolution_floor_s=est.resolution_floor_s,
        initial_row_time_s=initial,
        relative_change=est.row_time_s / initial - 1.0,
        frequencies_hz=freqs,
        max_error=max_error,
        lamps_used=est.lamps_used,
        frames_used=sum(1 for fr in frames if fr.lamps_used),
        lamps=lamps,
        frames=frames,
        previous=previous,
        applied=request.apply,
        version=cam.version,
        calibrated_at=utcnow(),
    )
