"""FastAPI dependencies, as ``Annotated`` aliases the routes use directly."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Annotated, NoReturn

from fastapi import Depends, Header, Query, Request, Security
from fastapi.security import APIKeyHeader
from sqlalchemy.orm import Session
from starlette.concurrency import run_in_threadpool

from server.api.policy import policy_of_request
from server.api.ratelimit import (
    RateLimiter,
    charge_failed_authentication,
    client_address,
    enforce_public,
    lockout_remaining_s,
    refuse_locked_out,
)
from server.api.ratelimit import enforce as enforce_rate_limit
from server.errors import Forbidden, NotFound, ServiceUnavailable, Unauthorized
from server.keys.domain import KeyRefused, Principal, key_check
from server.keys.service import check_key, is_admin_key, known_to_this_worker, well_formed
from server.services.cache import LampCache
from server.services.idempotency import mark_committed
from server.settings import Settings


# Plain attribute reads are ``async``: a sync dependency costs a threadpool round trip.
async def get_settings(request: Request) -> Settings:
    settings: Settings = request.app.state.settings
    return settings


def get_session(request: Request) -> Iterator[Session]:
    """The request's unit of work: commits when the route returns, rolls back on error.

    Used with ``scope="function"`` so the commit happens before the response is sent: a
    failed commit is answered with an error, never with 2xx.
    """
    factory = request.app.state.session_factory
    with factory() as session:
        try:
            yield session
            # A POST with Idempotency-Key: mark its key committed in this same transaction.
            reservation = getattr(request.state, "idempotency", None)
            if reservation is not None:
                mark_committed(session, reservation)
            session.commit()
        except BaseException:
            session.rollback()
            raise


async def get_lamp_cache(request: Request) -> LampCache:
    cache: LampCache = request.app.state.lamp_cache
    return cache


SettingsDep = Annotated[Settings, Depends(get_settings)]
SessionDep = Annotated[Session, Depends(get_session, scope="function")]
LampCacheDep = Annotated[LampCache, Depends(get_lamp_cache)]


API_KEY_HEADER = "X-API-Key"
# Declared as an OpenAPI security scheme, so docs and the fuzzer know how to authenticate.
api_key_header = APIKeyHeader(
    name=API_KEY_HEADER,
    auto_error=False,
    description="An API key: the bootstrap admin key or a secret from POST /v1/keys.",
)


def _limiter(request: Request) -> RateLimiter | None:
    return getattr(request.app.state, "rate_limiter", None)


def _address(request: Request) -> str:
    return client_address(request.client.host if request.client else None)


def limit_public(request: Request) -> None:
    """The per-address limit of the routes that need no key (429 + Retry-After)."""
    enforce_public(_limiter(request), _address(request))


def lockout_for(request: Request, secret: str | None) -> float:
    """Seconds the caller's address stays locked out for failed authentications, for a request
    sending ``secret``: 0 for the admin key or a key this worker confirmed lately, which pass a
    lockout (``server.keys.service.known_to_this_worker``). No database read."""
    left = lockout_remaining_s(_limiter(request), _address(request))
    if left > 0 and secret and known_to_this_worker(secret, request.app.state.admin_key_hash):
        return 0.0
    return left


# What a 401 says: a key that is merely unknown is never called revoked.
REFUSALS = {
    KeyRefused.unknown: "The API key is unknown: send the admin key or a secret from "
    "POST /v1/keys.",
    KeyRefused.revoked: "The API key has been revoked.",
}


def _refuse(request: Request, detail: str) -> NoReturn:
    """Spend one of the address's failures (429 once they are used up), else answer 401."""
    charge_failed_authentication(_limiter(request), _address(request))
    raise Unauthorized(detail)


def screen_key(request: Request, secret: str | None) -> str:
    """The part of authentication that needs neither the database nor the body: refuse a
    locked-out address (429), a missing or malformed key, and a key the Idempotency-Key
    middleware already found unknown (401). Returns the secret to look up.

    Every route that needs a key runs it before FastAPI reads the body
    (``server.api.routing.KeyFirstRoute``), then :func:`authenticate_first`, so
    :func:`get_principal` screens only a request whose key the route did not look up. A
    failure it charges ends the request, so each failure is charged once."""
    refuse_locked_out(lockout_for(request, secret))
    if not secret:
        _refuse(request, "Send an API key in the X-API-Key header.")
    refused = key_check(request.scope).refused
    if refused is None and not (
        well_formed(secret) or is_admin_key(secret, request.app.state.admin_key_hash)
    ):
        refused = KeyRefused.unknown
    if refused is not None:
        _refuse(request, REFUSALS[refused])
    return secret


