"""``POST /v1/cameras/{camera_id}/row-time:calibrate`` (scope ``survey``).

Multipart: one or more ``image`` parts (JPEG, PNG or WebP frames of PWM lamps, at the
profile's size or that turned by 90°) and a ``meta`` part (:class:`RowTimeMeta`): the known
frequencies (``building_id`` or ``frequencies_hz``), optionally ``initial_row_time_s``.
The method and its limits: :mod:`server.services.row_time`.

It replaces the profile's ``row_time_s``, so like every update it needs ``If-Match`` with the
profile's ETag (or ``*``) and answers with the new ETag; ``"apply": false`` in ``meta`` is a
dry run that needs no If-Match and stores nothing.
"""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Depends, Request, Response

from server.api.bodies import parse_part
from server.api.concurrency import cpu_slot
from server.api.conditional import etag
from server.api.deps import Caller, IfMatch, SessionDep, SettingsDep
from server.api.frame_calibration_schemas import RowTimeMeta, RowTimeOut
from server.api.observe import client_present
from server.api.policy import MULTIPART, route_policy
from server.api.routes.camera_calibration import (
    CALIBRATION_PROBLEMS,
    calibration_parts,
    camera_to_calibrate,
)
from server.api.routing import KeyFirstRoute
from server.api.uploads import Upload, openapi_body, upload_after
from server.errors import responses
from server.services import row_time as row_time_service

router = APIRouter(prefix="/v1/cameras", tags=["cameras"], route_class=KeyFirstRoute)

ROW_TIME_PARTS = calibration_parts(
    "Frames of PWM lamps, JPEG, PNG or WebP.", "JSON: the known frequencies (RowTimeMeta)."
)
RowTimeUpload = Annotated[Upload, Depends(upload_after(*ROW_TIME_PARTS))]


@router.post(
    "/{camera_id}/row-time:calibrate",
    response_model=RowTimeOut,
    responses=responses(*CALIBRATION_PROBLEMS),
    summary="Calibrate the rolling-shutter row time from frames of PWM lamps",
    openapi_extra=openapi_body(*ROW_TIME_PARTS),
)
@route_policy(
    scope="survey",
    body="calibration",
    media=MULTIPART,
    cpu_pool="calibration",
    cpu_held_by="endpoint",
)
def calibrate_row_time(
    request: Request,
    camera_id: str,
    upload: RowTimeUpload,
    session: SessionDep,
    settings: SettingsDep,
    _: Caller,
    response: Response,
    if_match: IfMatch = None,
) -> dict:
    body = parse_part(upload.text("meta"), RowTimeMeta)
    images = upload.files("image")
    cam = camera_to_calibrate(
        session, settings, camera_id, images, apply=body.apply, if_match=if_match
    )
    with cpu_slot(request):  # as the intrinsics route
        out = row_time_service.calibrate_row_time(
            session,
            settings,
            cam,
            body,
            [(part.filename, part.file) for part in images],
            client_present=client_present(request),
        )
    response.headers["ETag"] = etag(cam.version)
    return out
