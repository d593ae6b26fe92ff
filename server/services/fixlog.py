"""The opt-in fix log and a building's privacy settings (docs/api.md#privacy-and-fix-log).

A building opts in with ``PUT /v1/buildings/{id}/privacy`` (``fix_log_enabled``); from then
on every locate request against it is logged: request id, time, the key id, a pseudonymous
device id, the inputs (the request's features; the frame only as below), and the result or
the problem's slug. Rows older than the building's ``fix_log_retention_days`` are never listed
and are purged as new rows arrive. ``DELETE /v1/devices/{device_id}/fixes`` erases one
device's history in every building (its fix log rows and its tracks, docs/tracking.md).

**Device id.** An app that wants its users' histories to be erasable sends
``X-Device-ID``: an opaque id it chooses per installation (1–64 characters
``[A-Za-z0-9._:-]``; not a hardware id). Only a keyed pseudonym of it is stored: its
HMAC-SHA256 under the server's device-id key (:mod:`server.device_key`), which is kept out of
the database, so predictable ids cannot be recovered from the log by hashing guesses (a plain
SHA-256 could be). Rows written before the key (plain SHA-256) are still found by
:func:`device_hashes` when a device's history is listed or erased, until retention purges them.

**Raw frames** are never stored unless the building sets ``store_raw_frames``: then the frame
of each logged ``/v1/locate/frame`` request is kept with its row (``fix_frames``), listed as
``frame_stored`` and served by ``GET /v1/buildings/{id}/fixes/{request_id}/frame``; it is
erased and expires with its row. Frames are rows of the fix log, so a building that does not
log fixes stores none, and a fix held through a database outage (:class:`FixBacklog`) is
written without its frame (a worker does not hold megabytes per fix in memory).

``server.api.observe.FixObserver`` wraps the locate routes and calls :func:`record_fix`.

**During a database outage** the locate routes answer from the cache (docs/api.md#database-outages)
and the policy cannot be read: such fixes are held in the worker's :class:`FixBacklog` and
written, with the time they were answered, once the database answers again; what cannot be
held is counted as lost (``onelamp_fix_log_lost_total``); what a worker held when it stopped
or crashed is taken over from its spool by the next to start (:mod:`server.services.fix_spool`).
"""

from __future__ import annotations

import hashlib
import hmac
import logging
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, replace
from datetime import datetime, timedelta
from pathlib import Path
from typing import Any

from sqlalchemy.orm import Session

from server.db.base import utcnow
from server.db.models import Building
from server.db.ops_models import BuildingPrivacy, FixFrame, FixRecord
from server.db.ops_repositories import FixLogRepository, PrivacyRepository, building_pk_of
from server.device_key import resolve_device_key
from server.errors import NotFound
from server.observability.metrics import FIX_LOG_LOST, FIX_LOG_RECOVERED
from server.services.fix_spool import FixSpool
from server.settings import Settings

log = logging.getLogger("onelamp.fixlog")

DEVICE_ID_PATTERN = r"^[A-Za-z0-9._:-]{1,64}$"
PURGE_EVERY_S = 60.0


class _DeviceKey:
    """The process's device-id key: set by the app at start-up (:func:`use_device_key`),
    read from the data directory on first use. One per process, like the deployment it keys."""

    def __init__(self) -> None:
        self._given: str | None = None
        self._data_dir: Path | None = None
        self._key: bytes | None = None
        self._lock = threading.Lock()

    def configure(self, given: str | None, data_dir: Path) -> None:
        with self._lock:
            if (given, data_dir) != (self._given, self._data_dir):
                self._given, self._data_dir, self._key = given, data_dir, None

    def get(self) -> bytes:
        with self._lock:
            if self._key is None:
                if self._data_dir is None:  # no app configured it: the settings' own
                    settings = Settings()
                    secret = settings.device_id_key
                    self._given = secret.get_secret_value() if secret else None
                    self._data_dir = settings.data_dir
                self._key = resolve_device_key(self._given, self._data_dir)
            return self._key


_DEVICE_KEY = _DeviceKey()


def use_device_key(settings: Settings) -> None:
    """Key this process's device pseudonyms with ``settings``' device-id key (lazily read)."""
    given = settings.device_id_key.get_secret_value() if settings.device_id_key else None
    if given:
        resolve_device_key(given, settings.data_dir)  # a weak key is refused at start-up
    _DEVICE_KEY.configure(given, settings.data_dir)


def device_hash(device_id: str) -> str:
    """The stored pseudonym of ``device_id``: HMAC-SHA256 under the device-id key."""
    return hmac.new(_DEVICE_KEY.get(), device_id.encode("utf-8"), hashlib.sha256).hexdigest()


def device_hashes(device_id: str) -> tuple[str, str]:
    """Every pseudonym ``device_id``'s rows may carry: the keyed one, then the plain SHA-256
    of rows written before pseudonyms were keyed."""
    return device_hash(device_id), hashlib.sha256(device_id.encode("utf-8")).hexdigest()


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


