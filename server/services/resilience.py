"""Answering locate requests through a database outage, for a bounded time.

A locate request reads three things from the database: the API key, the building's
``lamp_db_version`` (to validate the per-process lamp snapshot) and the camera profile (the
last two in one round trip, ``server.services.identify.load_for_locate``). Each is read from
the database on every request while it answers — so a revoked key or a changed
lamp is seen at once — and each successful read is remembered, with the time it was last
confirmed, by this worker. When a read fails because the database does not answer
(connection refused, pool exhausted, connection lost), the worker uses what it last confirmed
if that is younger than ``db_outage_grace_s``, and the answer carries the quality flag
``stale-lamp-db``; otherwise the request is answered 503 with ``Retry-After``.

Only the locate scope is served this way (admin and survey routes need the database and get
503, with nothing written). A key is refused on every worker as soon as its revocation is
committed, whenever the database answers. Through an outage a worker honours a key only if
it knows of no revocation since it confirmed the key (:class:`ConfirmedKeys`): every key
lookup also reads how many keys have ever been revoked. Revocation is a database write, so
none can happen during the outage; the one left open is a revocation committed after the
worker's last successful key lookup (of any key) and before the outage, which the worker
had no chance to read: that key may locate on that worker until its grace runs out. A worker
under traffic looks keys up on every request, so for it that is the last moments before the
outage; an idle worker's window reaches back to its last request (at most the grace).
"""

from __future__ import annotations

import contextvars
import threading
import time
from collections import OrderedDict
from collections.abc import Hashable
from typing import Generic, TypeVar

from sqlalchemy.exc import DBAPIError, InterfaceError, OperationalError
from sqlalchemy.exc import TimeoutError as PoolTimeoutError
from sqlalchemy.orm import Session

from server.services.cache import StoredCamera

STALE_FLAG = "stale-lamp-db"


class RequestContext:
    """Per request: the app's fallbacks and the degradation flags raised while answering.

    The observability middleware binds a fresh one per request, so dependencies and the route
    (which run in threadpool copies of the request's context) share it."""

    __slots__ = ("fallbacks", "flags")

    def __init__(self, fallbacks: Fallbacks | None) -> None:
        self.fallbacks = fallbacks
        self.flags: list[str] = []


_CONTEXT: contextvars.ContextVar[RequestContext | None] = contextvars.ContextVar(
    "onelamp_request_resilience", default=None
)


def bind(fallbacks: Fallbacks | None) -> contextvars.Token[RequestContext | None]:
    return _CONTEXT.set(RequestContext(fallbacks))


def unbind(token: contextvars.Token[RequestContext | None]) -> None:
    _CONTEXT.reset(token)


def flag_degraded(name: str = STALE_FLAG) -> None:
    ctx = _CONTEXT.get()
    if ctx is not None and name not in ctx.flags:
        ctx.flags.append(name)
        if name == STALE_FLAG:
            from server.observability.metrics import STALE_ANSWERS

            STALE_ANSWERS.inc()


def degraded_flags() -> list[str]:
    ctx = _CONTEXT.get()
    return list(ctx.flags) if ctx is not None else []


def current() -> Fallbacks | None:
    ctx = _CONTEXT.get()
    return ctx.fallbacks if ctx is not None else None


def is_db_down(exc: BaseException) -> bool:
    """Whether ``exc`` says the database did not answer (as opposed to refusing a statement)."""
    if isinstance(exc, OperationalError | PoolTimeoutError | InterfaceError):
        return True
    return isinstance(exc, DBAPIError) and bool(exc.connection_invalidated)


def reset_session(session: Session) -> None:
    """After a failed statement the session's transaction is unusable; start over."""
    try:
        session.rollback()
    except Exception:  # the connection is gone; the session is reset anyway
        session.close()


K = TypeVar("K", bound=Hashable)
V = TypeVar("V")


class LastKnownGood(Generic[K, V]):
    """What was last confirmed by the database, and when (monotonic), bounded in size."""

    def __init__(self, max_items: int = 10_000) -> None:
        self._items: OrderedDict[K, tuple[V, float]] = OrderedDict()
        self._lock = threading.Lock()
        self._max = max_items

    def confirm(self, key: K, value: V) -> None:
        with self._lock:
            self._items[key] = (value, time.monotonic())
            self._items.move_to_end(key)
            while len(self._items) > self._max:
                self._items.popitem(last=False)

    def forget(self, key: K) -> None:
        with self._lock:
            self._items.pop(key, None)

    def recent(self, key: K, max_age_s: float) -> V | None:
        with self._lock:
            item = self._items.get(key)
        if item is None or time.monotonic() - item[1] > max_age_s:
            return None
        return item[0]

    def clear(self) -> None:
        with self._lock:
            self._items.clear()


class ConfirmedKeys:
    """The keys this worker confirmed valid, each with the number of keys the database had
    revoked at that read, and the highest such number any key lookup of this worker has read.

    Through an outage a key is honoured only if that number has not grown since the key was
    confirmed: the revocation the worker saw may have been this key's. (A key looked up again
    while the database answers is confirmed afresh, so only keys idle since a revocation
    wait for the database.)"""

    def __init__(self) -> None:
        self._confirmed: LastKnownGood[str, tuple[object, int]] = LastKnownGood()
        self._revocations_seen = 0
        self._lock = threading.Lock()

    def saw_revocations(self, revocations: int) -> None:
        with self._lock:
            self._revocations_seen = max(self._revocations_seen, revocations)

    def confirm(self, digest: str, principal: object, revocations: int) -> None:
        """``revocations``: the count read with the key (given to saw_revocations too)."""
        self._confirmed.confirm(digest, (principal, revocations))

    def forget(self, digest: str) -> None:
        self._confirmed.forget(digest)

    def recent(self, digest: str, max_age_s: float) -> object | None:
        """The principal confirmed within ``max_age_s``, unless a revocation came after it."""
        item = self._confirmed.recent(digest, max_age_s)
        if item is None:
            return None
        principal, revocations = item
        with self._lock:
            return principal if revocations >= self._revocations_seen else None


class Fallbacks:
    """The worker's last-known-good reads (``app.state.fallbacks``)."""

    def __init__(self, grace_s: float) -> None:
        self.grace_s = grace_s
        self.keys = ConfirmedKeys()
        self.cameras: LastKnownGood[str, StoredCamera] = LastKnownGood()


def confirm_camera(camera: StoredCamera) -> StoredCamera:
    """Remember a camera profile just read from the database; returns it."""
    fb = current()
    if fb is not None:
        fb.cameras.confirm(camera.camera_id, camera)
    return camera


def recent_camera(camera_id: str) -> StoredCamera | None:
    """Through an outage: the camera profile as last confirmed within the grace, or None."""
    fb = current()
    return fb.cameras.recent(camera_id, fb.grace_s) if fb is not None else None
