"""``GET /v1/ping``: a locate-scoped round trip that does no work.

It passes the same authentication (one indexed key lookup), scope check and rate limit as
``POST /v1/locate`` and nothing else, so a client can check its key and connectivity, and the
load test compares the locate path's throughput against it (docs/simulator.md#benchmark-protocols).
It also says how many requests each CPU pool of the worker runs at once, so a batch client
(``onelamp eval --path frame``) can size its concurrency to the frame pool instead of meeting
503s.
"""

from __future__ import annotations

from fastapi import APIRouter

from server.api import ops_schemas
from server.api.deps import Caller, SettingsDep
from server.api.policy import route_policy
from server.api.routing import KeyFirstRoute
from server.errors import Forbidden, Unauthorized, responses

router = APIRouter(prefix="/v1", tags=["locate"], route_class=KeyFirstRoute)


@router.get(
    "/ping",
    response_model=ops_schemas.Pong,
    responses=responses(Unauthorized, Forbidden),
    summary="Check a locate key: authentication and rate limit, no work",
)
@route_policy(scope="locate")
def ping(principal: Caller, settings: SettingsDep) -> dict:
    return {
        "status": "ok",
        "key_id": principal.key_id,
        "scopes": sorted(principal.scopes),
        "cpu_pools": dict(settings.cpu_concurrency),
    }
