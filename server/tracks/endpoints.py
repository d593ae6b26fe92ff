"""``/v1/tracks`` (scope ``locate``): open a track, post epochs, read and delete it."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Depends, Path, Request, Response

from server.api.bodies import parse_part
from server.api.concurrency import cpu_slot
from server.api.deps import Caller, LampCacheDep, SessionDep, SettingsDep, reach_building
from server.api.observe import client_present
from server.api.policy import MULTIPART, route_policy
from server.api.routing import KeyFirstRoute
from server.api.uploads import Part, Upload, openapi_body, upload_after
from server.errors import (
    Forbidden,
    NotFound,
    PayloadTooLarge,
    Unauthorized,
    UnsupportedMediaType,
    ValidationFailed,
    responses,
)
from server.tracks import schemas, service

router = APIRouter(prefix="/v1/tracks", tags=["tracks"], route_class=KeyFirstRoute)

TrackId = Annotated[str, Path(pattern=r"^[0-9a-f]{32}$")]
AUTH = (Unauthorized, Forbidden, ValidationFailed)


@router.post(
    "",
    status_code=201,
    response_model=schemas.TrackOut,
    responses=responses(*AUTH, NotFound),
    summary="Open a track for a device in a building with a camera profile",
)
@route_policy(scope="locate")
def open_track(
    body: schemas.TrackCreate,
    session: SessionDep,
    settings: SettingsDep,
    cache: LampCacheDep,
    principal: Caller,
) -> schemas.TrackOut:
    # The building is named in the body: the tenant check of docs/api.md#building-scoped-keys.
    reach_building(principal, body.building_id)
    return service.open_track(session, cache, settings, body, principal.key_id)


@router.post(
    "/{track_id}/epochs",
    response_model=schemas.EpochOut,
    responses=responses(
        *AUTH, NotFound, PayloadTooLarge, service.StaleSequence, service.EpochOutOfOrder
    ),
    summary="Apply an ordered batch of lamp observations, IMU samples or step events",
    description="`sequence` must be the track's last plus one (409 `stale-sequence` "
    "otherwise, also when another replica applied that number first). The answer is the "
    "filtered state at the batch's last stamp and what became of each measurement.",
)
@route_policy(scope="locate", cpu_pool="locate")
def post_epoch(
    track_id: TrackId,
    body: schemas.EpochIn,
    session: SessionDep,
    settings: SettingsDep,
    cache: LampCacheDep,
    _: Caller,
) -> schemas.EpochOut:
    return service.post_epoch(session, cache, settings, track_id, body)


EPOCH_PARTS = (
    Part("epoch", "FramedEpochIn as JSON: the epoch, with one `frames` entry per frame part"),
    Part("frame", "The epoch's frames in the order of `frames`: JPEG, PNG or WebP", True, True),
)
EpochUpload = Annotated[Upload, Depends(upload_after(*EPOCH_PARTS))]


@router.post(
    "/{track_id}/epochs:frames",
    response_model=schemas.EpochOut,
    responses=responses(
        *AUTH,
        NotFound,
        PayloadTooLarge,
        UnsupportedMediaType,
        service.StaleSequence,
        service.EpochOutOfOrder,
    ),
    summary="Apply an epoch whose lamp observations come from camera frames",
    description="Multipart: `epoch` (the JSON of `/epochs` plus `frames`, one entry per "
    "`frame` part: its time stamp and orientation) and the `frame` images. Each frame runs "
    "the frame path of `/v1/locate/frame`; the lamps it identifies enter the filter as "
    "observations at the frame's time, and a frame without one is reported as a `frame` "
    "measurement with the problem's slug as its reason.",
    openapi_extra=openapi_body(*EPOCH_PARTS),
)
@route_policy(
    scope="locate", body="calibration", media=MULTIPART, cpu_pool="frame", cpu_held_by="endpoint"
)
def post_frame_epoch(
    request: Request,
    track_id: TrackId,
    session: SessionDep,
    settings: SettingsDep,
    cache: LampCacheDep,
    upload: EpochUpload,
) -> schemas.EpochOut:
    body = parse_part(upload.text("epoch"), schemas.FramedEpochIn, "epoch")
    files = upload.files("frame")
    if len(files) != len(body.frames):
        raise ValidationFailed(
            f"{len(body.frames)} frames described but {len(files)} frame parts sent."
        )
    images = []
    for f in files:
        data = f.file.read(settings.max_image_bytes + 1)
        if len(data) > settings.max_image_bytes:
            raise PayloadTooLarge(f"A frame exceeds {settings.max_image_bytes} bytes.")
        images.append(data)
    # The frame pool, as /v1/locate/frame: taken once the upload is in; a client that left
    # while it queued, or between frames, gets no further decode (499, as that route).
    with cpu_slot(request):
        return service.post_epoch(
            session, cache, settings, track_id, body, images, client_present(request)
        )


@router.get(
    "/{track_id}",
    response_model=schemas.TrackDetail,
    responses=responses(*AUTH, NotFound),
    summary="The track's state and its trajectory, filtered and smoothed",
)
@route_policy(scope="locate")
def get_track(
    track_id: TrackId,
    session: SessionDep,
    settings: SettingsDep,
    cache: LampCacheDep,
    _: Caller,
) -> schemas.TrackDetail:
    return service.get_track(session, cache, settings, track_id)


@router.delete(
    "/{track_id}",
    status_code=204,
    responses=responses(*AUTH, NotFound),
    summary="Delete the track and everything stored of it",
)
@route_policy(scope="locate")
def delete_track(track_id: TrackId, session: SessionDep, _: Caller) -> Response:
    service.delete_track(session, track_id)
    return Response(status_code=204)
