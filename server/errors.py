"""One error base class carrying its HTTP status, rendered as RFC 9457 problem+json.

Routes raise subclasses of :class:`OneLampError`; :func:`install_error_handlers` renders those,
FastAPI's validation errors, unknown routes and anything unexpected the same way, so every
failure a client sees has ``type``, ``title``, ``status``, ``detail`` and a ``request_id``, and
never internal text.
"""

from __future__ import annotations

import logging
import re
import uuid
from collections.abc import Sequence
from typing import Any, ClassVar

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from pydantic import BaseModel, ConfigDict, Field
from sqlalchemy.exc import DataError, DBAPIError, InterfaceError, OperationalError
from sqlalchemy.exc import TimeoutError as PoolTimeoutError
from starlette.exceptions import HTTPException as StarletteHTTPException
from starlette.requests import ClientDisconnect

log = logging.getLogger("onelamp.errors")

PROBLEM_MEDIA_TYPE = "application/problem+json"
# The challenge every 401 carries: the API key goes in the X-API-Key header.
WWW_AUTHENTICATE = 'APIKey header="X-API-Key"'
# Status of a request whose client disconnected mid-body (nginx's convention; never sent).
CLIENT_CLOSED_REQUEST = 499


class ProblemError(BaseModel):
    loc: list[str | int] = Field(default_factory=list)
    msg: str
    type: str


class Problem(BaseModel):
    """RFC 9457 problem details, as every error response carries them."""

    model_config = ConfigDict(extra="allow")

    type: str = Field(examples=["/problems/validation-error"])
    title: str
    status: int
    detail: str
    errors: list[ProblemError] | None = None
    request_id: str | None = None


class OneLampError(Exception):
    """Base of every error the API answers on purpose."""

    status: ClassVar[int] = 400
    slug: ClassVar[str] = "bad-request"
    title: ClassVar[str] = "Bad request"

    def __init__(
        self,
        detail: str,
        *,
        errors: Sequence[dict[str, Any]] | None = None,
        headers: dict[str, str] | None = None,
        **extra: Any,
    ) -> None:
        super().__init__(detail)
        self.detail = detail
        self.errors = list(errors) if errors is not None else None
        self.headers = headers or {}
        self.extra = extra

    @classmethod
    def openapi_response(cls) -> dict[str, Any]:
        return {
            "description": cls.title,
            "content": {PROBLEM_MEDIA_TYPE: {"schema": {"$ref": "#/components/schemas/Problem"}}},
        }


class ValidationFailed(OneLampError):
    status, slug, title = 422, "validation-error", "Invalid request"


class InsufficientInputs(OneLampError):
    status, slug, title = 422, "insufficient-inputs", "Insufficient inputs for the algorithm"


class UndecodableFrame(OneLampError):
    status, slug, title = 422, "undecodable-frame", "No lamp or no readable signal"


class ClientGone(OneLampError):
    """The client closed its connection while its request waited or ran: the rest of the work
    is dropped, since nobody would read the answer (nginx's 499, "client closed request")."""

    status, slug, title = (
        CLIENT_CLOSED_REQUEST,
        "client-closed-request",
        "Client closed the request",
    )


class ImportRejected(OneLampError):
    status, slug, title = 422, "import-rejected", "Lamp import rejected; nothing was written"


class NotFound(OneLampError):
    status, slug, title = 404, "not-found", "Not found"


class UnknownLamp(OneLampError):
    status, slug, title = 404, "unknown-lamp", "No such lamp in the building"


class AlreadyExists(OneLampError):
    status, slug, title = 409, "already-exists", "Already exists"


class Conflict(OneLampError):
    status, slug, title = 409, "conflict", "Conflict"


class AmbiguousLamp(OneLampError):
    status, slug, title = 409, "ambiguous-lamp", "The signal matches more than one lamp"


class PreconditionFailed(OneLampError):
    status, slug, title = 412, "precondition-failed", "The resource changed (If-Match)"


class PreconditionRequired(OneLampError):
    status, slug, title = 428, "precondition-required", "If-Match is required"


