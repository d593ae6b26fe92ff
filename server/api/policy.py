"""Per-route policy, declared once where the route is declared.

A route's endpoint carries its :class:`RoutePolicy` (:func:`route_policy`, next to
``@router.post``): the key scope it needs, its body limit and media types, whether it is pure
(no ``Idempotency-Key``) and the CPU pool its work runs in. The body limit and media types
(``server/api/limits.py``), ``Idempotency-Key`` (``server/api/idempotency.py``) and the
OpenAPI document (``server/api/operations.py``: the security requirement's scope,
``x-onelamp-retry-safe``) read it through :class:`RoutePolicies`, instead of matching path
strings; the route (``server/api/routing.KeyFirstRoute``: key first, CPU slot) and the key
check (``server/api/deps.Caller``: the scope) read it from the matched route's endpoint
(:func:`policy_of_request`). The client's retry rule is checked against what the document
says (``x-onelamp-retry-safe``, docs/api.md#idempotency).
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any, Literal, TypeVar

from fastapi import Request
from fastapi.routing import APIRoute, RouteContext, iter_route_contexts
from starlette.routing import BaseRoute, Match

from server.settings import Settings

Endpoint = TypeVar("Endpoint", bound=Callable[..., Any])

# Which of the settings' body limits a route's body is held to.
BodyKind = Literal["json", "upload", "calibration", "import", "floor-plan", "report"]

# The key scope a route needs; "public" for the routes that need no key (health, metrics, the
# problem types' pages).
KeyScope = Literal["locate", "survey", "admin"]
RouteScope = Literal["locate", "survey", "admin", "public"]
# Who takes the route's CPU slot: the route once the body is in, before anything is validated;
# or the endpoint itself (server.api.concurrency.cpu_slot) once its upload has been read, so a
# slow upload holds none.
CpuHolder = Literal["route", "endpoint"]

JSON = ("application/json",)
JSON_OR_MULTIPART = ("application/json", "multipart/form-data")
MULTIPART = ("multipart/form-data",)

# The OpenAPI extension that marks a POST the client may send twice without a key.
RETRY_SAFE = "x-onelamp-retry-safe"

_ATTRIBUTE = "__onelamp_route_policy__"


@dataclass(frozen=True)
class RoutePolicy:
    """What the middleware and the document need to know of a route before it runs.

    Attributes
    ----------
    body : which body limit applies (``json``: ``max_json_bytes``; ``upload``: an image plus
        its multipart envelope and meta; ``calibration``: ``max_calibration_bytes``;
        ``import``: ``max_import_bytes``; ``floor-plan``: ``max_floor_plan_bytes``;
        ``report``: ``max_report_bytes``).
    media : the ``Content-Type``s a body may have (415 otherwise).
    pure : a POST that stores nothing (locate): safe to send twice, so it takes no
        ``Idempotency-Key`` and the client retries it on its own.
    scope : the key scope the route needs (``public``: none); ``None`` only on a route that
        declared no policy, which ``tests/test_project.py`` refuses.
    cpu_pool : the pool of ``settings.cpu_concurrency`` the route's work holds a slot of
        (server/api/concurrency.py), or ``None``.
    cpu_held_by : ``route``: the route takes the slot once the body is in, before FastAPI
        validates anything; ``endpoint``: the endpoint takes it
        (:func:`server.api.concurrency.cpu_slot`) once its upload is read.
    """

    body: BodyKind = "json"
    media: tuple[str, ...] = JSON
    pure: bool = False
    scope: RouteScope | None = None
    cpu_pool: str | None = None
    cpu_held_by: CpuHolder = "route"

    @property
    def key_scope(self) -> KeyScope | None:
        """The scope a caller's key must hold, or ``None`` for a route that needs no key."""
        if self.scope is None or self.scope == "public":
            return None
        return self.scope

    @property
    def route_cpu_pool(self) -> str | None:
        """The pool the route itself takes a slot of before the endpoint runs, if any."""
        return self.cpu_pool if self.cpu_held_by == "route" else None

    def body_limit(self, settings: Settings) -> int:
        if self.body == "upload":
            # The image plus its multipart envelope and meta (a JSON form is held to
            # max_json_bytes by the route).
            return settings.max_image_bytes + settings.max_json_bytes
        if self.body == "calibration":
            return settings.max_calibration_bytes
        if self.body == "import":
            return settings.max_import_bytes
        if self.body == "floor-plan":
            return settings.max_floor_plan_bytes
        if self.body == "report":
            return settings.max_report_bytes
        return settings.max_json_bytes


