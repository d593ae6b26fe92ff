"""Request and response bodies of the floor-plan routes (extends the contract of docs/api.md)."""

from __future__ import annotations

from datetime import datetime
from typing import Annotated, Literal

from pydantic import BaseModel, Field

from server.api.schemas import Page, Request

__all__ = [
    "FloorPlanControlPoint",
    "FloorPlanControlPointOut",
    "FloorPlanOut",
    "Page",
    "PlacementFit",
    "PlacementIn",
]

#: Most control points a placement takes: a handful fix it, more only average the clicks.
MAX_CONTROL_POINTS = 32
Pixel = Annotated[float, Field(ge=-1e6, le=1e6, allow_inf_nan=False)]
Metres = Annotated[float, Field(ge=-1e5, le=1e5, allow_inf_nan=False)]
FitModel = Literal["similarity", "affine"]


class FloorPlanControlPoint(Request):
    """One point seen on the image (pixel ``u`` right, ``v`` down, from its top-left corner)
    and where it is in the building (metres, x east, y north: docs/conventions.md#world-frame)."""

    pixel: Annotated[list[Pixel], Field(min_length=2, max_length=2)]
    position: Annotated[list[Metres], Field(min_length=2, max_length=2)]


class PlacementIn(Request):
    control_points: Annotated[
        list[FloorPlanControlPoint], Field(min_length=2, max_length=MAX_CONTROL_POINTS)
    ]
    # similarity: rotation, one scale and a shift (>= 2 points); affine: a scale per axis
    # and shear too (>= 3 points not on one line).
    model: FitModel = "similarity"


class PlacementFit(BaseModel):
    model: FitModel
    # Building metres of a pixel: [x, y] = matrix @ [u, v, 1].
    matrix: list[list[float]]
    # Metres per pixel along the image's u and v axes (equal for a similarity).
    scale_m_per_px: list[float]
    # Counter-clockwise angle of the image's u axis from the building's +x, degrees.
    rotation_deg: float
    # Per control point: |fitted - given| position, metres (zero when the points just fix it).
    residuals_m: list[float]
    rms_m: float
    # Equations left over after the unknowns: 0 means the residuals cannot show an error.
    redundancy: int


class FloorPlanControlPointOut(BaseModel):
    """A stored control point, as :class:`FloorPlanControlPoint` was given."""

    pixel: list[float]
    position: list[float]


class FloorPlanOut(BaseModel):
    building_id: str
    level: int
    media_type: str
    width_px: int
    height_px: int
    bytes: int
    sha256: str
    control_points: list[FloorPlanControlPointOut]
    # The placement's fit, or null until control points are given.
    fit: PlacementFit | None
    updated_at: datetime
