"""Liveness and readiness (no key needed)."""

from __future__ import annotations

from fastapi import APIRouter, Request
from fastapi.responses import JSONResponse

from server.db.session import ping
from server.errors import RateLimited, problem_response, responses

router = APIRouter(tags=["health"])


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
def readyz(request: Request) -> JSONResponse:
    limiter = getattr(request.app.state, "rate_limiter", None)
    redis = "off"
    if limiter is not None and limiter.redis is not None:
        # Informational: while Redis is down the rate limits are held per process.
        redis = "up" if limiter.redis.ping() else "down"
    if not ping(request.app.state.engine):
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