DEFAULT = RoutePolicy()


def route_policy(
    *,
    scope: RouteScope,
    body: BodyKind = "json",
    media: tuple[str, ...] = JSON,
    pure: bool = False,
    cpu_pool: str | None = None,
    cpu_held_by: CpuHolder = "route",
) -> Callable[[Endpoint], Endpoint]:
    """Declare the endpoint's :class:`RoutePolicy` (the endpoint itself is unchanged)."""
    policy = RoutePolicy(
        body=body, media=media, pure=pure, scope=scope, cpu_pool=cpu_pool, cpu_held_by=cpu_held_by
    )

    def mark(endpoint: Endpoint) -> Endpoint:
        setattr(endpoint, _ATTRIBUTE, policy)
        return endpoint

    return mark


def policy_of(endpoint: Callable[..., Any] | None) -> RoutePolicy:
    return getattr(endpoint, _ATTRIBUTE, DEFAULT)


def policy_of_request(request: Request) -> RoutePolicy:
    """The policy of the route the request was routed to (its endpoint, which the router puts
    in the request's scope), for the dependencies and endpoints that read it while it runs."""
    return policy_of(request.scope.get("endpoint"))


def _policy_of_route(route: RouteContext) -> RoutePolicy:
    original = route.original_route
    return policy_of(original.endpoint) if isinstance(original, APIRoute) else DEFAULT


class RoutePolicies:
    """The policies of an app's routes, found for a request before routing, as the router
    would find its route: the first route that matches path and method, else the first that
    matches the path (the router's 405). Read from ``routes`` once, at start-up
    (:meth:`prime`) or on first use; a route added later has the default policy."""

    def __init__(self, routes: Callable[[], Iterable[BaseRoute]]) -> None:
        self._routes = routes
        self._table: tuple[RouteContext, ...] | None = None
        # Bounded: paths carry ids, so they are not a closed set.
        self.for_request = functools.lru_cache(maxsize=4096)(self._find)

    def prime(self) -> None:
        """Read the routes now (at start-up: flattening the included routers takes a while)."""
        self._api_routes()

    def _api_routes(self) -> tuple[RouteContext, ...]:
        if self._table is None:
            # Included routers flattened, each route with its effective (prefixed) path.
            self._table = tuple(
                r
                for r in iter_route_contexts(list(self._routes()))
                if isinstance(r.original_route, APIRoute)
            )
        return self._table

    def _find(self, method: str, path: str) -> RoutePolicy:
        scope = {"type": "http", "method": method, "path": path, "root_path": ""}
        partial = None
        for route in self._api_routes():
            match, _ = route.matches(scope)
            if match is Match.FULL:
                return _policy_of_route(route)
            if match is Match.PARTIAL and partial is None:
                partial = _policy_of_route(route)
        return partial or DEFAULT

    def for_path(self, path: str) -> RoutePolicy:
        """The policy of a body-carrying request to ``path`` (the body limit's lookup, which
        is by path: every method of one path has the same body rules)."""
        return self.for_request("POST", path)

    def for_operation(self, path_format: str, method: str) -> RoutePolicy:
        """The policy of the document's operation ``method`` ``path_format``."""
        for route in self._api_routes():
            if route.path_format == path_format and method.upper() in (route.methods or ()):
                return _policy_of_route(route)
        return DEFAULT

    def takes_idempotency_key(self, method: str, path: str) -> bool:
        """``Idempotency-Key`` applies to the API's POSTs that are not pure."""
        return (
            method == "POST" and path.startswith("/v1/") and not self.for_request(method, path).pure
        )
