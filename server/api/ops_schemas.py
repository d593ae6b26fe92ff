"""Bodies of the privacy, fix log and ping routes."""

from __future__ import annotations

from datetime import datetime
from typing import Annotated, Any

from pydantic import BaseModel, Field

from server.api.schemas import Request


class PrivacyIn(Request):
    fix_log_enabled: bool
    fix_log_retention_days: Annotated[int, Field(ge=1, le=3650)] | None = None
    store_raw_frames: bool = False


class PrivacyOut(BaseModel):
    building_id: str
    fix_log_enabled: bool
    fix_log_retention_days: int
    store_raw_frames: bool


class FixOut(BaseModel):
    request_id: str
    created_at: datetime
    device_hash: str | None
    key_id: str | None
    path: str
    outcome: str
    algorithm: str | None
    inputs: dict[str, Any]
    result: dict[str, Any] | None
    lamp_db_version: str | None
    # The uploaded frame is kept (GET .../fixes/{request_id}/frame): store_raw_frames.
    frame_stored: bool = False


class FixPage(BaseModel):
    items: list[FixOut]
    total: int


class DeviceErased(BaseModel):
    device_id: str
    # Fix log rows deleted, and tracks (each with its epochs).
    deleted: int
    tracks_deleted: int = 0


class Pong(BaseModel):
    status: str
    key_id: str
    scopes: list[str]
    # Requests each CPU pool of this worker runs at once (ONELAMP_CPU_CONCURRENCY): a client
    # that sends more at a time per worker meets 503 overloaded.
    cpu_pools: dict[str, int] = Field(default_factory=dict)


class AuditOut(BaseModel):
    """One admin or survey write (docs/api.md#audit-log)."""

    created_at: datetime
    key_id: str
    key_name: str
    method: str
    route: str
    path: str
    building_id: str | None
    resource_id: str | None
    status: int
    request_id: str


class AuditPage(BaseModel):
    items: list[AuditOut]
    total: int