def stored_frame(
    session: Session, building: Building, request_id: str, default_retention_days: int
) -> FixFrame:
    """The frame kept with the building's fix ``request_id`` (within its retention).

    Raises
    ------
    NotFound
        When there is none: no such fix, past its retention, or no frame kept with it.
    """
    policy = policy_of(session, building, default_retention_days)
    since = utcnow() - timedelta(days=policy.fix_log_retention_days)
    frame = FixLogRepository(session).frame_of(building.id, request_id, since)
    if frame is None:
        raise NotFound(f"No frame is kept for fix '{request_id}' of '{building.building_id}'.")
    return frame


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


@dataclass(frozen=True)
class PendingFix:
    """One locate request to log, as the locate route saw it (``body`` and ``result`` are
    summarised only for a building that logs: :func:`inputs_summary`, :func:`result_summary`).
    ``created_at`` is when it was answered, so a row written late keeps its time."""

    building_id: str
    lamp_db_version: str
    request_id: str
    device_id: str | None
    key_id: str | None
    path: str
    outcome: str
    algorithm: str | None
    body: Any
    result: dict[str, Any] | None
    created_at: datetime
    frame: bytes | None = None  # the uploaded frame (frame path), kept if the building asks
    # Set on a fix held through an outage: ``body`` and ``result`` are already summarised
    # and the device is its stored pseudonym (``device_hash``); the id itself is not kept.
    summarised: bool = False
    device_hash: str | None = None

    def held(self) -> PendingFix:
        """The fix as a backlog holds it: summarised, pseudonymised, without its frame."""
        if self.summarised:
            return self
        return replace(
            self,
            body=inputs_summary(self.body),
            result=result_summary(self.result) if self.result is not None else None,
            device_id=None,
            device_hash=device_hash(self.device_id) if self.device_id else None,
            frame=None,
            summarised=True,
        )

    def as_json(self) -> dict[str, Any]:
        """The held fix as JSON (:mod:`server.services.fix_spool`)."""
        fix = self.held()
        return {
            "building_id": fix.building_id,
            "lamp_db_version": fix.lamp_db_version,
            "request_id": fix.request_id,
            "device_hash": fix.device_hash,
            "key_id": fix.key_id,
            "path": fix.path,
            "outcome": fix.outcome,
            "algorithm": fix.algorithm,
            "body": fix.body,
            "result": fix.result,
            "created_at": fix.created_at.isoformat(),
        }

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> PendingFix:
        return cls(
            building_id=str(data["building_id"]),
            lamp_db_version=str(data["lamp_db_version"]),
            request_id=str(data["request_id"]),
            device_id=None,
            key_id=data.get("key_id"),
            path=str(data["path"]),
            outcome=str(data["outcome"]),
            algorithm=data.get("algorithm"),
            body=dict(data["body"]),
            result=data.get("result"),
            created_at=datetime.fromisoformat(data["created_at"]),
            summarised=True,
            device_hash=data.get("device_hash"),
        )

    def stored_device_hash(self) -> str | None:
        if self.summarised:
            return self.device_hash
        return device_hash(self.device_id) if self.device_id else None

    def stored_result(self) -> dict[str, Any] | None:
        if self.summarised or self.result is None:
            return self.result
        return result_summary(self.result)


def frame_media_type(data: bytes) -> str:
    """The stored frame's media type, from its signature (the upload route accepted only these)."""
    if data.startswith(b"\xff\xd8"):
        return "image/jpeg"
    if data.startswith(b"\x89PNG"):
        return "image/png"
    if data[:4] == b"RIFF" and data[8:12] == b"WEBP":
        return "image/webp"
    return "application/octet-stream"


def logs_for_certain_not(policies: PolicyCache, fix: PendingFix) -> bool:
    """Whether this worker knows, without the database, that the fix's building does not log."""
    known, policy = policies.get(fix.building_id, fix.lamp_db_version)
    return known and (policy is None or not policy.fix_log_enabled)


def record_fix(
    factory: Any, policies: PolicyCache, fix: PendingFix, *, default_retention_days: int
) -> bool:
    """Write one fix log row if the building opted in (own transaction); whether it did."""
    known, policy = policies.get(fix.building_id, fix.lamp_db_version)
    if not known:
        with factory() as session:
            policy = _load_policy(session, fix.building_id, default_retention_days)
        policies.put(fix.building_id, fix.lamp_db_version, policy)
    if policy is None or not policy.fix_log_enabled:
        return False
    with factory() as session:
        repo = FixLogRepository(session)
        row = repo.add(
            FixRecord(
                building_pk=policy.building_pk,
                request_id=fix.request_id[:64],
                created_at=fix.created_at,
                device_hash=fix.stored_device_hash(),
                key_id=fix.key_id,
                path=fix.path,
                outcome=fix.outcome[:40],
                algorithm=fix.algorithm,
                inputs=inputs_summary(fix.body),
                result=fix.stored_result(),
                lamp_db_version=fix.lamp_db_version,
            )
        )
        if policy.store_raw_frames and fix.frame is not None:
            repo.add_frame(row, frame_media_type(fix.frame), fix.frame)
        if policies.due_for_purge(policy.building_pk):
            repo.purge_before(
                policy.building_pk, utcnow() - timedelta(days=policy.fix_log_retention_days)
            )
        session.commit()
        return True


