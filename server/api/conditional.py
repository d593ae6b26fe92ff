"""Conditional requests: a resource's ``ETag`` (its row's version), ``If-Match`` on writes, and
``If-None-Match`` on reads.

The routes own these: they send :func:`etag` and check :func:`check_if_match` before they ask
a service to write; services never see the headers. ``If-None-Match`` on GET and HEAD is
:class:`NotModifiedMiddleware`: a 200 whose ``ETag`` matches is answered ``304 Not Modified``
without its body (RFC 9110 section 13.1.2), so a client that keeps what it read revalidates
for the cost of the headers. Every route that sends an ETag gets it."""

from __future__ import annotations

from starlette.datastructures import Headers
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from server.errors import PreconditionFailed, PreconditionRequired

# Headers a 304 keeps (RFC 9110 section 15.4.5), besides the request id.
_KEPT = frozenset(
    {b"etag", b"cache-control", b"content-location", b"date", b"expires", b"vary", b"x-request-id"}
)


def etag(version: int) -> str:
    """The ``ETag`` of a resource at row version ``version`` (a strong tag)."""
    return f'"{version}"'


def check_if_match(if_match: str | None, version: int, what: str) -> None:
    """Enforce ``If-Match`` on a write (RFC 9110 13.1.1), ``*`` being an explicit overwrite."""
    if if_match is None:
        raise PreconditionRequired(
            f"Updating {what} needs an If-Match header with its ETag (or '*' to overwrite)."
        )
    tags = [t.strip() for t in if_match.split(",")]
    if "*" in tags:
        return
    current = etag(version)
    if not any(t.removeprefix("W/") == current for t in tags):
        raise PreconditionFailed(
            f"{what} has changed since it was read (its ETag is now {current}); "
            "read it again and re-apply the change."
        )


def _opaque(tag: str) -> str:
    """The tag without its weakness indicator: If-None-Match compares weakly."""
    tag = tag.strip()
    return tag[2:] if tag.startswith("W/") else tag


def etag_matches(if_none_match: str, etag: str) -> bool:
    """Whether an ``If-None-Match`` value (``*`` or a list of tags) matches ``etag``."""
    if if_none_match.strip() == "*":
        return True
    wanted = _opaque(etag)
    return any(_opaque(tag) == wanted for tag in if_none_match.split(","))


class NotModifiedMiddleware:
    """Turns a matching GET/HEAD 200 into a bodiless 304 (pure ASGI, streams untouched)."""

    def __init__(self, app: ASGIApp) -> None:
        self.app = app

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http" or scope["method"] not in ("GET", "HEAD"):
            await self.app(scope, receive, send)
            return
        condition = Headers(scope=scope).get("if-none-match")
        if not condition:
            await self.app(scope, receive, send)
            return
        not_modified = False

        async def reply(message: Message) -> None:
            nonlocal not_modified
            if message["type"] == "http.response.start" and message["status"] == 200:
                etag = Headers(raw=message.get("headers", [])).get("etag")
                if etag is not None and etag_matches(condition, etag):
                    not_modified = True
                    kept = [(k, v) for k, v in message["headers"] if k.lower() in _KEPT]
                    message = {"type": "http.response.start", "status": 304, "headers": kept}
            elif message["type"] == "http.response.body" and not_modified:
                if message.get("more_body", False):
                    return  # the body is not sent; only its end is
                message = {"type": "http.response.body", "body": b"", "more_body": False}
            await send(message)

        await self.app(scope, receive, reply)
