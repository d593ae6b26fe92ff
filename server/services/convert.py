"""Calibration records to the positioning package's plain dataclasses (a lamp row:
``server/buildings/domain.py``; a camera profile: ``server/cameras/domain.py``)."""

from __future__ import annotations

import numpy as np

from server.db.models import Calibration
from server.positioning.types import ChenCalibration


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
