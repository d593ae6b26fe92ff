"""Routes that screen the caller's key before their body is read, and take their CPU slot
once it has been read.

FastAPI reads and parses a route's JSON body (up to the body limit) in its request handler,
before it solves any dependency, so the key check in ``get_principal`` would come only after
a keyless or locked-out client had made the worker parse up to a megabyte. A
:class:`KeyFirstRoute` that needs a key runs :func:`server.api.deps.screen_key` first (header
present and well formed, address not locked out: no database read) and then looks the key up
(:func:`server.api.deps.authenticate_first`), both before the body is read, so a fake key
costs neither a body read nor a parse and is charged to its address; ``get_principal`` reuses
that lookup; a route that needs no key (health, readiness, metrics) spends its client
address's bucket for such routes instead (:func:`server.api.deps.limit_public`). The body is
then read whole (uploads excepted: they are parsed as they stream), and only then does the
request take its slot of the worker's bound on requests in flight
(:func:`server.api.concurrency.admit`). A route whose policy names a CPU pool held by the
route (``@route_policy(cpu_pool=...)``, server/api/policy.py) then takes a slot of it (503
past the pool's bound) before FastAPI validates anything. A request that queued for those
slots is dropped (499) if its client left meanwhile.

What the route does is read from the endpoint's :class:`~server.api.policy.RoutePolicy`: its
``scope`` (which every such route declares) says whether the key is screened first (any
scope but ``public``) and which scope :data:`server.api.deps.Caller` checks; the route
refuses, when it is built, a policy that disagrees with the endpoint's signature (a key
scope without ``Caller`` among its dependencies, or ``Caller`` on a public route), so the
key cannot be declared and not checked, or checked against no scope.

Every router is declared with ``route_class=KeyFirstRoute`` (FastAPI includes a route as the
object it is, class and all), and so is the app's own router; ``tests/test_project.py`` checks
that no router of the API is declared without it.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Coroutine
from typing import Any

from fastapi import Request, Response
from fastapi.dependencies.models import Dependant
from fastapi.routing import APIRoute

from server.api.bodies import has_body, media_type
from server.api.concurrency import CpuPools, admit, slot_wait_s
from server.api.deps import (
    API_KEY_HEADER,
    authenticate_first,
    get_principal,
    limit_public,
    screen_key,
)
from server.api.policy import RoutePolicy, policy_of
from server.errors import ClientGone
from server.observability.metrics import ABANDONED

Handler = Callable[[Request], Coroutine[Any, Any, Response]]


def needs_key(dependant: Dependant) -> bool:
    """Whether ``get_principal`` is among the dependencies, however deep."""
    stack = list(dependant.dependencies)
    while stack:
        dep = stack.pop()
        if dep.call is get_principal:
            return True
        stack.extend(dep.dependencies)
    return False


def streamed_media(route: APIRoute) -> frozenset[str]:
    """The media types of the uploads the route reads itself, as they stream in
    (server.api.uploads): those its documented body lists beside JSON (multipart, or an image
    as the whole body), which are not read whole before the route runs."""
    body = (route.openapi_extra or {}).get("requestBody", {})
    return frozenset(body.get("content", {})) - {"application/json"}


#: A request that waited longer than this for its slots (seconds) is asked whether its client
#: is still there before its work starts; one that did not wait is not asked (the hot path).
QUEUED_S = 0.005


async def _drop_if_left(request: Request, name: str, arrived: float) -> None:
    """After a wait in the queues: a request whose client left meanwhile (a burst's clients
    time out and retry) gets ``ClientGone`` (499) instead of its work, counted in
    ``onelamp_abandoned_requests_total{path=<route name>, stage="before-work"}``."""
    if time.monotonic() - arrived > QUEUED_S and await request.is_disconnected():
        ABANDONED.labels(path=name, stage="before-work").inc()
        raise ClientGone("The client left while the request queued; the request was dropped.")


class KeyFirstRoute(APIRoute):
    """An ``APIRoute`` whose handler, when the route needs a key, screens the caller before
    FastAPI reads the body, and otherwise applies the per-address limit of keyless routes."""

    def __init__(self, path: str, endpoint: Callable[..., Any], **kwargs: Any) -> None:
        # Before APIRoute's own __init__, which builds the handler (get_route_handler).
        self.policy: RoutePolicy = policy_of(endpoint)
        super().__init__(path, endpoint, **kwargs)
        if self.policy.scope is None:
            raise TypeError(f"{path}: no route policy (@route_policy(scope=...) on its endpoint)")
        takes_key = needs_key(self.dependant)
        if takes_key != (self.policy.key_scope is not None):
            raise TypeError(
                f"{path}: its route policy's scope is {self.policy.scope!r}, but the endpoint "
                + ("takes" if takes_key else "does not take")
                + " the caller's key (server.api.deps.Caller)"
            )

    @property
    def screens_key_first(self) -> bool:
        return self.policy.key_scope is not None

    @property
    def cpu_pool(self) -> str | None:
        return self.policy.route_cpu_pool

    def get_route_handler(self) -> Handler:
        handler = super().get_route_handler()
        screens, pool_name = self.screens_key_first, self.cpu_pool

        streamed = streamed_media(self)
        name = self.name

        async def guarded(request: Request) -> Response:
            # All raise the app's own errors (401, 429, 503), rendered as problem+json like any.
            if screens:
                # Before the body: a key that cannot exist (malformed, unknown) is refused and
                # charged to its address without the body being read.
                secret = screen_key(request, request.headers.get(API_KEY_HEADER))
                await authenticate_first(request, secret)
            else:
                limit_public(request)
            # Whether the whole body is read here: then the connection's next message can only
            # be its end, and asking for it cannot eat the body (see _drop_if_left).
            read = False
            arrived = 0.0
            if media_type(request) not in streamed:
                # The body first (Starlette keeps it for the handler), bounded in time by
                # BodyDeadline; only then the worker's request slot: a slow body holds none.
                # An upload takes its slot once read (server.api.uploads: parse_upload, read_whole).
                if has_body(request):
                    await request.body()
                    read, arrived = True, time.monotonic()
                await admit(request.state)
            if pool_name is None:
                if read:
                    await _drop_if_left(request, name, arrived)
                return await handler(request)
            pools: CpuPools = request.app.state.cpu_pools
            # Queued at most the pool's own wait, or what is left of the request's budget.
            pool = await pools.acquire_async(pool_name, slot_wait_s(pools, request.state))
            try:
                if read:
                    await _drop_if_left(request, name, arrived)
                return await handler(request)
            finally:
                pool.release()

        return guarded
