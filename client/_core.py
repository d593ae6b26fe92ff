"""What the sync and async clients share: request description, retry policy, response mapping.

An endpoint method builds a :class:`Call` (a description of one HTTP exchange and how to read
its answer); the client's ``_run`` sends it, asks :class:`RetryPolicy` whether to try again,
and hands the final outcome to :meth:`Call.finish`. Only sending and sleeping differ between
:class:`~client.OneLampClient` and :class:`~client.AsyncOneLampClient`.
"""

from __future__ import annotations

import json
import mimetypes
import random
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path
from typing import Any, Generic, TypedDict, TypeVar
from urllib.parse import quote

import httpx
from pydantic import BaseModel

from client.errors import (
    TransportError,
    UnexpectedResponseError,
    error_from_response,
    parse_retry_after,
)
from client.models import LENIENT, Page, Resource

T = TypeVar("T")
ModelT = TypeVar("ModelT", bound=BaseModel)
ResourceT = TypeVar("ResourceT", bound=Resource)

Outcome = httpx.Response | httpx.TransportError
FilePart = tuple[str, bytes, str]  # (filename, content, content type)

try:
    _VERSION = metadata.version("onelamp")
except metadata.PackageNotFoundError:  # running from a source tree that is not installed
    _VERSION = "0"

DEFAULT_USER_AGENT = f"onelamp-client/{_VERSION} httpx/{httpx.__version__}"

# Methods that RFC 9110 defines as idempotent, and POSTs that are pure computations.
_IDEMPOTENT_METHODS = frozenset({"GET", "HEAD", "PUT", "DELETE", "OPTIONS"})
# The POSTs openapi.yaml marks x-onelamp-retry-safe (tests/client/test_client_retries.py checks).
_PURE_POST_PATHS = frozenset({"/v1/locate", "/v1/locate/frame"})
_RETRY_STATUSES = frozenset({429, 503})
# Only errors that prove the request never reached the server; a read timeout might have
# been processed, and retrying it would add load exactly when the server is slow.
_RETRY_TRANSPORT_ERRORS = (httpx.ConnectError, httpx.ConnectTimeout)


class ClientOptions(TypedDict, total=False):
    """Keyword options shared by :class:`~client.OneLampClient` and its async twin.

    Keys
    ----
    timeout : float
        Seconds for connect, read, write and pool waits (default 10).
    max_retries : int
        Retries after the first attempt of a retryable call (default 3).
    backoff_s : float
        First exponential backoff step, doubled per retry, with jitter (default 0.5).
    max_backoff_s : float
        Longest single wait; a ``Retry-After`` beyond it is raised, not slept (default 30).
    user_agent : str
        ``User-Agent`` header.
    """

    timeout: float
    max_retries: int
    backoff_s: float
    max_backoff_s: float
    user_agent: str


def http_client_options(
    base_url: str,
    api_key: str | None,
    *,
    timeout: float,
    user_agent: str,
) -> dict[str, Any]:
    """Keyword arguments for ``httpx.Client`` / ``httpx.AsyncClient``."""
    headers = {"Accept": "application/json, application/problem+json", "User-Agent": user_agent}
    if api_key:
        headers["X-API-Key"] = api_key
    return {"base_url": base_url, "headers": headers, "timeout": timeout}


@dataclass(frozen=True)
class RetryPolicy:
    """When to try a call again, and after how long.

    Retries happen on 429 and 503 answers and on connect errors, only for retryable calls
    (:attr:`Call.retryable`), at most ``max_retries`` times. The wait honours ``Retry-After``
    (plus up to ``backoff_s`` of jitter so clients told the same time do not return together);
    without it, the wait is exponential, ``backoff_s · 2^attempt`` capped at ``max_backoff_s``,
    with "equal jitter" (between half and all of that).
    """

    max_retries: int = 3
    backoff_s: float = 0.5
    max_backoff_s: float = 30.0
    random: Callable[[], float] = random.random

    def delay(self, call: Call[Any], attempt: int, outcome: Outcome) -> float | None:
        """Seconds to wait before retrying after ``attempt`` (0-based), or None to stop."""
        if attempt >= self.max_retries or not call.retryable:
            return None
        if isinstance(outcome, httpx.TransportError):
            return self.backoff(attempt) if isinstance(outcome, _RETRY_TRANSPORT_ERRORS) else None
        if outcome.status_code not in _RETRY_STATUSES:
            return None
        retry_after = parse_retry_after(outcome.headers.get("Retry-After"))
        if retry_after is None:
            return self.backoff(attempt)
        if retry_after > self.max_backoff_s:
            return None  # the caller sees the error and its retry_after, and decides
        return retry_after + self.backoff_s * self.random()

    def backoff(self, attempt: int) -> float:
        """Jittered exponential wait for retry number ``attempt + 1``."""
        ceiling = min(self.max_backoff_s, self.backoff_s * 2**attempt)
        return ceiling * (0.5 + 0.5 * self.random())


