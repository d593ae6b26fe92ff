"""A small demo building, seeded on first start so a newcomer can try a locate call at once.

One lamp of each signal scheme and a demo camera profile; the ITF lamp carries a beacon and a
Chen calibration made from three synthetic references, so every algorithm can run.
"""

from __future__ import annotations

import numpy as np
from sqlalchemy.orm import Session

from server.buildings import service as buildings
from server.buildings.domain import LampSpec
from server.calibrations import service as calibrations
from server.calibrations.domain import CalibrationRequest
from server.cameras import service as cameras
from server.cameras.domain import CameraSpec, camera_intrinsics
from server.db.repositories import BuildingRepository, CameraRepository
from server.positioning.projection import project_point
from server.positioning.rotations import R_from_euler_deg
from server.positioning.types import ChenReference

DEMO_BUILDING = "demo"
DEMO_CAMERA = "demo-phone"

CAMERA = CameraSpec(
    width=4160,
    height=3120,
    fx=3571.0,
    fy=3571.0,
    cx=2079.5,
    cy=1559.5,
    row_time_s=1.0e-5,
    exposure_s=8.0e-5,
    rolling_axis="rows",
)

# The ITF lamp: beacon and Chen calibration, so every algorithm can run; the PWM lamp beside it.
ITF_LAMP = "L-ITF-47"
LAMPS = {
    ITF_LAMP: LampSpec(
        level=0,
        x=0.5,
        y=0.5,
        z=2.0,
        diameter_m=0.14,
        lambertian_order=1.0,
        optical_power_w=20.0,
        modulation_scheme="itf",
        itf_code="47",
        itf_unit_hz=20000.0,
        itf_wide_ratio=3,
        itf_quiet_units=10,
        beacon_dx=0.085,
        beacon_dy=0.0,
        beacon_diameter_m=0.012,
        rss_model={
            "form": "electrical",
            "c": 7.6e-5,
            "lambertian_order": 1.0,
            "sigma_rel": None,
        },
    ),
    "L-PWM-2000": LampSpec(
        level=0,
        x=2.5,
        y=0.5,
        z=2.0,
        diameter_m=0.174,
        lambertian_order=1.0,
        modulation_scheme="pwm",
        pwm_frequency_hz=2000.0,
        pwm_duty=0.5,
        rss_model={
            "form": "optical",
            "a": 1.0e-3,
            "lambertian_order": 1.0,
            "receiver_exponent": 1.0,
            "sigma_rel": None,
        },
    ),
}


def _reference(lamp: LampSpec, receiver: np.ndarray, yaw_deg: float) -> ChenReference:
    """Features of the ITF lamp and its beacon seen from a level camera at ``receiver``."""
    intr = camera_intrinsics(**CAMERA.columns())
    R = R_from_euler_deg(yaw_deg, 0.0, 0.0)
    centre = np.array([lamp.x, lamp.y, lamp.z])
    assert lamp.beacon_dx is not None and lamp.beacon_dy is not None
    beacon = centre + np.array([lamp.beacon_dx, lamp.beacon_dy, 0.0])
    return ChenReference(
        receiver_position=np.array([float(c) for c in receiver]),
        center_px=np.array([float(v) for v in project_point(centre, receiver, R, intr)]),
        beacon_px=np.array([float(v) for v in project_point(beacon, receiver, R, intr)]),
    )


def seed_demo(session: Session) -> bool:
    """Create the demo building unless it exists. Returns whether anything was written."""
    if BuildingRepository(session).get(DEMO_BUILDING) is not None:
        return False
    b = buildings.create_building(session, DEMO_BUILDING, "OneLamp demo lab", None)
    buildings.create_level(session, b, 0, "G", 0.0)
    for lamp_id, spec in LAMPS.items():
        buildings.create_lamp(session, b, lamp_id, spec)
    if CameraRepository(session).get(DEMO_CAMERA) is None:
        cameras.create_camera(session, DEMO_CAMERA, CAMERA)
    itf = LAMPS[ITF_LAMP]
    refs = [
        _reference(itf, np.array([0.2, 0.3, 0.0]), 0.0),
        _reference(itf, np.array([0.8, 0.7, 0.0]), 0.0),
        _reference(itf, np.array([0.8, 0.7, 0.0]), 90.0),
    ]
    calibrations.calibrate(
        session, CalibrationRequest(DEMO_BUILDING, ITF_LAMP, DEMO_CAMERA, tuple(refs))
    )
    return True
