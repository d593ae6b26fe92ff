"""Exceptions of the OneLamp client, one per problem the API can report.

Every exception derives from :class:`OneLampError`::

    OneLampError
    ├── TransportError                    no HTTP answer: connect error, timeout (wraps httpx)
    ├── UnexpectedResponseError           a 2xx/3xx answer that does not match the contract
    └── ApiError                          an HTTP error answer (status, problem, request_id)
        ├── BadRequestError               400
        ├── AuthenticationError           401 /problems/unauthorized
        ├── PermissionDeniedError         403 /problems/forbidden
        ├── NotFoundError                 404 /problems/not-found
        │   └── UnknownLampError          404 /problems/unknown-lamp
        ├── ConflictError                 409
        │   ├── AmbiguousLampError        409 /problems/ambiguous-lamp
        │   └── AlreadyExistsError        409 /problems/already-exists
        ├── PreconditionFailedError       412 /problems/precondition-failed (stale If-Match)
        ├── PayloadTooLargeError          413 /problems/payload-too-large
        ├── UnsupportedMediaTypeError     415 /problems/unsupported-media-type
        ├── ValidationError               422 /problems/validation-error
        │   ├── InsufficientInputsError   422 /problems/insufficient-inputs
        │   ├── UndecodableFrameError     422 /problems/undecodable-frame
        │   └── ImportRejectedError       422 /problems/import-rejected (.rows: per-row report)
        ├── PreconditionRequiredError     428 /problems/precondition-required (no If-Match)
        ├── RateLimitedError              429 /problems/rate-limited (.retry_after)
        └── ServerError                   5xx
            └── ServiceUnavailableError   503 /problems/service-unavailable (.retry_after)

:func:`error_from_response` picks the class by the problem's ``type`` slug first, then by the
status code, so a server that adds a slug the client does not know still maps by status, and a
body that is not JSON at all (a proxy's HTML page) maps by status too.

Note: :class:`ValidationError` is the server's 422, not :class:`pydantic.ValidationError`
(which the models raise for a body you build wrong, before anything is sent).
"""

from __future__ import annotations

import datetime
import email.utils
import functools
import time

import httpx
import pydantic

from client.models import ImportRow, Problem, ProblemError


class OneLampError(Exception):
    """Base of every exception the client raises."""


class TransportError(OneLampError):
    """The request got no HTTP answer (connection refused, DNS, timeout, broken connection).

    The underlying :class:`httpx.TransportError` is ``__cause__`` and :attr:`cause`.
    """

    def __init__(self, message: str, cause: httpx.TransportError | None = None) -> None:
        super().__init__(message)
        self.cause = cause


class UnexpectedResponseError(OneLampError):
    """A non-error answer the client cannot read (not JSON, or not the contract's shape)."""

    def __init__(self, message: str, response: httpx.Response) -> None:
        super().__init__(message)
        self.response = response


class ApiError(OneLampError):
    """An HTTP error answer, carrying the parsed RFC 9457 problem.

    Attributes
    ----------
    status : int
        HTTP status code.
    problem : Problem
        The problem document (synthesised from the status when the body is not one).
    request_id : str | None
        The server's request id, from the problem or the ``X-Request-ID`` header; quote it
        when reporting a failure.
    headers : httpx.Headers
        Response headers.
    """

    def __init__(
        self,
        status: int,
        problem: Problem,
        request_id: str | None = None,
        headers: httpx.Headers | None = None,
    ) -> None:
        self.status = status
        self.problem = problem
        self.request_id = request_id
        self.headers = headers if headers is not None else httpx.Headers()
        super().__init__(self._message())

    def _message(self) -> str:
        text = f"{self.status} {self.title}"
        if self.problem.detail:
            text += f": {self.problem.detail}"
        return text

    @property
    def title(self) -> str:
        """The problem's title (falls back to the HTTP reason phrase)."""
        return self.problem.title or httpx.codes.get_reason_phrase(self.status) or "Error"

    @property
    def detail(self) -> str | None:
        """The problem's human-readable detail."""
        return self.problem.detail

    @property
    def errors(self) -> list[ProblemError]:
        """Per-field errors of a validation problem (``errors[]``; none: empty)."""
        return self.problem.errors or []


class BadRequestError(ApiError):
    """400: the request is malformed."""


class AuthenticationError(ApiError):
    """401: no API key, or an unknown or revoked one."""


class PermissionDeniedError(ApiError):
    """403: the key lacks the scope this route needs."""


class NotFoundError(ApiError):
    """404: no such building, level, lamp, camera, key, …"""


class UnknownLampError(NotFoundError):
    """404: a lamp signal was decoded, but no lamp of the building has it."""


class ConflictError(ApiError):
    """409: the request conflicts with the stored state."""


class AmbiguousLampError(ConflictError):
    """409: the decoded signal matches more than one lamp within tolerance."""


class AlreadyExistsError(ConflictError):
    """409: a resource with this id already exists."""


class PreconditionFailedError(ApiError):
    """412: ``If-Match`` is stale; someone else changed the resource. Re-read and retry."""


class PreconditionRequiredError(ApiError):
    """428: the write needs an ``If-Match`` header (an ETag, or ``*`` to overwrite)."""


class PayloadTooLargeError(ApiError):
    """413: the body or the image exceeds the server's byte or pixel limits."""


