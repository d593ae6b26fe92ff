"""The audit log of admin and survey writes (scope ``admin``; docs/api.md#audit-log)."""

from __future__ import annotations

from datetime import UTC, datetime
from typing import Annotated, Literal

from fastapi import APIRouter, Query

from server.api import ops_schemas
from server.api.deps import Caller, PagingDep, SessionDep, SettingsDep
from server.api.policy import route_policy
from server.api.routing import KeyFirstRoute
from server.db.ops_repositories import AuditFilter
from server.errors import Forbidden, Unauthorized, ValidationFailed, responses
from server.services import audit

router = APIRouter(prefix="/v1/audit", tags=["keys"], route_class=KeyFirstRoute)

Method = Literal["POST", "PUT", "PATCH", "DELETE"]


def _utc(moment: datetime | None) -> datetime | None:
    # A time without a zone is read as UTC, the zone every stored time has.
    if moment is None or moment.tzinfo is not None:
        return moment
    return moment.replace(tzinfo=UTC)


@router.get(
    "",
    response_model=ops_schemas.AuditPage,
    responses=responses(Unauthorized, Forbidden, ValidationFailed),
    summary="Admin and survey writes: who, what, when (newest first)",
    description="Records older than `ONELAMP_AUDIT_RETENTION_DAYS` are never listed. "
    "`since` is inclusive, `until` exclusive.",
)
@route_policy(scope="admin")
def list_audit(
    session: SessionDep,
    settings: SettingsDep,
    _: Caller,
    paging: PagingDep,
    key_id: Annotated[str | None, Query(max_length=64)] = None,
    building_id: Annotated[str | None, Query(max_length=64)] = None,
    method: Method | None = None,
    status: Annotated[int | None, Query(ge=100, le=599)] = None,
    since: datetime | None = None,
    until: datetime | None = None,
) -> dict:
    where = AuditFilter(
        key_id=key_id,
        building_id=building_id,
        method=method,
        status=status,
        since=_utc(since),
        until=_utc(until),
    )
    rows, total = audit.list_records(
        session, where, settings.audit_retention_days, limit=paging.limit, offset=paging.offset
    )
    items = [
        {
            "created_at": r.created_at,
            "key_id": r.key_id,
            "key_name": r.key_name,
            "method": r.method,
            "route": r.route,
            "path": r.path,
            "building_id": r.building_id,
            "resource_id": r.resource_id,
            "status": r.status,
            "request_id": r.request_id,
        }
        for r in rows
    ]
    return {"items": items, "total": total}
