"""``POST /v1/locate/frame`` (scope ``locate``): the frame as the whole body, its meta in the
``X-Frame-Meta`` header, or a multipart ``image`` + ``meta`` (docs/api.md#frame-uploads)."""

from __future__ import annotations

import time
from collections.abc import AsyncIterator
from dataclasses import dataclass
from typing import Annotated, Any

from fastapi import APIRouter, Depends, Request, Response

from server.api import schemas
from server.api.bodies import media_type, parse_part
from server.api.concurrency import pool_slot
from server.api.deps import (
    Caller,
    LampCacheDep,
    SessionDep,
    SettingsDep,
    reach_building,
)
from server.api.examples import FRAME_EXAMPLES
from server.api.observe import DeviceIdHeader, FixObserver, client_present
from server.api.policy import route_policy
from server.api.routing import KeyFirstRoute
from server.api.uploads import Part, form_schema, parse_upload, read_whole
from server.errors import (
    AmbiguousLamp,
    Forbidden,
    InsufficientInputs,
    NotFound,
    PayloadTooLarge,
    Unauthorized,
    UndecodableFrame,
    UnknownLamp,
    UnsupportedMediaType,
    ValidationFailed,
    responses,
)
from server.services import frames
from server.services import locate as locate_service

router = APIRouter(prefix="/v1", tags=["locate"], route_class=KeyFirstRoute)

FRAME_PARTS = (
    Part("image", "The camera frame: JPEG, PNG or WebP", file=True),
    Part("meta", "FrameMeta as JSON: the locate request without observations"),
)
#: Media types of a frame sent as the whole body; its bytes decide the format, as a part's do.
FRAME_MEDIA_TYPES = ("image/jpeg", "image/png", "image/webp")
# The worker's bounded pool of frames being located; its slot is taken by read_frame once the
# upload is in (a slow upload must not hold it), from the event loop, queued in turn within the
# request's queueing budget (server.api.concurrency.slot_wait_s), then 503 + Retry-After.
FRAME_POOL = "frame"
#: The header that carries the meta of a frame sent as the whole body.
META_HEADER = "X-Frame-Meta"
#: Longest meta header, in characters: well within the 16 KB the HTTP servers allow for all
#: headers together, and room for an inline camera profile.
META_HEADER_MAX = 8192


def _openapi_body() -> dict[str, Any]:
    """Both forms of the body, and the meta header (which only the whole-body form reads)."""
    binary = {"schema": {"type": "string", "format": "binary"}}
    return {
        "requestBody": {
            "required": True,
            "content": {
                **{media: binary for media in FRAME_MEDIA_TYPES},
                "multipart/form-data": {
                    "schema": form_schema(FRAME_PARTS),
                    "examples": FRAME_EXAMPLES,
                },
            },
        },
        "parameters": [
            {
                "name": META_HEADER,
                "in": "header",
                "required": False,
                "description": "FrameMeta as JSON (UTF-8, one line, at most "
                f"{META_HEADER_MAX} characters): required when the body is the frame itself "
                f"({', '.join(FRAME_MEDIA_TYPES)}), refused with a multipart body.",
                "schema": {"type": "string", "maxLength": META_HEADER_MAX},
            }
        ],
    }


@dataclass(frozen=True)
class FrameInput:
    """The frame's encoded bytes and its meta's JSON text, however they were sent."""

    image: bytes
    meta: str
    # Where the meta came from, as its errors are located: ("body", "meta") for the part,
    # ("header", META_HEADER) for the header.
    loc: tuple[str, str]


def _header_meta(request: Request) -> str:
    raw = request.headers.get(META_HEADER)
    loc = ["header", META_HEADER]
    if raw is None:
        raise ValidationFailed(
            f"A frame sent as the body needs its meta in the {META_HEADER} header.",
            errors=[{"loc": loc, "msg": "missing", "type": "missing"}],
        )
    if len(raw) > META_HEADER_MAX:
        raise ValidationFailed(
            f"The {META_HEADER} header is longer than {META_HEADER_MAX} characters.",
            errors=[{"loc": loc, "msg": "too long", "type": "string_too_long"}],
        )
    try:
        # HTTP header values arrive as bytes, decoded by Starlette as Latin-1.
        return raw.encode("latin-1").decode("utf-8")
    except UnicodeDecodeError:
        raise ValidationFailed(
            f"The {META_HEADER} header is not UTF-8.",
            errors=[{"loc": loc, "msg": "not UTF-8", "type": "value_error"}],
        ) from None


