"""``Idempotency-Key`` on POSTs (admin creates, bulk import, calibrations, keys).

An ASGI middleware, inside the body limit: for a ``POST /v1/...`` (other than the pure ones,
locate: their route policy says so, server/api/policy.py) that carries ``Idempotency-Key``,
it verifies the API key, hashes the request, and lets :mod:`server.services.idempotency`
decide: run it (reserving the key), replay the stored response (``Idempotent-Replayed:
true``), or refuse with a problem. Requests without the header are untouched. See that
module for the table of answers.

The key check respects the per-address limit on failed authentications: a locked-out address
is not looked up at all, and a key found unknown is left to the route to charge (once) and
refuse, before it reads the body.
"""

from __future__ import annotations

import json
import logging
from typing import Any

import anyio
from sqlalchemy.exc import SQLAlchemyError
from starlette.requests import Request

from server.api.deps import lockout_for
from server.api.policy import RoutePolicies
from server.keys.domain import KeyRefused, key_check
from server.keys.service import check_key
from server.services import idempotency as svc

log = logging.getLogger("onelamp.idempotency")

Scope = dict[str, Any]
Message = dict[str, Any]

HEADER = "Idempotency-Key"


async def send_problem(
    send: Any,
    scope: Scope,
    status: int,
    slug: str,
    title: str,
    detail: str,
    headers: dict[str, str] | None = None,
    errors: list[dict[str, Any]] | None = None,
) -> None:
    rid = scope.get("state", {}).get("request_id", "")
    body: dict[str, Any] = {
        "type": f"/problems/{slug}",
        "title": title,
        "status": status,
        "detail": detail,
    }
    if errors is not None:
        body["errors"] = errors
    body["request_id"] = rid
    raw = json.dumps(body).encode()
    hdrs = [
        (b"content-type", b"application/problem+json"),
        (b"content-length", str(len(raw)).encode()),
        (b"x-request-id", str(rid).encode()),
    ]
    hdrs += [(k.lower().encode(), v.encode()) for k, v in (headers or {}).items()]
    await send({"type": "http.response.start", "status": status, "headers": hdrs})
    await send({"type": "http.response.body", "body": raw})


class IdempotencyMiddleware:
    """Applies to the POSTs whose route policy is not ``pure`` (server/api/policy.py)."""

    def __init__(self, app: Any, policies: RoutePolicies) -> None:
        self.app = app
        self.policies = policies

    async def __call__(self, scope: Scope, receive: Any, send: Any) -> None:
        if scope["type"] != "http" or not self.policies.takes_idempotency_key(
            scope.get("method", ""), scope.get("path", "")
        ):
            await self.app(scope, receive, send)
            return
        headers = {k.decode("latin-1").lower(): v.decode("latin-1") for k, v in scope["headers"]}
        idem_key = headers.get("idempotency-key")
        secret = headers.get("x-api-key")
        if idem_key is None or not secret:
            await self.app(scope, receive, send)  # no key: untouched; no API key: 401 below
            return
        request = Request(scope)
        if lockout_for(request, secret) > 0:
            # A locked-out address costs no lookup: the route refuses it (429) unread.
            await self.app(scope, receive, send)
            return
        app_state = scope["app"].state
        factory = app_state.session_factory
        try:
            principal = await anyio.to_thread.run_sync(
                _principal, factory, secret, app_state.admin_key_hash
            )
        except SQLAlchemyError:
            await self.app(scope, receive, send)  # the route's own authentication answers (503)
            return
        if isinstance(principal, KeyRefused):
            # Refused key: the route charges this one failure and answers 401 before reading
            # the body, without a second lookup.
            key_check(scope).refused = principal
            await self.app(scope, receive, send)
            return

        if not svc.valid_key(idem_key):
            await send_problem(
                send,
                scope,
                422,
                "validation-error",
                "Invalid request",
                f"{HEADER} must be 1 to {svc.MAX_KEY_LENGTH} printable ASCII characters.",
                errors=[{"loc": ["header", HEADER], "msg": "invalid", "type": "value_error"}],
            )
            return
        body = await _read_body(receive)
        qs = scope.get("query_string", b"").decode("latin-1")
        digest = svc.request_hash("POST", scope["path"], qs, headers.get("content-type", ""), body)
        settings = app_state.settings
        try:
            outcome = await anyio.to_thread.run_sync(
                lambda: svc.begin(
                    factory,
                    principal=principal,
                    idem_key=idem_key,
                    request_hash_=digest,
                    method="POST",
                    path=scope["path"],
                    retention_s=settings.idempotency_retention_s,
                    lease_s=settings.idempotency_lease_s,
                )
            )
        except SQLAlchemyError:
            await send_problem(
                send,
                scope,
                503,
                "service-unavailable",
                "Service temporarily unavailable",
                "The database is unavailable; nothing was written. Retry later.",
                headers={"Retry-After": "2"},
            )
            return

        if outcome.kind == "replay":
            await _replay(send, scope, outcome)
            return
        if outcome.kind != "proceed":
            await _refuse(send, scope, outcome)
            return
        reservation = outcome.reservation
        assert reservation is not None
        scope.setdefault("state", {})["idempotency"] = reservation

        sent = False

        async def replay_receive() -> Message:
            nonlocal sent
            if not sent:
                sent = True
                return {"type": "http.request", "body": body, "more_body": False}
            return await receive()

        status = 500
        resp_headers: dict[str, str] = {}
        chunks: list[bytes] = []

        async def capture(message: Message) -> None:
            nonlocal status
            if message["type"] == "http.response.start":
                status = int(message["status"])
                for k, v in message.get("headers", ()):
                    name = k.decode("latin-1").lower()
                    if name in svc.STORED_HEADERS:
                        resp_headers[name] = v.decode("latin-1")
            elif message["type"] == "http.response.body":
                chunks.append(message.get("body", b""))
            await send(message)

        try:
            await self.app(scope, replay_receive, capture)
        finally:
            try:
                if 200 <= status < 300:
                    raw = b"".join(chunks)
                    await anyio.to_thread.run_sync(
                        svc.complete, factory, reservation, status, resp_headers, raw
                    )
                else:
                    await anyio.to_thread.run_sync(svc.release, factory, reservation)
            except SQLAlchemyError:
                # The write (if any) is marked committed; a retry is answered 409, never re-run.
                log.warning("could not store the Idempotency-Key response")


