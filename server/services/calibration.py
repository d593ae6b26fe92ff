"""Chen et al.'s optical-centre calibration from reference observations (section II.C)."""

from __future__ import annotations

import numpy as np
from sqlalchemy.orm import Session

from server.api import schemas
from server.buildings import service as buildings
from server.buildings.domain import positioning_lamp
from server.cameras import service as cameras
from server.cameras.domain import positioning_camera
from server.db.models import Building, Calibration, CameraProfile, Lamp, ReferenceObservation
from server.db.repositories import BuildingRepository, CalibrationRepository, ReferenceRepository
from server.errors import NotFound, ValidationFailed
from server.positioning.chen import calibrate_chen
from server.positioning.types import ChenReference


def add_reference(
    session: Session, building: Building, lamp: Lamp, body: schemas.ReferenceCreate
) -> ReferenceObservation:
    camera = cameras.get_camera(session, body.camera_id)
    repo = ReferenceRepository(session)
    rotated_from = None
    if body.rotated_from is not None:
        rotated_from = repo.get(body.rotated_from)
        if rotated_from is None or rotated_from.lamp_pk != lamp.id:
            raise ValidationFailed(
                f"rotated_from '{body.rotated_from}' is not a reference of lamp '{lamp.lamp_id}'."
            )
    ref = ReferenceObservation(
        reference_id="",
        lamp=lamp,
        camera=camera,
        receiver_x=body.receiver_position.x,
        receiver_y=body.receiver_position.y,
        receiver_z=body.receiver_position.z,
        center_u=body.center_px[0],
        center_v=body.center_px[1],
        beacon_u=body.beacon_px[0],
        beacon_v=body.beacon_px[1],
        rotated_from=rotated_from,
    )
    return repo.add(ref)


def _resolve(
    session: Session,
    lamp: Lamp,
    camera: CameraProfile,
    refs: list[schemas.ReferenceFeatures | schemas.ReferenceById],
) -> list[ChenReference]:
    out = []
    for i, r in enumerate(refs, start=1):
        if isinstance(r, schemas.ReferenceById):
            row = ReferenceRepository(session).get(r.reference_id)
            if row is None:
                raise NotFound(f"Reference {i}: '{r.reference_id}' does not exist.")
            if row.lamp_pk != lamp.id or row.camera_pk != camera.id:
                raise ValidationFailed(
                    f"Reference {i}: '{r.reference_id}' belongs to another lamp or camera."
                )
            out.append(
                ChenReference(
                    receiver_position=np.array([row.receiver_x, row.receiver_y, row.receiver_z]),
                    center_px=np.array([row.center_u, row.center_v]),
                    beacon_px=np.array([row.beacon_u, row.beacon_v]),
                )
            )
        else:
            p = r.receiver_position
            out.append(
                ChenReference(
                    receiver_position=np.array([p.x, p.y, p.z]),
                    center_px=np.array(r.center_px, dtype=float),
                    beacon_px=np.array(r.beacon_px, dtype=float),
                )
            )
    return out


def calibrate(session: Session, body: schemas.CalibrationCreate) -> tuple[Calibration, Building]:
    building = buildings.get_building(session, body.building_id)
    lamp = buildings.get_lamp(session, building, body.lamp_id)
    camera = cameras.get_camera(session, body.camera_id)
    refs = _resolve(session, lamp, camera, list(body.references))
    result = calibrate_chen(refs, positioning_camera(camera), positioning_lamp(lamp))
    if not result.ok:
        raise ValidationFailed(f"The calibration failed: {result.reason}")
    cal = Calibration(
        calibration_id="",
        lamp=lamp,
        camera=camera,
        optical_center_x=float(result.optical_center[0]),
        optical_center_y=float(result.optical_center[1]),
        k1=float(result.k[0]),
        k2=float(result.k[1]),
        b1=float(result.b[0]),
        b2=float(result.b[1]),
        vertical_distance_m=float(result.vertical_distance_m),
        focal_eff_px=None if result.focal_eff_px is None else float(result.focal_eff_px),
        beacon_azimuth_rad=float(result.beacon_azimuth_rad),
        residuals={k: float(v) for k, v in result.residuals.items()},
        references=[
            {
                "receiver_position": r.receiver_position.tolist(),
                "center_px": r.center_px.tolist(),
                "beacon_px": r.beacon_px.tolist(),
            }
            for r in refs
        ],
    )
    CalibrationRepository(session).add(cal)
    # Calibrations travel with the building's lamp snapshot, so the cache must notice.
    BuildingRepository(session).bump_lamp_db_version(building)
    return cal, building
