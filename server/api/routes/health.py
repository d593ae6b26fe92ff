"""Liveness and readiness (no key needed)."""

from __future__ import annotations

from fastapi import APIRouter, Request
from fastapi.responses import JSONResponse

from server.db.session import ping
from server.errors import RateLimited, problem_response, responses

router = APIRouter(tags=["health"])


@router.get("/healthz", summary="The process is up", responses=responses(RateLimited))
def healthz() -> dict:
    return {"status": "ok"}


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
