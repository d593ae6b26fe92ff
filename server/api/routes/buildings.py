"""Buildings and levels (scope ``survey``)."""

from __future__ import annotations

from fastapi import APIRouter, Response, status

from server.api import schemas
from server.api.deps import IfMatch, PagingDep, SessionDep, SurveyKey
from server.db.repositories import BuildingRepository, LevelRepository
from server.errors import (
    AlreadyExists,
    Conflict,
    Forbidden,
    NotFound,
    PreconditionFailed,
    PreconditionRequired,
    Unauthorized,
    ValidationFailed,
    responses,
)
from server.services import admin
from server.services.views import building_view, check_if_match, etag, level_view

router = APIRouter(prefix="/v1/buildings", tags=["buildings"])

AUTH = (Unauthorized, Forbidden, ValidationFailed)
WRITE = (*AUTH, NotFound, PreconditionFailed, PreconditionRequired)


@router.post(
    "",
    status_code=status.HTTP_201_CREATED,
    response_model=schemas.BuildingOut,
    responses=responses(*AUTH, AlreadyExists),
)
def create_building(
    body: schemas.BuildingCreate, session: SessionDep, _: SurveyKey, response: Response
) -> dict:
    b = admin.create_building(session, body)
    response.headers["ETag"] = etag(b.version)
    response.headers["Location"] = f"/v1/buildings/{b.building_id}"
    return building_view(b)


@router.get("", response_model=schemas.Page[schemas.BuildingOut], responses=responses(*AUTH))
def list_buildings(session: SessionDep, principal: SurveyKey, paging: PagingDep) -> dict:
    # A building-scoped key sees its own buildings only.
    rows, total = BuildingRepository(session).list(
        limit=paging.limit, offset=paging.offset, only=principal.buildings
    )
    return {"items": [building_view(b) for b in rows], "total": total}


@router.get(
    "/{building_id}",
    response_model=schemas.BuildingOut,
    responses=responses(*AUTH, NotFound),
)
def get_building(building_id: str, session: SessionDep, _: SurveyKey, response: Response) -> dict:
    b = admin.get_building(session, building_id)
    response.headers["ETag"] = etag(b.version)
    return building_view(b)


@router.patch("/{building_id}", response_model=schemas.BuildingOut, responses=responses(*WRITE))
def patch_building(
    building_id: str,
    body: schemas.BuildingPatch,
    session: SessionDep,
    _: SurveyKey,
    response: Response,
    if_match: IfMatch = None,
) -> dict:
    b = admin.get_building(session, building_id)
    check_if_match(if_match, b.version, f"building '{building_id}'")
    admin.patch_building(b, body)
    session.flush()
    response.headers["ETag"] = etag(b.version)
    return building_view(b)


@router.delete(
    "/{building_id}", status_code=status.HTTP_204_NO_CONTENT, responses=responses(*WRITE)
)
def delete_building(
    building_id: str, session: SessionDep, _: SurveyKey, if_match: IfMatch = None
) -> Response:
    b = admin.get_building(session, building_id)
    check_if_match(if_match, b.version, f"building '{building_id}'")
    BuildingRepository(session).delete(b)
    return Response(status_code=status.HTTP_204_NO_CONTENT)


# --------------------------------------------------------------------------- levels


@router.post(
    "/{building_id}/levels",
    status_code=status.HTTP_201_CREATED,
    response_model=schemas.LevelOut,
    responses=responses(*AUTH, NotFound, AlreadyExists),
)
def create_level(
    building_id: str,
    body: schemas.LevelCreate,
    session: SessionDep,
    _: SurveyKey,
    response: Response,
) -> dict:
    b = admin.get_building(session, building_id)
    lv = admin.create_level(session, b, body)
    response.headers["ETag"] = etag(lv.version)
    return level_view(lv, building_id)


@router.get(
    "/{building_id}/levels",
    response_model=schemas.Page[schemas.LevelOut],
    responses=responses(*AUTH, NotFound),
)
def list_levels(building_id: str, session: SessionDep, _: SurveyKey, paging: PagingDep) -> dict:
    b = admin.get_building(session, building_id)
    rows, total = LevelRepository(session).list(b, limit=paging.limit, offset=paging.offset)
    return {"items": [level_view(lv, building_id) for lv in rows], "total": total}


@router.get(
    "/{building_id}/levels/{ordinal}",
    response_model=schemas.LevelOut,
    responses=responses(*AUTH, NotFound),
)
def get_level(
    building_id: str, ordinal: int, session: SessionDep, _: SurveyKey, response: Response
) -> dict:
    b = admin.get_building(session, building_id)
    lv = admin.get_level(session, b, ordinal)
    response.headers["ETag"] = etag(lv.version)
    return level_view(lv, building_id)


@router.patch(
    "/{building_id}/levels/{ordinal}",
    response_model=schemas.LevelOut,
    responses=responses(*WRITE),
)
def patch_level(
    building_id: str,
    ordinal: int,
    body: schemas.LevelPatch,
    session: SessionDep,
    _: SurveyKey,
    response: Response,
    if_match: IfMatch = None,
) -> dict:
    b = admin.get_building(session, building_id)
    lv = admin.get_level(session, b, ordinal)
    check_if_match(if_match, lv.version, f"level {ordinal}")
    admin.patch_level(session, b, lv, body)
    session.flush()
    response.headers["ETag"] = etag(lv.version)
    return level_view(lv, building_id)


@router.delete(
    "/{building_id}/levels/{ordinal}",
    status_code=status.HTTP_204_NO_CONTENT,
    responses=responses(*WRITE, Conflict),
)
def delete_level(
    building_id: str, ordinal: int, session: SessionDep, _: SurveyKey, if_match: IfMatch = None
) -> Response:
    b = admin.get_building(session, building_id)
    lv = admin.get_level(session, b, ordinal)
    check_if_match(if_match, lv.version, f"level {ordinal}")
    admin.delete_level(session, b, lv)
    return Response(status_code=status.HTTP_204_NO_CONTENT)
