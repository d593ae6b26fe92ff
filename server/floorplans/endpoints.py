"""``/v1/buildings/{building_id}/levels/{ordinal}/floor-plan`` (scope ``survey``): a level's
floor-plan image, its placement by control points, and removing both
(docs/api.md#floor-plans)."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Depends, Request, Response, status

from server.api.bodies import read_limited, require_media
from server.api.conditional import check_if_match, etag
from server.api.deps import Caller, IfMatch, SessionDep, SettingsDep
from server.api.policy import route_policy
from server.api.routing import KeyFirstRoute
from server.buildings import service as buildings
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
from server.floorplans import schemas, service

router = APIRouter(tags=["floor plans"], route_class=KeyFirstRoute)
PLAN = "/v1/buildings/{building_id}/levels/{ordinal}/floor-plan"

AUTH = (Unauthorized, Forbidden, ValidationFailed, NotFound)
WRITE = (*AUTH, PreconditionFailed, PreconditionRequired)
IMAGE_MEDIA_TYPES = tuple(service.MEDIA_TYPES.values())

_IMAGE_BODY = {
    "requestBody": {
        "required": True,
        "content": {
            m: {"schema": {"type": "string", "format": "binary"}} for m in IMAGE_MEDIA_TYPES
        },
    }
}


async def image_body(request: Request, settings: SettingsDep, _: Caller) -> bytes:
    """The upload's bytes, within ``max_floor_plan_bytes`` (refused as soon as it passes
    them). Depends on the key, so an unauthorised caller is refused before the body is read."""
    require_media(request, *IMAGE_MEDIA_TYPES)
    return await read_limited(request, settings.max_floor_plan_bytes)


@router.get(
    "/v1/buildings/{building_id}/floor-plans",
    response_model=schemas.Page[schemas.FloorPlanOut],
    responses=responses(*AUTH),
    summary="The building's floor plans, one per level that has one (lowest ordinal first)",
)
@route_policy(scope="survey")
def list_floor_plans(building_id: str, session: SessionDep, _: Caller) -> dict:
    b = buildings.get_building(session, building_id)
    items = [
        service.view(row, building_id, ordinal) for row, ordinal in service.list_all(session, b)
    ]
    return {"items": items, "total": len(items)}


@router.get(
    PLAN,
    response_model=schemas.FloorPlanOut,
    responses=responses(*AUTH),
    summary="The level's floor plan: image size and type, control points and their fit",
)
@route_policy(scope="survey")
def get_floor_plan(
    building_id: str, ordinal: int, session: SessionDep, _: Caller, response: Response
) -> dict:
    lv = buildings.get_level(session, buildings.get_building(session, building_id), ordinal)
    row = service.get(session, lv)
    response.headers["ETag"] = etag(row.version)
    return service.view(row, building_id, ordinal)


@router.put(
    f"{PLAN}/image",
    response_model=schemas.FloorPlanOut,
    responses={
        201: {"model": schemas.FloorPlanOut, "description": "Created: the level had no plan."},
        **responses(*WRITE, PayloadTooLarge, UnsupportedMediaType),
    },
    summary="Store the level's floor-plan image (PNG, JPEG or WebP)",
    description="Creates the floor plan (201) or replaces its image (200, If-Match required); "
    "a new image drops the control points, which named the old one's pixels.",
    openapi_extra=_IMAGE_BODY,
)
@route_policy(scope="survey", body="floor-plan", media=IMAGE_MEDIA_TYPES)
def put_floor_plan_image(
    building_id: str,
    ordinal: int,
    data: Annotated[bytes, Depends(image_body)],
    session: SessionDep,
    settings: SettingsDep,
    response: Response,
    if_match: IfMatch = None,
) -> dict:
    lv = buildings.get_level(session, buildings.get_building(session, building_id), ordinal)
    what = f"the floor plan of level {ordinal}"
    row, created = service.put_image(
        session, settings, lv, data, lambda old: check_if_match(if_match, old.version, what)
    )
    response.status_code = status.HTTP_201_CREATED if created else status.HTTP_200_OK
    response.headers["ETag"] = etag(row.version)
    return service.view(row, building_id, ordinal)


@router.get(
    f"{PLAN}/image",
    response_class=Response,
    responses={
        200: {
            "content": {
                m: {"schema": {"type": "string", "format": "binary"}} for m in IMAGE_MEDIA_TYPES
            }
        },
        **responses(*AUTH),
    },
    summary="The level's floor-plan image, as uploaded",
)
@route_policy(scope="survey")
def get_floor_plan_image(
    building_id: str, ordinal: int, session: SessionDep, _: Caller
) -> Response:
    lv = buildings.get_level(session, buildings.get_building(session, building_id), ordinal)
    row = service.get(session, lv)
    return Response(
        row.image,
        media_type=row.media_type,
        headers={"ETag": etag(row.version), "X-Content-Type-Options": "nosniff"},
    )


@router.put(
    f"{PLAN}/placement",
    response_model=schemas.FloorPlanOut,
    responses=responses(*WRITE),
    summary="Place the image on the level by two or more control points",
    description="`similarity` (rotation, one scale, shift; two points or more) or `affine` "
    "(three points or more, not on one line), fitted by least squares; the answer's `fit` "
    "gives the pixel-to-metres matrix and each point's residual. If-Match required.",
)
@route_policy(scope="survey")
def put_floor_plan_placement(
    building_id: str,
    ordinal: int,
    body: schemas.PlacementIn,
    session: SessionDep,
    _: Caller,
    response: Response,
    if_match: IfMatch = None,
) -> dict:
    lv = buildings.get_level(session, buildings.get_building(session, building_id), ordinal)
    row = service.get(session, lv)
    check_if_match(if_match, row.version, f"the floor plan of level {ordinal}")
    row = service.put_placement(session, row, body)
    response.headers["ETag"] = etag(row.version)
    return service.view(row, building_id, ordinal)


@router.delete(
    PLAN,
    status_code=status.HTTP_204_NO_CONTENT,
    responses=responses(*WRITE),
    summary="Remove the level's floor plan (image and placement)",
)
@route_policy(scope="survey")
def delete_floor_plan(
    building_id: str, ordinal: int, session: SessionDep, _: Caller, if_match: IfMatch = None
) -> Response:
    lv = buildings.get_level(session, buildings.get_building(session, building_id), ordinal)
    row = service.get(session, lv)
    check_if_match(if_match, row.version, f"the floor plan of level {ordinal}")
    service.delete(session, row)
    return Response(status_code=status.HTTP_204_NO_CONTENT)