def retry_reason(outcome: Outcome) -> str:
    """Why a call was retried, in a few words: ``"503 overloaded"``, ``"connect error"``."""
    if isinstance(outcome, httpx.TransportError):
        return (
            "connect error" if isinstance(outcome, httpx.ConnectError) else type(outcome).__name__
        )
    slug = ""
    if outcome.headers.get("content-type", "").startswith("application/problem+json"):
        try:
            slug = str(outcome.json().get("type", "")).rsplit("/", 1)[-1]
        except ValueError:
            slug = ""
    return f"{outcome.status_code} {slug}".strip()


@dataclass(frozen=True)
class Call(Generic[T]):
    """One API exchange: what to send and how to read a successful answer."""

    method: str
    path: str
    parse: Callable[[httpx.Response], T]
    params: Mapping[str, Any] | None = None
    json: Any = None
    content: bytes | str | None = None
    data: Mapping[str, str] | None = None
    # A mapping, or (name, part) pairs when a name repeats (several ``image`` parts).
    files: Mapping[str, FilePart] | Sequence[tuple[str, FilePart]] | None = None
    headers: Mapping[str, str] = field(default_factory=dict)
    idempotency_key: str | None = None

    @property
    def retryable(self) -> bool:
        """Whether sending this call twice is safe."""
        return (
            self.method in _IDEMPOTENT_METHODS
            or (self.method == "POST" and self.path in _PURE_POST_PATHS)
            or self.idempotency_key is not None
        )

    def build(self, http: httpx.Client | httpx.AsyncClient) -> httpx.Request:
        """The request, with its body buffered so that a retry can send it again."""
        headers = dict(self.headers)
        if self.idempotency_key is not None:
            headers["Idempotency-Key"] = self.idempotency_key
        params = {k: v for k, v in (self.params or {}).items() if v is not None}
        request = http.build_request(
            self.method,
            self.path,
            params=params or None,
            json=self.json,
            content=self.content,
            data=self.data,
            files=self.files,
            headers=headers,
        )
        request.read()
        return request

    def finish(self, outcome: Outcome) -> T:
        """The parsed answer, or the exception that describes the failure."""
        where = f"{self.method} {self.path}"
        if isinstance(outcome, httpx.TransportError):
            raise TransportError(f"{where}: {outcome!r}", outcome) from outcome
        if outcome.is_error:
            raise error_from_response(outcome)
        if not outcome.is_success:
            raise UnexpectedResponseError(f"{where}: HTTP {outcome.status_code}", outcome)
        try:
            return self.parse(outcome)
        except ValueError as exc:  # bad JSON, or pydantic.ValidationError (a ValueError)
            raise UnexpectedResponseError(f"{where}: unreadable answer: {exc}", outcome) from exc


# --- parsers ----------------------------------------------------------------------------------


def parse_resource(model: type[ResourceT]) -> Callable[[httpx.Response], ResourceT]:
    """Parse a single resource and attach the answer's ``ETag``."""
    return lambda response: model.from_api(response.json(), etag=response.headers.get("ETag"))


def parse_model(model: type[ModelT]) -> Callable[[httpx.Response], ModelT]:
    """Parse a response model (unknown fields dropped)."""
    return lambda response: model.model_validate(response.json(), context=LENIENT)


def parse_page(model: type[ModelT]) -> Callable[[httpx.Response], Page[ModelT]]:
    """Parse one page of a list endpoint."""
    page_model = Page[model]  # type: ignore[valid-type]
    return lambda response: page_model.model_validate(response.json(), context=LENIENT)


def parse_json(response: httpx.Response) -> Any:
    """The decoded JSON body, or None for an empty one (204)."""
    return response.json() if response.content else None


def parse_nothing(response: httpx.Response) -> None:
    """For answers without a body of interest (204 No Content)."""
    return None


