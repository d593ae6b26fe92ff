"""Buildings, their levels and their lamps, one by one and in bulk (scope ``survey``).

The routes own the HTTP: status codes, ``ETag`` and ``Location`` headers, ``If-Match``. They
turn bodies into domain values (:meth:`schemas.LampFields.spec`), call the service, and answer
rows through the response models (``from_attributes``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Annotated, Literal

from fastapi import APIRouter, Depends, Query, Request, Response, status
from pydantic import ValidationError

from server.api.bodies import decode_text, parse_json, read_limited, require_media
from server.api.conditional import check_if_match, etag
from server.api.deps import Caller, IfMatch, PagingDep, SessionDep, SettingsDep
from server.api.policy import route_policy
from server.api.routing import KeyFirstRoute
from server.api.schemas import Page
from server.buildings import schemas, service
from server.buildings.domain import BuildingChange, ImportItem
from server.db.models import Building
from server.db.repositories import BuildingRepository, LampRepository, LevelRepository
from server.errors import (
    AlreadyExists,
    Conflict,
    Forbidden,
    ImportRejected,
    NotFound,
    PayloadTooLarge,
    PreconditionFailed,
    PreconditionRequired,
    Unauthorized,
    UnsupportedMediaType,
    ValidationFailed,
    responses,
)
from server.services import lamp_import
from server.services.georef import georeference_of
from server.services.lamp_import import RawRow

router = APIRouter(prefix="/v1/buildings", tags=["buildings"], route_class=KeyFirstRoute)
lamps_router = APIRouter(
    prefix="/v1/buildings/{building_id}/lamps", tags=["lamps"], route_class=KeyFirstRoute
)

AUTH = (Unauthorized, Forbidden, ValidationFailed)
WRITE = (*AUTH, NotFound, PreconditionFailed, PreconditionRequired)
LAMP_AUTH = (*AUTH, NotFound)


def _answer(response: Response, version: int, location: str | None = None) -> None:
    response.headers["ETag"] = etag(version)
    if location is not None:
        response.headers["Location"] = location


# --------------------------------------------------------------------------- buildings


@router.post(
    "",
    status_code=status.HTTP_201_CREATED,
    response_model=schemas.BuildingOut,
    responses=responses(*AUTH, AlreadyExists),
)
@route_policy(scope="survey")
def create_building(
    body: schemas.BuildingCreate, session: SessionDep, _: Caller, response: Response
) -> schemas.BuildingOut:
    geo = body.georeference.model_dump() if body.georeference else None
    b = service.create_building(session, body.building_id, body.name, geo)
    _answer(response, b.version, f"/v1/buildings/{b.building_id}")
    return schemas.BuildingOut.model_validate(b)


@router.get("", response_model=Page[schemas.BuildingOut], responses=responses(*AUTH))
@route_policy(scope="survey")
def list_buildings(session: SessionDep, principal: Caller, paging: PagingDep) -> dict:
    # A building-scoped key sees its own buildings only.
    rows, total = BuildingRepository(session).list(
        limit=paging.limit, offset=paging.offset, only=principal.buildings
    )
    return {"items": [schemas.BuildingOut.model_validate(b) for b in rows], "total": total}


@router.get(
    "/{building_id}",
    response_model=schemas.BuildingOut,
    responses=responses(*AUTH, NotFound),
)
@route_policy(scope="survey")
def get_building(
    building_id: str, session: SessionDep, _: Caller, response: Response
) -> schemas.BuildingOut:
    b = service.get_building(session, building_id)
    _answer(response, b.version)
    return schemas.BuildingOut.model_validate(b)


@router.patch("/{building_id}", response_model=schemas.BuildingOut, responses=responses(*WRITE))
@route_policy(scope="survey")
def patch_building(
    building_id: str,
    body: schemas.BuildingPatch,
    session: SessionDep,
    _: Caller,
    response: Response,
    if_match: IfMatch = None,
) -> schemas.BuildingOut:
    b = service.get_building(session, building_id)
    check_if_match(if_match, b.version, f"building '{building_id}'")
    fields = body.model_dump(exclude_unset=True)
    change = BuildingChange(
        name=fields.get("name"),
        georeference=fields.get("georeference"),
        sets_georeference="georeference" in fields,
    )
    service.change_building(b, change)
    session.flush()
    _answer(response, b.version)
    return schemas.BuildingOut.model_validate(b)


@router.delete(
    "/{building_id}", status_code=status.HTTP_204_NO_CONTENT, responses=responses(*WRITE)
)
@route_policy(scope="survey")
def delete_building(
    building_id: str, session: SessionDep, _: Caller, if_match: IfMatch = None
) -> Response:
    b = service.get_building(session, building_id)
    check_if_match(if_match, b.version, f"building '{building_id}'")
    service.delete_building(session, b)
    return Response(status_code=status.HTTP_204_NO_CONTENT)


# --------------------------------------------------------------------------- levels


@router.post(
    "/{building_id}/levels",
    status_code=status.HTTP_201_CREATED,
    response_model=schemas.LevelOut,
    responses=responses(*AUTH, NotFound, AlreadyExists),
)
@route_policy(scope="survey")
def create_level(
    building_id: str,
    body: schemas.LevelCreate,
    session: SessionDep,
    _: Caller,
    response: Response,
) -> schemas.LevelOut:
    b = service.get_building(session, building_id)
    lv = service.create_level(session, b, body.ordinal, body.short_name, body.elevation_m)
    _answer(response, lv.version)
    return schemas.LevelOut.model_validate(lv)


@router.get(
    "/{building_id}/levels",
    response_model=Page[schemas.LevelOut],
    responses=responses(*AUTH, NotFound),
)
@route_policy(scope="survey")
def list_levels(building_id: str, session: SessionDep, _: Caller, paging: PagingDep) -> dict:
    b = service.get_building(session, building_id)
    rows, total = LevelRepository(session).list(b, limit=paging.limit, offset=paging.offset)
    return {"items": [schemas.LevelOut.model_validate(lv) for lv in rows], "total": total}


@router.get(
    "/{building_id}/levels/{ordinal}",
    response_model=schemas.LevelOut,
    responses=responses(*AUTH, NotFound),
)
@route_policy(scope="survey")
def get_level(
    building_id: str, ordinal: int, session: SessionDep, _: Caller, response: Response
) -> schemas.LevelOut:
    b = service.get_building(session, building_id)
    lv = service.get_level(session, b, ordinal)
    _answer(response, lv.version)
    return schemas.LevelOut.model_validate(lv)


@router.patch(
    "/{building_id}/levels/{ordinal}",
    response_model=schemas.LevelOut,
    responses=responses(*WRITE),
)
@route_policy(scope="survey")
def patch_level(
    building_id: str,
    ordinal: int,
    body: schemas.LevelPatch,
    session: SessionDep,
    _: Caller,
    response: Response,
    if_match: IfMatch = None,
) -> schemas.LevelOut:
    b = service.get_building(session, building_id)
    lv = service.get_level(session, b, ordinal)
    check_if_match(if_match, lv.version, f"level {ordinal}")
    fields = body.model_dump(exclude_unset=True)
    for name, value in fields.items():
        if value is None:
            raise ValidationFailed(f"{name} cannot be null.")
    service.change_level(session, b, lv, **fields)
    session.flush()
    _answer(response, lv.version)
    return schemas.LevelOut.model_validate(lv)


@router.delete(
    "/{building_id}/levels/{ordinal}",
    status_code=status.HTTP_204_NO_CONTENT,
    responses=responses(*WRITE, Conflict),
)
@route_policy(scope="survey")
def delete_level(
    building_id: str, ordinal: int, session: SessionDep, _: Caller, if_match: IfMatch = None
) -> Response:
    b = service.get_building(session, building_id)
    lv = service.get_level(session, b, ordinal)
    check_if_match(if_match, lv.version, f"level {ordinal}")
    service.delete_level(session, b, lv)
    return Response(status_code=status.HTTP_204_NO_CONTENT)


# --------------------------------------------------------------------------- lamps

IMPORT_MEDIA = ("application/json", "text/csv", lamp_import.GEOJSON_MEDIA_TYPE)
_IMPORT_BODY = {
    "requestBody": {
        "required": True,
        "content": {
            "application/json": {
                "schema": {"type": "array", "items": {"$ref": "#/components/schemas/LampCreate"}}
            },
            "text/csv": {
                "schema": {"type": "string"},
                "example": "lamp_id,level,x,y,z,diameter_m,scheme,frequency_hz,duty\n"
                "L-1,0,1.0,2.0,2.8,0.15,pwm,2000,0.5\n",
            },
            lamp_import.GEOJSON_MEDIA_TYPE: {
                "schema": {"type": "object", "description": "a FeatureCollection of lamps"}
            },
        },
    }
}


async def import_rows(request: Request, settings: SettingsDep, _: Caller) -> list:
    """The import's rows from a JSON list, a GeoJSON FeatureCollection or a CSV body, each a
    lamp body or a parse error.

    Depends on the key, so an unauthorised caller is refused before the body is read."""
    media = require_media(request, *IMPORT_MEDIA)
    raw = await read_limited(request, settings.max_import_bytes)
    if media == "text/csv":
        rows: list = lamp_import.parse_csv(decode_text(raw), settings.max_import_rows)
    else:
        data = parse_json(raw)
        if isinstance(data, dict) and set(data) == {"lamps"}:
            data = data["lamps"]
        if lamp_import.is_feature_collection(data):
            rows = lamp_import.parse_geojson(data, settings.max_import_rows)
        elif isinstance(data, list):
            if len(data) > settings.max_import_rows:
                raise PayloadTooLarge(f"At most {settings.max_import_rows} rows per import.")
            rows = data
        else:
            raise ValidationFailed(
                "A JSON import is a list of lamp bodies or a GeoJSON FeatureCollection."
            )
    if not rows:
        raise ValidationFailed("The import holds no rows.")
    return rows


def import_items(building: Building, rows: Sequence[RawRow]) -> list[ImportItem]:
    """Each import row checked against the lamp body (a WGS84 feature placed through the
    building's georeference first), as the domain's import items."""
    georeference = georeference_of(building.georeference)
    items = []
    for i, raw in enumerate(rows, start=1):
        named = raw.body if isinstance(raw, lamp_import.Wgs84Feature) else raw
        lamp_id = named.get("lamp_id") if isinstance(named, dict) else getattr(raw, "lamp_id", None)
        named_id = lamp_id if isinstance(lamp_id, str) else None
        if isinstance(raw, lamp_import.Wgs84Feature):
            raw = raw.resolve(georeference, building.building_id)
        if isinstance(raw, Exception):
            items.append(ImportItem(i, named_id, errors=tuple(lamp_import.row_errors(raw))))
            continue
        try:
            body = schemas.LampCreate.model_validate(raw)
        except ValidationError as exc:
            items.append(ImportItem(i, named_id, errors=tuple(lamp_import.row_errors(exc))))
            continue
        items.append(ImportItem(i, named_id, body.lamp_id, body.spec()))
    return items


@lamps_router.post(
    "",
    status_code=status.HTTP_201_CREATED,
    response_model=schemas.LampOut,
    responses=responses(*LAMP_AUTH, AlreadyExists),
)
@route_policy(scope="survey")
def create_lamp(
    building_id: str,
    body: schemas.LampCreate,
    session: SessionDep,
    _: Caller,
    response: Response,
) -> schemas.LampOut:
    b = service.get_building(session, building_id)
    lamp = service.create_lamp(session, b, body.lamp_id, body.spec())
    _answer(response, lamp.version, f"/v1/buildings/{building_id}/lamps/{lamp.lamp_id}")
    return schemas.LampOut.model_validate(lamp)


@lamps_router.get("", response_model=Page[schemas.LampOut], responses=responses(*LAMP_AUTH))
@route_policy(scope="survey")
def list_lamps(building_id: str, session: SessionDep, _: Caller, paging: PagingDep) -> dict:
    b = service.get_building(session, building_id)
    # Plain rows, not ORM objects: building those was most of a long list's answer.
    rows, total = LampRepository(session).list_rows(b, limit=paging.limit, offset=paging.offset)
    return {"items": [schemas.LampOut.model_validate(lamp) for lamp in rows], "total": total}


@lamps_router.post(
    ":import",
    response_model=schemas.ImportReport,
    responses=responses(*LAMP_AUTH, ImportRejected, PayloadTooLarge, UnsupportedMediaType),
    openapi_extra=_IMPORT_BODY,
    summary="Import lamps from a JSON list or CSV, all or nothing",
)
@route_policy(scope="survey", body="import", media=IMPORT_MEDIA)
def import_lamps(
    building_id: str,
    rows: Annotated[list, Depends(import_rows)],
    session: SessionDep,
    _: Caller,
    mode: Annotated[Literal["create", "upsert"], Query()] = "create",
) -> schemas.ImportReport:
    b = service.get_building(session, building_id)
    items = import_items(b, rows)
    return schemas.ImportReport.model_validate(
        dataclasses.asdict(service.import_lamps(session, b, items, mode))
    )


@lamps_router.get("/{lamp_id}", response_model=schemas.LampOut, responses=responses(*LAMP_AUTH))
@route_policy(scope="survey")
def get_lamp(
    building_id: str, lamp_id: str, session: SessionDep, _: Caller, response: Response
) -> schemas.LampOut:
    b = service.get_building(session, building_id)
    lamp = service.get_lamp(session, b, lamp_id)
    _answer(response, lamp.version)
    return schemas.LampOut.model_validate(lamp)


@lamps_router.put("/{lamp_id}", response_model=schemas.LampOut, responses=responses(*WRITE))
@route_policy(scope="survey")
def replace_lamp(
    building_id: str,
    lamp_id: str,
    body: schemas.LampPut,
    session: SessionDep,
    _: Caller,
    response: Response,
    if_match: IfMatch = None,
) -> schemas.LampOut:
    if body.lamp_id is not None and body.lamp_id != lamp_id:
        raise ValidationFailed("The body's lamp_id differs from the one in the path.")
    b = service.get_building(session, building_id)
    lamp = service.get_lamp(session, b, lamp_id)
    check_if_match(if_match, lamp.version, f"lamp '{lamp_id}'")
    service.replace_lamp(session, b, lamp, body.spec())
    session.flush()
    _answer(response, lamp.version)
    return schemas.LampOut.model_validate(lamp)


@lamps_router.patch("/{lamp_id}", response_model=schemas.LampOut, responses=responses(*WRITE))
@route_policy(scope="survey")
def patch_lamp(
    building_id: str,
    lamp_id: str,
    body: schemas.LampPatch,
    session: SessionDep,
    _: Caller,
    response: Response,
    if_match: IfMatch = None,
) -> schemas.LampOut:
    b = service.get_building(session, building_id)
    lamp = service.get_lamp(session, b, lamp_id)
    check_if_match(if_match, lamp.version, f"lamp '{lamp_id}'")
    whole = body.merged_over(schemas.LampOut.model_validate(lamp))
    service.replace_lamp(session, b, lamp, whole.spec())
    session.flush()
    _answer(response, lamp.version)
    return schemas.LampOut.model_validate(lamp)


@lamps_router.delete(
    "/{lamp_id}", status_code=status.HTTP_204_NO_CONTENT, responses=responses(*WRITE)
)
@route_policy(scope="survey")
def delete_lamp(
    building_id: str, lamp_id: str, session: SessionDep, _: Caller, if_match: IfMatch = None
) -> Response:
    b = service.get_building(session, building_id)
    lamp = service.get_lamp(session, b, lamp_id)
    check_if_match(if_match, lamp.version, f"lamp '{lamp_id}'")
    service.delete_lamp(session, b, lamp)
    return Response(status_code=status.HTTP_204_NO_CONTENT)
