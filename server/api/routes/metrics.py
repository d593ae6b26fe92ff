"""``GET /metrics``: Prometheus exposition (no key; expose it only to the scraper)."""

from __future__ import annotations

from fastapi import APIRouter, Response

from server.api.policy import route_policy
from server.api.routing import KeyFirstRoute
from server.errors import RateLimited, responses
from server.observability.metrics import render

router = APIRouter(tags=["health"], route_class=KeyFirstRoute)


@router.get(
    "/metrics",
    summary="Prometheus metrics of every worker",
    response_class=Response,
    responses={
        200: {"content": {"text/plain": {"schema": {"type": "string"}}}},
        **responses(RateLimited),
    },
)
@route_policy(scope="public")
def metrics() -> Response:
    body, content_type = render()
    return Response(body, media_type=content_type)
