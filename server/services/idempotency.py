"""Idempotency-Key for POSTs: a retried request is answered once, never executed twice.

A record per (verified key id, Idempotency-Key) holds the request's hash and, once answered,
its response, for ``idempotency_retention_s``. The request's own transaction marks the record
*committed* before it commits (``get_session`` calls :func:`mark_committed`), so the write and
the mark land together or not at all:

============================  ==========================================================
record found                  answer
============================  ==========================================================
none, or expired              run the request (reserve the key first)
same hash, completed          replay the stored status, headers and body
same hash, pending            409 idempotency-in-progress + Retry-After (another attempt
                              is running; after ``idempotency_lease_s`` it counts as
                              abandoned and the next attempt takes it over)
same hash, committed          409 idempotency-response-lost (the write landed but the
                              worker died before storing the answer: nothing is re-run)
different hash                422 idempotency-key-reused
============================  ==========================================================

A reservation taken over from an abandoned attempt gets a new token; the old attempt's
:func:`mark_committed` then finds no row and its transaction is rolled back, so exactly one
attempt ever commits. Failed attempts (non-2xx) release the reservation: they wrote nothing.
"""

from __future__ import annotations

import hashlib
import json
import secrets
import threading
import time
from dataclasses import dataclass
from datetime import timedelta
from typing import Any, Literal

from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session, sessionmaker

from server.db.base import utcnow
from server.db.ops_models import IdempotencyRecord
from server.db.ops_repositories import IdempotencyRepository
from server.errors import Conflict

MAX_KEY_LENGTH = 255
# Responses that carry a secret shown once: never stored, so never replayed.
SECRET_RESPONSE_PATHS = ("/v1/keys",)
STORED_HEADERS = ("content-type", "etag", "location")

_last_purge = 0.0
_purge_lock = threading.Lock()


def valid_key(value: str) -> bool:
    return 0 < len(value) <= MAX_KEY_LENGTH and all(32 <= ord(c) <= 126 for c in value)


def _is_json(media_type: str) -> bool:
    return media_type == "application/json" or media_type.endswith("+json")


def canonical_body(media_type: str, body: bytes) -> bytes:
    """The body as the request means it: a JSON body parsed and written back with sorted keys
    and no whitespace, so the same JSON with its keys in another order or spaced otherwise is
    the same request. A body that does not parse (or nests too deep) is taken byte for byte:
    the route refuses it anyway, and a retry sends the same bytes."""
    if not _is_json(media_type):
        return body
    try:
        doc = json.loads(body)
        return json.dumps(doc, sort_keys=True, separators=(",", ":"), ensure_ascii=False).encode()
    except (ValueError, RecursionError):
        return body


def request_hash(method: str, path: str, query: str, content_type: str, body: bytes) -> str:
    """The request's fingerprint: method, path, query, media type and canonical body."""
    media_type = content_type.split(";")[0].strip().lower()
    h = hashlib.sha256()
    for part in (method.upper(), path, query, media_type):
        h.update(part.encode("utf-8", "surrogateescape"))
        h.update(b"\0")
    h.update(canonical_body(media_type, body))
    return h.hexdigest()


@dataclass(frozen=True)
class Reservation:
    record_id: int
    token: str
    replayable: bool


@dataclass(frozen=True)
class Outcome:
    kind: Literal["proceed", "replay", "mismatch", "in_progress", "lost", "unreplayable"]
    reservation: Reservation | None = None
    status_code: int | None = None
    headers: dict[str, str] | None = None
    body: bytes | None = None


def _fresh_values(
    request_hash_: str, method: str, path: str, retention_s: int, replayable: bool
) -> dict[str, Any]:
    now = utcnow()
    return {
        "request_hash": request_hash_,
        "method": method,
        "path": path[:500],
        "state": "pending",
        "token": secrets.token_hex(16),
        "status_code": None,
        "response_headers": None,
        "response_body": None,
        "replayable": replayable,
        "created_at": now,
        "expires_at": now + timedelta(seconds=retention_s),
    }


def begin(
    factory: sessionmaker[Session],
    *,
    principal: str,
    idem_key: str,
    request_hash_: str,
    method: str,
    path: str,
    retention_s: int,
    lease_s: int,
) -> Outcome:
    """Reserve ``idem_key`` for this attempt, or say how an earlier attempt is answered."""
    _maybe_purge(factory)
    replayable = not path.startswith(SECRET_RESPONSE_PATHS)
    for _ in range(3):
        with factory() as session:
            repo = IdempotencyRepository(session)
            rec = repo.find(principal, idem_key)
            now = utcnow()
            if rec is None:
                values = _fresh_values(request_hash_, method, path, retention_s, replayable)
                try:
                    row = repo.add(
                        IdempotencyRecord(principal=principal, idem_key=idem_key, **values)
                    )
                    session.commit()
                except IntegrityError:
                    session.rollback()
                    continue  # another attempt reserved it first: look again
                return Outcome("proceed", Reservation(row.id, values["token"], replayable))
            expired = rec.expires_at <= now
            abandoned = rec.state == "pending" and rec.created_at <= now - timedelta(
                seconds=lease_s
            )
            if expired or (abandoned and rec.request_hash == request_hash_):
                values = _fresh_values(request_hash_, method, path, retention_s, replayable)
                states = ("pending", "committed", "completed") if expired else ("pending",)
                if repo.take_over(rec.id, rec.token, values, states=states):
                    session.commit()
                    return Outcome("proceed", Reservation(rec.id, values["token"], replayable))
                session.rollback()
                continue
            if rec.request_hash != request_hash_:
                return Outcome("mismatch")
            if rec.state == "completed":
                if not rec.replayable:
                    return Outcome("unreplayable", status_code=rec.status_code)
                return Outcome(
                    "replay",
                    status_code=rec.status_code,
                    headers=dict(rec.response_headers or {}),
                    body=rec.response_body or b"",
                )
            if rec.state == "committed":
                return Outcome("lost")
            return Outcome("in_progress")
    return Outcome("in_progress")


def mark_committed(session: Session, reservation: Reservation) -> None:
    """In the request's own transaction, just before it commits (see ``get_session``)."""
    ok = IdempotencyRepository(session).set_state(
        reservation.record_id, reservation.token, "pending", {"state": "committed"}
    )
    if not ok:
        raise Conflict(
            "This request's Idempotency-Key was taken over by a later attempt; "
            "nothing was written by this one."
        )


def complete(
    factory: sessionmaker[Session],
    reservation: Reservation,
    status_code: int,
    headers: dict[str, str],
    body: bytes,
) -> None:
    with factory() as session:
        IdempotencyRepository(session).complete(
            reservation.record_id,
            reservation.token,
            {
                "status_code": status_code,
                "response_headers": headers if reservation.replayable else None,
                "response_body": body if reservation.replayable else None,
            },
        )
        session.commit()


def release(factory: sessionmaker[Session], reservation: Reservation) -> None:
    with factory() as session:
        IdempotencyRepository(session).release(reservation.record_id, reservation.token)
        session.commit()


def _maybe_purge(factory: sessionmaker[Session], every_s: float = 300.0) -> None:
    global _last_purge
    with _purge_lock:
        if time.monotonic() - _last_purge < every_s:
            return
        _last_purge = time.monotonic()
    with factory() as session:
        IdempotencyRepository(session).purge_expired(utcnow())
        session.commit()
