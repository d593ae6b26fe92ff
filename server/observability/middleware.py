"""The outermost ASGI middleware: request id, access log and HTTP metrics for every request.

- The request id is the client's ``X-Request-ID`` when it is 1–64 printable ASCII characters,
  else a fresh UUID; it is put in ``request.state.request_id`` (problem bodies, locate
  responses), in the ``X-Request-ID`` response header, and in a context variable that every
  log record of the request carries.
- Metrics are labelled by the *route template* (``/v1/buildings/{building_id}``), never the
  raw path, so ids in paths cannot explode the label set; unmatched paths share one label.
"""

from __future__ import annotations

import logging
import time
import uuid
from typing import Any

from server.keys.domain import authenticated_principal
from server.observability import metrics
from server.observability.logs import REQUEST_ID
from server.services import resilience

access_log = logging.getLogger("onelamp.access")

Scope = dict[str, Any]
Message = dict[str, Any]

_METHODS = {"GET", "HEAD", "POST", "PUT", "PATCH", "DELETE", "OPTIONS"}
UNMATCHED = "<unmatched>"


def valid_request_id(value: str) -> bool:
    return 0 < len(value) <= 64 and all(33 <= ord(c) <= 126 for c in value)


def route_template(scope: Scope) -> str:
    route = scope.get("route")
    path = getattr(route, "path", None)
    return path if isinstance(path, str) else UNMATCHED


class ObservabilityMiddleware:
    def __init__(self, app: Any, *, access_log_enabled: bool = True) -> None:
        self.app = app
        self.access_log_enabled = access_log_enabled

    async def __call__(self, scope: Scope, receive: Any, send: Any) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        started = time.perf_counter()
        incoming = ""
        for name, value in scope.get("headers", ()):
            if name == b"x-request-id":
                incoming = value.decode("latin-1")
                break
        rid = incoming if valid_request_id(incoming) else uuid.uuid4().hex
        state = scope.setdefault("state", {})
        state["request_id"] = rid
        state["started"] = started
        token = REQUEST_ID.set(rid)
        app_state = getattr(scope.get("app"), "state", None)
        rtoken = resilience.bind(getattr(app_state, "fallbacks", None))
        status = 500

        async def send_with_id(message: Message) -> None:
            nonlocal status
            if message["type"] == "http.response.start":
                status = int(message["status"])
                headers = list(message.get("headers", ()))
                if not any(k.lower() == b"x-request-id" for k, _ in headers):
                    headers.append((b"x-request-id", rid.encode()))
                message = {**message, "headers": headers}
            await send(message)

        try:
            await self.app(scope, receive, send_with_id)
        finally:
            elapsed = time.perf_counter() - started
            method = scope.get("method", "GET")
            method = method if method in _METHODS else "OTHER"
            route = route_template(scope)
            metrics.HTTP_REQUESTS.labels(method=method, route=route, status=str(status)).inc()
            metrics.HTTP_LATENCY.labels(
                method=method, route=route, status_class=f"{status // 100}xx"
            ).observe(elapsed)
            if self.access_log_enabled:
                principal = authenticated_principal(scope)
                access_log.info(
                    "%s %s %d",
                    method,
                    route,
                    status,
                    extra={
                        "http": {
                            "method": method,
                            "route": route,
                            "path": scope.get("path", ""),
                            "status": status,
                            "duration_ms": round(elapsed * 1e3, 3),
                            "key_id": getattr(principal, "key_id", None),
                            "client": (scope.get("client") or ("", 0))[0],
                        }
                    },
                )
            resilience.unbind(rtoken)
            REQUEST_ID.reset(token)
