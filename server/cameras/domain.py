"""The camera profile's domain values, and the one mapping from a camera's fields to the
positioning model.

A camera profile row (``server/db/models.CameraProfile``) is read two ways: as the API's
``CameraOut`` straight from its attributes (``from_attributes``), and as the positioning
package's :class:`~server.positioning.types.CameraIntrinsics` (:func:`positioning_camera`;
:func:`camera_intrinsics` for the same fields given inline or read from the cache). It is
written from a :class:`CameraSpec`, which the request schemas build
(``server/api/schemas.CameraFields.spec``) and the service stores column by column.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

from server.db.models import CameraProfile
from server.positioning.hou import pd_offset_from_hou
from server.positioning.types import CameraIntrinsics


@dataclass(frozen=True)
class CameraSpec:
    """A camera profile as registered, in the profile table's columns: everything a create or
    a replace writes but the profile's id and version. ``photodiode`` is the stored form of the
    photodiode (the body's fields that are set: ``offset_m`` or Hou's ``d1_m``, ``d2_m``,
    ``omega1_deg``, ``omega2_deg``, and ``normal``)."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    distortion: tuple[float, ...] = ()
    row_time_s: float | None = None
    exposure_s: float | None = None
    rolling_axis: str = "rows"
    photodiode: dict[str, Any] | None = None

    def columns(self) -> dict[str, Any]:
        """The profile table's columns (``distortion`` as the stored JSON list)."""
        cols = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        cols["distortion"] = list(self.distortion)
        return cols


def _photodiode_fields(photodiode: dict[str, Any] | None) -> dict[str, Any]:
    """The photodiode's offset and normal in the camera frame (``CameraIntrinsics``'s
    ``pd_offset_c`` and ``pd_normal_c``), from its stored or inline form; Hou et al. eq. 15
    turns ``d1_m``, ``d2_m``, ``omega1_deg``, ``omega2_deg`` into the offset. The body's
    schema (``server/api/schemas.Photodiode``) has checked that exactly one form is given."""
    if not photodiode:
        return {}
    offset_m = photodiode.get("offset_m")
    if offset_m is not None:
        offset: tuple[float, ...] = tuple(float(offset_m[k]) for k in "xyz")
    elif photodiode.get("d1_m") is not None:
        # The four go together (the body's schema checks it).
        offset = pd_offset_from_hou(
            float(photodiode["d1_m"]),
            math.radians(photodiode["omega1_deg"]),
            float(photodiode["d2_m"]),
            math.radians(photodiode["omega2_deg"]),
        )
    else:
        offset = (0.0, 0.0, 0.0)
    out: dict[str, Any] = {"pd_offset_c": offset}
    if photodiode.get("normal") is not None:
        out["pd_normal_c"] = tuple(float(c) for c in photodiode["normal"])
    return out


def camera_intrinsics(
    *,
    width: int,
    height: int,
    fx: float,
    fy: float,
    cx: float,
    cy: float,
    distortion: list[float] | None = None,
    photodiode: dict[str, Any] | None = None,
    **_: Any,
) -> CameraIntrinsics:
    """The positioning model of a camera given by its fields (a profile's columns, an inline
    camera's JSON, the cache's copy); other fields (``camera_id``, ``row_time_s``, …) are
    ignored."""
    return CameraIntrinsics(
        width=width,
        height=height,
        fx=fx,
        fy=fy,
        cx=cx,
        cy=cy,
        distortion=tuple(distortion or ()),
        **_photodiode_fields(photodiode),
    )


def positioning_camera(row: CameraProfile) -> CameraIntrinsics:
    """The camera profile row as the positioning package takes it."""
    return camera_intrinsics(
        width=row.width,
        height=row.height,
        fx=row.fx,
        fy=row.fy,
        cx=row.cx,
        cy=row.cy,
        distortion=list(row.distortion or []),
        photodiode=row.photodiode,
    )
