"""The calibrations' routes (scope ``survey``): Chen's reference observations and
calibrations, and a camera's intrinsics and row time from uploaded frames.

The routes own the HTTP: status codes, ``ETag`` and ``If-Match``, the bodies (JSON or
multipart) and their limits, the CPU pool a frame's decode holds. They turn bodies into domain
values (``schemas``), call the services (``service``, ``reference_frames``, ``intrinsics``,
``row_time``) and answer rows and results through the response models.

``POST /v1/buildings/{building_id}/lamps/{lamp_id}/references`` takes either JSON features
(:class:`~server.calibrations.schemas.ReferenceCreate`) or a frame as multipart ``image`` +
``meta`` (:class:`~server.calibrations.schemas.ReferenceFrameMeta`): the route reads its body
itself (:func:`reference_upload`), within the JSON limit for JSON and the image limit for the
frame, and :data:`REFERENCE_BODY` documents both in the OpenAPI document, as FastAPI cannot
infer them.

The camera calibrations (``POST /v1/cameras/{camera_id}/intrinsics:calibrate`` and
``…/row-time:calibrate``) take multipart: one or more ``image`` parts and a ``meta`` part
(:class:`~server.calibrations.schemas.IntrinsicsMeta`, the board;
:class:`~server.calibrations.schemas.RowTimeMeta`, the known frequencies). They replace the
profile's intrinsics or ``row_time_s``, so like every update they need ``If-Match`` with the
profile's ETag (or ``*``) and answer with the new ETag; ``"apply": false`` in ``meta`` is a dry
run that needs no If-Match and stores nothing.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Annotated, Any

from fastapi import APIRouter, Depends, Query, Request, Response, status
from pydantic import ValidationError
from sqlalchemy.orm import Session
from starlette.datastructures import UploadFile

from server.api.bodies import media_type, parse_json, parse_part, read_limited
from server.api.concurrency import cpu_slot
from server.api.conditional import check_if_match, etag
from server.api.deps import (
    Caller,
    IfMatch,
    PagingDep,
    SessionDep,
    SettingsDep,
    reach_building,
)
from server.api.observe import client_present
from server.api.policy import JSON_OR_MULTIPART, MULTIPART, route_policy
from server.api.routing import KeyFirstRoute
from server.api.schemas import Page
from server.api.uploads import Part, Upload, form_schema, openapi_body, parse_upload, upload_after
from server.buildings import service as buildings
from server.calibrations import intrinsics, reference_frames, row_time, schemas, service
from server.calibrations.domain import CalibrationRejected
from server.cameras import service as cameras
from server.db.models import CameraProfile
from server.errors import (
    AmbiguousLamp,
    Forbidden,
    NotFound,
    PayloadTooLarge,
    PreconditionFailed,
    PreconditionRequired,
    Unauthorized,
    UndecodableFrame,
    UnsupportedMediaType,
    ValidationFailed,
    responses,
)
from server.settings import Settings

router = APIRouter(tags=["calibration"], route_class=KeyFirstRoute)
cameras_router = APIRouter(prefix="/v1/cameras", tags=["cameras"], route_class=KeyFirstRoute)

AUTH = (Unauthorized, Forbidden, ValidationFailed, NotFound)

# --------------------------------------------------------------------------- the reference body

_JSON_SCHEMA = schemas.ReferenceCreate.model_json_schema(
    ref_template="#/components/schemas/{model}"
)
_JSON_SCHEMA.pop("$defs", None)  # Point3 is a component of the document already

REFERENCE_PARTS = (
    Part(
        "image",
        "The reference frame: JPEG, PNG or WebP, at the camera profile's size (or that turned "
        "by 90°).",
        file=True,
    ),
    Part(
        "meta",
        "JSON: camera_id, receiver_position and optional rotated_from (the JSON body without "
        "center_px and beacon_px, which the frame pipeline measures).",
    ),
)

REFERENCE_BODY: dict[str, Any] = {
    "requestBody": {
        "required": True,
        "content": {
            "application/json": {"schema": _JSON_SCHEMA},
            "multipart/form-data": {"schema": form_schema(REFERENCE_PARTS)},
        },
    }
}


@dataclass(frozen=True)
class ReferenceUpload:
    """Either ``features`` (the JSON form) or ``meta`` and ``image`` (the frame form)."""

    features: schemas.ReferenceCreate | None = None
    meta: schemas.ReferenceFrameMeta | None = None
    image: bytes | None = None
    filename: str | None = None


def _json_body(raw: bytes) -> schemas.ReferenceCreate:
    data = parse_json(raw)
    try:
        return schemas.ReferenceCreate.model_validate(data)
    except ValidationError as exc:
        errors = [
            {
                "loc": ["body", *[p for p in e["loc"] if isinstance(p, str | int)]],
                "msg": e["msg"],
                "type": e["type"],
            }
            for e in exc.errors()
        ]
        where = ".".join(str(p) for p in errors[0]["loc"])
        detail = f"{where}: {errors[0]['msg']}"
        if len(errors) > 1:
            detail += f" (and {len(errors) - 1} more)"
        raise ValidationFailed(detail, errors=errors) from None


async def reference_upload(request: Request, settings: SettingsDep, _: Caller) -> ReferenceUpload:
    """The reference body, from JSON or multipart. Depends on the key, so an unauthorised
    caller is refused before the body is read."""
    media = media_type(request)
    if media in ("application/json", ""):
        raw = await read_limited(request, settings.max_json_bytes)
        return ReferenceUpload(features=_json_body(raw))
    if media != "multipart/form-data":
        raise UnsupportedMediaType(
            f"Content-Type '{media}' is not accepted here; send JSON features, or a frame as "
            "multipart/form-data (image + meta)."
        )
    async with parse_upload(request, settings, REFERENCE_PARTS) as form:
        meta = parse_part(form.text("meta"), schemas.ReferenceFrameMeta)
        upload = form.file("image")
        data = await upload.read(settings.max_image_bytes + 1)
        if len(data) > settings.max_image_bytes:
            raise PayloadTooLarge(f"The image exceeds {settings.max_image_bytes} bytes.")
        if not data:
            raise ValidationFailed(
                "The image part is empty.",
                errors=[{"loc": ["body", "image"], "msg": "empty file", "type": "value_error"}],
            )
        return ReferenceUpload(meta=meta, image=data, filename=upload.filename)


# --------------------------------------------------------------------------- Chen


@router.post(
    "/v1/buildings/{building_id}/lamps/{lamp_id}/references",
    status_code=status.HTTP_201_CREATED,
    response_model=schemas.ReferenceOut,
    responses=responses(
        *AUTH, UndecodableFrame, AmbiguousLamp, PayloadTooLarge, UnsupportedMediaType
    ),
    openapi_extra=REFERENCE_BODY,
    summary="Store a reference observation (features, or a frame) for Chen's calibration",
)
@route_policy(
    scope="survey",
    body="upload",
    media=JSON_OR_MULTIPART,
    cpu_pool="calibration",
    cpu_held_by="endpoint",
)
def add_reference(
    request: Request,
    building_id: str,
    lamp_id: str,
    upload: Annotated[ReferenceUpload, Depends(reference_upload)],
    session: SessionDep,
    settings: SettingsDep,
    _: Caller,
) -> schemas.ReferenceOut:
    """JSON features, or multipart ``image`` + ``meta``: the frame pipeline then measures the
    lamp's centre and beacon (server/calibrations/reference_frames.py)."""
    b = buildings.get_building(session, building_id)
    lamp = buildings.get_lamp(session, b, lamp_id)
    if upload.features is not None:
        ref = service.add_reference(session, b, lamp, upload.features.spec())
    else:
        assert upload.meta is not None and upload.image is not None
        # The frame's decode holds a "calibration" slot, as the camera calibrations do; a
        # client that left while it queued, or between stages, gets no more work (499).
        with cpu_slot(request):
            ref = reference_frames.add_reference_from_frame(
                session,
                settings,
                b,
                lamp,
                upload.meta.reference(),
                upload.image,
                client_present=client_present(request),
            )
    return schemas.ReferenceOut.of(ref, building_id)


