"""FastAPI dependencies, as ``Annotated`` aliases the routes use directly."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Annotated

from fastapi import Depends, Header, Query, Request, Security
from fastapi.security import APIKeyHeader
from sqlalchemy.orm import Session

from server.api.ratelimit import (
    charge_failed_authentication,
    client_address,
    refuse_locked_out,
)
from server.api.ratelimit import enforce as enforce_rate_limit
from server.errors import Forbidden, ServiceUnavailable, Unauthorized
from server.services.cache import LampCache
from server.services.idempotency import mark_committed
from server.services.keys import Principal, authenticate, known_to_this_worker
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


# Declared as an OpenAPI security scheme, so docs and the fuzzer know how to authenticate.
api_key_header = APIKeyHeader(
    name="X-API-Key",
    auto_error=False,
    description="An API key: the bootstrap admin key or a secret from POST /v1/keys.",
)


def get_principal(
    request: Request,
    session: SessionDep,
    x_api_key: Annotated[str | None, Security(api_key_header)] = None,
) -> Principal:
    """The caller's key; a missing or refused one spends its client address's failures
    (429 once they are used up; server/api/ratelimit.py)."""
    limiter = getattr(request.app.state, "rate_limiter", None)
    address = client_address(request.client.host if request.client else None)
    admin_key_hash = request.app.state.admin_key_hash
    if not (x_api_key and known_to_this_worker(x_api_key, admin_key_hash)):
        refuse_locked_out(limiter, address)
    principal = authenticate(session, x_api_key, admin_key_hash) if x_api_key else None
    if principal is None:
        charge_failed_authentication(limiter, address)
        if not x_api_key:
            raise Unauthorized("Send an API key in the X-API-Key header.")
        raise Unauthorized("The API key is unknown or revoked.")
    request.state.principal = principal
    return principal


ApiKeyDep = Annotated[Principal, Depends(get_principal)]


def require_scope(scope: str) -> Callable[..., Principal]:
    """The route's scope check, then the key's rate limit for that scope (429)."""

    def _check(request: Request, principal: ApiKeyDep) -> Principal:
        if not principal.may(scope):
            raise Forbidden(f"This route needs the '{scope}' scope.")
        if principal.degraded and scope != "locate":
            raise ServiceUnavailable(
                "The database is unavailable; nothing was written. Retry later.",
                headers={"Retry-After": "2"},
            )
        enforce_rate_limit(
            getattr(request.app.state, "rate_limiter", None), scope, principal.key_id
        )
        return principal

    _check.__name__ = f"require_{scope}"
    _check.required_scope = scope  # type: ignore[attr-defined]  # read by the route-table test
    return _check


LocateKey = Annotated[Principal, Depends(require_scope("locate"))]
SurveyKey = Annotated[Principal, Depends(require_scope("survey"))]
AdminKey = Annotated[Principal, Depends(require_scope("admin"))]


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
