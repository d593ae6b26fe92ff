"""Request and response bodies of camera profiles (docs/api.md#data-model).

A profile's fields (``CameraFields``, with the photodiode) are in ``server/api/schemas.py``,
beside the locate requests whose inline camera carries the same fields; a body becomes the
domain's :class:`~server.cameras.domain.CameraSpec` through ``CameraFields.spec``, and a row
becomes :class:`CameraOut` from its attributes.
"""

from __future__ import annotations

from datetime import datetime
from typing import Any

from pydantic import field_validator

from server.api.schemas import CameraFields, Response, Slug


class CameraCreate(CameraFields):
    camera_id: Slug


class CameraPut(CameraFields):
    camera_id: Slug | None = None


class CameraOut(Response):
    camera_id: str
    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    distortion: list[float]
    row_time_s: float | None
    exposure_s: float | None
    rolling_axis: str
    photodiode: dict[str, Any] | None
    version: int
    updated_at: datetime

    @field_validator("distortion", mode="before")
    @classmethod
    def _no_distortion(cls, value: Any) -> Any:
        # A profile stored without coefficients has none: an empty list, never null.
        return [] if value is None else value