class UnsupportedMediaTypeError(ApiError):
    """415: the body's content type (or the image format) is not accepted."""


class ValidationError(ApiError):
    """422: the server rejected the body; :attr:`errors` says which fields and why."""


class InsufficientInputsError(ValidationError):
    """422: the requested algorithm lacks an input it needs (the detail names it)."""


class UndecodableFrameError(ValidationError):
    """422: no lamp, or no readable signal, in the uploaded frame."""


class ImportRejectedError(ValidationError):
    """422: a bulk import had bad rows; nothing was written.

    Attributes
    ----------
    rows : list[ImportRow]
        The per-row report (``status`` ``"ok"`` or ``"error"`` with ``errors``).
    """

    @functools.cached_property
    def rows(self) -> list[ImportRow]:
        """The per-row report, from the problem's ``rows`` extension member."""
        extension = (self.problem.model_extra or {}).get("rows") or []
        try:
            return [ImportRow.model_validate(row) for row in extension]
        except pydantic.ValidationError:
            return []

    @property
    def error_rows(self) -> list[ImportRow]:
        """Only the rows that failed."""
        return [row for row in self.rows if row.status == "error"]


class _RetryAfterMixin(ApiError):
    """An error whose answer may say, in ``Retry-After``, when to try again."""

    @property
    def retry_after(self) -> float | None:
        """Seconds to wait before retrying, from ``Retry-After`` (None when absent)."""
        return parse_retry_after(self.headers.get("Retry-After"))


class RateLimitedError(_RetryAfterMixin):
    """429: too many requests; wait :attr:`retry_after` seconds."""


class ServerError(ApiError):
    """5xx: the server failed."""


class ServiceUnavailableError(ServerError, _RetryAfterMixin):
    """503: the server is overloaded or its database is away; wait :attr:`retry_after`."""


_BY_SLUG: dict[str, type[ApiError]] = {
    "validation-error": ValidationError,
    "insufficient-inputs": InsufficientInputsError,
    "undecodable-frame": UndecodableFrameError,
    "import-rejected": ImportRejectedError,
    "not-found": NotFoundError,
    "unknown-lamp": UnknownLampError,
    "already-exists": AlreadyExistsError,
    "ambiguous-lamp": AmbiguousLampError,
    "precondition-failed": PreconditionFailedError,
    "precondition-required": PreconditionRequiredError,
    "payload-too-large": PayloadTooLargeError,
    "unsupported-media-type": UnsupportedMediaTypeError,
    "unauthorized": AuthenticationError,
    "forbidden": PermissionDeniedError,
    "rate-limited": RateLimitedError,
    "service-unavailable": ServiceUnavailableError,
}

_BY_STATUS: dict[int, type[ApiError]] = {
    400: BadRequestError,
    401: AuthenticationError,
    403: PermissionDeniedError,
    404: NotFoundError,
    409: ConflictError,
    412: PreconditionFailedError,
    413: PayloadTooLargeError,
    415: UnsupportedMediaTypeError,
    422: ValidationError,
    428: PreconditionRequiredError,
    429: RateLimitedError,
    503: ServiceUnavailableError,
}


def error_class_for(status: int, slug: str | None) -> type[ApiError]:
    """The exception class for a problem ``slug`` and HTTP ``status`` (slug wins)."""
    if slug in _BY_SLUG:
        return _BY_SLUG[slug]
    if status in _BY_STATUS:
        return _BY_STATUS[status]
    return ServerError if status >= 500 else ApiError


def _problem_of(response: httpx.Response) -> Problem:
    """The response's problem document, or one synthesised from its status and text."""
    fallback = Problem(
        status=response.status_code,
        title=response.reason_phrase or None,
        detail=response.text[:500].strip() or None,
    )
    if "json" not in response.headers.get("Content-Type", ""):
        return fallback
    try:
        return Problem.model_validate_json(response.content)
    except pydantic.ValidationError:
        # JSON but not a problem (or one with malformed members): keep what is readable.
        try:
            body = response.json()
        except ValueError:
            return fallback
        if not isinstance(body, dict):
            return fallback
        keep = {k: body[k] for k in ("type", "title", "detail") if isinstance(body.get(k), str)}
        return fallback.model_copy(update=keep)


def error_from_response(response: httpx.Response) -> ApiError:
    """Build the :class:`ApiError` subclass that describes an HTTP error ``response``."""
    problem = _problem_of(response)
    cls = error_class_for(response.status_code, problem.slug)
    request_id = problem.request_id or response.headers.get("X-Request-ID")
    return cls(response.status_code, problem, request_id, response.headers)


def parse_retry_after(value: str | None, *, now: float | None = None) -> float | None:
    """Seconds to wait from a ``Retry-After`` value: delta-seconds or an HTTP-date.

    Returns None when the header is absent or unreadable; a date in the past gives 0.
    """
    if value is None or not value.strip():
        return None
    value = value.strip()
    try:
        return max(0.0, float(value))
    except ValueError:
        pass
    try:
        when = email.utils.parsedate_to_datetime(value)
    except (TypeError, ValueError):
        return None
    if when.tzinfo is None:  # RFC 9110 dates are GMT; "-0000" parses as naive
        when = when.replace(tzinfo=datetime.UTC)
    return max(0.0, when.timestamp() - (time.time() if now is None else now))
