"""Reference observation and calibration records to their API representations (ETags and
``If-Match``: ``server/api/conditional.py``)."""

from __future__ import annotations

from typing import Any

from server.db.models import (
    Calibration,
    ReferenceObservation,
)


def reference_view(r: ReferenceObservation, building_id: str) -> dict[str, Any]:
    return {
        "reference_id": r.reference_id,
        "building_id": building_id,
        "lamp_id": r.lamp.lamp_id,
        "camera_id": r.camera.camera_id,
        "receiver_position": {"x": r.receiver_x, "y": r.receiver_y, "z": r.receiver_z},
        "center_px": [r.center_u, r.center_v],
        "beacon_px": [r.beacon_u, r.beacon_v],
        "rotated_from": r.rotated_from.reference_id if r.rotated_from else None,
        "created_at": r.created_at,
    }


def calibration_view(cal: Calibration, building_id: str) -> dict[str, Any]:
    cam = cal.camera
    res = dict(cal.residuals or {})
    return {
        "calibration_id": cal.calibration_id,
        "building_id": building_id,
        "lamp_id": cal.lamp.lamp_id,
        "camera_id": cam.camera_id,
        "optical_center_px": [cal.optical_center_x, cal.optical_center_y],
        "k": [cal.k1, cal.k2],
        "b": [cal.b1, cal.b2],
        "vertical_distance_m": cal.vertical_distance_m,
        "residuals": res,
        "principal_point_offset_px": [
            cal.optical_center_x - cam.cx,
            cal.optical_center_y - cam.cy,
        ],
        # A level camera's map has |k| = H / f, so f_eff = H / mean |k|.
        "effective_focal_px": cal.focal_eff_px
        or (
            2.0 * cal.vertical_distance_m / (abs(cal.k1) + abs(cal.k2))
            if cal.k1 and cal.k2
            else 0.0
        ),
        "created_at": cal.created_at,
    }