@router.get(
    "/v1/buildings/{building_id}/lamps/{lamp_id}/references",
    response_model=Page[schemas.ReferenceOut],
    responses=responses(*AUTH),
)
@route_policy(scope="survey")
def list_references(
    building_id: str, lamp_id: str, session: SessionDep, _: Caller, paging: PagingDep
) -> dict:
    rows, total = service.list_references(
        session, building_id, lamp_id, limit=paging.limit, offset=paging.offset
    )
    return {"items": [schemas.ReferenceOut.of(r, building_id) for r in rows], "total": total}


@router.post(
    "/v1/calibrations",
    status_code=status.HTTP_201_CREATED,
    response_model=schemas.CalibrationOut,
    responses=responses(*AUTH),
    summary="Chen et al.'s optical-centre and scale calibration from three references",
)
@route_policy(scope="survey")
def create_calibration(
    body: schemas.CalibrationCreate, session: SessionDep, principal: Caller
) -> schemas.CalibrationOut:
    reach_building(principal, body.building_id)
    cal = service.calibrate(session, body.request())
    return schemas.CalibrationOut.of(cal, body.building_id)


@router.get(
    "/v1/calibrations",
    response_model=Page[schemas.CalibrationOut],
    responses=responses(Unauthorized, Forbidden, ValidationFailed),
)
@route_policy(scope="survey")
def list_calibrations(
    session: SessionDep,
    principal: Caller,
    paging: PagingDep,
    building_id: Annotated[str | None, Query(max_length=64)] = None,
    lamp_id: Annotated[str | None, Query(max_length=64)] = None,
    camera_id: Annotated[str | None, Query(max_length=64)] = None,
) -> dict:
    if building_id is not None:
        reach_building(principal, building_id)
    rows, total = service.list_calibrations(
        session,
        reach=principal.buildings,
        building_id=building_id,
        lamp_id=lamp_id,
        camera_id=camera_id,
        limit=paging.limit,
        offset=paging.offset,
    )
    return {
        "items": [schemas.CalibrationOut.of(c, c.lamp.building.building_id) for c in rows],
        "total": total,
    }


