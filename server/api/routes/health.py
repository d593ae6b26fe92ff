"""Liveness and readiness (no key needed)."""

from __future__ import annotations

import asyncio
from typing import Any

from fastapi import APIRouter, Request
from fastapi.responses import JSONResponse
from starlette.concurrency import run_in_threadpool

from server.api.policy import route_policy
from server.api.routing import KeyFirstRoute
from server.db.session import ping
from server.errors import RateLimited, problem_response, responses

router = APIRouter(tags=["health"], route_class=KeyFirstRoute)


@router.get(
    "/healthz",
    summary="The process is up and can serve",
    responses={
        **responses(RateLimited),
        503: {
            "description": "Not live: every request slot has been held too long, none released",
            "content": {
                "application/problem+json": {"schema": {"$ref": "#/components/schemas/Problem"}}
            },
        },
    },
)
@route_policy(scope="public")
async def healthz(request: Request) -> JSONResponse:
    slots = getattr(request.app.state, "request_slots", None)
    if slots is not None and slots.stalled():
        # Answering at all shows the event loop runs; a worker whose every slot is stuck
        # cannot serve, and a supervisor should restart it.
        return problem_response(
            request,
            status=503,
            slug="not-live",
            title="Not live",
            detail=f"Every request slot has been held for over {slots.stall_s:g} s.",
            extra={"requests_in_flight": slots.pool.in_use},
        )
    return JSONResponse({"status": "ok"})


@router.get(
    "/readyz",
    summary="The database answers",
    responses={
        **responses(RateLimited),
        503: {
            "description": "Not ready: the database does not answer",
            "content": {
                "application/problem+json": {"schema": {"$ref": "#/components/schemas/Problem"}}
            },
        },
    },
)
@route_policy(scope="public")
async def readyz(request: Request) -> JSONResponse:
    limiter = getattr(request.app.state, "rate_limiter", None)
    redis = "off"
    if limiter is not None and limiter.redis is not None:
        # Informational: while Redis is down the rate limits are held per process.
        redis = "up" if await run_in_threadpool(limiter.redis.ping) else "down"
    if not await _database_answers(request.app.state, READY_WITHIN_S):
        return problem_response(
            request,
            status=503,
            slug="not-ready",
            title="Not ready",
            detail="The database does not answer.",
            headers={"Retry-After": "2"},
            extra={"database": "down", "redis": redis},
        )
    return JSONResponse({"status": "ok", "database": "up", "redis": redis})


# A load balancer's probe gets its answer within this, whatever the database does.
READY_WITHIN_S = 0.9


async def _database_answers(state: Any, within_s: float) -> bool:
    """Whether the database answers a ping within ``within_s``. A ping that takes longer is
    left to finish on its thread (its own round trips are bounded, server/db/session.py) and
    shared by the probes that come meanwhile, so a hung database costs one thread, not one per
    probe."""
    loop = asyncio.get_running_loop()
    probe: asyncio.Future[bool] | None = getattr(state, "ready_probe", None)
    if probe is None or probe.done() or probe.get_loop() is not loop:
        probe = asyncio.ensure_future(run_in_threadpool(ping, state.engine))
        state.ready_probe = probe
    try:
        return await asyncio.wait_for(asyncio.shield(probe), within_s)
    except TimeoutError:
        return False
