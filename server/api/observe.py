"""What every locate route does around its work: outcome metrics, degradation flags, fix log.

Use it in a locate route (features or frame)::

    with FixObserver(request, body, principal, device_id, path="frame") as fix:
        result = locate_service.locate(...)
        return fix.respond(result)

- ``respond`` adds the request's degradation flags (``stale-lamp-db`` when the lamp snapshot,
  camera or key came from this worker's cache during a database outage) to
  ``quality_flags``, then validates the answer against ``LocateResponse`` and serialises it
  right there, in the endpoint's thread: a returned dict would be validated by FastAPI in a
  second threadpool round trip, a tenth of the locate path's cost.
- On exit it counts ``onelamp_locate_requests_total{path, outcome}`` (``fix`` or the
  problem's slug), ``onelamp_fixes_total{algorithm}``, ``onelamp_no_fix_total`` and
  ``onelamp_decode_failures_total``, and writes the building's fix log row when it opted in
  (best-effort, its own transaction). An answer served from the cache while the database is
  down is held in the worker's backlog and written once it is back
  (:class:`server.services.fixlog.FixBacklog`).
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from types import TracebackType
from typing import Annotated, Any

import anyio.from_thread
from fastapi import Header, Request, Response
from pydantic import TypeAdapter

from server.api.schemas import LocateResponse
from server.db.base import utcnow
from server.errors import OneLampError
from server.observability import metrics
from server.services import fixlog, resilience

log = logging.getLogger("onelamp.fixlog")

NO_FIX_OUTCOMES = {"no-fix", "insufficient-inputs"}
_LOCATE_RESPONSE = TypeAdapter(LocateResponse)

DeviceIdHeader = Annotated[
    str | None,
    Header(
        alias="X-Device-ID",
        pattern=fixlog.DEVICE_ID_PATTERN,
        description="Optional pseudonymous id of the app installation, for the building's "
        "fix log and its erasure (DELETE /v1/devices/{device_id}/fixes). Only its HMAC-SHA256 "
        "under a server secret is stored.",
    ),
]


def client_present(request: Request) -> Callable[[], bool]:
    """For a route running in the threadpool: a check, callable from its thread, of whether
    the client is still connected (the event loop sees the ``http.disconnect``; each call is
    one hop to it). Outside a worker thread it answers True."""

    def present() -> bool:
        try:
            return not anyio.from_thread.run(request.is_disconnected)
        except RuntimeError:  # not called from an anyio worker thread
            return True

    return present


class FixObserver:
    def __init__(
        self,
        request: Request,
        body: Any,
        principal: Any,
        device_id: str | None = None,
        *,
        path: str = "features",
        frame: bytes | None = None,
    ) -> None:
        self.frame = frame  # the upload, stored only for a building with store_raw_frames
        self.request = request
        self.body = body
        self.principal = principal
        self.device_id = device_id
        self.path = path
        self.result: dict[str, Any] | None = None

    def __enter__(self) -> FixObserver:
        return self

    def respond(self, result: dict[str, Any]) -> Response:
        flags = resilience.degraded_flags()
        if flags:
            qf = result.setdefault("quality_flags", [])
            qf.extend(f for f in flags if f not in qf)
        answer = _LOCATE_RESPONSE.validate_python(result)
        self.result = result
        return Response(_LOCATE_RESPONSE.dump_json(answer), media_type="application/json")

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if self.result is not None and exc is None:
            outcome = "fix"
            metrics.FIXES.labels(
                algorithm=str(self.result.get("algorithm")), mode=str(self.result.get("mode"))
            ).inc()
        elif isinstance(exc, OneLampError):
            outcome = exc.slug
        else:
            outcome = "error"
        metrics.LOCATE_REQUESTS.labels(path=self.path, outcome=outcome).inc()
        if outcome in NO_FIX_OUTCOMES:
            metrics.NO_FIX.labels(path=self.path).inc()
        elif outcome == "undecodable-frame":
            metrics.DECODE_FAILURES.labels(path=self.path).inc()
        if outcome == "error":
            return
        try:
            self._log(outcome)
        except Exception as err:  # the fix log never fails an answer
            metrics.FIX_LOG_LOST.labels(reason="write-failed").inc()
            log.warning("fix log write failed: %s", type(err).__name__)

    def _pending(self, outcome: str) -> fixlog.PendingFix | None:
        """This request as a fix log entry, or None when it has no building to log it in."""
        state = self.request.app.state
        building_id = getattr(self.body, "building_id", None)
        if building_id is None:
            return None
        version = (self.result or {}).get("lamp_db_version")
        if version is None:
            snap = state.lamp_cache.peek(building_id)
            version = snap.lamp_db_version if snap is not None else None
        if version is None:
            return None  # the building never resolved (unknown building): nothing to log
        return fixlog.PendingFix(
            building_id=building_id,
            lamp_db_version=version,
            request_id=str(getattr(self.request.state, "request_id", "")),
            device_id=self.device_id,
            key_id=getattr(self.principal, "key_id", None),
            path=self.path,
            outcome=outcome,
            algorithm=(self.result or {}).get("algorithm"),
            body=self.body,
            result=self.result,
            created_at=utcnow(),
            frame=self.frame,
        )

    def _log(self, outcome: str) -> None:
        state = self.request.app.state
        fix = self._pending(outcome)
        if fix is None or fixlog.logs_for_certain_not(state.fix_policies, fix):
            return
        if resilience.degraded_flags():
            # Answered from the cache: the database is away, so the row waits in this
            # worker's backlog (server/services/fixlog.py) instead of being dropped.
            state.fix_backlog.hold(fix)
            return

        def write(pending: fixlog.PendingFix) -> None:
            fixlog.record_fix(
                state.session_factory,
                state.fix_policies,
                pending,
                default_retention_days=state.settings.fix_log_default_retention_days,
            )

        state.fix_backlog.drain(write)
        write(fix)
