"""Multipart uploads, read only after the caller's key has been checked.

FastAPI reads and parses a route's ``File``/``Form`` parameters before it solves any of the
route's dependencies, so such a route would spool an unauthenticated upload, up to the body
limit, before answering 401. Upload routes therefore declare their parts as :class:`Part`s
instead: :func:`openapi_body` documents them, and :func:`upload_after` gives a dependency that
resolves the key first and only then parses the body, closing its files after the route::

    FrameUpload = Annotated[Upload, Depends(upload_after(*FRAME_PARTS))]
"""

import io
import time
from collections.abc import AsyncIterator, Callable
from contextlib import aclosing, asynccontextmanager
from dataclasses import dataclass
from typing import Any

from fastapi import Request
from starlette.datastructures import UploadFile
from starlette.exceptions import HTTPException
from starlette.formparsers import MultiPartException, MultiPartParser

from server.api.bodies import media_type
from server.api.concurrency import Overloaded, admit
from server.api.deps import Caller, SettingsDep
from server.errors import PayloadTooLarge, UnsupportedMediaType, ValidationFailed
from server.settings import Settings


@dataclass(frozen=True)
class Part:
    """One named part of a multipart body: a file or a text field, once or repeated."""

    name: str
    description: str
    file: bool = False
    many: bool = False
    max_length: int | None = None

    def schema(self) -> dict[str, Any]:
        one: dict[str, Any] = {"type": "string"}
        if self.file:
            one.update(format="binary", contentMediaType="application/octet-stream")
        elif self.max_length is not None:
            one["maxLength"] = self.max_length
        out: dict[str, Any] = {"type": "array", "items": one} if self.many else one
        return {**out, "description": self.description}


def form_schema(parts: tuple[Part, ...]) -> dict[str, Any]:
    return {
        "type": "object",
        "required": [p.name for p in parts],
        "properties": {p.name: p.schema() for p in parts},
        "additionalProperties": False,
    }


def openapi_body(*parts: Part, examples: dict[str, Any] | None = None) -> dict[str, Any]:
    """The route's ``openapi_extra``: the body FastAPI would have inferred from File/Form,
    with the media type's named ``examples`` (OpenAPI Example Objects) when given."""
    media: dict[str, Any] = {"schema": form_schema(parts)}
    if examples:
        media["examples"] = examples
    return {"requestBody": {"required": True, "content": {"multipart/form-data": media}}}


@dataclass(frozen=True)
class Upload:
    """The validated parts of a multipart body, by name."""

    parts: dict[str, list[Any]]

    def text(self, name: str) -> str:
        value: str = self.parts[name][0]
        return value

    def file(self, name: str) -> UploadFile:
        value: UploadFile = self.parts[name][0]
        return value

    def files(self, name: str) -> list[UploadFile]:
        return list(self.parts[name])

    def data(self, name: str, limit: int) -> bytes:
        """File part ``name``'s bytes; more than ``limit`` bytes means it is past the limit
        (a spooled part is read no further). A part held in memory is handed over without a
        copy: ``BytesIO.getvalue`` shares its buffer, which the body limit bounds."""
        f = self.file(name).file
        if isinstance(f, _MemoryFile):
            return f.getvalue()
        f.seek(0)
        return f.read(limit + 1)


def _invalid(name: str, detail: str, msg: str, type_: str) -> ValidationFailed:
    return ValidationFailed(detail, errors=[{"loc": ["body", name], "msg": msg, "type": type_}])


def _validated(form: Any, parts: tuple[Part, ...]) -> Upload:
    declared = {p.name for p in parts}
    unknown = sorted({k for k, _ in form.multi_items()} - declared)
    if unknown:
        raise ValidationFailed(
            f"Unknown multipart part(s): {', '.join(unknown)}; send "
            f"{' and '.join(p.name for p in parts)}.",
            errors=[
                {"loc": ["body", k], "msg": "unknown part", "type": "extra_forbidden"}
                for k in unknown
            ],
        )
    out: dict[str, list[Any]] = {}
    for part in parts:
        values = form.getlist(part.name)
        kind = "file" if part.file else "text field"
        if not values:
            raise _invalid(part.name, f"The '{part.name}' part is required.", "missing", "missing")
        if not part.many and len(values) > 1:
            raise _invalid(
                part.name, f"Send exactly one '{part.name}' part.", "one part", "value_error"
            )
        if not all(isinstance(v, UploadFile) == part.file for v in values):
            raise _invalid(
                part.name, f"The '{part.name}' part must be a {kind}.", f"a {kind}", "value_error"
            )
        if part.max_length is not None and any(len(v) > part.max_length for v in values):
            raise _invalid(
                part.name,
                f"The '{part.name}' part is longer than {part.max_length} characters.",
                "too long",
                "string_too_long",
            )
        out[part.name] = values
    return Upload(out)


class _MemoryBudget:
    """Bytes of upload bodies this process holds in memory. Only the event loop touches it
    (parsing and its clean-up run there), so it needs no lock."""

    def __init__(self) -> None:
        self.held = 0

    def reserve(self, size: int | None, cap: int) -> int:
        if size is None or size <= 0 or self.held + size > cap:
            return 0
        self.held += size
        return size

    def release(self, size: int) -> None:
        self.held -= size


_memory = _MemoryBudget()


class _MemoryFile(io.BytesIO):
    """A file part held in memory. Starlette's ``UploadFile`` writes to a file directly (not
    through a threadpool) when the file's ``_rolled`` says it is still in memory, as a
    ``SpooledTemporaryFile`` under its size says."""

    _rolled = False


