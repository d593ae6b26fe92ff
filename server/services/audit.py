"""The audit log of admin and survey writes: who (key id and name), what (method, route,
building, resource id, status) and when (docs/api.md#audit-log).

One row per write request that reached a scope check, whatever its outcome, written in its own
transaction once the answer is known. Rows older than ``audit_retention_days`` are never listed
and are purged as new rows arrive, as the fix log's are (``server.services.fixlog``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from datetime import timedelta

from sqlalchemy.orm import Session

from server.db.base import utcnow
from server.db.ops_models import AuditRecord
from server.db.ops_repositories import AuditFilter, AuditRepository


@dataclass(frozen=True)
class AuditEntry:
    """One write, as the API layer saw it.

    Attributes
    ----------
    key_id, key_name : str
        The key that made the request (never its secret).
    method, route, path : str
        The HTTP method, the route template and the path sent.
    building_id, resource_id : str or None
        The building the route names and the resource written, when known.
    status : int
        The answer's HTTP status.
    request_id : str
        The request's ``X-Request-ID``.
    """

    key_id: str
    key_name: str
    method: str
    route: str
    path: str
    building_id: str | None
    resource_id: str | None
    status: int
    request_id: str


def record(session: Session, entry: AuditEntry, retention_days: int) -> AuditRecord:
    """Store ``entry`` and purge the rows past the retention; the caller commits."""
    now = utcnow()
    repo = AuditRepository(session)
    repo.purge_before(now - timedelta(days=retention_days))
    return repo.add(
        AuditRecord(
            created_at=now,
            key_id=entry.key_id[:64],
            key_name=entry.key_name[:200],
            method=entry.method,
            route=entry.route[:200],
            path=entry.path[:500],
            building_id=None if entry.building_id is None else entry.building_id[:64],
            resource_id=None if entry.resource_id is None else entry.resource_id[:200],
            status=entry.status,
            request_id=entry.request_id[:64],
        )
    )


def list_records(
    session: Session, where: AuditFilter, retention_days: int, *, limit: int, offset: int
) -> tuple[Sequence[AuditRecord], int]:
    """A page of the records matching ``where`` within the retention, newest first."""
    cutoff = utcnow() - timedelta(days=retention_days)
    since = cutoff if where.since is None else max(where.since, cutoff)
    return AuditRepository(session).list(replace(where, since=since), limit=limit, offset=offset)