class FixBacklog:
    """Per worker: fixes answered from the cache while the database was away, written once
    it answers again (oldest first, a few per request so no one request pays for the whole
    outage). At most ``capacity`` are held; past that a fix is dropped and counted in
    ``onelamp_fix_log_lost_total{reason="backlog-full"}``, as is one whose write failed
    :data:`MAX_FAILURES` times (``write-failed``): a fix log is then incomplete, never
    silently.

    With a ``spool`` (:mod:`server.services.fix_spool`) the backlog is mirrored on disk: what
    a worker holds when it stops or dies is taken over by the next one to start
    (:meth:`recover`); without one, what it holds at shutdown is counted lost (``shutdown``).
    """

    DRAIN_PER_REQUEST = 32
    MAX_FAILURES = 3

    def __init__(self, capacity: int, spool: FixSpool | None = None) -> None:
        self.capacity = capacity
        self.spool = spool
        self._held: deque[tuple[PendingFix, int, int]] = deque()  # (fix, failed writes, seq)
        self._seq = 0
        self._writing = 0  # fixes taken out by drain() and not yet finished
        self._lock = threading.Lock()

    def __len__(self) -> int:
        return len(self._held)

    def hold(self, fix: PendingFix) -> bool:
        """Keep ``fix`` for later; False (and counted lost) when the backlog is full."""
        with self._lock:
            if len(self._held) < self.capacity:
                kept = fix.held()
                self._seq += 1
                self._spool_add(self._seq, kept)
                self._held.append((kept, 0, self._seq))
                return True
        FIX_LOG_LOST.labels(reason="backlog-full").inc()
        return False

    def _spool_add(self, seq: int, fix: PendingFix) -> None:
        if self.spool is None:
            return
        try:
            self.spool.add(seq, fix.as_json())
        except OSError as err:  # a read-only or full data directory: memory only from now
            log.warning("fix log: cannot spool held fixes (%s); they stay in memory", err)
            self.spool = None

    def _finished(self, seq: int | None) -> None:
        """A fix taken by drain() was written or dropped (``seq``), or put back (None)."""
        with self._lock:
            self._writing -= 1
            if self.spool is None or seq is None:
                return
            if self._held or self._writing:
                self.spool.done(seq)
            else:
                self.spool.clear()

    def drain(self, write: Callable[[PendingFix], object]) -> int:
        """Write up to :data:`DRAIN_PER_REQUEST` held fixes with ``write``; how many went.

        A write that fails puts its fix back at the front and re-raises (the database went
        away again), unless that fix has failed :data:`MAX_FAILURES` times: then it is dropped
        and counted, so one bad row cannot block the rest."""
        done = 0
        while done < self.DRAIN_PER_REQUEST:
            with self._lock:
                if not self._held:
                    break
                fix, failures, seq = self._held.popleft()
                self._writing += 1
            try:
                write(fix)
            except Exception:
                if failures + 1 >= self.MAX_FAILURES:
                    FIX_LOG_LOST.labels(reason="write-failed").inc()
                    self._finished(seq)
                else:
                    with self._lock:
                        self._held.appendleft((fix, failures + 1, seq))
                    self._finished(None)
                raise
            self._finished(seq)
            done += 1
        return done

    def recover(self) -> int:
        """At start-up: hold what the spools of this database's stopped workers still held
        (counted in ``onelamp_fix_log_recovered_total``); how many."""
        if self.spool is None:
            return 0
        recovered = 0
        for fixes, unreadable in self.spool.orphans():
            if unreadable:
                FIX_LOG_LOST.labels(reason="spool-unreadable").inc(unreadable)
            for data in fixes:
                try:
                    fix = PendingFix.from_json(data)
                except (KeyError, TypeError, ValueError):
                    FIX_LOG_LOST.labels(reason="spool-unreadable").inc()
                    continue
                if self.hold(fix):
                    recovered += 1
        FIX_LOG_RECOVERED.inc(recovered)
        return recovered

    def abandon(self) -> int:
        """At shutdown: what is still held is left in the spool for the next worker, or,
        without one, counted as lost; how many."""
        with self._lock:
            left = len(self._held)
            self._held.clear()
            if self.spool is not None:
                self.spool.close(keep=left > 0)
                return left
        if left:
            FIX_LOG_LOST.labels(reason="shutdown").inc(left)
        return left
