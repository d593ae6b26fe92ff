"""Survey operations on buildings, levels, lamps and cameras.

Each function works inside the caller's session and never commits: the request owns the
transaction. Every write that changes what positioning sees bumps the building's
``lamp_db_version`` so per-process caches notice.
"""

from __future__ import annotations

from typing import Any

from sqlalchemy.orm import Session

from server.api import schemas
from server.db.models import Building, CameraProfile, Lamp, Level
from server.db.repositories import (
    BuildingRepository,
    CameraRepository,
    LampRepository,
    LevelRepository,
    new_lamp_db_version,
)
from server.errors import AlreadyExists, Conflict, NotFound, ValidationFailed

# --------------------------------------------------------------------------- buildings


def get_building(session: Session, building_id: str) -> Building:
    b = BuildingRepository(session).get(building_id)
    if b is None:
        raise NotFound(f"Building '{building_id}' does not exist.")
    return b


def create_building(session: Session, body: schemas.BuildingCreate) -> Building:
    repo = BuildingRepository(session)
    if repo.get(body.building_id) is not None:
        raise AlreadyExists(f"Building '{body.building_id}' already exists.")
    geo = body.georeference.model_dump() if body.georeference else None
    return repo.add(body.building_id, body.name, geo)


def patch_building(building: Building, body: schemas.BuildingPatch) -> Building:
    fields = body.model_dump(exclude_unset=True)
    if "name" in fields and fields["name"] is not None:
        building.name = fields["name"]
    if "georeference" in fields:
        building.georeference = fields["georeference"]
        # Locate answers carry WGS84 positions: a new georeference is a new lamp database.
        building.lamp_db_version = new_lamp_db_version()
    return building


# --------------------------------------------------------------------------- levels


def get_level(session: Session, building: Building, ordinal: int) -> Level:
    # No level exists outside the ordinals a level may have; a path ordinal beyond int64 is
    # not even sent to SQLite, which raised OverflowError (500) for it.
    lo, hi = schemas.LEVEL_ORDINALS
    lv = LevelRepository(session).get(building, ordinal) if lo <= ordinal <= hi else None
    if lv is None:
        raise NotFound(f"Level {ordinal} does not exist in building '{building.building_id}'.")
    return lv


def create_level(session: Session, building: Building, body: schemas.LevelCreate) -> Level:
    repo = LevelRepository(session)
    if repo.get(building, body.ordinal) is not None:
        raise AlreadyExists(
            f"Level {body.ordinal} already exists in building '{building.building_id}'."
        )
    lv = repo.add(building, body.ordinal, body.short_name, body.elevation_m)
    BuildingRepository(session).bump_lamp_db_version(building)
    return lv


def patch_level(session: Session, building: Building, lv: Level, body: schemas.LevelPatch) -> Level:
    for name, value in body.model_dump(exclude_unset=True).items():
        if value is None:
            raise ValidationFailed(f"{name} cannot be null.")
        setattr(lv, name, value)
    BuildingRepository(session).bump_lamp_db_version(building)
    return lv


def delete_level(session: Session, building: Building, lv: Level) -> None:
    repo = LevelRepository(session)
    if repo.has_lamps(lv):
        raise Conflict(f"Level {lv.ordinal} still has lamps; move or delete them first.")
    repo.delete(lv)
    BuildingRepository(session).bump_lamp_db_version(building)


# --------------------------------------------------------------------------- lamps


def lamp_columns(body: schemas.LampFields) -> dict[str, Any]:
    """Flatten a validated lamp body into the lamp table's columns (level excluded)."""
    normal = body.normal or [0.0, 0.0, -1.0]
    m = body.lambertian_order
    if m is None and body.half_power_semi_angle_deg is not None:
        m = schemas.lambertian_order_from_semi_angle(body.half_power_semi_angle_deg)
    cols: dict[str, Any] = {
        "x": body.position.x,
        "y": body.position.y,
        "z": body.position.z,
        "diameter_m": body.diameter_m,
        "normal_x": normal[0],
        "normal_y": normal[1],
        "normal_z": normal[2],
        "lambertian_order": m,
        "half_power_semi_angle_deg": body.half_power_semi_angle_deg,
        "optical_power_w": body.optical_power_w,
        "modulation_scheme": body.modulation.scheme,
        "pwm_frequency_hz": None,
        "pwm_duty": None,
        "itf_code": None,
        "itf_unit_hz": None,
        "itf_wide_ratio": None,
        "itf_quiet_units": None,
        "beacon_dx": body.beacon.offset_m.x if body.beacon else None,
        "beacon_dy": body.beacon.offset_m.y if body.beacon else None,
        "beacon_diameter_m": body.beacon.diameter_m if body.beacon else None,
        "rss_model": body.rss_model.model_dump() if body.rss_model else None,
        "surveyed_by": body.survey.surveyed_by if body.survey else None,
        "surveyed_at": body.survey.surveyed_at if body.survey else None,
        "position_sigma_m": body.survey.position_sigma_m if body.survey else None,
    }
    mod = body.modulation
    if isinstance(mod, schemas.PwmModulation):
        cols.update(pwm_frequency_hz=mod.frequency_hz, pwm_duty=mod.duty)
    else:
        cols.update(
            itf_code=mod.code,
            itf_unit_hz=mod.unit_hz,
            itf_wide_ratio=mod.wide_ratio,
            itf_quiet_units=mod.quiet_units,
        )
    return cols


