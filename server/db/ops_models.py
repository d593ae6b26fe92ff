"""Tables of the reliability and privacy features (migration 0003).

- ``idempotency_records``: one per (principal, Idempotency-Key) of a POST, with the request's
  hash and, once answered, the response to replay; expires after the retention window.
- ``building_privacy``: a building's opt-ins — the fix log and its retention, raw frames.
- ``fix_log``: the opt-in log of locate requests (docs/api.md#privacy-and-fix-log): request id,
  time, the inputs (features), the result; a device's rows can be deleted on request.
- ``fix_frames`` (migration 0008): the uploaded frame of a logged frame request, only for a
  building that sets ``store_raw_frames``; it goes with its fix row (erasure, retention).
"""

from __future__ import annotations

from datetime import datetime
from typing import Any

from sqlalchemy import (
    JSON,
    Boolean,
    ForeignKey,
    Integer,
    LargeBinary,
    String,
    UniqueConstraint,
)
from sqlalchemy.orm import Mapped, mapped_column

from server.db.base import Base, UTCDateTime


class IdempotencyRecord(Base):
    __tablename__ = "idempotency_records"
    __table_args__ = (UniqueConstraint("principal", "idem_key"),)

    id: Mapped[int] = mapped_column(primary_key=True)
    # The verified key's id (never its secret), so keys never share records.
    principal: Mapped[str] = mapped_column(String(64))
    idem_key: Mapped[str] = mapped_column(String(255))
    # SHA-256 of method, path, query, media type and body (a JSON body canonicalised).
    request_hash: Mapped[str] = mapped_column(String(64))
    method: Mapped[str] = mapped_column(String(8))
    path: Mapped[str] = mapped_column(String(500))
    # pending: reserved, running; committed: the request's transaction committed, response
    # not yet stored; completed: response stored and replayable.
    state: Mapped[str] = mapped_column(String(12))
    # Changes when an abandoned reservation is taken over, so the old holder cannot commit.
    token: Mapped[str] = mapped_column(String(32))
    status_code: Mapped[int | None] = mapped_column(Integer, nullable=True)
    response_headers: Mapped[dict[str, Any] | None] = mapped_column(JSON, nullable=True)
    response_body: Mapped[bytes | None] = mapped_column(LargeBinary, nullable=True)
    # False when the response held a secret that is never stored (a new API key).
    replayable: Mapped[bool] = mapped_column(Boolean, default=True)
    created_at: Mapped[datetime] = mapped_column(UTCDateTime())
    expires_at: Mapped[datetime] = mapped_column(UTCDateTime(), index=True)


class BuildingPrivacy(Base):
    __tablename__ = "building_privacy"

    building_pk: Mapped[int] = mapped_column(
        ForeignKey("buildings.id", ondelete="CASCADE"), primary_key=True
    )
    fix_log_enabled: Mapped[bool] = mapped_column(Boolean, default=False)
    fix_log_retention_days: Mapped[int] = mapped_column(Integer)
    store_raw_frames: Mapped[bool] = mapped_column(Boolean, default=False)
    updated_at: Mapped[datetime] = mapped_column(UTCDateTime())
    version: Mapped[int] = mapped_column(Integer)
    __mapper_args__ = {"version_id_col": version}  # noqa: RUF012


class FixRecord(Base):
    __tablename__ = "fix_log"

    id: Mapped[int] = mapped_column(primary_key=True)
    building_pk: Mapped[int] = mapped_column(
        ForeignKey("buildings.id", ondelete="CASCADE"), index=True
    )
    request_id: Mapped[str] = mapped_column(String(64))
    created_at: Mapped[datetime] = mapped_column(UTCDateTime(), index=True)
    # HMAC-SHA256 of the X-Device-ID the app sent under the device-id key (plain SHA-256 in
    # rows written before it: server/services/fixlog.py), or null.
    device_hash: Mapped[str | None] = mapped_column(String(64), nullable=True, index=True)
    key_id: Mapped[str | None] = mapped_column(String(64), nullable=True)
    path: Mapped[str] = mapped_column(String(16))
    outcome: Mapped[str] = mapped_column(String(40))
    algorithm: Mapped[str | None] = mapped_column(String(32), nullable=True)
    inputs: Mapped[dict[str, Any]] = mapped_column(JSON)
    result: Mapped[dict[str, Any] | None] = mapped_column(JSON, nullable=True)
    lamp_db_version: Mapped[str | None] = mapped_column(String(40), nullable=True)


class FixFrame(Base):
    __tablename__ = "fix_frames"

    fix_id: Mapped[int] = mapped_column(
        ForeignKey("fix_log.id", ondelete="CASCADE"), primary_key=True
    )
    media_type: Mapped[str] = mapped_column(String(32))
    data: Mapped[bytes] = mapped_column(LargeBinary)


class AuditRecord(Base):
    """One admin or survey write (migration 0005): who, what, when, and how it ended."""

    __tablename__ = "audit_log"

    id: Mapped[int] = mapped_column(primary_key=True)
    created_at: Mapped[datetime] = mapped_column(UTCDateTime(), index=True)
    key_id: Mapped[str] = mapped_column(String(64), index=True)
    key_name: Mapped[str] = mapped_column(String(200))
    method: Mapped[str] = mapped_column(String(8))
    # The route template (``/v1/buildings/{building_id}/lamps/{lamp_id}``), and the path sent.
    route: Mapped[str] = mapped_column(String(200))
    path: Mapped[str] = mapped_column(String(500))
    # No foreign key: the record outlives a deleted building.
    building_id: Mapped[str | None] = mapped_column(String(64), nullable=True, index=True)
    resource_id: Mapped[str | None] = mapped_column(String(200), nullable=True)
    status: Mapped[int] = mapped_column(Integer)
    request_id: Mapped[str] = mapped_column(String(64))
