"""``POST /v1/cameras/{camera_id}/intrinsics:calibrate`` (scope ``survey``).

Multipart: one or more ``image`` parts (JPEG, PNG or WebP views of a chessboard or ChArUco
board, at the profile's size) and a ``meta`` part with the board (:class:`IntrinsicsMeta`).

It replaces the profile's intrinsics, so like every update it needs ``If-Match`` with the
profile's ETag (or ``*``) and answers with the new ETag; ``"apply": false`` in ``meta`` is a
dry run that needs no If-Match and stores nothing.
"""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Depends, Request, Response
from sqlalchemy.orm import Session
from starlette.datastructures import UploadFile

from server.api import survey_schemas as ss
from server.api.bodies import parse_part
from server.api.concurrency import cpu_slot
from server.api.conditional import check_if_match, etag
from server.api.deps import Caller, IfMatch, SessionDep, SettingsDep
from server.api.observe import client_present
from server.api.policy import MULTIPART, route_policy
from server.api.routing import KeyFirstRoute
from server.api.uploads import Part, Upload, openapi_body, upload_after
from server.cameras import service as cameras
from server.db.models import CameraProfile
from server.errors import (
    Forbidden,
    NotFound,
    PayloadTooLarge,
    PreconditionFailed,
    PreconditionRequired,
    Unauthorized,
    UnsupportedMediaType,
    ValidationFailed,
    responses,
)
from server.services.intrinsics import CalibrationRejected, calibrate_camera
from server.settings import Settings

router = APIRouter(prefix="/v1/cameras", tags=["cameras"], route_class=KeyFirstRoute)

# The problems every frame-based camera calibration can answer.
CALIBRATION_PROBLEMS = (
    Unauthorized,
    Forbidden,
    NotFound,
    ValidationFailed,
    CalibrationRejected,
    PreconditionFailed,
    PreconditionRequired,
    PayloadTooLarge,
    UnsupportedMediaType,
)


def calibration_parts(images: str, meta: str) -> tuple[Part, ...]:
    """The multipart body of a frame-based calibration: repeated ``image`` files + ``meta``."""
    return (
        Part("image", images, file=True, many=True),
        Part("meta", meta, max_length=10_000),
    )


def camera_to_calibrate(
    session: Session,
    settings: Settings,
    camera_id: str,
    images: list[UploadFile],
    *,
    apply: bool,
    if_match: str | None,
) -> CameraProfile:
    """The camera a calibration upload updates, after the checks every such upload shares:
    the number of images, and If-Match unless it is a dry run."""
    if len(images) > settings.max_calibration_images:
        raise ValidationFailed(
            f"At most {settings.max_calibration_images} images per calibration; got {len(images)}.",
            errors=[{"loc": ["body", "image"], "msg": "too many images", "type": "too_long"}],
        )
    cam = cameras.get_camera(session, camera_id)
    if apply:
        check_if_match(if_match, cam.version, f"camera '{camera_id}'")
    return cam


INTRINSICS_PARTS = calibration_parts(
    "Views of the board, JPEG, PNG or WebP.", "JSON: the board (IntrinsicsMeta)."
)
IntrinsicsUpload = Annotated[Upload, Depends(upload_after(*INTRINSICS_PARTS))]


@router.post(
    "/{camera_id}/intrinsics:calibrate",
    response_model=ss.IntrinsicsOut,
    responses=responses(*CALIBRATION_PROBLEMS),
    summary="Calibrate the camera's intrinsics and distortion from checkerboard views",
    openapi_extra=openapi_body(*INTRINSICS_PARTS),
)
@route_policy(
    scope="survey",
    body="calibration",
    media=MULTIPART,
    cpu_pool="calibration",
    cpu_held_by="endpoint",
)
def calibrate_intrinsics(
    request: Request,
    camera_id: str,
    upload: IntrinsicsUpload,
    session: SessionDep,
    settings: SettingsDep,
    _: Caller,
    response: Response,
    if_match: IfMatch = None,
) -> dict:
    body = parse_part(upload.text("meta"), ss.IntrinsicsMeta)
    images = upload.files("image")
    cam = camera_to_calibrate(
        session, settings, camera_id, images, apply=body.apply, if_match=if_match
    )
    # Decoding every view is the route's cost: it holds a slot of the "calibration" pool
    # (server/api/concurrency.py), taken once the upload is in, as the frame route does.
    with cpu_slot(request):
        out = calibrate_camera(
            session,
            settings,
            cam,
            body,
            [(part.filename, part.file) for part in images],
            client_present=client_present(request),
        )
    response.headers["ETag"] = etag(cam.version)
    return out
