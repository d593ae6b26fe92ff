"""Reading raw request bodies within their byte limits (imports, frames and other uploads)."""

from __future__ import annotations

import json
from typing import Any, TypeVar

from fastapi import Request
from pydantic import BaseModel, ValidationError

from server.errors import PayloadTooLarge, UnsupportedMediaType, ValidationFailed


async def read_limited(request: Request, limit: int) -> bytes:
    """The body, refusing it as soon as it passes ``limit`` bytes (no full buffering)."""
    declared = request.headers.get("content-length")
    if declared is not None and declared.isdigit() and int(declared) > limit:
        raise PayloadTooLarge(f"The body is {declared} bytes; the limit is {limit}.")
    chunks: list[bytes] = []
    size = 0
    async for chunk in request.stream():
        size += len(chunk)
        if size > limit:
            raise PayloadTooLarge(f"The body exceeds the limit of {limit} bytes.")
        chunks.append(chunk)
    return b"".join(chunks)


def has_body(request: Request) -> bool:
    """Whether the request says a body follows (a length above 0, or chunked)."""
    length = request.headers.get("content-length")
    if length is not None:
        return length.strip() not in ("", "0")
    return "transfer-encoding" in request.headers


def media_type(request: Request) -> str:
    return request.headers.get("content-type", "").split(";")[0].strip().lower()


def parse_json(raw: bytes) -> Any:
    try:
        return json.loads(raw, parse_constant=_reject_constant)
    except (UnicodeDecodeError, json.JSONDecodeError, ValueError) as exc:
        raise ValidationFailed(f"The body is not valid JSON: {exc}") from None
    except RecursionError:
        # A hostile body of deeply nested brackets fits in any byte limit.
        raise ValidationFailed("The body's JSON is nested too deeply.") from None


def _reject_constant(name: str) -> Any:
    raise ValueError(f"{name} is not a number JSON allows")


def decode_text(raw: bytes) -> str:
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise ValidationFailed("The body must be UTF-8 text.") from None


def require_media(request: Request, *allowed: str) -> str:
    mt = media_type(request)
    if mt not in allowed:
        raise UnsupportedMediaType(
            f"Content-Type '{mt or 'none'}' is not accepted here; use one of {', '.join(allowed)}."
        )
    return mt


ModelT = TypeVar("ModelT", bound=BaseModel)


def parse_part(
    raw: str, model: type[ModelT], part: str = "meta", *, source: str = "body"
) -> ModelT:
    """A multipart form field (or, with ``source="header"``, a header) holding JSON, validated
    as ``model``; errors are located under ``[source, part, ...]`` like a JSON body's."""
    try:
        return model.model_validate_json(raw)
    except ValidationError as exc:
        errors = [
            {
                "loc": [source, part, *[p for p in e["loc"] if isinstance(p, str | int)]],
                "msg": e["msg"],
                "type": e["type"],
            }
            for e in exc.errors()
        ]
        first = errors[0]
        where = ".".join(str(p) for p in first["loc"][1:])
        raise ValidationFailed(f"{where}: {first['msg']}", errors=errors) from None
