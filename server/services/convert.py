"""Camera and calibration records to the positioning package's plain dataclasses (a lamp row:
``server/buildings/domain.py``)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from server.db.models import Calibration, CameraProfile
from server.positioning.hou import pd_offset_from_hou
from server.positioning.types import CameraIntrinsics, ChenCalibration


def _photodiode_fields(photodiode: dict[str, Any] | None) -> dict[str, Any]:
    if not photodiode:
        return {}
    from server.api.schemas import Photodiode

    pd = Photodiode.model_validate(photodiode)
    if pd.offset_m is not None:
        offset: tuple[float, ...] = (pd.offset_m.x, pd.offset_m.y, pd.offset_m.z)
    elif pd.d1_m is not None:
        assert pd.d2_m is not None and pd.omega1_deg is not None and pd.omega2_deg is not None
        offset = pd_offset_from_hou(
            pd.d1_m, math.radians(pd.omega1_deg), pd.d2_m, math.radians(pd.omega2_deg)
        )
    else:
        offset = (0.0, 0.0, 0.0)
    out: dict[str, Any] = {"pd_offset_c": offset}
    if pd.normal is not None:
        out["pd_normal_c"] = tuple(pd.normal)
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


def camera_from_record(cam: CameraProfile) -> CameraIntrinsics:
    return camera_intrinsics(
        width=cam.width,
        height=cam.height,
        fx=cam.fx,
        fy=cam.fy,
        cx=cam.cx,
        cy=cam.cy,
        distortion=list(cam.distortion or []),
        photodiode=cam.photodiode,
    )


def calibration_from_record(cal: Calibration) -> ChenCalibration:
    return ChenCalibration(
        optical_center=np.array([cal.optical_center_x, cal.optical_center_y]),
        k=np.array([cal.k1, cal.k2]),
        b=np.array([cal.b1, cal.b2]),
        vertical_distance_m=cal.vertical_distance_m,
        residuals=dict(cal.residuals or {}),
        focal_eff_px=cal.focal_eff_px,
        principal_point_offset_px=None,
        beacon_azimuth_rad=cal.beacon_azimuth_rad,
    )
