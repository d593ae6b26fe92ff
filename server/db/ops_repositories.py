"""Repositories of the reliability and privacy tables (see ``ops_models``); they never commit."""

from __future__ import annotations

from collections.abc import Collection, Sequence
from dataclasses import dataclass
from datetime import datetime
from typing import Any

from sqlalchemy import delete, func, select, update
from sqlalchemy.orm import Session

from server.db.base import utcnow
from server.db.models import Building
from server.db.ops_models import (
    AuditRecord,
    BuildingPrivacy,
    FixFrame,
    FixRecord,
    IdempotencyRecord,
)


def _rowcount(result: Any) -> int:
    """Rows an UPDATE or DELETE matched (a CursorResult's rowcount)."""
    return int(getattr(result, "rowcount", 0) or 0)


class IdempotencyRepository:
    def __init__(self, session: Session) -> None:
        self.session = session

    def find(self, principal: str, idem_key: str) -> IdempotencyRecord | None:
        return self.session.scalar(
            select(IdempotencyRecord).where(
                IdempotencyRecord.principal == principal, IdempotencyRecord.idem_key == idem_key
            )
        )

    def add(self, record: IdempotencyRecord) -> IdempotencyRecord:
        self.session.add(record)
        self.session.flush()
        return record

    def take_over(
        self, record_id: int, old_token: str, values: dict[str, Any], *, states: Sequence[str]
    ) -> bool:
        """Replace an abandoned or expired record's contents, if nobody changed it meanwhile."""
        result = self.session.execute(
            update(IdempotencyRecord)
            .where(
                IdempotencyRecord.id == record_id,
                IdempotencyRecord.token == old_token,
                IdempotencyRecord.state.in_(states),
            )
            .values(**values)
            .execution_options(synchronize_session=False)
        )
        return _rowcount(result) > 0

    def set_state(
        self, record_id: int, token: str, from_state: str, values: dict[str, Any]
    ) -> bool:
        result = self.session.execute(
            update(IdempotencyRecord)
            .where(
                IdempotencyRecord.id == record_id,
                IdempotencyRecord.token == token,
                IdempotencyRecord.state == from_state,
            )
            .values(**values)
            .execution_options(synchronize_session=False)
        )
        return _rowcount(result) > 0

    def complete(self, record_id: int, token: str, values: dict[str, Any]) -> bool:
        result = self.session.execute(
            update(IdempotencyRecord)
            .where(IdempotencyRecord.id == record_id, IdempotencyRecord.token == token)
            .values(state="completed", **values)
            .execution_options(synchronize_session=False)
        )
        return _rowcount(result) > 0

    def release(self, record_id: int, token: str) -> None:
        """Drop a reservation whose request wrote nothing (it failed)."""
        self.session.execute(
            delete(IdempotencyRecord)
            .where(
                IdempotencyRecord.id == record_id,
                IdempotencyRecord.token == token,
                IdempotencyRecord.state == "pending",
            )
            .execution_options(synchronize_session=False)
        )

    def purge_expired(self, now: datetime) -> int:
        result = self.session.execute(
            delete(IdempotencyRecord)
            .where(IdempotencyRecord.expires_at < now)
            .execution_options(synchronize_session=False)
        )
        return _rowcount(result)


class PrivacyRepository:
    def __init__(self, session: Session) -> None:
        self.session = session

    def get(self, building_pk: int) -> BuildingPrivacy | None:
        return self.session.get(BuildingPrivacy, building_pk)

    def add(self, row: BuildingPrivacy) -> BuildingPrivacy:
        self.session.add(row)
        self.session.flush()
        return row


