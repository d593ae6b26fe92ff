"""The application factory. Its lifespan owns the database engine."""

from __future__ import annotations

import logging
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager

from fastapi import FastAPI, Request, Response
from fastapi.middleware.cors import CORSMiddleware
from fastapi.openapi.utils import get_openapi
from sqlalchemy.orm.exc import StaleDataError

from server.api import operations
from server.api.audit import AuditMiddleware
from server.api.concurrency import InFlightLimit
from server.api.conditional import NotModifiedMiddleware
from server.api.docs import install_docs, operation_id, readable_schema_names
from server.api.idempotency import IdempotencyMiddleware
from server.api.limits import BodyLimitMiddleware
from server.api.policy import RoutePolicies
from server.api.problem_types import install_problem_pages
from server.api.routes import audit, frames, health, locate, survey
from server.api.routing import KeyFirstRoute
from server.api.slow_clients import BodyDeadline
from server.buildings import endpoints as buildings
from server.calibrations import endpoints as calibrations
from server.cameras import endpoints as cameras
from server.console import router as console_router
from server.db.session import make_engine, make_session_factory
from server.errors import (
    PreconditionFailed,
    add_problem_schemas,
    install_error_handlers,
    problem_response,
)
from server.floorplans import endpoints as floorplans
from server.keys import endpoints as keys
from server.keys.service import hash_secret
from server.native import size_native_pools
from server.observability.middleware import ObservabilityMiddleware
from server.reports import endpoints as reports
from server.services.cache import LampCache
from server.settings import Settings, environment_names, unknown_variables
from server.tracks import endpoints as tracks

log = logging.getLogger("onelamp")

API_DESCRIPTION = """\
OneLamp locates a phone camera from one ceiling LED lamp: the lamp's identity (decoded from its
rolling-shutter stripes) and its pixel features, against a surveyed lamp database.
Conventions, frames and units: docs/conventions.md; algorithms: docs/algorithms.md; the stable
contract and the API guide: docs/api.md (in the repository).
Authentication: `X-API-Key`. Errors: RFC 9457 problem+json.
"""


def get_openapi_document(app: FastAPI) -> dict:
    return get_openapi(
        title=app.title,
        version=app.version,
        summary=app.summary,
        description=app.description,
        routes=app.routes,
    )


# What a browser page on an allowed origin may send and read (ONELAMP_CORS_ORIGINS).
CORS_REQUEST_HEADERS = [
    "X-API-Key",
    "Content-Type",
    "If-Match",
    "If-None-Match",
    "Idempotency-Key",
    "X-Request-ID",
    "X-Device-ID",
]
CORS_RESPONSE_HEADERS = ["ETag", "Retry-After", "X-Request-ID", "Idempotent-Replayed"]


def warn_unknown_variables() -> None:
    """Log each ``ONELAMP_`` variable (environment or ``.env``) that nothing reads, naming the
    closest one that is read: a typo must not silently leave a default in force."""
    for name, closest in unknown_variables(environment_names()):
        hint = f"; did you mean {closest}?" if closest else ""
        log.warning("%s is not a OneLamp setting and is ignored%s", name, hint)


def create_app(settings: Settings | None = None) -> FastAPI:
    settings = settings or Settings()

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        warn_unknown_variables()
        # Native pools would multiply with uvicorn's workers and threadpool (server/native.py).
        size_native_pools(settings.blas_threads, settings.opencv_threads)
        # Every router is included by now: read the route policies once, not on a request.
        app.state.route_policies.prime()
        engine = make_engine(settings.resolved_database_url, settings)
        app.state.engine = engine
        app.state.session_factory = make_session_factory(engine)
        operations.start(app)
        try:
            yield
        finally:
            operations.shutdown(app)
            engine.dispose()

    app = FastAPI(
        title="OneLamp",
        version="1.0.0",
        summary="Single-LED visible-light indoor positioning",
        description=API_DESCRIPTION,
        lifespan=lifespan,
        generate_unique_id_function=operation_id,
        # Swagger UI from the package (server/api/docs.py), not a CDN; ReDoc needs one.
        docs_url=None,
        redoc_url=None,
    )
    app.state.settings = settings
    app.state.route_policies = RoutePolicies(lambda: app.routes)
    app.state.lamp_cache = LampCache(max_stale_s=settings.db_outage_grace_s)
    app.state.admin_key_hash = (
        hash_secret(settings.admin_key.get_secret_value()) if settings.admin_key else None
    )
    install_error_handlers(app)
    # Rate limits, CPU pools, outage fallbacks, fix log policies (server/api/operations.py).
    operations.install_state(app, settings)

    def openapi() -> dict:
        if app.openapi_schema is None:
            doc = add_problem_schemas(get_openapi_document(app))
            app.openapi_schema = readable_schema_names(
                operations.document(doc, app.state.route_policies)
            )
        return app.openapi_schema

    app.openapi = openapi  # type: ignore[method-assign]

    @app.exception_handler(StaleDataError)
    async def _stale(request: Request, exc: StaleDataError) -> Response:
        err = PreconditionFailed("Another write changed the resource first; read it again.")
        return problem_response(
            request, status=err.status, slug=err.slug, title=err.title, detail=err.detail
        )

    # Innermost to outermost: the audit log of writes (once answered), Idempotency-Key (reads
    # the bounded body), the body limit, the worker's bound on requests in flight (a slot is
    # taken by the route once the body is in), the body's deadline, then request id + access
    # log + metrics.
    app.add_middleware(AuditMiddleware)
    # Body limits, media types, Idempotency-Key: as the routes declare them (server/api/policy.py).
    policies: RoutePolicies = app.state.route_policies
    app.add_middleware(IdempotencyMiddleware, policies=policies)
    app.add_middleware(
        BodyLimitMiddleware,
        limit_for=lambda path: policies.for_path(path).body_limit(settings),
        media_for=lambda path: policies.for_path(path).media,
    )
    app.add_middleware(InFlightLimit, slots=app.state.request_slots)
    app.add_middleware(
        BodyDeadline,
        timeout_s=settings.body_timeout_s,
        min_bytes_per_s=settings.body_min_bytes_per_s,
    )
    app.add_middleware(NotModifiedMiddleware)
    app.add_middleware(ObservabilityMiddleware, access_log_enabled=settings.access_log)
    if settings.cors_origin_list:
        # Outermost: a preflight is answered before any key is asked for.
        app.add_middleware(
            CORSMiddleware,
            allow_origins=settings.cors_origin_list,
            allow_methods=["GET", "POST", "PUT", "PATCH", "DELETE"],
            allow_headers=CORS_REQUEST_HEADERS,
            expose_headers=CORS_RESPONSE_HEADERS,
            max_age=600,
        )

    # Every route that needs a key screens it before its body is read (server/api/routing.py):
    # the routers declare route_class=KeyFirstRoute, and routes added to the app itself get it here.
    app.router.route_class = KeyFirstRoute
    install_docs(app)
    install_problem_pages(app)
    app.include_router(health.router)
    for router in (buildings.router, buildings.lamps_router):
        app.include_router(router)
    for module in (cameras, calibrations, keys, audit, locate, frames, survey):
        app.include_router(module.router)
    # The camera calibrations (intrinsics, row time) sit under /v1/cameras after the survey's.
    app.include_router(calibrations.cameras_router)
    for module in (tracks, floorplans, reports):
        app.include_router(module.router)
    for router in operations.routers(settings):
        app.include_router(router)
    app.include_router(console_router)
    return app