class _Parser(MultiPartParser):
    """Starlette's parser with its file parts in memory (``in_memory``), or spooled as
    Starlette spools them.

    Starlette rolls a file part over 1 MB to a temporary file, and from then on hands every
    chunk of the body (~64 KB) to a threadpool thread to write it: a 12 MP frame took ~50
    thread round trips and a disk write before the route read it back. In memory, the part is
    a :class:`_MemoryFile`, whose bytes the route takes without copying them
    (:meth:`Upload.data`)."""

    def __init__(self, *args: Any, in_memory: bool, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.in_memory = in_memory

    def on_headers_finished(self) -> None:
        super().on_headers_finished()
        part = self._current_part.file
        if self.in_memory and part is not None:
            # The spooled file Starlette just made is empty: swap it for one in memory.
            self._files_to_close_on_error.pop().close()
            memory = _MemoryFile()
            self._files_to_close_on_error.append(memory)  # type: ignore[arg-type]
            # A new UploadFile: the old one took the spooled file's 1 MB as its own bound
            # and would write past it through the threadpool.
            self._current_part.file = UploadFile(
                file=memory, size=0, filename=part.filename, headers=part.headers
            )


def _declared_length(request: Request) -> int | None:
    try:
        return int(request.headers["content-length"])
    except (KeyError, ValueError):
        return None


@asynccontextmanager
async def parse_upload(
    request: Request, settings: Settings, parts: tuple[Part, ...]
) -> AsyncIterator[Upload]:
    """The body's parts, validated against ``parts``; their files are closed on exit.

    A body whose declared length fits this process's ``max_upload_memory_bytes`` (less what
    other uploads hold) is parsed in memory; one without a length, or past it, is spooled to
    temporary files as Starlette does. The body limit (server/api/limits.py) bounds both."""
    media = media_type(request)
    if media != "multipart/form-data":
        raise UnsupportedMediaType(
            f"Content-Type '{media or 'none'}' is not accepted here; send multipart/form-data "
            f"({' + '.join(p.name for p in parts)})."
        )
    held = _memory.reserve(_declared_length(request), settings.max_upload_memory_bytes)
    try:
        async with aclosing(request.stream()) as stream:
            # Parser bounds: one file past the most any route takes (its own check answers
            # that 422), a few text fields, each held to the JSON limit. The body limit bounds
            # the rest.
            parser = _Parser(
                request.headers,
                stream,
                max_files=settings.max_calibration_images + 1,
                max_fields=len(parts) + 4,
                max_part_size=settings.max_json_bytes,
                in_memory=held > 0,
            )
            try:
                form = await parser.parse()
            except MultiPartException as exc:
                raise HTTPException(status_code=400, detail=exc.message) from None
        request.state.upload_parsed = time.perf_counter()
        try:
            upload = _validated(form, parts)
            # Parsed as it streamed in, outside the worker's request slots: take one now.
            await admit(request.state)
            yield upload
        finally:
            await form.close()
            # A file part the body cut short is in no form item, so form.close() misses it.
            for f in getattr(parser, "_files_to_close_on_error", ()):
                f.close()
    finally:
        _memory.release(held)


@asynccontextmanager
async def read_whole(request: Request, settings: Settings, limit: int) -> AsyncIterator[bytes]:
    """A body that is one file (a frame sent as the whole body), read in memory within this
    process's ``max_upload_memory_bytes`` as multipart uploads are, and refused with 413 as
    soon as it passes ``limit``. Held until the route is done with it.

    A body with a declared length reserves it up front; one without (chunked) reserves what
    it has sent so far, chunk by chunk, so a small chunked frame does not hold ``limit``. A
    body that does not fit what other uploads leave of the budget is answered 503 with
    ``Retry-After``: unlike a multipart part, it has no temporary file to go to (the route
    would only read it back whole)."""
    declared = _declared_length(request)
    held = 0
    if declared is not None and declared > 0:
        held = _hold(declared, settings)
    try:
        chunks: list[bytes] = []
        seen = 0
        async with aclosing(request.stream()) as stream:
            async for chunk in stream:
                seen += len(chunk)
                if seen > limit:
                    raise PayloadTooLarge(f"The image exceeds {limit} bytes.")
                if seen > held:  # no declared length: the hold grows with the body
                    held += _hold(seen - held, settings)
                chunks.append(chunk)
        request.state.upload_parsed = time.perf_counter()
        # Read outside the worker's request slots, as a multipart upload is: take one now.
        await admit(request.state)
        # One copy, as Starlette's Request.body() makes (a single chunk is not copied).
        yield chunks[0] if len(chunks) == 1 else b"".join(chunks)
    finally:
        _memory.release(held)


def _hold(size: int, settings: Settings) -> int:
    """Reserve ``size`` more bytes of the worker's upload memory, or answer 503."""
    held = _memory.reserve(size, settings.max_upload_memory_bytes)
    if not held:
        raise Overloaded(
            "This worker holds as many uploads in memory as it may; retry shortly.",
            headers={"Retry-After": str(settings.overload_retry_after_s)},
            retry_after_s=settings.overload_retry_after_s,
        )
    return held


def upload_after(*parts: Part) -> Callable[..., AsyncIterator[Upload]]:
    """A dependency yielding the route's parts, parsed only once the caller's key has passed
    the route's scope (``Caller``, which the route takes too, so the key is checked once)."""

    async def read_upload(
        request: Request, settings: SettingsDep, _: Caller
    ) -> AsyncIterator[Upload]:
        async with parse_upload(request, settings, parts) as upload:
            yield upload

    return read_upload
