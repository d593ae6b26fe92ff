"""Buildings, levels and lamps: the survey's rules over the rows.

Each function works inside the caller's session and never commits: the request owns the
transaction. It takes domain values (``server/buildings/domain.py``) and returns rows, never
request or response bodies; the routes own status codes, ETags and headers. Every write that
changes what positioning sees bumps the building's ``lamp_db_version`` so per-process caches
notice (docs/architecture.md#lamp-cache).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Any, Literal

from sqlalchemy.orm import Session

from server.buildings.domain import (
    LEVEL_ORDINALS,
    BuildingChange,
    ImportItem,
    ImportOutcome,
    ImportRowOutcome,
    LampSpec,
)
from server.db.models import Building, Lamp, Level
from server.db.repositories import (
    BuildingRepository,
    LampRepository,
    LevelRepository,
    new_lamp_db_version,
)
from server.errors import AlreadyExists, Conflict, ImportRejected, NotFound, ValidationFailed

# --------------------------------------------------------------------------- buildings


def get_building(session: Session, building_id: str) -> Building:
    b = BuildingRepository(session).get(building_id)
    if b is None:
        raise NotFound(f"Building '{building_id}' does not exist.")
    return b


def create_building(
    session: Session, building_id: str, name: str, georeference: dict[str, Any] | None
) -> Building:
    repo = BuildingRepository(session)
    if repo.get(building_id) is not None:
        raise AlreadyExists(f"Building '{building_id}' already exists.")
    return repo.add(building_id, name, georeference)


def change_building(building: Building, change: BuildingChange) -> Building:
    if change.name is not None:
        building.name = change.name
    if change.sets_georeference:
        building.georeference = change.georeference
        # Locate answers carry WGS84 positions: a new georeference is a new lamp database.
        building.lamp_db_version = new_lamp_db_version()
    return building


def delete_building(session: Session, building: Building) -> None:
    BuildingRepository(session).delete(building)


# --------------------------------------------------------------------------- levels


def get_level(session: Session, building: Building, ordinal: int) -> Level:
    # No level exists outside the ordinals a level may have; a path ordinal beyond int64 is
    # not even sent to SQLite, which raised OverflowError (500) for it.
    lo, hi = LEVEL_ORDINALS
    lv = LevelRepository(session).get(building, ordinal) if lo <= ordinal <= hi else None
    if lv is None:
        raise NotFound(f"Level {ordinal} does not exist in building '{building.building_id}'.")
    return lv


def create_level(
    session: Session, building: Building, ordinal: int, short_name: str, elevation_m: float
) -> Level:
    repo = LevelRepository(session)
    if repo.get(building, ordinal) is not None:
        raise AlreadyExists(f"Level {ordinal} already exists in building '{building.building_id}'.")
    lv = repo.add(building, ordinal, short_name, elevation_m)
    BuildingRepository(session).bump_lamp_db_version(building)
    return lv


def change_level(
    session: Session,
    building: Building,
    lv: Level,
    *,
    short_name: str | None = None,
    elevation_m: float | None = None,
) -> Level:
    """Set the given fields (``None``: unchanged)."""
    if short_name is not None:
        lv.short_name = short_name
    if elevation_m is not None:
        lv.elevation_m = elevation_m
    BuildingRepository(session).bump_lamp_db_version(building)
    return lv


def delete_level(session: Session, building: Building, lv: Level) -> None:
    repo = LevelRepository(session)
    if repo.has_lamps(lv):
        raise Conflict(f"Level {lv.ordinal} still has lamps; move or delete them first.")
    repo.delete(lv)
    BuildingRepository(session).bump_lamp_db_version(building)


# --------------------------------------------------------------------------- lamps


def get_lamp(session: Session, building: Building, lamp_id: str) -> Lamp:
    lamp = LampRepository(session).get(building, lamp_id)
    if lamp is None:
        raise NotFound(f"Lamp '{lamp_id}' does not exist in building '{building.building_id}'.")
    return lamp


def level_for(session: Session, building: Building, ordinal: int) -> Level:
    """The level a lamp names, or 422 (a lamp body naming a level that does not exist)."""
    lv = LevelRepository(session).get(building, ordinal)
    if lv is None:
        raise ValidationFailed(
            f"Level {ordinal} does not exist in building '{building.building_id}'; "
            "create it first.",
            errors=[{"loc": ["body", "level"], "msg": "unknown level", "type": "unknown_level"}],
        )
    return lv


def new_lamp(building: Building, lamp_id: str, spec: LampSpec, level: Level) -> Lamp:
    """A lamp row for ``spec`` on ``level``, not yet added to the session."""
    lamp = Lamp(building_pk=building.id, lamp_id=lamp_id, **spec.columns())
    lamp.level = level
    return lamp


def assign(lamp: Lamp, spec: LampSpec, level: Level) -> Lamp:
    """Overwrite every surveyed column of ``lamp`` with ``spec``."""
    for name, value in spec.columns().items():
        setattr(lamp, name, value)
    lamp.level = level
    return lamp


def create_lamp(session: Session, building: Building, lamp_id: str, spec: LampSpec) -> Lamp:
    repo = LampRepository(session)
    if repo.get(building, lamp_id) is not None:
        raise AlreadyExists(
            f"Lamp '{lamp_id}' already exists in building '{building.building_id}'."
        )
    lamp = new_lamp(building, lamp_id, spec, level_for(session, building, spec.level))
    repo.add(lamp)
    BuildingRepository(session).bump_lamp_db_version(building)
    return lamp


def replace_lamp(session: Session, building: Building, lamp: Lamp, spec: LampSpec) -> Lamp:
    assign(lamp, spec, level_for(session, building, spec.level))
    BuildingRepository(session).bump_lamp_db_version(building)
    return lamp


def delete_lamp(session: Session, building: Building, lamp: Lamp) -> None:
    LampRepository(session).delete(lamp)
    BuildingRepository(session).bump_lamp_db_version(building)


# --------------------------------------------------------------------------- bulk import


def _check_items(items: Sequence[ImportItem], levels: dict[int, Level]) -> list[ImportRowOutcome]:
    """Each row's outcome before anything is written: its own errors, a level that does not
    exist, a lamp id given twice."""
    outcomes = []
    seen: set[str] = set()
    for item in items:
        errors = list(item.errors)
        if item.spec is not None and item.lamp_id is not None:
            if item.spec.level not in levels:
                errors.append(
                    {
                        "loc": ["level"],
                        "msg": f"level {item.spec.level} does not exist",
                        "type": "unknown_level",
                    }
                )
            if item.lamp_id in seen:
                errors.append(
                    {
                        "loc": ["lamp_id"],
                        "msg": "duplicate lamp_id in this import",
                        "type": "duplicate",
                    }
                )
            seen.add(item.lamp_id)
        outcomes.append(ImportRowOutcome(item.row, item.named, "error" if errors else "ok", errors))
    return outcomes


def import_lamps(
    session: Session,
    building: Building,
    items: Sequence[ImportItem],
    mode: Literal["create", "upsert"],
) -> ImportOutcome:
    """Write every row or none (``ImportRejected`` with every row's outcome when one is bad):
    ``create`` refuses lamps that exist, ``upsert`` overwrites them."""
    levels = LevelRepository(session).by_ordinal(building)
    outcomes = _check_items(items, levels)
    good = [item if out.status == "ok" else None for item, out in zip(items, outcomes, strict=True)]
    repo = LampRepository(session)
    existing = repo.existing_ids(building, [i.lamp_id for i in good if i and i.lamp_id])
    if mode == "create":
        for out, item in zip(outcomes, good, strict=True):
            if item is not None and item.lamp_id in existing:
                out.status = "error"
                out.errors = [
                    {
                        "loc": ["lamp_id"],
                        "msg": "lamp already exists (use mode=upsert)",
                        "type": "already_exists",
                    }
                ]
    bad = [out for out in outcomes if out.status == "error"]
    if bad:
        raise ImportRejected(
            f"{len(bad)} of {len(outcomes)} rows are invalid; nothing was imported.",
            rows=[dataclasses.asdict(out) for out in outcomes],
        )
    created = updated = 0
    new_lamps: list[Lamp] = []
    for out, item in zip(outcomes, good, strict=True):
        assert item is not None and item.lamp_id is not None and item.spec is not None
        level = levels[item.spec.level]
        lamp = existing.get(item.lamp_id)
        if lamp is None:
            new_lamps.append(new_lamp(building, item.lamp_id, item.spec, level))
            out.status = "created"
            created += 1
        else:
            assign(lamp, item.spec, level)
            out.status = "updated"
            updated += 1
    repo.add_many(new_lamps)
    version = BuildingRepository(session).bump_lamp_db_version(building)
    return ImportOutcome(created, updated, outcomes, version)