class FixLogRepository:
    def __init__(self, session: Session) -> None:
        self.session = session

    def add(self, row: FixRecord) -> FixRecord:
        self.session.add(row)
        self.session.flush()
        return row

    def list(
        self,
        building_pk: int,
        *,
        since: datetime,
        device_hashes: Collection[str] | None,
        limit: int,
        offset: int,
    ) -> tuple[Sequence[FixRecord], int]:
        cond = [FixRecord.building_pk == building_pk, FixRecord.created_at >= since]
        if device_hashes is not None:
            cond.append(FixRecord.device_hash.in_(sorted(device_hashes)))
        total = self.session.scalar(select(func.count()).select_from(FixRecord).where(*cond)) or 0
        rows = self.session.scalars(
            select(FixRecord)
            .where(*cond)
            .order_by(FixRecord.created_at.desc(), FixRecord.id.desc())
            .limit(limit)
            .offset(offset)
        ).all()
        return rows, total

    def delete_device(
        self,
        device_hashes: Collection[str],
        building_pk: int | None = None,
        *,
        building_ids: Collection[str] | None = None,
    ) -> int:
        """Delete a device's rows (any of its pseudonyms): in one building, in the buildings
        named, or everywhere."""
        stmt = delete(FixRecord).where(FixRecord.device_hash.in_(sorted(device_hashes)))
        if building_pk is not None:
            stmt = stmt.where(FixRecord.building_pk == building_pk)
        if building_ids is not None:
            pks = select(Building.id).where(Building.building_id.in_(sorted(building_ids)))
            stmt = stmt.where(FixRecord.building_pk.in_(pks.scalar_subquery()))
        result = self.session.execute(stmt.execution_options(synchronize_session=False))
        return _rowcount(result)

    def add_frame(self, fix: FixRecord, media_type: str, data: bytes) -> None:
        self.session.flush()  # the fix row's id
        self.session.add(FixFrame(fix_id=fix.id, media_type=media_type, data=data))

    def with_frames(self, fix_ids: Collection[int]) -> set[int]:
        """Which of ``fix_ids`` have a stored frame."""
        if not fix_ids:
            return set()
        stmt = select(FixFrame.fix_id).where(FixFrame.fix_id.in_(sorted(fix_ids)))
        return set(self.session.scalars(stmt))

    def frame_of(self, building_pk: int, request_id: str, since: datetime) -> FixFrame | None:
        """The stored frame of the building's fix ``request_id`` within its retention."""
        stmt = (
            select(FixFrame)
            .join(FixRecord, FixRecord.id == FixFrame.fix_id)
            .where(
                FixRecord.building_pk == building_pk,
                FixRecord.request_id == request_id,
                FixRecord.created_at >= since,
            )
            .limit(1)
        )
        return self.session.scalars(stmt).first()

    def purge_before(self, building_pk: int, cutoff: datetime) -> int:
        result = self.session.execute(
            delete(FixRecord)
            .where(FixRecord.building_pk == building_pk, FixRecord.created_at < cutoff)
            .execution_options(synchronize_session=False)
        )
        return _rowcount(result)


@dataclass(frozen=True)
class AuditFilter:
    """What ``GET /v1/audit`` may narrow its answer to (None: no condition)."""

    key_id: str | None = None
    building_id: str | None = None
    method: str | None = None
    status: int | None = None
    since: datetime | None = None
    until: datetime | None = None


class AuditRepository:
    def __init__(self, session: Session) -> None:
        self.session = session

    def add(self, row: AuditRecord) -> AuditRecord:
        self.session.add(row)
        self.session.flush()
        return row

    def list(
        self, where: AuditFilter, *, limit: int, offset: int
    ) -> tuple[Sequence[AuditRecord], int]:
        """Matching records, newest first, and how many match in all."""
        cond = _audit_conditions(where)
        total = self.session.scalar(select(func.count()).select_from(AuditRecord).where(*cond))
        rows = self.session.scalars(
            select(AuditRecord)
            .where(*cond)
            .order_by(AuditRecord.created_at.desc(), AuditRecord.id.desc())
            .limit(limit)
            .offset(offset)
        ).all()
        return rows, total or 0

    def purge_before(self, cutoff: datetime) -> int:
        result = self.session.execute(
            delete(AuditRecord)
            .where(AuditRecord.created_at < cutoff)
            .execution_options(synchronize_session=False)
        )
        return _rowcount(result)


def _audit_conditions(where: AuditFilter) -> list[Any]:
    pairs = (
        (where.key_id, AuditRecord.key_id),
        (where.building_id, AuditRecord.building_id),
        (where.method, AuditRecord.method),
        (where.status, AuditRecord.status),
    )
    cond: list[Any] = [column == value for value, column in pairs if value is not None]
    if where.since is not None:
        cond.append(AuditRecord.created_at >= where.since)
    if where.until is not None:
        cond.append(AuditRecord.created_at < where.until)
    return cond


def building_pk_of(session: Session, building_id: str) -> int | None:
    return session.scalar(select(Building.id).where(Building.building_id == building_id))


def now() -> datetime:
    return utcnow()
