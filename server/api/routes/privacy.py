"""A building's privacy settings, its opt-in fix log, and erasing a device's history."""

from __future__ import annotations

from datetime import timedelta
from typing import Annotated

from fastapi import APIRouter, Path, Query, Response

from server.api import ops_schemas
from server.api.conditional import check_if_match, etag
from server.api.deps import Caller, IfMatch, PagingDep, SessionDep, SettingsDep
from server.api.policy import route_policy
from server.api.routing import KeyFirstRoute
from server.buildings import service as buildings
from server.db.base import utcnow
from server.db.ops_repositories import FixLogRepository
from server.db.repositories import BuildingRepository
from server.errors import (
    Forbidden,
    NotFound,
    PreconditionFailed,
    Unauthorized,
    ValidationFailed,
    responses,
)
from server.services import fixlog
from server.tracks import service as track_service

router = APIRouter(tags=["privacy"], route_class=KeyFirstRoute)

AUTH = (Unauthorized, Forbidden, ValidationFailed)
DeviceId = Annotated[str, Path(pattern=fixlog.DEVICE_ID_PATTERN)]


def _view(building_id: str, row: object) -> dict:
    return {
        "building_id": building_id,
        "fix_log_enabled": row.fix_log_enabled,  # type: ignore[attr-defined]
        "fix_log_retention_days": row.fix_log_retention_days,  # type: ignore[attr-defined]
        "store_raw_frames": row.store_raw_frames,  # type: ignore[attr-defined]
    }


@router.get(
    "/v1/buildings/{building_id}/privacy",
    response_model=ops_schemas.PrivacyOut,
    responses=responses(*AUTH, NotFound),
    summary="The building's privacy settings: fix log, its retention, raw frames",
)
@route_policy(scope="survey")
def get_privacy(
    building_id: str,
    session: SessionDep,
    settings: SettingsDep,
    _: Caller,
    response: Response,
) -> dict:
    b = buildings.get_building(session, building_id)
    policy = fixlog.policy_of(session, b, settings.fix_log_default_retention_days)
    response.headers["ETag"] = etag(fixlog.privacy_version(session, b))
    return {
        "building_id": building_id,
        "fix_log_enabled": policy.fix_log_enabled,
        "fix_log_retention_days": policy.fix_log_retention_days,
        "store_raw_frames": policy.store_raw_frames,
    }


@router.put(
    "/v1/buildings/{building_id}/privacy",
    response_model=ops_schemas.PrivacyOut,
    responses=responses(*AUTH, NotFound, PreconditionFailed),
    summary="Opt the building in or out of the fix log; allow raw frames to be stored",
    description="`If-Match` is optional here (the settings are replaced whole); when given "
    "it must match. Every worker applies the change on its next request.",
)
@route_policy(scope="survey")
def put_privacy(
    building_id: str,
    body: ops_schemas.PrivacyIn,
    session: SessionDep,
    settings: SettingsDep,
    _: Caller,
    response: Response,
    if_match: IfMatch = None,
) -> dict:
    b = buildings.get_building(session, building_id)
    if if_match is not None:
        what = f"the privacy settings of '{building_id}'"
        check_if_match(if_match, fixlog.privacy_version(session, b), what)
    row = fixlog.set_privacy(
        session,
        b,
        fix_log_enabled=body.fix_log_enabled,
        fix_log_retention_days=body.fix_log_retention_days,
        store_raw_frames=body.store_raw_frames,
        default_retention_days=settings.fix_log_default_retention_days,
    )
    # Locate workers cache the policy by lamp_db_version: bump it so all see the change.
    BuildingRepository(session).bump_lamp_db_version(b)
    response.headers["ETag"] = etag(row.version)
    return _view(building_id, row)


@router.get(
    "/v1/buildings/{building_id}/fixes",
    response_model=ops_schemas.FixPage,
    responses=responses(*AUTH, NotFound),
    summary="The building's fix log, newest first, within its retention",
)
@route_policy(scope="survey")
def list_fixes(
    building_id: str,
    session: SessionDep,
    settings: SettingsDep,
    _: Caller,
    paging: PagingDep,
    device_id: Annotated[str | None, Query(pattern=fixlog.DEVICE_ID_PATTERN)] = None,
) -> dict:
    b = buildings.get_building(session, building_id)
    policy = fixlog.policy_of(session, b, settings.fix_log_default_retention_days)
    since = utcnow() - timedelta(days=policy.fix_log_retention_days)
    rows, total = FixLogRepository(session).list(
        b.id,
        since=since,
        device_hashes=fixlog.device_hashes(device_id) if device_id else None,
        limit=paging.limit,
        offset=paging.offset,
    )
    framed = FixLogRepository(session).with_frames([r.id for r in rows])
    items = [
        {
            "request_id": r.request_id,
            "created_at": r.created_at,
            "device_hash": r.device_hash,
            "key_id": r.key_id,
            "path": r.path,
            "outcome": r.outcome,
            "algorithm": r.algorithm,
            "inputs": r.inputs,
            "result": r.result,
            "lamp_db_version": r.lamp_db_version,
            "frame_stored": r.id in framed,
        }
        for r in rows
    ]
    return {"items": items, "total": total}


@router.get(
    "/v1/buildings/{building_id}/fixes/{request_id}/frame",
    response_class=Response,
    responses={
        200: {
            "description": "The uploaded frame, as it was sent",
            "content": {t: {} for t in ("image/jpeg", "image/png", "image/webp")},
        },
        **responses(*AUTH, NotFound),
    },
    summary="The frame kept with a logged frame fix (store_raw_frames)",
)
@route_policy(scope="survey")
def get_fix_frame(
    building_id: str,
    request_id: Annotated[str, Path(max_length=64)],
    session: SessionDep,
    settings: SettingsDep,
    _: Caller,
) -> Response:
    b = buildings.get_building(session, building_id)
    frame = fixlog.stored_frame(session, b, request_id, settings.fix_log_default_retention_days)
    return Response(frame.data, media_type=frame.media_type)


@router.delete(
    "/v1/devices/{device_id}/fixes",
    response_model=ops_schemas.DeviceErased,
    responses=responses(*AUTH),
    summary="Erase one device's fix history and tracks in every building",
    description="The device is the `X-Device-ID` an app sent with its locate requests and "
    "the `device_id` it opened tracks with. Answers how many fix log rows (`deleted`) and "
    "tracks (`tracks_deleted`) were deleted (0 when there were none).",
)
@route_policy(scope="locate")
def erase_device(device_id: DeviceId, session: SessionDep, principal: Caller) -> dict:
    # A building-scoped key erases the device's rows in its own buildings only.
    deleted = FixLogRepository(session).delete_device(
        fixlog.device_hashes(device_id), building_ids=principal.buildings
    )
    tracks = track_service.erase_device(session, device_id, principal.buildings)
    return {"device_id": device_id, "deleted": deleted, "tracks_deleted": tracks}