def get_lamp(session: Session, building: Building, lamp_id: str) -> Lamp:
    lamp = LampRepository(session).get(building, lamp_id)
    if lamp is None:
        raise NotFound(f"Lamp '{lamp_id}' does not exist in building '{building.building_id}'.")
    return lamp


def _level_for(session: Session, building: Building, ordinal: int) -> Level:
    lv = LevelRepository(session).get(building, ordinal)
    if lv is None:
        raise ValidationFailed(
            f"Level {ordinal} does not exist in building '{building.building_id}'; "
            "create it first.",
            errors=[{"loc": ["body", "level"], "msg": "unknown level", "type": "unknown_level"}],
        )
    return lv


def create_lamp(session: Session, building: Building, body: schemas.LampCreate) -> Lamp:
    repo = LampRepository(session)
    if repo.get(building, body.lamp_id) is not None:
        raise AlreadyExists(
            f"Lamp '{body.lamp_id}' already exists in building '{building.building_id}'."
        )
    level = _level_for(session, building, body.level)
    lamp = Lamp(building_pk=building.id, lamp_id=body.lamp_id, **lamp_columns(body))
    lamp.level = level
    repo.add(lamp)
    BuildingRepository(session).bump_lamp_db_version(building)
    return lamp


def replace_lamp(
    session: Session, building: Building, lamp: Lamp, body: schemas.LampFields
) -> Lamp:
    lamp.level = _level_for(session, building, body.level)
    for name, value in lamp_columns(body).items():
        setattr(lamp, name, value)
    BuildingRepository(session).bump_lamp_db_version(building)
    return lamp


def lamp_as_body(lamp: Lamp) -> dict[str, Any]:
    """The lamp as a create body (for PATCH: merge, then validate the whole)."""
    from server.services.views import lamp_view

    view = lamp_view(lamp, "")
    body = {k: view[k] for k in schemas.LampFields.model_fields if view.get(k) is not None}
    if body.get("survey"):
        body["survey"] = {k: v for k, v in body["survey"].items() if v is not None}
    if body.get("modulation"):
        body["modulation"] = {k: v for k, v in body["modulation"].items() if v is not None}
    if body.get("lambertian_order") is not None and body.get("half_power_semi_angle_deg"):
        body.pop("lambertian_order")
    return body


def patch_lamp(session: Session, building: Building, lamp: Lamp, body: schemas.LampPatch) -> Lamp:
    merged = lamp_as_body(lamp)
    changes = body.model_dump(exclude_unset=True, mode="json")
    if "lambertian_order" in changes:
        merged.pop("half_power_semi_angle_deg", None)
    if "half_power_semi_angle_deg" in changes:
        merged.pop("lambertian_order", None)
    for k, v in changes.items():
        if v is None:
            merged.pop(k, None)
        else:
            merged[k] = v
    try:
        full = schemas.LampFields.model_validate(merged)
    except ValueError as exc:
        raise ValidationFailed(f"The patched lamp is not valid: {exc}") from None
    return replace_lamp(session, building, lamp, full)


def delete_lamp(session: Session, building: Building, lamp: Lamp) -> None:
    LampRepository(session).delete(lamp)
    BuildingRepository(session).bump_lamp_db_version(building)


# --------------------------------------------------------------------------- cameras


def camera_columns(body: schemas.CameraFields) -> dict[str, Any]:
    cols = body.model_dump(exclude={"camera_id", "photodiode"})
    cols["photodiode"] = body.photodiode.model_dump(exclude_none=True) if body.photodiode else None
    return cols


def get_camera(session: Session, camera_id: str) -> CameraProfile:
    cam = CameraRepository(session).get(camera_id)
    if cam is None:
        raise NotFound(f"Camera profile '{camera_id}' does not exist.")
    return cam


def create_camera(session: Session, body: schemas.CameraCreate) -> CameraProfile:
    repo = CameraRepository(session)
    if repo.get(body.camera_id) is not None:
        raise AlreadyExists(f"Camera profile '{body.camera_id}' already exists.")
    return repo.add(CameraProfile(camera_id=body.camera_id, **camera_columns(body)))


def replace_camera(cam: CameraProfile, body: schemas.CameraFields) -> CameraProfile:
    for name, value in camera_columns(body).items():
        setattr(cam, name, value)
    return cam
