"""``POST /v1/locate/frame`` (scope ``locate``): multipart ``image`` + ``meta``."""

from __future__ import annotations

import time
from typing import Annotated

from fastapi import APIRouter, Depends, Request, Response

from server.api import schemas
from server.api.bodies import parse_part
from server.api.deps import LampCacheDep, LocateKey, SessionDep, SettingsDep, reach_building
from server.api.examples import FRAME_EXAMPLES
from server.api.observe import DeviceIdHeader, FixObserver
from server.api.uploads import Part, Upload, openapi_body, upload_after
from server.errors import (
    AmbiguousLamp,
    Forbidden,
    InsufficientInputs,
    NotFound,
    PayloadTooLarge,
    Unauthorized,
    UndecodableFrame,
    UnknownLamp,
    UnsupportedMediaType,
    ValidationFailed,
    responses,
)
from server.services import frames
from server.services import locate as locate_service

router = APIRouter(prefix="/v1", tags=["locate"])

FRAME_PARTS = (
    Part("image", "The camera frame: JPEG, PNG or WebP", file=True),
    Part("meta", "FrameMeta as JSON: the locate request without observations"),
)
FrameUpload = Annotated[Upload, Depends(upload_after(LocateKey, *FRAME_PARTS))]


@router.post(
    "/locate/frame",
    response_model=schemas.LocateResponse,
    responses=responses(
        Unauthorized,
        Forbidden,
        NotFound,
        UnknownLamp,
        AmbiguousLamp,
        UndecodableFrame,
        InsufficientInputs,
        ValidationFailed,
        PayloadTooLarge,
        UnsupportedMediaType,
        locate_service.NoFix,
    ),
    summary="Position from an uploaded frame (JPEG, PNG or WebP)",
    openapi_extra=openapi_body(*FRAME_PARTS, examples=FRAME_EXAMPLES),
)
def locate_frame(
    request: Request,
    session: SessionDep,
    settings: SettingsDep,
    cache: LampCacheDep,
    principal: LocateKey,
    upload: FrameUpload,
    device_id: DeviceIdHeader = None,
) -> Response:
    body = parse_part(upload.text("meta"), schemas.FrameMeta)
    reach_building(principal, body.building_id)
    data = upload.file("image").file.read(settings.max_image_bytes + 1)
    if len(data) > settings.max_image_bytes:
        raise PayloadTooLarge(f"The image exceeds {settings.max_image_bytes} bytes.")
    # A bounded pool per worker, taken once the upload is in (a slow upload must not hold
    # it): past it the frame is refused with 503 + Retry-After rather than queued. Then the
    # outcome metrics, the stale-lamp-db flag and the opt-in fix log, as for /v1/locate; the
    # fix log keeps the echoed features, never the frame (server/services/fixlog.py).
    with (
        request.app.state.cpu_pools.slot("frame"),
        FixObserver(request, body, principal, device_id, path="frame") as fix,
    ):
        started = getattr(request.state, "started", time.perf_counter())
        result = frames.locate_frame(
            session,
            cache,
            settings,
            body,
            data,
            request_id=request.state.request_id,
            started=started,
        )
        # The body's reception and multipart parsing, up to the route (part of total).
        parsed = getattr(request.state, "upload_parsed", None)
        if parsed is not None:
            result["timing_ms"]["upload"] = (parsed - started) * 1e3
        return fix.respond(result)