async def read_frame(
    request: Request, settings: SettingsDep, _: Caller
) -> AsyncIterator[FrameInput]:
    """The frame, once the key has accepted the caller (server/api/uploads.py says why).

    Either form is read here, as it streams in (server/api/routing.py leaves both to the
    route), in memory within the worker's upload budget and the body deadline."""
    media = media_type(request)
    if media in FRAME_MEDIA_TYPES:
        meta = _header_meta(request)
        async with (
            read_whole(request, settings, settings.max_image_bytes) as image,
            pool_slot(request, FRAME_POOL),
        ):
            yield FrameInput(image, meta, ("header", META_HEADER))
        return
    if media == "multipart/form-data" and META_HEADER.lower() in request.headers:
        raise ValidationFailed(
            f"A multipart frame carries its meta in the 'meta' part; drop the {META_HEADER} "
            "header.",
            errors=[
                {
                    "loc": ["header", META_HEADER],
                    "msg": "not with multipart",
                    "type": "extra_forbidden",
                }
            ],
        )
    if media != "multipart/form-data":
        raise UnsupportedMediaType(
            f"Content-Type '{media or 'none'}' is not accepted here; send the frame as the "
            f"body ({', '.join(FRAME_MEDIA_TYPES)}, meta in {META_HEADER}) or as "
            "multipart/form-data (image + meta)."
        )
    async with (
        parse_upload(request, settings, FRAME_PARTS) as upload,
        pool_slot(request, FRAME_POOL),
    ):
        yield FrameInput(
            upload.data("image", settings.max_image_bytes), upload.text("meta"), ("body", "meta")
        )


# Torn down when the route returns (before its answer is sent): the frame's slot and memory
# are free by the time the client reads the answer and sends its next frame.
FrameDep = Annotated[FrameInput, Depends(read_frame, scope="function")]


@router.post(
    "/locate/frame",
    response_model=schemas.LocateResponse,
    responses=responses(
        Unauthorized,
        Forbidden,
        NotFound,
        UnknownLamp,
        AmbiguousLamp,
        UndecodableFrame,
        InsufficientInputs,
        ValidationFailed,
        PayloadTooLarge,
        UnsupportedMediaType,
        locate_service.NoFix,
    ),
    summary="Position from an uploaded frame (JPEG, PNG or WebP)",
    openapi_extra=_openapi_body(),
)
@route_policy(
    scope="locate",
    body="upload",
    media=("multipart/form-data", *FRAME_MEDIA_TYPES),
    pure=True,
    cpu_pool="frame",
    cpu_held_by="endpoint",
)
def locate_frame(
    request: Request,
    session: SessionDep,
    settings: SettingsDep,
    cache: LampCacheDep,
    principal: Caller,
    frame: FrameDep,
    device_id: DeviceIdHeader = None,
) -> Response:
    source, part = frame.loc
    body = parse_part(frame.meta, schemas.FrameMeta, part, source=source)
    reach_building(principal, body.building_id)
    if len(frame.image) > settings.max_image_bytes:
        raise PayloadTooLarge(f"The image exceeds {settings.max_image_bytes} bytes.")
    # The frame holds its slot of the worker's frame pool (FRAME_POOL, taken by read_frame).
    # The outcome metrics, the stale-lamp-db flag and the opt-in fix log, as for /v1/locate; the
    # fix log keeps the echoed features, and the frame only for a building that set
    # store_raw_frames (server/services/fixlog.py).
    with FixObserver(request, body, principal, device_id, path="frame", frame=frame.image) as fix:
        started = getattr(request.state, "started", time.perf_counter())
        result = frames.locate_frame(
            session,
            cache,
            settings,
            body,
            frame.image,
            request_id=request.state.request_id,
            started=started,
            locate_inputs_epoch=principal.locate_inputs_epoch,
            # A client that left while the frame queued for its slot, or between stages, is
            # not decoded for (499, onelamp_abandoned_requests_total).
            client_present=client_present(request),
        )
        # The body's reception and parsing, up to the route (part of total).
        parsed = getattr(request.state, "upload_parsed", None)
        if parsed is not None:
            result["timing_ms"]["upload"] = (parsed - started) * 1e3
        return fix.respond(result)
