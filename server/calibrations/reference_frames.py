"""Chen reference observations from an uploaded frame (``POST …/lamps/{lamp_id}/references``,
multipart ``image`` + ``meta``).

The frame runs through the frame pipeline as on ``/v1/locate/frame`` (the same decode limits;
a frame stored turned by 90° is turned back to the profile's sensor grid first, so the
features are in the same pixel frame as the JSON form's and as every fix). The lamp taken is
the one whose decoded signal is this lamp's (ITF code, or PWM frequency and duty within the
identification tolerances); failing that, the single lamp in view when its signal could not
be read. Its outline centre and its beacon become the reference's ``center_px`` and
``beacon_px``, stored exactly as the JSON form stores them
(:func:`server.calibrations.service.add_reference`). A frame in which the lamp, or its beacon,
is not found is refused with ``422 undecodable-frame`` saying which. A client that leaves
gets no further work, as on the frame route (:mod:`server.services.abandon`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from sqlalchemy.orm import Session

from server.calibrations import service
from server.calibrations.domain import FrameReference
from server.cameras import service as cameras
from server.db.models import Building, CameraProfile, Lamp, ReferenceObservation
from server.db.repositories import LampRepository
from server.errors import (
    AmbiguousLamp,
    PayloadTooLarge,
    UndecodableFrame,
    UnsupportedMediaType,
    ValidationFailed,
)
from server.services.abandon import ClientPresent, abandon_if_gone, always_present, during
from server.settings import Settings
from server.vision import (
    ImageError,
    ImageTooLarge,
    ItfSignal,
    LampFeatures,
    NotAnImage,
    PwmSignal,
    TooManyPixels,
    UnsupportedImageType,
    decode_grey,
    extract_lamps,
    sensor_views,
)

__all__ = ["add_reference_from_frame", "signal_matches"]


def _image_problem(exc: ImageError) -> Exception:
    if isinstance(exc, ImageTooLarge | TooManyPixels):
        return PayloadTooLarge(str(exc))
    if isinstance(exc, UnsupportedImageType | NotAnImage):
        return UnsupportedMediaType(f"{exc}; send a JPEG, PNG or WebP frame.")
    return UndecodableFrame(f"The image cannot be decoded: {exc}")


def signal_matches(signal: Any, lamp: Lamp, freq_tol_rel: float, duty_tol: float) -> bool:
    """Whether a decoded signal is ``lamp``'s registered one."""
    if isinstance(signal, ItfSignal):
        return lamp.modulation_scheme == "itf" and signal.code == lamp.itf_code
    if isinstance(signal, PwmSignal):
        if lamp.modulation_scheme != "pwm" or not lamp.pwm_frequency_hz:
            return False
        if abs(signal.frequency_hz / lamp.pwm_frequency_hz - 1.0) > freq_tol_rel:
            return False
        return lamp.pwm_duty is None or abs(signal.duty - lamp.pwm_duty) <= duty_tol
    return False


def _describe(signal: Any) -> str:
    if isinstance(signal, ItfSignal):
        return f"ITF code {signal.code}"
    if isinstance(signal, PwmSignal):
        return f"PWM {signal.frequency_hz:.0f} Hz duty {signal.duty:.2f}"
    return "an unreadable signal"


def _pick(
    lamps: Sequence[LampFeatures], lamp: Lamp, settings: Settings
) -> tuple[LampFeatures | None, str]:
    """The lamp of the frame that is ``lamp``, or None and why not."""
    tol = (settings.pwm_frequency_tolerance_rel, settings.pwm_duty_tolerance)
    mine = [f for f in lamps if signal_matches(f.signal, lamp, *tol)]
    if len(mine) > 1:
        where = ", ".join(f"({f.center_px[0]:.0f}, {f.center_px[1]:.0f})" for f in mine)
        raise AmbiguousLamp(
            f"{len(mine)} lamps in the frame send lamp '{lamp.lamp_id}'s signal (at {where}); "
            "frame the reference so that only one of them is in view."
        )
    if mine:
        return mine[0], ""
    if not lamps:
        return None, "No lamp was found in the frame."
    if len(lamps) == 1 and lamps[0].signal is None:
        return lamps[0], ""
    seen = "; ".join(
        f"{_describe(f.signal)} at ({f.center_px[0]:.0f}, {f.center_px[1]:.0f})" for f in lamps
    )
    return None, (
        f"Lamp '{lamp.lamp_id}' ({_describe_registered(lamp)}) is not in the frame: it shows "
        f"{len(lamps)} lamp(s), {seen}."
    )


