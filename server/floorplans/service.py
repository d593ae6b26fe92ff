"""A level's floor-plan image (stored in the database, one per level) and its placement in
building metres by control points (docs/api.md#floor-plans).

The placement is a least-squares fit of the pixel -> building map to the control points:

* ``similarity``: ``[x, y] = s R(θ) [u, -v] + t`` (the image's ``v`` runs down, the
  building's ``y`` north), four unknowns ``a = s cos θ``, ``b = s sin θ``, ``t``; linear in
  them, so two points fix it exactly and more are averaged;
* ``affine``: ``[x, y] = A [u, v] + t``, six unknowns, three points not on one line.

Each control point's residual is the distance between where the fit puts its pixel and where
the survey says it is; ``redundancy`` (equations minus unknowns) says whether the residuals
can show anything at all.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from sqlalchemy.orm import Session

from server.db.base import utcnow
from server.db.floorplan_models import FloorPlanRecord
from server.db.floorplan_repositories import FloorPlanRepository
from server.db.models import Building, Level
from server.errors import NotFound, PayloadTooLarge, UnsupportedMediaType, ValidationFailed
from server.floorplans import schemas
from server.settings import Settings
from server.vision import ImageError, ImageTooLarge, NotAnImage, TooManyPixels, UnsupportedImageType
from server.vision import probe as probe_image

MEDIA_TYPES = {"png": "image/png", "jpeg": "image/jpeg", "webp": "image/webp"}
_UNKNOWNS = {"similarity": 4, "affine": 6}
# Smallest singular value, relative to the largest, of a design the points may give: below
# it they do not fix the fit (coincident pixels, or collinear ones for an affine fit).
_RANK_TOL = 1e-9


@dataclass(frozen=True)
class Fit:
    """A placement: ``matrix`` maps ``[u, v, 1]`` to building ``[x, y]`` metres."""

    model: str
    matrix: np.ndarray
    residuals_m: tuple[float, ...]
    redundancy: int

    @property
    def rms_m(self) -> float:
        r = np.asarray(self.residuals_m)
        return float(np.sqrt(np.mean(r**2))) if r.size else 0.0

    def as_dict(self) -> dict[str, Any]:
        m = self.matrix
        return {
            "model": self.model,
            "matrix": [[float(v) for v in row] for row in m],
            "scale_m_per_px": [
                float(math.hypot(m[0, 0], m[1, 0])),
                float(math.hypot(m[0, 1], m[1, 1])),
            ],
            "rotation_deg": math.degrees(math.atan2(m[1, 0], m[0, 0])),
            "residuals_m": list(self.residuals_m),
            "rms_m": self.rms_m,
            "redundancy": self.redundancy,
        }


def _design(model: str, uv: np.ndarray) -> np.ndarray:
    """Rows of the linear system in the unknowns, x equations first then y."""
    n = len(uv)
    u, v = uv[:, 0], uv[:, 1]
    one, zero = np.ones(n), np.zeros(n)
    if model == "similarity":
        # x = a u + b v + tx ; y = b u - a v + ty
        return np.vstack([np.column_stack([u, v, one, zero]), np.column_stack([-v, u, zero, one])])
    return np.vstack(
        [
            np.column_stack([u, v, one, zero, zero, zero]),
            np.column_stack([zero, zero, zero, u, v, one]),
        ]
    )


def _matrix(model: str, p: np.ndarray) -> np.ndarray:
    if model == "similarity":
        a, b, tx, ty = p
        return np.array([[a, b, tx], [b, -a, ty]])
    return p.reshape(2, 3)


def fit_placement(points: list[schemas.FloorPlanControlPoint], model: str) -> Fit:
    """Fit the pixel -> building map to the control points (module docstring).

    Parameters
    ----------
    points : list of FloorPlanControlPoint
        At least two (three for ``affine``).
    model : {"similarity", "affine"}

    Returns
    -------
    Fit

    Raises
    ------
    ValidationFailed
        Too few points for the model, or points that do not fix it (coincident pixels; for
        ``affine``, pixels on one line).
    """
    need = _UNKNOWNS[model] // 2
    if len(points) < need:
        raise ValidationFailed(f"A {model} placement needs at least {need} control points.")
    uv = np.array([p.pixel for p in points], dtype=float)
    xy = np.array([p.position for p in points], dtype=float)
    # Centred, so the design's conditioning does not depend on where the image's origin is.
    uv0, xy0 = uv.mean(axis=0), xy.mean(axis=0)
    design = _design(model, uv - uv0)
    sv = np.linalg.svd(design, compute_uv=False)
    if sv[-1] <= _RANK_TOL * max(sv[0], 1e-300):
        shape = "on one line" if model == "affine" else "at one pixel"
        raise ValidationFailed(
            f"The control points' pixels are {shape}: they do not place the image."
        )
    target = np.concatenate([(xy - xy0)[:, 0], (xy - xy0)[:, 1]])
    params, *_ = np.linalg.lstsq(design, target, rcond=None)
    m = _matrix(model, params)
    # Back to the image's own origin: x = M (uv - uv0) + xy0.
    m[:, 2] = m[:, 2] + xy0 - m[:, :2] @ uv0
    fitted = uv @ m[:, :2].T + m[:, 2]
    residuals = tuple(float(r) for r in np.hypot(*(fitted - xy).T))
    return Fit(model, m, residuals, 2 * len(points) - _UNKNOWNS[model])


def _image_problem(exc: ImageError) -> Exception:
    if isinstance(exc, ImageTooLarge | TooManyPixels):
        return PayloadTooLarge(str(exc))
    if isinstance(exc, UnsupportedImageType | NotAnImage):
        return UnsupportedMediaType(f"{exc}; send a PNG, JPEG or WebP image.")
    return ValidationFailed(f"The image cannot be read: {exc}")


def view(row: FloorPlanRecord, building_id: str, ordinal: int) -> dict[str, Any]:
    points = [schemas.FloorPlanControlPoint.model_validate(p) for p in row.control_points]
    fit = fit_placement(points, row.model).as_dict() if row.model and points else None
    return {
        "building_id": building_id,
        "level": ordinal,
        "media_type": row.media_type,
        "width_px": row.width_px,
        "height_px": row.height_px,
        "bytes": row.size_bytes,
        "sha256": row.sha256,
        "control_points": row.control_points,
        "fit": fit,
        "updated_at": row.updated_at,
    }


def list_all(session: Session, building: Building) -> list[tuple[FloorPlanRecord, int]]:
    """Every floor plan of the building with its level's ordinal, lowest ordinal first."""
    return FloorPlanRepository(session).for_building(building)


