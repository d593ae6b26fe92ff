"""The middleware that writes the audit log (``server.services.audit``).

It wraps the app inside the request-id middleware and watches every ``POST``, ``PUT``,
``PATCH`` and ``DELETE``: once the answer has gone out, a request whose key passed
authentication (``server.keys.domain.authenticated_principal``) on a route whose policy's
scope is ``survey`` or ``admin`` (server/api/policy.py) gets one audit row, in its own short
transaction. The answer is never held up or changed by the audit: a row that cannot be
written (the database went away) is logged as lost.
"""

from __future__ import annotations

import json
import logging
from typing import Any

from starlette.concurrency import run_in_threadpool
from starlette.types import Message, Receive, Send

from server.api.policy import policy_of
from server.keys.domain import authenticated_principal
from server.observability.middleware import Scope, route_template
from server.services import audit

log = logging.getLogger("onelamp.audit")

WRITES = frozenset({"POST", "PUT", "PATCH", "DELETE"})
AUDITED_SCOPES = frozenset({"survey", "admin"})
# The id fields a create's answer may carry, most specific first (a created resource without
# a Location header: levels, references, calibrations, keys).
_ID_FIELDS = ("key_id", "calibration_id", "reference_id", "lamp_id", "camera_id", "ordinal")
# A create's answer is read for its id only when it is at most this long.
_MAX_CAPTURE = 65_536


class _Seen:
    """What the answer said: its status, its Location and (for a 201) its body."""

    def __init__(self) -> None:
        self.status = 500
        self.location: str | None = None
        self.body = bytearray()

    def watch(self, message: Message) -> None:
        if message["type"] == "http.response.start":
            self.status = int(message["status"])
            for name, value in message.get("headers", ()):
                if name.lower() == b"location":
                    self.location = value.decode("latin-1")
        elif (
            message["type"] == "http.response.body"
            and self.status == 201
            and len(self.body) < _MAX_CAPTURE
        ):
            self.body.extend(message.get("body", b""))


def _created_id(seen: _Seen) -> str | None:
    if seen.location:
        return seen.location.rstrip("/").rsplit("/", 1)[-1]
    if seen.status != 201 or not seen.body or len(seen.body) >= _MAX_CAPTURE:
        return None
    try:
        doc = json.loads(seen.body)
    except ValueError:
        return None
    if not isinstance(doc, dict):
        return None
    found = next((doc[f] for f in _ID_FIELDS if doc.get(f) is not None), None)
    return None if found is None else str(found)


def resource_id(scope: Scope, seen: _Seen) -> str | None:
    """The resource written: the one a create answered with (a reference under its lamp), else
    the path's innermost id other than the building's, else None (the building itself is
    ``building_id``)."""
    created = _created_id(seen) if seen.status == 201 else None
    if created is not None:
        return created
    params = {k: v for k, v in scope.get("path_params", {}).items() if k != "building_id"}
    return str(list(params.values())[-1]) if params else None


def building_of(scope: Scope, seen: _Seen) -> str | None:
    """The building the write touched: the path's, else a created building's."""
    found = scope.get("path_params", {}).get("building_id")
    if found is not None:
        return str(found)
    if route_template(scope) == "/v1/buildings" and seen.status == 201:
        return _created_id(seen)
    return None


def entry_for(scope: Scope, seen: _Seen) -> audit.AuditEntry | None:
    """The audit entry of a finished request, or None when it is not an audited write."""
    state: dict[str, Any] = scope.get("state", {})
    principal = authenticated_principal(scope)
    if principal is None or policy_of(scope.get("endpoint")).scope not in AUDITED_SCOPES:
        return None
    building = building_of(scope, seen)
    resource = resource_id(scope, seen)
    return audit.AuditEntry(
        key_id=principal.key_id,
        key_name=principal.name,
        method=scope["method"],
        route=route_template(scope),
        path=scope.get("path", ""),
        building_id=building,
        resource_id=None if resource == building else resource,
        status=seen.status,
        request_id=str(state.get("request_id", "")),
    )


class AuditMiddleware:
    """Writes one audit row per audited write, after its answer (see the module docstring)."""

    def __init__(self, app: Any) -> None:
        self.app = app

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http" or scope["method"] not in WRITES:
            await self.app(scope, receive, send)
            return
        seen = _Seen()

        async def watched(message: Message) -> None:
            seen.watch(message)
            await send(message)

        try:
            await self.app(scope, receive, watched)
        finally:
            entry = entry_for(scope, seen)
            if entry is not None:
                await run_in_threadpool(_store, scope["app"], entry)


def _store(app: Any, entry: audit.AuditEntry) -> None:
    settings = app.state.settings
    try:
        with app.state.session_factory() as session:
            audit.record(session, entry, settings.audit_retention_days)
            session.commit()
    except Exception:
        # The write itself is done (or refused) and answered; only its audit row is lost.
        log.warning(
            "audit record lost",
            extra={"audit": {"key_id": entry.key_id, "route": entry.route, "status": entry.status}},
            exc_info=True,
        )
