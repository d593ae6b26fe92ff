"""The opt-in fix log and a building's privacy settings (docs/api.md#privacy-and-fix-log).

A building opts in with ``PUT /v1/buildings/{id}/privacy`` (``fix_log_enabled``); from then
on every locate request against it is logged: request id, time, the key id, a pseudonymous
device id, the inputs (the request's features — never a frame), and the result or the
problem's slug. Rows older than the building's ``fix_log_retention_days`` are never listed
and are purged as new rows arrive. ``DELETE /v1/devices/{device_id}/fixes`` erases one
device's history in every building (its fix log rows and its tracks, docs/tracking.md).

**Device id.** An app that wants its users' histories to be erasable sends
``X-Device-ID``: an opaque id it chooses per installation (1–64 characters
``[A-Za-z0-9._:-]``; not a hardware id). Only its SHA-256 is stored.

**Raw frames** are never stored unless the building sets ``store_raw_frames`` (the frame
route asks :func:`frames_allowed`); the setting exists before any frame is.

``server.api.observe.FixObserver`` wraps the locate routes and calls :func:`record_fix`.
"""

from __future__ import annotations

import hashlib
import threading
import time
from dataclasses import dataclass
from datetime import timedelta
from typing import Any

from sqlalchemy.orm import Session

from server.db.base import utcnow
from server.db.models import Building
from server.db.ops_models import BuildingPrivacy, FixRecord
from server.db.ops_repositories import FixLogRepository, PrivacyRepository, building_pk_of

DEVICE_ID_PATTERN = r"^[A-Za-z0-9._:-]{1,64}$"
PURGE_EVERY_S = 60.0


def device_hash(device_id: str) -> str:
    return hashlib.sha256(device_id.encode("utf-8")).hexdigest()


@dataclass(frozen=True)
class Policy:
    building_pk: int
    fix_log_enabled: bool
    fix_log_retention_days: int
    store_raw_frames: bool


def policy_of(session: Session, building: Building, default_retention_days: int) -> Policy:
    row = PrivacyRepository(session).get(building.id)
    if row is None:
        return Policy(building.id, False, default_retention_days, False)
    return Policy(
        building.id, row.fix_log_enabled, row.fix_log_retention_days, row.store_raw_frames
    )


def retention_days(session: Session, building_pk: int, default_retention_days: int) -> int:
    """How long the building keeps what it stores of a device (its fix log and its tracks):
    its ``fix_log_retention_days``, or the default while it has never set one."""
    row = PrivacyRepository(session).get(building_pk)
    return default_retention_days if row is None else row.fix_log_retention_days


def set_privacy(
    session: Session,
    building: Building,
    *,
    fix_log_enabled: bool,
    fix_log_retention_days: int | None,
    store_raw_frames: bool,
    default_retention_days: int,
) -> BuildingPrivacy:
    """Replace the building's settings (a first write creates them at version 1)."""
    repo = PrivacyRepository(session)
    row = repo.get(building.id)
    if row is None:
        return repo.add(
            BuildingPrivacy(
                building_pk=building.id,
                fix_log_enabled=fix_log_enabled,
                fix_log_retention_days=fix_log_retention_days or default_retention_days,
                store_raw_frames=store_raw_frames,
                updated_at=utcnow(),
                version=1,
            )
        )
    row.fix_log_enabled = fix_log_enabled
    if fix_log_retention_days is not None:
        row.fix_log_retention_days = fix_log_retention_days
    row.store_raw_frames = store_raw_frames
    row.updated_at = utcnow()
    session.flush()
    return row


def privacy_version(session: Session, building: Building) -> int:
    """The settings' version (their ETag); 0 while the building has never changed them."""
    row = PrivacyRepository(session).get(building.id)
    return 0 if row is None else row.version


def frames_allowed(session: Session, building: Building) -> bool:
    """Whether the building asked for raw frames to be stored (default: never)."""
    row = PrivacyRepository(session).get(building.id)
    return bool(row is not None and row.store_raw_frames)


