"""Slow clients: bounded time to send a request's headers and its body.

uvicorn bounds neither: a connection that trickles its headers, or sends headers announcing a
body that never comes, is kept for as long as the client likes. Left so, a few hundred such
connections used to hold every request slot of a worker. Now:

- :class:`HeaderTimeoutProtocol` (``onelamp serve`` runs uvicorn with it) closes a connection
  whose request headers are not complete ``header_timeout_s`` after it opened or after its
  previous response.
- :class:`BodyDeadline` (ASGI middleware) gives a body ``body_timeout_s`` plus its length at
  ``body_min_bytes_per_s`` (a chunked body: what has arrived so far at that rate) and answers
  ``408 /problems/request-timeout`` with ``Connection: close`` past it. A response sent before
  the body was read (a 401 for a fake key) closes the connection too, so an unread body cannot
  keep it open.

Bodies are read before a request takes its slot of the worker's bound on requests in flight
(``server.api.concurrency``), so a slow body costs a connection and a coroutine, not a slot.
"""

from __future__ import annotations

import asyncio
import time
from functools import cache
from typing import Any

from starlette.exceptions import HTTPException
from uvicorn.protocols.http.auto import AutoHTTPProtocol

from server.api.idempotency import send_problem

Scope = dict[str, Any]
Message = dict[str, Any]


class BodyTimeout(HTTPException):
    """An HTTPException, so FastAPI's body reading re-raises it and the problem handler renders
    it like any other error."""

    def __init__(self, detail: str) -> None:
        super().__init__(408, detail, headers={"Connection": "close"})


class BodyDeadline:
    def __init__(self, app: Any, timeout_s: float, min_bytes_per_s: int) -> None:
        self.app = app
        self.timeout_s = timeout_s
        self.rate = float(min_bytes_per_s)

    async def __call__(self, scope: Scope, receive: Any, send: Any) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        started = time.monotonic()
        declared = _declared_length(scope)
        received = 0
        # No Content-Length and not chunked: no body (HTTP/1.1), nothing to wait for.
        done = not _chunked(scope) and not declared
        response_started = False

        async def timed_receive() -> Message:
            nonlocal received, done
            if done:  # the body is in; waits for a disconnect are the app's business
                message: Message = await receive()
                return message
            allowance = declared if declared is not None else received
            left = started + self.timeout_s + allowance / self.rate - time.monotonic()
            try:
                async with asyncio.timeout(max(left, 0.0)):
                    message = await receive()
            except TimeoutError:
                raise BodyTimeout(
                    f"The body did not arrive in time ({received} bytes after "
                    f"{time.monotonic() - started:.1f} s)."
                ) from None
            if message["type"] == "http.request":
                received += len(message.get("body", b""))
                done = not message.get("more_body", False)
            else:
                done = True  # disconnected
            return message

        async def closing_send(message: Message) -> None:
            nonlocal response_started
            if message["type"] == "http.response.start":
                response_started = True
                if not done:  # answered before its body was read: do not wait for the rest
                    kept = [h for h in message.get("headers", ()) if h[0].lower() != b"connection"]
                    message = {**message, "headers": [*kept, (b"connection", b"close")]}
            await send(message)

        try:
            await self.app(scope, timed_receive, closing_send)
        except BodyTimeout as exc:  # raised outside the routes (the Idempotency-Key middleware)
            if response_started:
                raise
            await send_problem(
                send, scope, 408, "request-timeout", "Request timeout", str(exc.detail),
                headers={"Connection": "close"},
            )  # fmt: skip


def _declared_length(scope: Scope) -> int | None:
    for name, value in scope.get("headers", ()):
        if name == b"content-length":
            try:
                return max(0, int(value))
            except ValueError:
                return None
    return None


def _chunked(scope: Scope) -> bool:
    return any(name == b"transfer-encoding" for name, _ in scope.get("headers", ()))


@cache
def _header_timeout_s() -> float:
    from server.settings import Settings

    return Settings().header_timeout_s


class HeaderTimeoutProtocol(AutoHTTPProtocol):  # type: ignore[misc,valid-type]
    """uvicorn's HTTP protocol, closing a connection whose request headers take longer than
    ``ONELAMP_HEADER_TIMEOUT_S`` (from the connection, or from its previous response)."""

    _header_timer: asyncio.TimerHandle | None = None

    def connection_made(self, transport: Any) -> None:
        super().connection_made(transport)
        self._arm_header_timer()

    def on_response_complete(self) -> None:
        super().on_response_complete()
        self._arm_header_timer()

    def connection_lost(self, exc: Exception | None) -> None:
        if self._header_timer is not None:
            self._header_timer.cancel()
        super().connection_lost(exc)

    def _arm_header_timer(self) -> None:
        if self._header_timer is not None:
            self._header_timer.cancel()
        # A new request replaces the cycle once its headers are complete.
        cycle = self.cycle
        self._header_timer = self.loop.call_later(_header_timeout_s(), self._headers_overdue, cycle)

    def _headers_overdue(self, cycle: Any) -> None:
        self._header_timer = None
        if self.cycle is cycle and not self.transport.is_closing():
            self.transport.close()
