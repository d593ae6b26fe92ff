"""The two bodies ``POST /v1/buildings/{building_id}/lamps/{lamp_id}/references`` accepts:
JSON features (:class:`~server.api.schemas.ReferenceCreate`), or a frame as multipart
``image`` + ``meta`` (:class:`~server.api.frame_calibration_schemas.ReferenceFrameMeta`).

The route reads its body itself (so it can take either), within the JSON limit for JSON and
the image limit for the frame; :data:`REFERENCE_BODY` documents both in the OpenAPI
document, as FastAPI cannot infer them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from fastapi import Request
from pydantic import ValidationError

from server.api import schemas
from server.api.bodies import media_type, parse_json, parse_part, read_limited
from server.api.deps import Caller, SettingsDep
from server.api.frame_calibration_schemas import ReferenceFrameMeta
from server.api.uploads import Part, form_schema, parse_upload
from server.errors import PayloadTooLarge, UnsupportedMediaType, ValidationFailed

__all__ = ["REFERENCE_BODY", "ReferenceUpload", "reference_upload"]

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
    meta: ReferenceFrameMeta | None = None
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
        meta = parse_part(form.text("meta"), ReferenceFrameMeta)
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