# --------------------------------------------------------------------------- camera calibrations

# The problems every frame-based camera calibration can answer.
CALIBRATION_PROBLEMS = (
    Unauthorized,
    Forbidden,
    NotFound,
    ValidationFailed,
    CalibrationRejected,
    PreconditionFailed,
    PreconditionRequired,
    PayloadTooLarge,
    UnsupportedMediaType,
)


def calibration_parts(images: str, meta: str) -> tuple[Part, ...]:
    """The multipart body of a frame-based calibration: repeated ``image`` files + ``meta``."""
    return (
        Part("image", images, file=True, many=True),
        Part("meta", meta, max_length=10_000),
    )


def camera_to_calibrate(
    session: Session,
    settings: Settings,
    camera_id: str,
    images: list[UploadFile],
    *,
    apply: bool,
    if_match: str | None,
) -> CameraProfile:
    """The camera a calibration upload updates, after the checks every such upload shares:
    the number of images, and If-Match unless it is a dry run."""
    if len(images) > settings.max_calibration_images:
        raise ValidationFailed(
            f"At most {settings.max_calibration_images} images per calibration; got {len(images)}.",
            errors=[{"loc": ["body", "image"], "msg": "too many images", "type": "too_long"}],
        )
    cam = cameras.get_camera(session, camera_id)
    if apply:
        check_if_match(if_match, cam.version, f"camera '{camera_id}'")
    return cam


INTRINSICS_PARTS = calibration_parts(
    "Views of the board, JPEG, PNG or WebP.", "JSON: the board (IntrinsicsMeta)."
)
IntrinsicsUpload = Annotated[Upload, Depends(upload_after(*INTRINSICS_PARTS))]


@cameras_router.post(
    "/{camera_id}/intrinsics:calibrate",
    response_model=schemas.IntrinsicsOut,
    responses=responses(*CALIBRATION_PROBLEMS),
    summary="Calibrate the camera's intrinsics and distortion from checkerboard views",
    openapi_extra=openapi_body(*INTRINSICS_PARTS),
)
@route_policy(
    scope="survey",
    body="calibration",
    media=MULTIPART,
    cpu_pool="calibration",
    cpu_held_by="endpoint",
)
def calibrate_intrinsics(
    request: Request,
    camera_id: str,
    upload: IntrinsicsUpload,
    session: SessionDep,
    settings: SettingsDep,
    _: Caller,
    response: Response,
    if_match: IfMatch = None,
) -> schemas.IntrinsicsOut:
    body = parse_part(upload.text("meta"), schemas.IntrinsicsMeta)
    images = upload.files("image")
    cam = camera_to_calibrate(
        session, settings, camera_id, images, apply=body.apply, if_match=if_match
    )
    # Decoding every view is the route's cost: it holds a slot of the "calibration" pool
    # (server/api/concurrency.py), taken once the upload is in, as the frame route does.
    with cpu_slot(request):
        out = intrinsics.calibrate_camera(
            session,
            settings,
            cam,
            body.request(),
            [(part.filename, part.file) for part in images],
            client_present=client_present(request),
        )
    response.headers["ETag"] = etag(cam.version)
    return schemas.IntrinsicsOut.model_validate(dataclasses.asdict(out))


ROW_TIME_PARTS = calibration_parts(
    "Frames of PWM lamps, JPEG, PNG or WebP.", "JSON: the known frequencies (RowTimeMeta)."
)
RowTimeUpload = Annotated[Upload, Depends(upload_after(*ROW_TIME_PARTS))]


@cameras_router.post(
    "/{camera_id}/row-time:calibrate",
    response_model=schemas.RowTimeOut,
    responses=responses(*CALIBRATION_PROBLEMS),
    summary="Calibrate the rolling-shutter row time from frames of PWM lamps",
    openapi_extra=openapi_body(*ROW_TIME_PARTS),
)
@route_policy(
    scope="survey",
    body="calibration",
    media=MULTIPART,
    cpu_pool="calibration",
    cpu_held_by="endpoint",
)
def calibrate_row_time(
    request: Request,
    camera_id: str,
    upload: RowTimeUpload,
    session: SessionDep,
    settings: SettingsDep,
    _: Caller,
    response: Response,
    if_match: IfMatch = None,
) -> schemas.RowTimeOut:
    body = parse_part(upload.text("meta"), schemas.RowTimeMeta)
    images = upload.files("image")
    cam = camera_to_calibrate(
        session, settings, camera_id, images, apply=body.apply, if_match=if_match
    )
    with cpu_slot(request):  # as the intrinsics route
        out = row_time.calibrate_row_time(
            session,
            settings,
            cam,
            body.request(),
            [(part.filename, part.file) for part in images],
            client_present=client_present(request),
        )
    response.headers["ETag"] = etag(cam.version)
    return schemas.RowTimeOut.model_validate(dataclasses.asdict(out))