def _describe_registered(lamp: Lamp) -> str:
    if lamp.modulation_scheme == "itf":
        return f"ITF code {lamp.itf_code}"
    return f"PWM {lamp.pwm_frequency_hz:g} Hz"


def _frame_size(w: int, h: int, cam: CameraProfile) -> bool:
    """Whether a ``w`` x ``h`` frame was stored turned by 90°; refuses any other size."""
    turned = (w, h) == (cam.height, cam.width) and cam.width != cam.height
    if not turned and (w, h) != (cam.width, cam.height):
        raise ValidationFailed(
            f"The frame is {w}x{h} but camera '{cam.camera_id}' is {cam.width}x{cam.height} "
            "(or that turned by 90°).",
            errors=[{"loc": ["body", "image"], "msg": "wrong size", "type": "image_size"}],
        )
    return turned


def add_reference_from_frame(
    session: Session,
    settings: Settings,
    building: Building,
    lamp: Lamp,
    meta: FrameReference,
    image: bytes,
    *,
    client_present: ClientPresent = always_present,
) -> ReferenceObservation:
    """Measure ``lamp``'s reference in ``image`` and store it (see the module notes); a
    client that has left (``client_present``) gets ``ClientGone`` before the decode, before
    the vision, between the two turns and before each candidate lamp."""
    abandon_if_gone(client_present, "reference", "before-decode")
    cam = cameras.get_camera(session, meta.camera_id)
    if cam.row_time_s is None:
        raise ValidationFailed(
            f"Camera '{cam.camera_id}' has no row_time_s; without it the stripes that identify "
            "the lamp cannot be decoded."
        )
    try:
        grey = decode_grey(
            image,
            max_bytes=settings.max_image_bytes,
            max_pixels=settings.max_image_pixels,
            max_scans=settings.max_jpeg_scans,
            # From the header: a frame of the wrong size costs no decode.
            check=lambda info: _frame_size(info.width, info.height, cam),
        )
    except ImageError as exc:
        raise _image_problem(exc) from None
    abandon_if_gone(client_present, "reference", "before-vision")
    h, w = grey.shape
    turned = _frame_size(w, h, cam)
    # What the pipeline uses of the registered lamps: signals and beacon geometry.
    expected = [
        {"modulation": row.modulation, "diameter_m": row.diameter_m, "beacon": row.beacon}
        for row in LampRepository(session).all_for_building(building.id)
    ]
    # As on the frame path: a turned frame is turned back to the sensor grid (clockwise
    # storage first); if the lamp is not found that way, the other turn is tried.
    found: LampFeatures | None = None
    why = ""
    checkpoint = during(client_present, "reference", "during-vision")
    for n, (_turn, sensor) in enumerate(sensor_views(grey, turned)):
        if n:
            abandon_if_gone(client_present, "reference", "between-turns")
        features = extract_lamps(
            sensor,
            row_time_s=cam.row_time_s,
            exposure_s=cam.exposure_s,
            expected=expected,
            checkpoint=checkpoint,
        )
        del sensor
        found, why = _pick(features.lamps, lamp, settings)
        if found is not None:
            break
    del grey
    if found is None:
        raise UndecodableFrame(why, lamp_id=lamp.lamp_id)
    at = f"({found.center_px[0]:.1f}, {found.center_px[1]:.1f})"
    if "cut-by-edge" in found.flags:
        raise UndecodableFrame(
            f"Lamp '{lamp.lamp_id}' at {at} is cut by the frame edge: its centre cannot be "
            "measured; frame the whole lamp.",
            lamp_id=lamp.lamp_id,
        )
    if found.beacon_px is None:
        raise UndecodableFrame(
            f"Lamp '{lamp.lamp_id}' was found at {at}, but not its beacon: Chen's reference "
            "needs both (check the lamp's registered beacon, and that the beacon is in view "
            "and not saturated into the lamp).",
            lamp_id=lamp.lamp_id,
            center_px=[float(found.center_px[0]), float(found.center_px[1])],
        )
    spec = meta.measured(
        (float(found.center_px[0]), float(found.center_px[1])),
        (float(found.beacon_px[0]), float(found.beacon_px[1])),
    )
    return service.add_reference(session, building, lamp, spec)
