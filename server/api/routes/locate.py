"""``POST /v1/locate`` (scope ``locate``)."""

from __future__ import annotations

import time
from typing import Annotated

from fastapi import APIRouter, Body, Request, Response

from server.api import schemas
from server.api.deps import Caller, LampCacheDep, SessionDep, SettingsDep, reach_building
from server.api.examples import LOCATE_EXAMPLES
from server.api.observe import DeviceIdHeader, FixObserver
from server.api.policy import route_policy
from server.api.routing import KeyFirstRoute
from server.errors import (
    AmbiguousLamp,
    Forbidden,
    InsufficientInputs,
    NotFound,
    PayloadTooLarge,
    Unauthorized,
    UnknownLamp,
    ValidationFailed,
    responses,
)
from server.services import locate as locate_service

router = APIRouter(prefix="/v1", tags=["locate"], route_class=KeyFirstRoute)


@router.post(
    "/locate",
    response_model=schemas.LocateResponse,
    response_model_exclude_none=False,
    responses=responses(
        Unauthorized,
        Forbidden,
        NotFound,
        UnknownLamp,
        AmbiguousLamp,
        InsufficientInputs,
        ValidationFailed,
        PayloadTooLarge,
        locate_service.NoFix,
    ),
    summary="Position from the features a phone extracted",
)
# Bounded CPU work per worker: past the pool's size, 503 + Retry-After (not a queue).
@route_policy(scope="locate", cpu_pool="locate", pure=True)
def locate(
    body: Annotated[schemas.LocateRequest, Body(openapi_examples=LOCATE_EXAMPLES)],
    request: Request,
    session: SessionDep,
    settings: SettingsDep,
    cache: LampCacheDep,
    principal: Caller,
    device_id: DeviceIdHeader = None,
) -> Response:
    reach_building(principal, body.building_id)
    # Outcome metrics, the stale-lamp-db flag and the opt-in fix log (server/api/observe.py).
    with FixObserver(request, body, principal, device_id, path="features") as fix:
        result = locate_service.locate(
            session,
            cache,
            settings,
            body,
            request_id=request.state.request_id,
            started=getattr(request.state, "started", time.perf_counter()),
            locate_inputs_epoch=principal.locate_inputs_epoch,
        )
        return fix.respond(result)
