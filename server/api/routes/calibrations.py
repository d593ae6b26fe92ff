"""Reference observations and Chen calibrations (scope ``survey``)."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Depends, Query, Request, status

from server.api import schemas
from server.api.concurrency import cpu_slot
from server.api.deps import Caller, PagingDep, SessionDep, SettingsDep, reach_building
from server.api.observe import client_present
from server.api.policy import JSON_OR_MULTIPART, route_policy
from server.api.reference_upload import REFERENCE_BODY, ReferenceUpload, reference_upload
from server.api.routing import KeyFirstRoute
from server.buildings import service as buildings
from server.db.repositories import CalibrationRepository, ReferenceRepository
from server.errors import (
    AmbiguousLamp,
    Forbidden,
    NotFound,
    PayloadTooLarge,
    Unauthorized,
    UndecodableFrame,
    UnsupportedMediaType,
    ValidationFailed,
    responses,
)
from server.services import calibration, reference_frames
from server.services.views import calibration_view, reference_view

router = APIRouter(tags=["calibration"], route_class=KeyFirstRoute)

AUTH = (Unauthorized, Forbidden, ValidationFailed, NotFound)


@router.post(
    "/v1/buildings/{building_id}/lamps/{lamp_id}/references",
    status_code=status.HTTP_201_CREATED,
    response_model=schemas.ReferenceOut,
    responses=responses(
        *AUTH, UndecodableFrame, AmbiguousLamp, PayloadTooLarge, UnsupportedMediaType
    ),
    openapi_extra=REFERENCE_BODY,
    summary="Store a reference observation (features, or a frame) for Chen's calibration",
)
@route_policy(
    scope="survey",
    body="upload",
    media=JSON_OR_MULTIPART,
    cpu_pool="calibration",
    cpu_held_by="endpoint",
)
def add_reference(
    request: Request,
    building_id: str,
    lamp_id: str,
    upload: Annotated[ReferenceUpload, Depends(reference_upload)],
    session: SessionDep,
    settings: SettingsDep,
    _: Caller,
) -> dict:
    """JSON features, or multipart ``image`` + ``meta``: the frame pipeline then measures the
    lamp's centre and beacon (server/services/reference_frames.py)."""
    b = buildings.get_building(session, building_id)
    lamp = buildings.get_lamp(session, b, lamp_id)
    if upload.features is not None:
        ref = calibration.add_reference(session, b, lamp, upload.features)
    else:
        assert upload.meta is not None and upload.image is not None
        # The frame's decode holds a "calibration" slot, as the camera calibrations do; a
        # client that left while it queued, or between stages, gets no more work (499).
        with cpu_slot(request):
            ref = reference_frames.add_reference_from_frame(
                session,
                settings,
                b,
                lamp,
                upload.meta,
                upload.image,
                client_present=client_present(request),
            )
    return reference_view(ref, building_id)


@router.get(
    "/v1/buildings/{building_id}/lamps/{lamp_id}/references",
    response_model=schemas.Page[schemas.ReferenceOut],
    responses=responses(*AUTH),
)
@route_policy(scope="survey")
def list_references(
    building_id: str, lamp_id: str, session: SessionDep, _: Caller, paging: PagingDep
) -> dict:
    b = buildings.get_building(session, building_id)
    lamp = buildings.get_lamp(session, b, lamp_id)
    rows, total = ReferenceRepository(session).list_for_lamp(
        lamp, limit=paging.limit, offset=paging.offset
    )
    return {"items": [reference_view(r, building_id) for r in rows], "total": total}


@router.post(
    "/v1/calibrations",
    status_code=status.HTTP_201_CREATED,
    response_model=schemas.CalibrationOut,
    responses=responses(*AUTH),
    summary="Chen et al.'s optical-centre and scale calibration from three references",
)
@route_policy(scope="survey")
def create_calibration(
    body: schemas.CalibrationCreate, session: SessionDep, principal: Caller
) -> dict:
    reach_building(principal, body.building_id)
    cal, building = calibration.calibrate(session, body)
    return calibration_view(cal, building.building_id)


@router.get(
    "/v1/calibrations",
    response_model=schemas.Page[schemas.CalibrationOut],
    responses=responses(Unauthorized, Forbidden, ValidationFailed),
)
@route_policy(scope="survey")
def list_calibrations(
    session: SessionDep,
    principal: Caller,
    paging: PagingDep,
    building_id: Annotated[str | None, Query(max_length=64)] = None,
    lamp_id: Annotated[str | None, Query(max_length=64)] = None,
    camera_id: Annotated[str | None, Query(max_length=64)] = None,
) -> dict:
    if building_id is not None:
        reach_building(principal, building_id)
    rows, total = CalibrationRepository(session).list(
        buildings=principal.buildings,
        building_id=building_id,
        lamp_id=lamp_id,
        camera_id=camera_id,
        limit=paging.limit,
        offset=paging.offset,
    )
    return {
        "items": [calibration_view(c, c.lamp.building.building_id) for c in rows],
        "total": total,
    }