def _lookup(request: Request, session: Session, secret: str) -> Principal:
    found = check_key(session, secret, request.app.state.admin_key_hash)
    if isinstance(found, KeyRefused):
        _refuse(request, REFUSALS[found])
    return found


def _lookup_alone(request: Request, secret: str) -> Principal:
    with request.app.state.session_factory() as session:
        return _lookup(request, session, secret)


async def authenticate_first(request: Request, secret: str) -> None:
    """Look a screened key up before the body is read (its own short session), so an unknown
    key is refused (401, charged to the address) without its body being read or parsed;
    :func:`get_principal` then uses the answer instead of a second lookup."""
    principal = await run_in_threadpool(_lookup_alone, request, secret)
    key_check(request.scope).looked_up = (secret, principal)


async def get_principal(
    request: Request,
    session: SessionDep,
    x_api_key: Annotated[str | None, Security(api_key_header)] = None,
) -> Principal:
    """The caller's key; a missing or refused one spends its client address's failures
    (429 once they are used up; server/api/ratelimit.py)."""
    check = key_check(request.scope)
    # Looked up before the body was read (KeyFirstRoute): not again.
    if check.looked_up is not None and check.looked_up[0] == x_api_key:
        principal = check.looked_up[1]
    else:
        secret = screen_key(request, x_api_key)
        principal = await run_in_threadpool(_lookup, request, session, secret)
    check.principal = principal
    return principal


ApiKeyDep = Annotated[Principal, Depends(get_principal)]


# Routes whose building is named in the body (or the frame's meta), not the path: each calls
# :func:`reach_building` with it once the body is parsed.
BODY_BUILDING_ROUTES = frozenset({"/v1/locate", "/v1/locate/frame", "/v1/calibrations"})
_READS = frozenset({"GET", "HEAD", "OPTIONS"})


def reach_building(principal: Principal, building_id: str) -> None:
    """Refuse a key limited to other buildings: 404, exactly as if the building did not exist,
    so a building-scoped key cannot learn which other buildings there are."""
    if not principal.reaches(building_id):
        raise NotFound(f"Building '{building_id}' does not exist.")


def enforce_reach(request: Request, scope: str, principal: Principal) -> None:
    """The one tenant check of every scoped route (docs/api.md#building-scoped-keys).

    A path's ``{building_id}`` outside the key's buildings is 404 (:func:`reach_building`).
    A write by a building-scoped key to a route of no building (creating a building, camera
    profiles and their calibrations, which every building shares) is 403. The routes of
    :data:`BODY_BUILDING_ROUTES` check the body's building themselves; lists filter.
    """
    if principal.buildings is None:
        return
    building_id = request.path_params.get("building_id")
    if building_id is not None:
        reach_building(principal, str(building_id))
        return
    route = getattr(request.scope.get("route"), "path", "")
    if request.method not in _READS and scope != "locate" and route not in BODY_BUILDING_ROUTES:
        raise Forbidden(
            "This key is limited to some buildings; creating buildings and changing what "
            "every building shares (camera profiles) needs a key for every building."
        )


def authorize(request: Request, principal: ApiKeyDep) -> Principal:
    """The route's scope check (the scope its :class:`~server.api.policy.RoutePolicy`
    declares), its building reach, then the key's rate limit for that scope (429)."""
    scope = policy_of_request(request).key_scope
    if scope is None:
        # KeyFirstRoute refuses such a route when it is built; a plain route fails closed.
        raise Forbidden("This route declares no key scope.")
    if not principal.may(scope):
        raise Forbidden(f"This route needs the '{scope}' scope.")
    enforce_reach(request, scope, principal)
    if principal.degraded and scope != "locate":
        raise ServiceUnavailable(
            "The database is unavailable; nothing was written. Retry later.",
            headers={"Retry-After": "2"},
        )
    enforce_rate_limit(_limiter(request), scope, principal.key_id, _address(request))
    return principal


# The caller's key, checked against the scope the route's policy declares
# (``@route_policy(scope=...)``): what routes and their dependencies take the principal as.
Caller = Annotated[Principal, Depends(authorize)]


class Paging:
    def __init__(
        self,
        limit: Annotated[int, Query(ge=1, le=1000)] = 100,
        offset: Annotated[int, Query(ge=0, le=10_000_000)] = 0,
    ) -> None:
        self.limit = limit
        self.offset = offset


PagingDep = Annotated[Paging, Depends()]
IfMatch = Annotated[str | None, Header(alias="If-Match")]