def get(session: Session, level: Level) -> FloorPlanRecord:
    row = FloorPlanRepository(session).get(level)
    if row is None:
        raise NotFound(f"Level {level.ordinal} has no floor plan.")
    return row


def put_image(
    session: Session,
    settings: Settings,
    level: Level,
    data: bytes,
    before_replacing: Callable[[FloorPlanRecord], None],
) -> tuple[FloorPlanRecord, bool]:
    """Store the level's image (its header checked against the limits before anything is
    kept); a new image keeps no control points, since they named the old one's pixels.
    ``before_replacing`` sees the existing row, once the image has passed, before it is
    overwritten (the route's ``If-Match`` check). Returns the row and whether it was
    created."""
    try:
        info = probe_image(
            data,
            max_bytes=settings.max_floor_plan_bytes,
            max_pixels=settings.max_floor_plan_pixels,
            max_scans=settings.max_jpeg_scans,
        )
    except ImageError as exc:
        raise _image_problem(exc) from None
    repo = FloorPlanRepository(session)
    row = repo.get(level)
    values = {
        "media_type": MEDIA_TYPES[info.format],
        "width_px": info.width,
        "height_px": info.height,
        "image": bytes(data),
        "size_bytes": len(data),
        "sha256": hashlib.sha256(data).hexdigest(),
        "control_points": [],
        "model": None,
        "updated_at": utcnow(),
    }
    if row is None:
        return repo.add(FloorPlanRecord(level_pk=level.id, **values)), True
    before_replacing(row)
    for key, value in values.items():
        setattr(row, key, value)
    repo.flush()
    return row, False


def put_placement(
    session: Session, row: FloorPlanRecord, body: schemas.PlacementIn
) -> FloorPlanRecord:
    """Place the level's image by control points (the fit is checked before it is kept)."""
    outside = [
        i
        for i, p in enumerate(body.control_points)
        if not (0 <= p.pixel[0] <= row.width_px and 0 <= p.pixel[1] <= row.height_px)
    ]
    if outside:
        raise ValidationFailed(
            f"Control points {outside} lie outside the {row.width_px} x {row.height_px} px image.",
            errors=[
                {
                    "loc": ["body", "control_points", i, "pixel"],
                    "msg": "outside the image",
                    "type": "value_error",
                }
                for i in outside
            ],
        )
    fit_placement(body.control_points, body.model)
    row.control_points = [p.model_dump() for p in body.control_points]
    row.model = body.model
    row.updated_at = utcnow()
    FloorPlanRepository(session).flush()
    return row


def delete(session: Session, row: FloorPlanRecord) -> None:
    FloorPlanRepository(session).delete(row)
