"""``POST /v1/cameras/{camera_id}/intrinsics:calibrate``: a camera's intrinsics from views of
a calibration board (the numerics are :mod:`server.vision.intrinsics`).

Each upload is decoded, searched for the board and dropped before the next is decoded, so
memory holds one frame at a time. Frames must have the profile's stored size (sensor
orientation): the intrinsics are those of that image grid. A refused calibration is a 422
``calibration-rejected`` problem naming every reason and carrying the per-view report; an
accepted one replaces ``fx, fy, cx, cy`` and ``distortion`` (other fields are kept) and bumps the
profile's version, unless ``apply`` is false.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Any, BinaryIO

from sqlalchemy.orm import Session

from server.calibrations.domain import (
    BoardView,
    CalibrationRejected,
    IntrinsicsCalibration,
    IntrinsicsRequest,
)
from server.db.base import utcnow
from server.db.models import CameraProfile
from server.errors import PayloadTooLarge, UnsupportedMediaType, ValidationFailed
from server.services.abandon import ClientPresent, abandon_if_gone, always_present
from server.settings import Settings
from server.vision.decode import decode_grey
from server.vision.errors import ImageError
from server.vision.intrinsics import calibrate_from_detections, detect_board

__all__ = ["calibrate_camera"]


def _decode(
    data: bytes, index: int, filename: str | None, settings: Settings, cam: CameraProfile
) -> Any:
    name = f"image {index}" + (f" ({filename})" if filename else "")
    try:
        return decode_grey(
            data,
            max_bytes=settings.max_image_bytes,
            max_pixels=settings.max_image_pixels,
            max_scans=settings.max_jpeg_scans,
            # From the header: a view of the wrong size costs no decode.
            check=lambda info: _check_size(info.width, info.height, cam, index),
        )
    except ImageError as exc:
        if exc.http_status == 413:
            raise PayloadTooLarge(f"{name}: {exc}") from None
        if exc.http_status == 415:
            raise UnsupportedMediaType(f"{name}: {exc}; send JPEG, PNG or WebP") from None
        raise ValidationFailed(
            f"{name}: {exc}",
            errors=[{"loc": ["body", "image", index], "msg": str(exc), "type": "image"}],
        ) from None


def _check_size(w: int, h: int, cam: CameraProfile, index: int) -> None:
    """Views must have the profile's stored size: the intrinsics are those of that grid."""
    if (w, h) != (cam.width, cam.height):
        turned = (
            " (turned by 90 degrees: upload frames as the sensor reads them)"
            if ((h, w) == (cam.width, cam.height))
            else ""
        )
        raise ValidationFailed(
            f"image {index} is {w}x{h}; camera '{cam.camera_id}' is {cam.width}x{cam.height}"
            f"{turned}.",
            errors=[{"loc": ["body", "image", index], "msg": "wrong size", "type": "image_size"}],
        )


def _sentence(text: str) -> str:
    return text[:1].upper() + text[1:] + "."


def _detect_all(
    settings: Settings,
    cam: CameraProfile,
    request: IntrinsicsRequest,
    images: Sequence[tuple[str | None, BinaryIO]],
    client_present: ClientPresent,
) -> list[Any]:
    """The board in each upload, read, decoded and dropped one at a time."""
    detections = []
    for i, (filename, file) in enumerate(images):
        abandon_if_gone(client_present, "intrinsics", "before-image")
        data = file.read(settings.max_image_bytes + 1)
        if len(data) > settings.max_image_bytes:
            raise PayloadTooLarge(f"image {i} exceeds {settings.max_image_bytes} bytes.")
        grey = _decode(data, i, filename, settings, cam)
        del data
        detections.append(detect_board(grey, request.board))
        del grey
    return detections


def calibrate_camera(
    session: Session,
    settings: Settings,
    cam: CameraProfile,
    request: IntrinsicsRequest,
    images: Sequence[tuple[str | None, BinaryIO]],
    *,
    client_present: ClientPresent = always_present,
) -> IntrinsicsCalibration:
    """Calibrate ``cam`` from ``(filename, file)`` uploads, read one at a time; a client that
    has left (``client_present``, :mod:`server.services.abandon`) gets no further image read."""
    board = request.board
    detections = _detect_all(settings, cam, request, images, client_present)
    result = calibrate_from_detections(
        detections,
        (cam.width, cam.height),
        distortion_coefficients=request.distortion_coefficients,
        fix_aspect_ratio=request.fix_aspect_ratio,
        requirements=request.requirements,
    )
    views = [
        BoardView(
            index=v.index,
            filename=images[v.index][0],
            found=v.found,
            corners=v.corners,
            rms_px=v.rms_px,
            tilt_deg=v.tilt_deg,
            tilt_direction_deg=v.tilt_direction_deg,
            reason=v.reason,
        )
        for v in result.views
    ]
    if not result.ok:
        raise CalibrationRejected(
            _sentence("; ".join(result.reasons)),
            reasons=list(result.reasons),
            views=[dataclasses.asdict(v) for v in views],
            coverage=result.coverage,
            reprojection_error_px=result.rms_px,
        )
    assert result.fx is not None and result.fy is not None
    assert result.cx is not None and result.cy is not None and result.rms_px is not None
    assert result.max_tilt_deg is not None and result.tilt_direction_spread_deg is not None
    previous = {
        "fx": cam.fx,
        "fy": cam.fy,
        "cx": cam.cx,
        "cy": cam.cy,
        "distortion": list(cam.distortion or []),
    }
    calibrated_at = utcnow()
    summary = {
        "calibrated_at": calibrated_at.isoformat(),
        "pattern": board.pattern,
        "board": {
            "columns": board.columns,
            "rows": board.rows,
            "square_size_m": board.square_size_m,
        },
        "views": len(images),
        "views_used": result.views_used,
        "reprojection_error_px": result.rms_px,
        "coverage": result.coverage,
        "max_tilt_deg": result.max_tilt_deg,
        "stddev_px": result.stddev,
    }
    if request.apply:
        cam.fx, cam.fy, cam.cx, cam.cy = result.fx, result.fy, result.cx, result.cy
        cam.distortion = list(result.distortion)
        cam.intrinsics_calibration = summary
        session.flush()
    return IntrinsicsCalibration(
        camera_id=cam.camera_id,
        width=cam.width,
        height=cam.height,
        fx=result.fx,
        fy=result.fy,
        cx=result.cx,
        cy=result.cy,
        distortion=list(result.distortion),
        reprojection_error_px=result.rms_px,
        stddev_px=result.stddev,
        views_used=result.views_used,
        views=views,
        coverage=result.coverage,
        max_tilt_deg=result.max_tilt_deg,
        tilt_direction_spread_deg=result.tilt_direction_spread_deg,
        previous=previous,
        applied=request.apply,
        version=cam.version,
        calibrated_at=calibrated_at,
    )