class PolicyCache:
    """Per process: each building's policy, valid while its ``lamp_db_version`` holds (a
    privacy change bumps that version, so every worker sees it on its next request)."""

    def __init__(self) -> None:
        self._items: dict[str, tuple[str, Policy | None]] = {}
        self._lock = threading.Lock()
        self._purged: dict[int, float] = {}

    def get(self, building_id: str, version: str) -> tuple[bool, Policy | None]:
        with self._lock:
            item = self._items.get(building_id)
        if item is None or item[0] != version:
            return False, None
        return True, item[1]

    def put(self, building_id: str, version: str, policy: Policy | None) -> None:
        with self._lock:
            self._items[building_id] = (version, policy)
            if len(self._items) > 4096:
                self._items.pop(next(iter(self._items)))

    def due_for_purge(self, building_pk: int) -> bool:
        now = time.monotonic()
        with self._lock:
            if now - self._purged.get(building_pk, -1e9) < PURGE_EVERY_S:
                return False
            self._purged[building_pk] = now
            return True


def _load_policy(session: Session, building_id: str, default_retention_days: int) -> Policy | None:
    pk = building_pk_of(session, building_id)
    if pk is None:
        return None
    row = PrivacyRepository(session).get(pk)
    if row is None:
        return Policy(pk, False, default_retention_days, False)
    return Policy(pk, row.fix_log_enabled, row.fix_log_retention_days, row.store_raw_frames)


def inputs_summary(body: Any) -> dict[str, Any]:
    """The request as validated (features, orientation, camera, algorithm) — what is needed
    to re-run it; a frame route passes its meta and the extracted features, never pixels."""
    if hasattr(body, "model_dump"):
        data: dict[str, Any] = body.model_dump(mode="json", exclude_none=True)
        return data
    return dict(body)


def result_summary(result: dict[str, Any]) -> dict[str, Any]:
    keys = ("position", "level", "heading_deg", "accuracy", "algorithm", "mode", "quality_flags")
    out = {k: result.get(k) for k in keys}
    out["lamp_ids"] = [lamp.get("lamp_id") for lamp in result.get("lamps", [])]
    out["total_ms"] = (result.get("timing_ms") or {}).get("total")
    if result.get("features"):
        out["features"] = result["features"]  # the frame path's extracted features (re-runnable)
    return out


def record_fix(
    factory: Any,
    policies: PolicyCache,
    *,
    building_id: str,
    lamp_db_version: str,
    default_retention_days: int,
    request_id: str,
    device_id: str | None,
    key_id: str | None,
    path: str,
    outcome: str,
    algorithm: str | None,
    body: Any,
    result: dict[str, Any] | None,
) -> bool:
    """Write one fix log row if the building opted in (own transaction); whether it did.

    ``body`` and ``result`` are the request and the answer; they are summarised
    (:func:`inputs_summary`, :func:`result_summary`) only for a building that logs.
    """
    known, policy = policies.get(building_id, lamp_db_version)
    if not known:
        with factory() as session:
            policy = _load_policy(session, building_id, default_retention_days)
        policies.put(building_id, lamp_db_version, policy)
    if policy is None or not policy.fix_log_enabled:
        return False
    with factory() as session:
        repo = FixLogRepository(session)
        now = utcnow()
        repo.add(
            FixRecord(
                building_pk=policy.building_pk,
                request_id=request_id[:64],
                created_at=now,
                device_hash=device_hash(device_id) if device_id else None,
                key_id=key_id,
                path=path,
                outcome=outcome[:40],
                algorithm=algorithm,
                inputs=inputs_summary(body),
                result=result_summary(result) if result is not None else None,
                lamp_db_version=lamp_db_version,
            )
        )
        if policies.due_for_purge(policy.building_pk):
            repo.purge_before(
                policy.building_pk, now - timedelta(days=policy.fix_log_retention_days)
            )
        session.commit()
        return True
