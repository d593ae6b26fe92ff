"""``POST /v1/locate/frame``: decode the upload, find and identify the lamps, then locate.

The frame's features are turned into the same observations a phone would send to
``/v1/locate``, echoed back as ``features`` so that re-submitting them gives the same fix.

Orientation, intrinsics and the echoed features always refer to the camera profile's sensor
frame. A frame whose stored size is the profile's size transposed was stored turned by 90°
(docs/conventions.md#frames-stored-turned-by-90-degrees): it is turned back to the sensor grid
before the lamps are measured, and the response says so with the ``frame-turned-90`` flag and
which way it was stored with ``frame-turned-90-cw`` or ``frame-turned-90-ccw``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from sqlalchemy.orm import Session

from server.api import schemas
from server.cameras.domain import camera_intrinsics
from server.errors import (
    PayloadTooLarge,
    UndecodableFrame,
    UnknownLamp,
    UnsupportedMediaType,
    ValidationFailed,
)
from server.positioning.projection import undistort_observation
from server.positioning.types import CameraIntrinsics, Ellipse, Observation
from server.services import locate as locate_service
from server.services.abandon import ClientPresent, abandon_if_gone, always_present, during
from server.services.association import (
    OPTION_WINDOW,
    Association,
    Detection,
    associate,
    candidates,
)
from server.services.cache import BuildingSnapshot, LampCache, StoredCamera
from server.services.identify import Tolerances, load_for_locate, signal_disagrees
from server.settings import Settings
from server.vision import (
    ImageError,
    ImageInfo,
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


def resolve_camera(meta: schemas.FrameMeta, stored: StoredCamera | None) -> CameraProfile:
    """The inline profile's fields, or the stored profile's as read with the building (from
    the cache when the locate inputs have not changed), never a read of its own."""
    if meta.camera is not None:
        cam = meta.camera
        return CameraProfile(
            cam.width, cam.height, cam.rolling_axis, cam.row_time_s, cam.exposure_s
        )
    assert stored is not None  # FrameMeta names a stored profile when it has no inline one
    return CameraProfile(
        width=stored.intrinsics.width,
        height=stored.intrinsics.height,
        rolling_axis=stored.rolling_axis,
        row_time_s=stored.row_time_s,
        exposure_s=stored.exposure_s,
    )


def _check_size(info: ImageInfo, camera: CameraProfile, camera_id: str | None) -> None:
    """Refuse a frame whose header's size is not the profile's (or that turned by 90°), before
    any pixel is decoded: a wrong-size frame costs no decode."""
    w, h = info.width, info.height
    if (w, h) not in ((camera.width, camera.height), (camera.height, camera.width)):
        raise ValidationFailed(
            f"The frame is {w}x{h} but camera '{camera_id or 'inline'}' is "
            f"{camera.width}x{camera.height} (or that turned by 90°)."
        )


def _image_problem(exc: ImageError) -> Exception:
    if isinstance(exc, ImageTooLarge | TooManyPixels):
        return PayloadTooLarge(str(exc))
    if isinstance(exc, UnsupportedImageType | NotAnImage):
        return UnsupportedMediaType(f"{exc}; send a JPEG, PNG or WebP frame.")
    return UndecodableFrame(f"The image cannot be decoded: {exc}")


def _expected_signals(snap: BuildingSnapshot) -> list[Mapping[str, object]]:
    return [lamp.modulation for lamp in snap.lamps.values() if lamp.modulation]


#: Relative uncertainty of a camera profile's nominal row time: the nuisance range (three
#: sigmas) within which each registered PWM frequency is fitted when a lamp is identified.
#: Phones' nominal row times are within about 1 % (the row-time calibration measures it to
#: 0.2 %, see the README); a larger error moves every lamp's frequency alike, and
#: ``onelamp cameras row-time`` corrects it.
ROW_TIME_SIGMA = 0.01


def _signal_echo(lamp: LampFeatures) -> dict[str, Any] | None:
    if lamp.signal is None:
        return None
    sig = lamp.signal.as_dict()
    return {k: v for k, v in sig.items() if k in ("scheme", "frequency_hz", "duty", "code")}


def _observation(
    lamp: LampFeatures, lamp_id: str, snap: BuildingSnapshot, tol: Tolerances
) -> dict[str, Any]:
    """A /v1/locate observation of one lamp the frame shows (the lamp decided by
    association); the measured signal rides along when it would name that lamp by itself."""
    obs: dict[str, Any] = {
        "lamp_id": lamp_id,
        "center_px": list(lamp.center_px),
        "decode_score": round(float(lamp.decode_score), 4),
    }
    echo = _signal_echo(lamp)
    if echo is not None:
        probe = schemas.ObservationIn.model_validate({**obs, "signal": echo})
        if not signal_disagrees(snap, snap.lamps[lamp_id], probe, tol):
            obs["signal"] = echo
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
    sigma = cut_centre_sigma_px(lamp)
    if sigma is not None:
        obs["center_sigma_px"] = sigma
    return obs


def cut_centre_sigma_px(lamp: LampFeatures) -> float | None:
    """A lamp cut by the frame's edge: its visible part's centre may lie up to the lamp's
    radius from the lamp's, so that radius is two sigmas of it. None for a whole lamp.

    The lamp's size is the blob's larger side (the chord along the edge, the diameter when
    less than half is cut), or the outline fitted to the visible arc when larger, up to
    twice that side (an arc's fit can run away)."""
    if "cut-by-edge" not in lamp.flags:
        return None
    u0, v0, u1, v1 = lamp.bbox
    side = float(max(u1 - u0, v1 - v0))
    arc = float(lamp.ellipse.major_px) if lamp.ellipse is not None else 0.0
    size = max(side, min(arc, 2.0 * side))
    return round(max(size / 4.0, 0.5), 3)


def _detection(
    index: int,
    lamp: LampFeatures,
    snap: BuildingSnapshot,
    camera: CameraIntrinsics,
    level: int | None,
) -> Detection:
    """What association needs of one detected lamp (positions undistorted)."""
    ellipse = None
    if lamp.ellipse is not None and "cut-by-edge" not in lamp.flags:
        e = lamp.ellipse
        ellipse = Ellipse(
            center=np.asarray(e.center, dtype=float),
            major_px=float(e.major_px),
            minor_px=float(min(e.minor_px, e.major_px)),
            angle_rad=math.radians(float(e.angle_deg)),
        )
    observation = undistort_observation(
        Observation(
            center_px=np.asarray(lamp.center_px, dtype=float),
            ellipse=ellipse,
            beacon_px=None if lamp.beacon_px is None else np.asarray(lamp.beacon_px, dtype=float),
            center_sigma_px=cut_centre_sigma_px(lamp),
        ),
        camera,
    )
    identity = lamp.identity
    hypotheses = [(h.signal, h.log_likelihood) for h in identity.hypotheses]
    margin = identity.margin if identity.margin is not None else 0.0
    size = lamp.ellipse.minor_px if lamp.ellipse is not None else 0.0
    return Detection(
        index=index,
        observation=observation,
        # An unsure reading keeps every signal it was scored against (all that its reading
        # could be): short windows overstate their margins, and geometry decides.
        candidates=candidates(
            snap, hypotheses, level, OPTION_WINDOW if identity.identified else math.inf
        ),
        confident=identity.identified,
        evidence=float(lamp.decode_score) * min(margin, 50.0),
        size_px=float(size),
        reason=identity.reason,
        unlisted_cost=max([OPTION_WINDOW] + [hypotheses[0][1] - ll for _, ll in hypotheses[1:]]),
    )


def _decode_margin(lamp: LampFeatures) -> float | None:
    """How much likelier the detection's best reading is than the runner-up (nats), as the
    identification rule weighs it (docs/algorithms.md#identification); None when nothing
    was scored or no second registered signal competed (an unbounded margin)."""
    margin = lamp.identity.margin
    return round(float(margin), 3) if margin is not None and math.isfinite(margin) else None


def _unidentified(
    lamp: LampFeatures, reason: str, snap: BuildingSnapshot, level: int | None
) -> dict[str, Any]:
    """A detection the answer reports instead of solving with: where, why, what it may be."""
    hyps = [(h.signal, h.log_likelihood) for h in lamp.identity.hypotheses]
    plausible = candidates(snap, hyps, level)
    return {
        "center_px": [float(lamp.center_px[0]), float(lamp.center_px[1])],
        "reason": reason,
        "signal": _signal_echo(lamp),
        "decode_score": round(float(lamp.decode_score), 4),
        "decode_margin": _decode_margin(lamp),
        "candidates": [
            {"lamp_id": c.lamp_id, "log_likelihood_below_best": round(c.cost, 2)}
            for c in plausible[:5]
        ],
    }


def _frame_camera(meta: schemas.FrameMeta, stored: StoredCamera | None) -> CameraIntrinsics:
    if meta.camera is not None:
        return camera_intrinsics(**meta.camera.model_dump(mode="json"))
    assert stored is not None  # FrameMeta names a stored profile when it has no inline one
    return stored.intrinsics


def _associate(
    found_lamps: tuple[LampFeatures, ...],
    snap: BuildingSnapshot,
    meta: schemas.FrameMeta,
    camera: CameraIntrinsics,
) -> Association:
    """Which detection is which lamp (:mod:`server.services.association`); a lamp hint
    names the frame's only lamp."""
    if meta.lamp_hint is not None and len(found_lamps) == 1:
        if meta.lamp_hint not in snap.lamps:
            raise UnknownLamp(f"Lamp '{meta.lamp_hint}' is not in building '{snap.building_id}'.")
        return Association(((0, meta.lamp_hint),), ())
    detections = [
        _detection(i, lamp, snap, camera, meta.level) for i, lamp in enumerate(found_lamps)
    ]
    return associate(
        detections,
        snap,
        camera,
        locate_service.orientation_matrix(meta.orientation),
        locate_service.input_sigmas(meta.sigmas),
    )


def _no_lamp_problem(
    found_lamps: tuple[LampFeatures, ...], unidentified: list[dict[str, Any]], building_id: str
) -> Exception:
    """The 422 (or 404) for a frame in which no lamp could be identified, saying why."""
    if not found_lamps:
        return UndecodableFrame("No lamp found in the frame.", lamps_found=0)
    decoded = [u for u in unidentified if u["signal"] is not None]
    if not decoded:
        return UndecodableFrame(
            "No lamp's signal could be read.",
            lamps_found=len(found_lamps),
            unidentified=unidentified,
        )
    if all(not u["candidates"] for u in decoded):
        sigs = ", ".join(_describe(u["signal"]) for u in decoded)
        return UnknownLamp(
            f"Decoded {sigs}, which no lamp of building '{building_id}' sends.",
            unidentified=unidentified,
        )
    reasons = ", ".join(sorted({u["reason"] for u in unidentified}))
    return UndecodableFrame(
        f"{len(found_lamps)} lamp(s) found, none identified with confidence ({reasons}); "
        "send a lamp_hint or a sharper frame.",
        lamps_found=len(found_lamps),
        unidentified=unidentified,
    )


@dataclass(frozen=True)
class FrameFeatures:
    """What the frame pipeline read of one frame: the ``/v1/locate`` observations of the lamps
    it identified, the detections it could not use, its flags, each identified lamp's decode
    margin and its timings (ms)."""

    observations: list[dict[str, Any]]
    unidentified: list[dict[str, Any]]
    flags: list[str]
    decode_ms: float
    vision_ms: float
    margins: dict[str, float | None]


def frame_features(
    session: Session,
    cache: LampCache,
    settings: Settings,
    meta: schemas.FrameMeta,
    image: bytes,
    *,
    locate_inputs_epoch: int | None = None,
    client_present: ClientPresent = always_present,
    path: str = "frame",
) -> FrameFeatures:
    """Decode ``image``, find its lamps and identify them (docs/algorithms.md#frame-pipeline);
    the problem of ``/v1/locate/frame`` when no lamp is identified.

    ``locate_inputs_epoch`` as for /v1/locate (the building and camera reads are skipped while
    it holds, :func:`load_for_locate`). ``client_present`` says whether the client still waits
    for the answer; it is asked between the stages (before the decode, before the vision,
    between the two turns of a turned frame, and inside the vision before each candidate
    lamp), and a client that left gets ``ClientGone`` instead of the rest of the work
    (:mod:`server.services.abandon`), counted under the route's ``path``. The decode, one
    call into the codec, runs to its end: it is bounded by bytes, pixels and scans
    (docs/api.md#request-bounds).
    """
    abandon_if_gone(client_present, path, "before-decode")
    snap, stored = load_for_locate(
        session, cache, meta.building_id, meta.camera_id, locate_inputs_epoch
    )
    intrinsics = _frame_camera(meta, stored)
    camera = resolve_camera(meta, stored)
    if camera.row_time_s is None:
        raise ValidationFailed(
            "The camera profile has no row_time_s; without it the stripes cannot be decoded."
        )
    t0 = time.perf_counter()
    try:
        grey = decode_grey(
            image,
            max_bytes=settings.max_image_bytes,
            max_pixels=settings.max_image_pixels,
            max_scans=settings.max_jpeg_scans,
            check=lambda info: _check_size(info, camera, meta.camera_id),
        )
    except ImageError as exc:
        raise _image_problem(exc) from None
    decode_ms = (time.perf_counter() - t0) * 1e3
    abandon_if_gone(client_present, path, "before-vision")
    h, w = grey.shape
    turned = (w, h) == (camera.height, camera.width) and camera.width != camera.height
    tol = Tolerances(settings.pwm_frequency_tolerance_rel, settings.pwm_duty_tolerance)
    t1 = time.perf_counter()
    checkpoint = during(client_present, path, "during-vision")
    # Turned frames are read in the sensor grid (server.vision.turn); if nothing decodes the
    # likelier way, the other turn is tried.
    for n, (turn, sensor) in enumerate(sensor_views(grey, turned)):  # noqa: B007 - read after
        if n:
            abandon_if_gone(client_present, path, "between-turns")
        found = extract_lamps(
            sensor,
            row_time_s=camera.row_time_s,
            exposure_s=camera.exposure_s,
            rolling_axis=meta.rolling_axis,
            expected=_expected_signals(snap),
            row_time_sigma=ROW_TIME_SIGMA,
            checkpoint=checkpoint,
        )
        del sensor
        if any(lamp.signal is not None for lamp in found.lamps):
            break
    vision_ms = (time.perf_counter() - t1) * 1e3
    del grey

    flags = [f for f in found.flags if f != "no-lamp"]
    if turned:
        # Which way it was stored (it is turned back the other way); the bare flag, once only
        # the clockwise case's, now marks every turned frame, so its readers see both.
        flags += [
            "frame-turned-90",
            "frame-turned-90-cw" if turn == "ccw" else "frame-turned-90-ccw",
        ]
    expected_axis = meta.rolling_axis or camera.rolling_axis
    if found.rolling_axis is not None and found.rolling_axis != expected_axis:
        flags.append(f"rolling-axis-detected:{found.rolling_axis}")
    association = _associate(found.lamps, snap, meta, intrinsics)
    flags += association.flags
    observations = [
        _observation(found.lamps[i], lamp_id, snap, tol) for i, lamp_id in association.assigned
    ]
    unidentified = [
        _unidentified(found.lamps[i], reason, snap, meta.level)
        for i, reason in association.unassigned
    ]
    if not observations:
        raise _no_lamp_problem(found.lamps, unidentified, meta.building_id)
    margins = {lamp_id: _decode_margin(found.lamps[i]) for i, lamp_id in association.assigned}
    return FrameFeatures(observations, unidentified, flags, decode_ms, vision_ms, margins)


def locate_frame(
    session: Session,
    cache: LampCache,
    settings: Settings,
    meta: schemas.FrameMeta,
    image: bytes,
    *,
    request_id: str,
    started: float,
    locate_inputs_epoch: int | None = None,
    client_present: ClientPresent = always_present,
) -> dict[str, Any]:
    """Locate from one frame (see the module notes): :func:`frame_features`, then the
    ``/v1/locate`` service on them (a client that left before it gets ``ClientGone``)."""
    seen = frame_features(
        session,
        cache,
        settings,
        meta,
        image,
        locate_inputs_epoch=locate_inputs_epoch,
        client_present=client_present,
    )
    observations = seen.observations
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
    abandon_if_gone(client_present, "frame", "before-locate")
    out = locate_service.locate(
        session,
        cache,
        settings,
        body,
        request_id=request_id,
        started=started,
        extra_timing={"decode": seen.decode_ms, "vision": seen.vision_ms},
        features=request_body,
        locate_inputs_epoch=locate_inputs_epoch,
    )
    out["quality_flags"] = [*seen.flags, *out["quality_flags"]]
    for used in out["lamps"]:
        used["decode_margin"] = seen.margins.get(used["lamp_id"])
    out["unidentified"] = seen.unidentified
    return out


def _describe(sig: dict[str, Any]) -> str:
    if sig["scheme"] == "itf":
        return f"ITF code {sig['code']}"
    duty = sig.get("duty")
    return f"PWM {sig['frequency_hz']:.0f} Hz" + (f" duty {duty:.2f}" if duty is not None else "")
