"""Chen et al.'s optical-centre calibration from reference observations (section II.C): the
references stored per lamp, and the calibrations made from three of them.

Each function works inside the caller's session and never commits. It takes domain values
(``server/calibrations/domain.py``) and returns rows; the routes answer them through the
response models (``server/calibrations/schemas.py``).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from sqlalchemy.orm import Session

from server.buildings import service as buildings
from server.buildings.domain import positioning_lamp
from server.calibrations.domain import CalibrationRequest, ReferenceSpec, StoredReference
from server.cameras import service as cameras
from server.cameras.domain import positioning_camera
from server.db.models import Building, Calibration, CameraProfile, Lamp, ReferenceObservation
from server.db.repositories import BuildingRepository, CalibrationRepository, ReferenceRepository
from server.errors import NotFound, ValidationFailed
from server.positioning.chen import calibrate_chen
from server.positioning.types import ChenReference


def add_reference(
    session: Session, building: Building, lamp: Lamp, spec: ReferenceSpec
) -> ReferenceObservation:
    """Store ``lamp``'s reference observation; ``rotated_from`` must be one of the lamp's."""
    camera = cameras.get_camera(session, spec.camera_id)
    repo = ReferenceRepository(session)
    rotated_from = None
    if spec.rotated_from is not None:
        rotated_from = repo.get(spec.rotated_from)
        if rotated_from is None or rotated_from.lamp_pk != lamp.id:
            raise ValidationFailed(
                f"rotated_from '{spec.rotated_from}' is not a reference of lamp '{lamp.lamp_id}'."
            )
    x, y, z = spec.receiver_position
    ref = ReferenceObservation(
        reference_id="",
        lamp=lamp,
        camera=camera,
        receiver_x=x,
        receiver_y=y,
        receiver_z=z,
        center_u=spec.center_px[0],
        center_v=spec.center_px[1],
        beacon_u=spec.beacon_px[0],
        beacon_v=spec.beacon_px[1],
        rotated_from=rotated_from,
    )
    return repo.add(ref)


def list_references(
    session: Session, building_id: str, lamp_id: str, *, limit: int, offset: int
) -> tuple[Sequence[ReferenceObservation], int]:
    """One page of a lamp's references, and how many it has."""
    building = buildings.get_building(session, building_id)
    lamp = buildings.get_lamp(session, building, lamp_id)
    return ReferenceRepository(session).list_for_lamp(lamp, limit=limit, offset=offset)


def list_calibrations(
    session: Session,
    *,
    reach: frozenset[str] | None,
    building_id: str | None,
    lamp_id: str | None,
    camera_id: str | None,
    limit: int,
    offset: int,
) -> tuple[Sequence[Calibration], int]:
    """One page of the calibrations of the buildings in ``reach`` (None: every building)
    matching the filters, and how many there are."""
    return CalibrationRepository(session).list(
        buildings=reach,
        building_id=building_id,
        lamp_id=lamp_id,
        camera_id=camera_id,
        limit=limit,
        offset=offset,
    )


def _stored(
    session: Session, i: int, ref: StoredReference, lamp: Lamp, camera: CameraProfile
) -> ChenReference:
    row = ReferenceRepository(session).get(ref.reference_id)
    if row is None:
        raise NotFound(f"Reference {i}: '{ref.reference_id}' does not exist.")
    if row.lamp_pk != lamp.id or row.camera_pk != camera.id:
        raise ValidationFailed(
            f"Reference {i}: '{ref.reference_id}' belongs to another lamp or camera."
        )
    return ChenReference(
        receiver_position=np.array([row.receiver_x, row.receiver_y, row.receiver_z]),
        center_px=np.array([row.center_u, row.center_v]),
        beacon_px=np.array([row.beacon_u, row.beacon_v]),
    )


def _resolve(
    session: Session,
    lamp: Lamp,
    camera: CameraProfile,
    refs: Sequence[ChenReference | StoredReference],
) -> list[ChenReference]:
    return [
        _stored(session, i, r, lamp, camera) if isinstance(r, StoredReference) else r
        for i, r in enumerate(refs, start=1)
    ]


def calibrate(session: Session, request: CalibrationRequest) -> Calibration:
    """Chen's calibration of the request's camera on its lamp, stored; the building's lamp
    snapshot changes with it (its ``lamp_db_version`` is bumped)."""
    building = buildings.get_building(session, request.building_id)
    lamp = buildings.get_lamp(session, building, request.lamp_id)
    camera = cameras.get_camera(session, request.camera_id)
    refs = _resolve(session, lamp, camera, request.references)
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
    return cal