def _principal(factory: Any, secret: str, admin_key_hash: str | None) -> str | KeyRefused:
    with factory() as session:
        p = check_key(session, secret, admin_key_hash)
        return p if isinstance(p, KeyRefused) else p.key_id


async def _read_body(receive: Any) -> bytes:
    """The whole body (the body limit outside this middleware bounds it)."""
    chunks: list[bytes] = []
    while True:
        message = await receive()
        if message["type"] == "http.disconnect":
            return b"".join(chunks)
        chunks.append(message.get("body", b""))
        if not message.get("more_body", False):
            return b"".join(chunks)


async def _replay(send: Any, scope: Scope, outcome: svc.Outcome) -> None:
    from server.observability.metrics import IDEMPOTENT_REPLAYS

    IDEMPOTENT_REPLAYS.inc()
    body = outcome.body or b""
    rid = scope.get("state", {}).get("request_id", "")
    hdrs = [(k.encode(), v.encode()) for k, v in (outcome.headers or {}).items()]
    hdrs += [
        (b"content-length", str(len(body)).encode()),
        (b"idempotent-replayed", b"true"),
        (b"x-request-id", str(rid).encode()),
    ]
    await send({"type": "http.response.start", "status": outcome.status_code, "headers": hdrs})
    await send({"type": "http.response.body", "body": body})


async def _refuse(send: Any, scope: Scope, outcome: svc.Outcome) -> None:
    if outcome.kind == "mismatch":
        await send_problem(
            send,
            scope,
            422,
            "idempotency-key-reused",
            "Idempotency-Key reused for a different request",
            f"This {HEADER} was used for a request with another method, path or body; "
            "use a new key for a new request.",
        )
    elif outcome.kind == "in_progress":
        await send_problem(
            send,
            scope,
            409,
            "idempotency-in-progress",
            "A request with this Idempotency-Key is in progress",
            "Another attempt with this key has not finished; retry after it.",
            headers={"Retry-After": "1"},
        )
    elif outcome.kind == "lost":
        await send_problem(
            send,
            scope,
            409,
            "idempotency-response-lost",
            "The request was applied; its response was not recorded",
            "An earlier attempt with this key was applied, but its response could not be "
            "stored; it is not re-run. Read the resource to see its state.",
        )
    else:  # unreplayable
        await send_problem(
            send,
            scope,
            409,
            "idempotency-not-replayable",
            "The request was applied; its response is shown only once",
            "An earlier attempt with this key was applied; its response held a secret that "
            "is never stored. Revoke that key if its secret was lost and create another.",
        )