def next_offset(page: Page[Any], offset: int) -> int | None:
    """Offset of the page after ``page`` (fetched at ``offset``), or None when it was the last."""
    offset += len(page.items)
    return offset if page.items and offset < page.total else None


# --- bodies -----------------------------------------------------------------------------------


def path(*segments: str | int) -> str:
    """``/v1/…`` path with each segment percent-encoded (ids may hold ``:`` and ``.``)."""
    for segment in segments:
        if str(segment) in ("", ".", ".."):
            raise ValueError(f"invalid path segment {segment!r}")
    return "/v1/" + "/".join(quote(str(segment), safe="") for segment in segments)


def as_body(value: Any) -> Any:
    """A JSON-ready body: models through their ``to_body``, anything else as given.

    Mappings are sent verbatim, so the server (not this client's models) is the judge of
    fields a newer server accepts.
    """
    if isinstance(value, BaseModel):
        to_body = getattr(value, "to_body", None)
        return to_body() if to_body else value.model_dump(mode="json", exclude_none=True)
    if isinstance(value, Mapping):
        return {key: as_body(item) for key, item in value.items()}
    if isinstance(value, list | tuple):
        return [as_body(item) for item in value]
    return value


def field_of(value: Any, name: str) -> Any:
    """``value.name`` for a model, ``value[name]`` for a mapping."""
    return value[name] if isinstance(value, Mapping) else getattr(value, name)


_IMAGE_SIGNATURES = ((b"\xff\xd8\xff", "image/jpeg"), (b"\x89PNG\r\n\x1a\n", "image/png"))


def image_part(
    image: bytes | Path, content_type: str | None, filename: str | None
) -> tuple[str, bytes, str]:
    """The ``image`` part of a multipart upload: (filename, bytes, content type).

    The content type is, in order: the one given, the one the bytes' signature says (JPEG,
    PNG, WebP), the one the file name's extension says, ``application/octet-stream``.
    """
    if isinstance(image, Path):
        filename = filename or image.name
        data = image.read_bytes()
    else:
        data = bytes(image)
    if content_type is None:
        content_type = next(
            (kind for magic, kind in _IMAGE_SIGNATURES if data.startswith(magic)), None
        )
    if content_type is None and data[:4] == b"RIFF" and data[8:12] == b"WEBP":
        content_type = "image/webp"
    if content_type is None and filename:
        content_type = mimetypes.guess_type(filename)[0]
    content_type = content_type or "application/octet-stream"
    if filename is None:
        filename = "frame" + (mimetypes.guess_extension(content_type) or "")
    return filename, data, content_type


#: Media types the server takes as a whole-body frame (docs/api.md#frame-uploads).
FRAME_BODY_TYPES = frozenset({"image/jpeg", "image/png", "image/webp"})


def frame_call(
    path_: str,
    parse: Callable[[httpx.Response], T],
    image: bytes | Path,
    meta: Any,
    *,
    content_type: str | None,
    filename: str | None,
    multipart: bool = False,
) -> Call[T]:
    """A frame upload: the image as the whole body and its meta in ``X-Frame-Meta`` (the
    server parses no envelope), or multipart when asked or when the image's type is not one
    the body form takes (the server then judges the bytes, as a part's are judged)."""
    name, data, kind = image_part(image, content_type, filename)
    if multipart or kind not in FRAME_BODY_TYPES:
        return multipart_call(path_, parse, data, meta, content_type=kind, filename=name)
    return Call(
        "POST",
        path_,
        parse,
        content=data,
        headers={
            "Content-Type": kind,
            # ASCII JSON: a header value is Latin-1 on the wire.
            "X-Frame-Meta": json.dumps(as_body(meta), allow_nan=False, separators=(",", ":")),
        },
    )


def multipart_call(
    path_: str,
    parse: Callable[[httpx.Response], T],
    image: bytes | Path,
    meta: Any,
    *,
    content_type: str | None,
    filename: str | None,
    idempotency_key: str | None = None,
) -> Call[T]:
    """A multipart POST of an ``image`` part and a ``meta`` part holding JSON text."""
    return Call(
        "POST",
        path_,
        parse,
        data={"meta": json.dumps(as_body(meta), allow_nan=False)},
        files={"image": image_part(image, content_type, filename)},
        idempotency_key=idempotency_key,
    )
