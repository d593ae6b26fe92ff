"""``POST /v1/locate/frame``: decode the upload, find and identify the lamps, then locate.

The frame's features are turned into the same observations a phone would send to
``/v1/locate``, echoed back as ``features`` so that re-submitting them gives the same fix.

Orientation, intrinsics and the echoed features always refer to the camera profile's sensor
frame. A frame whose stored size is the profile's size transposed was stored turned by 90°
(DESIGN section 3): it is turned back to the sensor grid before the lamps are measured, and the
response says so with the ``frame-turned-90`` flag.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from sqlalchemy.orm import Session

from server.api import schemas
from server.errors import (
    AmbiguousLamp,
    PayloadTooLarge,
    UndecodableFrame,
    UnknownLamp,
    UnsupportedMediaType,
    ValidationFailed,
)
from server.services import admin
from server.services import locate as locate_service
from server.services.cache import BuildingSnapshot, LampCache
from server.services.identify import Tolerances, identify, load_snapshot
from server.settings import Settings
from server.vision import (
    ImageError,
    ImageTooLarge,
    LampFeatures,
    NotAnImage,
    TooManyPixels,
    UnsupportedImageType,
    decode_grey,
    extract_lamps,
    sensor_views,
)


@dataclass(frozen=True)
class CameraProfile:
    """The profile fields the frame path needs beyond the intrinsics."""

    width: int
    height: int
    rolling_axis: str
    row_time_s: float | None
    exposure_s: float | None


def resolve_camera(session: Session, meta: schemas.FrameMeta) -> CameraProfile:
    src: Any = (
        meta.camera if meta.camera is not None else admin.get_camera(session, meta.camera_id or "")
    )
    return CameraProfile(
        width=src.width,
        height=src.height,
        rolling_axis=src.rolling_axis,
        row_time_s=src.row_time_s,
        exposure_s=src.exposure_s,
    )


def _image_problem(exc: ImageError) -> Exception:
    if isinstance(exc, ImageTooLarge | TooManyPixels):
        return PayloadTooLarge(str(exc))
    if isinstance(exc, UnsupportedImageType | NotAnImage):
        return UnsupportedMediaType(f"{exc}; send a JPEG, PNG or WebP frame.")
    return UndecodableFrame(f"The image cannot be decoded: {exc}")


def _expected_signals(snap: BuildingSnapshot) -> list[Mapping[str, object]]:
    return [lamp.modulation for lamp in snap.lamps.values() if lamp.modulation]


def _observation(lamp: LampFeatures, lamp_id: str | None) -> dict[str, Any] | None:
    """A /v1/locate observation from one lamp the pipeline found."""
    if lamp.signal is None and lamp_id is None:
        return None
    obs: dict[str, Any] = {
        "center_px": list(lamp.center_px),
        "decode_score": round(float(lamp.decode_score), 4),
    }
    if lamp_id is not None:
        obs["lamp_id"] = lamp_id
    else:
        assert lamp.signal is not None
        sig = lamp.signal.as_dict()
        obs["signal"] = {
            k: v for k, v in sig.items() if k in ("scheme", "frequency_hz", "duty", "code")
        }
    # An outline cut by the frame edge says nothing about the lamp's size or shape.
    if lamp.ellipse is not None and "cut-by-edge" not in lamp.flags:
        e = lamp.ellipse
        obs["ellipse"] = {
            "center_px": list(e.center),
            "major_px": float(e.major_px),
            "minor_px": float(min(e.minor_px, e.major_px)),
            "angle_deg": float(e.angle_deg) % 180.0,
        }
    if lamp.beacon_px is not None:
        obs["beacon_px"] = list(lamp.beacon_px)
    return obs


def _known(snap: BuildingSnapshot, obs: dict[str, Any], tol: Tolerances) -> bool:
    """Whether a decoded signal names some lamp of the building; an ambiguous one does, and
    locate answers it with 409."""
    try:
        identify(snap, schemas.ObservationIn.model_validate(obs), tol)
    except UnknownLamp:
        return False
    except AmbiguousLamp:
        return True
    return True


def locate_frame(
    session: Session,
    cache: LampCache,
    settings: Settings,
    meta: schemas.FrameMeta,
    image: bytes,
    *,
    request_id: str,
    started: float,
) -> dict[str, Any]:
    t0 = time.perf_counter()
    try:
        grey = decode_grey(
            image, max_bytes=settings.max_image_bytes, max_pixels=settings.max_image_pixels
        )
    except ImageError as exc:
        raise _image_problem(exc) from None
    decode_ms = (time.perf_counter() - t0) * 1e3

    snap = load_snapshot(session, cache, meta.building_id)
    camera = resolve_camera(session, meta)
    if camera.row_time_s is None:
        raise ValidationFailed(
            "The camera profile has no row_time_s; without it the stripes cannot be decoded."
        )
    h, w = grey.shape
    turned = (w, h) == (camera.height, camera.width) and camera.width != camera.height
    if not turned and (w, h) != (camera.width, camera.height):
        raise ValidationFailed(
            f"The frame is {w}x{h} but camera '{meta.camera_id or 'inline'}' is "
            f"{camera.width}x{camera.height} (or that turned by 90°)."
        )
    tol = Tolerances(settings.pwm_frequency_tolerance_rel, settings.pwm_duty_tolerance)
    t1 = time.perf_counter()
    # Turned frames are read in the sensor grid (server.vision.turn); if nothing decodes the
    # likelier way, the other turn is tried.
    for turn, sensor in sensor_views(grey, turned):  # noqa: B007 - read after the loop
        found = extract_lamps(
            sensor,
            row_time_s=camera.row_time_s,
            exposure_s=camera.exposure_s,
            rolling_axis=meta.rolling_axis,
            expected=_expected_signals(snap),
        )
        del sensor
        if any(lamp.signal is not None for lamp in found.lamps):
            break
    vision_ms = (time.perf_counter() - t1) * 1e3
    del grey

    flags = [f for f in found.flags if f != "no-lamp"]
    if turned:
        flags.append("frame-turned-90" if turn == "ccw" else "frame-turned-90-ccw")
    expected_axis = meta.rolling_axis or camera.rolling_axis
    if found.rolling_axis is not None and found.rolling_axis != expected_axis:
        flags.append(f"rolling-axis-detected:{found.rolling_axis}")
    hint = meta.lamp_hint if len(found.lamps) == 1 else None
    observations = []
    unknown = []
    for lamp in found.lamps:
        obs = _observation(lamp, hint)
        if obs is None:
            continue
        if _known(snap, obs, tol):
            observations.append(obs)
        else:
            unknown.append(obs)
    if not observations:
        if unknown:
            sigs = ", ".join(_describe(o["signal"]) for o in unknown)
            raise UnknownLamp(
                f"Decoded {sigs}, which no lamp of building '{meta.building_id}' sends."
            )
        detail = (
            "No lamp found in the frame." if not found.lamps else "No lamp's signal could be read."
        )
        raise UndecodableFrame(detail, lamps_found=len(found.lamps))
    if meta.rss is not None and len(observations) == 1:
        # One photodiode sees every lamp at once: its reading belongs to a lamp only when alone.
        observations[0]["rss"] = meta.rss

    request_body = {
        **meta.model_dump(
            mode="json", exclude_none=True, exclude={"rss", "lamp_hint", "rolling_axis"}
        ),
        "observations": observations,
    }
    body = schemas.LocateRequest.model_validate(request_body)
    out = locate_service.locate(
        session,
        cache,
        settings,
        body,
        request_id=request_id,
        started=started,
        extra_timing={"decode": decode_ms, "vision": vision_ms},
        features=request_body,
    )
    out["quality_flags"] = [*flags, *out["quality_flags"]]
    return out


def _describe(sig: dict[str, Any]) -> str:
    if sig["scheme"] == "itf":
        return f"ITF code {sig['code']}"
    duty = sig.get("duty")
    return f"PWM {sig['frequency_hz']:.0f} Hz" + (f" duty {duty:.2f}" if duty is not None else "")