class PayloadTooLarge(OneLampError):
    status, slug, title = 413, "payload-too-large", "Request body too large"


class UnsupportedMediaType(OneLampError):
    status, slug, title = 415, "unsupported-media-type", "Unsupported media type"


class Unauthorized(OneLampError):
    status, slug, title = 401, "unauthorized", "Missing or invalid API key"


class Forbidden(OneLampError):
    status, slug, title = 403, "forbidden", "The API key lacks the required scope"


class RateLimited(OneLampError):
    status, slug, title = 429, "rate-limited", "Too many requests"


class ServiceUnavailable(OneLampError):
    status, slug, title = 503, "service-unavailable", "Service temporarily unavailable"


def add_problem_schemas(openapi: dict[str, Any]) -> dict[str, Any]:
    """Register the Problem schema that every declared error response refers to."""
    schema = Problem.model_json_schema(ref_template="#/components/schemas/{model}")
    components = openapi.setdefault("components", {}).setdefault("schemas", {})
    for name, sub in schema.pop("$defs", {}).items():
        components.setdefault(name, sub)
    components.setdefault("Problem", schema)
    return openapi


def responses(*errors: type[OneLampError]) -> dict[int | str, dict[str, Any]]:
    """OpenAPI ``responses`` for a route, so each declares the problems it can answer."""
    out: dict[int | str, dict[str, Any]] = {}
    for err in errors:
        out.setdefault(err.status, err.openapi_response())
    return out


def _request_id(request: Request) -> str:
    rid = getattr(request.state, "request_id", None)
    if rid is None:
        rid = uuid.uuid4().hex
        request.state.request_id = rid
    return str(rid)


def problem_response(
    request: Request,
    *,
    status: int,
    slug: str,
    title: str,
    detail: str,
    errors: list[dict[str, Any]] | None = None,
    headers: dict[str, str] | None = None,
    extra: dict[str, Any] | None = None,
) -> JSONResponse:
    body: dict[str, Any] = {
        "type": f"/problems/{slug}",
        "title": title,
        "status": status,
        "detail": detail,
    }
    if errors is not None:
        body["errors"] = errors
    if extra:
        body.update(extra)
    body["request_id"] = _request_id(request)
    hdrs = {"X-Request-ID": body["request_id"], **(headers or {})}
    if status == 401:
        # RFC 9110 section 11.6.1: a 401 names the scheme that would be accepted.
        hdrs.setdefault("WWW-Authenticate", WWW_AUTHENTICATE)
    return JSONResponse(body, status_code=status, media_type=PROBLEM_MEDIA_TYPE, headers=hdrs)


_CLASS_REPR = re.compile(r"<class '(?:[\w]+\.)*([\w]+)'>")


def _clean_validation_errors(errs: Sequence[Any]) -> list[dict[str, Any]]:
    cleaned = []
    for e in errs:
        loc = [p for p in e.get("loc", ()) if isinstance(p, str | int)]
        # No Python reprs in a client's message ("<class 'str'>" -> "str").
        msg = _CLASS_REPR.sub(r"\1", str(e.get("msg", "invalid")))
        cleaned.append({"loc": loc, "msg": msg, "type": str(e.get("type", "value_error"))})
    return cleaned


_HTTP_SLUGS = {
    400: ("bad-request", "Bad request"),
    401: ("unauthorized", "Missing or invalid API key"),
    403: ("forbidden", Forbidden.title),  # one title per type
    404: ("not-found", "Not found"),
    405: ("method-not-allowed", "Method not allowed"),
    406: ("not-acceptable", "Not acceptable"),
    408: ("request-timeout", "Request timeout"),
    413: ("payload-too-large", "Request body too large"),
    415: ("unsupported-media-type", "Unsupported media type"),
}


def install_error_handlers(app: FastAPI) -> None:
    @app.exception_handler(OneLampError)
    async def _onelamp(request: Request, exc: OneLampError) -> JSONResponse:
        return problem_response(
            request,
            status=exc.status,
            slug=exc.slug,
            title=exc.title,
            detail=exc.detail,
            errors=exc.errors,
            headers=exc.headers,
            extra=exc.extra,
        )

    @app.exception_handler(RequestValidationError)
    async def _validation(request: Request, exc: RequestValidationError) -> JSONResponse:
        errors = _clean_validation_errors(exc.errors())
        first = errors[0] if errors else {"loc": [], "msg": "invalid"}
        where = ".".join(str(p) for p in first["loc"])
        detail = f"{where}: {first['msg']}" if where else str(first["msg"])
        if len(errors) > 1:
            detail += f" (and {len(errors) - 1} more)"
        return problem_response(
            request,
            status=422,
            slug="validation-error",
            title="Invalid request",
            detail=detail,
            errors=errors,
        )

    @app.exception_handler(ClientDisconnect)
    async def _gone(request: Request, exc: Exception) -> JSONResponse:
        # The client left before its body arrived: nobody reads this answer, nothing failed
        # here. One line, no traceback, and counted as 499 (nginx's "client closed request"),
        # not as a 500 of the service.
        log.info("client disconnected before its body arrived")
        return problem_response(
            request,
            status=CLIENT_CLOSED_REQUEST,
            slug="client-closed-request",
            title="Client closed the request",
            detail="The connection closed before the request body arrived.",
        )

    @app.exception_handler(StarletteHTTPException)
    async def _http(request: Request, exc: StarletteHTTPException) -> JSONResponse:
        if isinstance(exc.__cause__, ClientDisconnect):  # FastAPI's own body reading
            return await _gone(request, exc.__cause__)
        slug, title = _HTTP_SLUGS.get(exc.status_code, ("http-error", "HTTP error"))
        detail = exc.detail if isinstance(exc.detail, str) else title
        return problem_response(
            request,
            status=exc.status_code,
            slug=slug,
            title=title,
            detail=detail,
            headers=dict(exc.headers or {}),
        )

    @app.exception_handler(OperationalError)
    @app.exception_handler(PoolTimeoutError)
    async def _db_down(request: Request, exc: Exception) -> JSONResponse:
        log.warning("database unavailable: %s", type(exc).__name__)
        from server.observability.metrics import DB_UNAVAILABLE

        DB_UNAVAILABLE.inc()
        return problem_response(
            request,
            status=503,
            slug="service-unavailable",
            title="Service temporarily unavailable",
            detail="The database is unavailable; nothing was written. Retry later.",
            headers={"Retry-After": "2"},
        )

    @app.exception_handler(DBAPIError)
    async def _db_error(request: Request, exc: DBAPIError) -> JSONResponse:
        if exc.connection_invalidated or isinstance(exc, InterfaceError):
            return await _db_down(request, exc)  # the connection died: not a conflict
        if isinstance(exc, DataError):
            # The database refused a value the schemas let through (PostgreSQL: a NUL
            # character in text): the client's input, not a conflict.
            log.info("database refused a value: %s", type(exc.orig).__name__ if exc.orig else exc)
            return problem_response(
                request,
                status=422,
                slug="validation-error",
                title="Invalid request",
                detail="A value cannot be stored or searched for (text may not contain NUL "
                "characters; numbers must fit their fields).",
                errors=[{"loc": [], "msg": "value not storable", "type": "value_error"}],
            )
        # Integrity races the repositories did not foresee end here: nothing was committed.
        log.warning("database error: %s", type(exc.orig).__name__ if exc.orig else exc)
        return problem_response(
            request,
            status=409,
            slug="conflict",
            title="Conflict",
            detail="The write conflicts with the current state; nothing was written.",
        )

    @app.exception_handler(Exception)
    async def _unexpected(request: Request, exc: Exception) -> JSONResponse:
        # Logged outside the request's middleware, so the request id is passed explicitly.
        log.error("unhandled error", exc_info=exc, extra={"request_id": _request_id(request)})
        return problem_response(
            request,
            status=500,
            slug="internal-error",
            title="Internal error",
            detail="An unexpected error occurred; it has been logged.",
        )
