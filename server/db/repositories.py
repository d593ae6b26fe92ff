"""Repositories: every SQL statement of the service lives here.

Repositories add, query and delete on the session they are given; they never commit. The
request-scoped session (``server.api.deps``) owns the transaction, so a request's writes land
together or not at all.
"""

from __future__ import annotations

import secrets
import uuid
from collections.abc import Collection, Sequence
from typing import Any

from sqlalchemy import bindparam, func, select, update
from sqlalchemy.orm import Session, selectinload
from sqlalchemy.orm.attributes import set_committed_value

from server.db.base import utcnow
from server.db.models import (
    ApiKey,
    Building,
    Calibration,
    CameraProfile,
    ChangeCounter,
    Lamp,
    LampRow,
    Level,
    LevelRef,
    ReferenceObservation,
)


def new_lamp_db_version() -> str:
    return uuid.uuid4().hex


# Lamp columns the lamp list does not read (LampRepository.list_rows).
_NOT_LISTED = frozenset({"id", "building_pk", "level_pk", "created_at", "rss_fit"})

LOCATE_INPUTS = "locate-inputs"
# Read with every key lookup: how many changes a locate's inputs have seen (ChangeCounter).
_LOCATE_INPUTS_EPOCH = (
    select(ChangeCounter.value)
    .where(ChangeCounter.name == LOCATE_INPUTS)
    .correlate(None)
    .scalar_subquery()
)


def count_locate_input_change(session: Session) -> None:
    """One more change to the locate path's inputs, committed with the caller's transaction."""
    session.execute(
        update(ChangeCounter)
        .where(ChangeCounter.name == LOCATE_INPUTS)
        .values(value=ChangeCounter.value + 1)
    )


def count_locate_input_changes_in_flush(session: Session, *_: Any) -> None:
    """``before_flush``: a building or camera profile added, changed or deleted through the
    ORM counts as a change (writes of a building's ``lamp_db_version`` through Core count in
    :meth:`BuildingRepository.bump_lamp_db_version`)."""
    for objects in (session.new, session.dirty, session.deleted):
        if any(isinstance(o, Building | CameraProfile) for o in objects):
            count_locate_input_change(session)
            return


def new_public_id(prefix: str) -> str:
    return f"{prefix}_{secrets.token_hex(8)}"


# The camera profile columns the locate path turns into intrinsics.
_LOCATE_CAMERA_COLUMNS = (
    CameraProfile.camera_id,
    CameraProfile.width,
    CameraProfile.height,
    CameraProfile.fx,
    CameraProfile.fy,
    CameraProfile.cx,
    CameraProfile.cy,
    CameraProfile.distortion,
    CameraProfile.photodiode,
    CameraProfile.rolling_axis,
    CameraProfile.row_time_s,
    CameraProfile.exposure_s,
)
# Built once, so SQLAlchemy computes its cache key once; executed as Core on the session's
# connection, as the ORM's per-statement work costs several times the query's own here.
_VERSION_AND_CAMERA = (
    select(Building.id.label("building_pk"), Building.lamp_db_version, *_LOCATE_CAMERA_COLUMNS)
    .outerjoin(CameraProfile, CameraProfile.camera_id == bindparam("camera_id"))
    .where(Building.building_id == bindparam("building_id"))
)


class BuildingRepository:
    def __init__(self, session: Session) -> None:
        self.session = session

    def get(self, building_id: str) -> Building | None:
        return self.session.scalar(select(Building).where(Building.building_id == building_id))

    def version_and_camera(
        self, building_id: str, camera_id: str | None
    ) -> tuple[int, str, dict[str, Any] | None] | None:
        """The building's pk and ``lamp_db_version`` and, in the same round trip, the columns
        of camera profile ``camera_id`` (None when there is none, or no id is given); None
        when the building does not exist. The locate path's only read on a cache hit."""
        row = (
            self.session.connection()
            .execute(_VERSION_AND_CAMERA, {"building_id": building_id, "camera_id": camera_id})
            .first()
        )
        if row is None:
            return None
        camera = None
        if row.camera_id is not None:
            camera = {c.key: getattr(row, c.key) for c in _LOCATE_CAMERA_COLUMNS}
        return row.building_pk, row.lamp_db_version, camera

    def list(
        self, *, limit: int, offset: int, only: Collection[str] | None = None
    ) -> tuple[Sequence[Building], int]:
        """A page of buildings by id; ``only``: just those ids (a building-scoped key's)."""
        cond = [] if only is None else [Building.building_id.in_(sorted(only))]
        total = self.session.scalar(select(func.count()).select_from(Building).where(*cond)) or 0
        rows = self.session.scalars(
            select(Building).where(*cond).order_by(Building.building_id).limit(limit).offset(offset)
        ).all()
        return rows, total

    def add(self, building_id: str, name: str, georeference: dict[str, Any] | None) -> Building:
        b = Building(
            building_id=building_id,
            name=name,
            georeference=georeference,
            lamp_db_version=new_lamp_db_version(),
            version=1,
        )
        self.session.add(b)
        self.session.flush()
        return b

    def bump_lamp_db_version(self, building: Building) -> str:
        """A new lamp_db_version, written at once and *without* the building's optimistic
        version check: writes to two different lamps of one building must not 412 each
        other (the building's own ETag is about its own fields). The row lock this takes
        orders concurrent lamp writers; their own rows keep their version checks."""
        version = new_lamp_db_version()
        self.session.execute(
            update(Building)
            .where(Building.id == building.id)
            .values(lamp_db_version=version)
            .execution_options(synchronize_session=False)
        )
        set_committed_value(building, "lamp_db_version", version)
        count_locate_input_change(self.session)
        return version

    def delete(self, building: Building) -> None:
        # Lamps hold a RESTRICT key to levels, so remove lamps first, then the building.
        lamp_pks = select(Lamp.id).where(Lamp.building_pk == building.id)
        self.session.query(Calibration).filter(Calibration.lamp_pk.in_(lamp_pks)).delete(
            synchronize_session=False
        )
        self.session.query(ReferenceObservation).filter(
            ReferenceObservation.lamp_pk.in_(lamp_pks)
        ).delete(synchronize_session=False)
        self.session.query(Lamp).filter(Lamp.building_pk == building.id).delete(
            synchronize_session=False
        )
        self.session.query(Level).filter(Level.building_pk == building.id).delete(
            synchronize_session=False
        )
        self.session.delete(building)
        self.session.flush()


class LevelRepository:
    def __init__(self, session: Session) -> None:
        self.session = session

    def get(self, building: Building, ordinal: int) -> Level | None:
        return self.session.scalar(
            select(Level).where(Level.building_pk == building.id, Level.ordinal == ordinal)
        )

    def by_ordinal(self, building: Building) -> dict[int, Level]:
        rows = self.session.scalars(select(Level).where(Level.building_pk == building.id))
        return {lv.ordinal: lv for lv in rows}

    def list(self, building: Building, *, limit: int, offset: int) -> tuple[Sequence[Level], int]:
        cond = Level.building_pk == building.id
        total = self.session.scalar(select(func.count()).select_from(Level).where(cond)) or 0
        rows = self.session.scalars(
            select(Level).where(cond).order_by(Level.ordinal).limit(limit).offset(offset)
        ).all()
        return rows, total

    def add(self, building: Building, ordinal: int, short_name: str, elevation_m: float) -> Level:
        lv = Level(
            building_pk=building.id,
            ordinal=ordinal,
            short_name=short_name,
            elevation_m=elevation_m,
            version=1,
        )
        self.session.add(lv)
        self.session.flush()
        return lv

    def has_lamps(self, level: Level) -> bool:
        return bool(self.session.scalar(select(func.count()).where(Lamp.level_pk == level.id)))

    def delete(self, level: Level) -> None:
        self.session.delete(level)
        self.session.flush()


class LampRepository:
    def __init__(self, session: Session) -> None:
        self.session = session

    def get(self, building: Building, lamp_id: str) -> Lamp | None:
        return self.session.scalar(
            select(Lamp)
            .options(selectinload(Lamp.level))
            .where(Lamp.building_pk == building.id, Lamp.lamp_id == lamp_id)
        )

    def existing_ids(self, building: Building, lamp_ids: Sequence[str]) -> dict[str, Lamp]:
        if not lamp_ids:
            return {}
        rows = self.session.scalars(
            select(Lamp).where(Lamp.building_pk == building.id, Lamp.lamp_id.in_(lamp_ids))
        )
        return {lamp.lamp_id: lamp for lamp in rows}

    def list(self, building: Building, *, limit: int, offset: int) -> tuple[Sequence[Lamp], int]:
        cond = Lamp.building_pk == building.id
        total = self.session.scalar(select(func.count()).select_from(Lamp).where(cond)) or 0
        rows = self.session.scalars(
            select(Lamp)
            .options(selectinload(Lamp.level))
            .where(cond)
            .order_by(Lamp.lamp_id)
            .limit(limit)
            .offset(offset)
        ).all()
        return rows, total

    def list_rows(
        self, building: Building, *, limit: int, offset: int
    ) -> tuple[Sequence[LampRow], int]:
        """:meth:`list` as plain rows (:class:`LampRow`): one query for the lamps with their
        level's ordinal, no ORM objects (the lamp list's answer, docs/api.md#lamps)."""
        cond = Lamp.building_pk == building.id
        total = self.session.scalar(select(func.count()).select_from(Lamp).where(cond)) or 0
        # Every column the answer shows: not the keys, the creation time or the fit report
        # (possibly large JSON to decode).
        shown = [c for c in Lamp.__table__.c if c.key not in _NOT_LISTED]
        result = self.session.execute(
            select(Level.ordinal, *shown)
            .join(Level, Level.id == Lamp.level_pk)
            .where(cond)
            .order_by(Lamp.lamp_id)
            .limit(limit)
            .offset(offset)
        )
        keys = [c.key for c in shown]
        levels: dict[int, LevelRef] = {}
        rows: list[LampRow] = []
        for ordinal, *values in result.tuples():
            level = levels.get(ordinal) or levels.setdefault(ordinal, LevelRef(ordinal))
            rows.append(LampRow(dict(zip(keys, values, strict=True)), building, level))
        return rows, total

    def all_for_building(self, building_pk: int) -> Sequence[Lamp]:
        return self.session.scalars(
            select(Lamp)
            .options(selectinload(Lamp.level))
            .where(Lamp.building_pk == building_pk)
            .order_by(Lamp.lamp_id)
        ).all()

    def add(self, lamp: Lamp) -> Lamp:
        self.session.add(lamp)
        self.session.flush()
        return lamp

    def add_many(self, lamps: Sequence[Lamp]) -> None:
        self.session.add_all(lamps)
        self.session.flush()

    def delete(self, lamp: Lamp) -> None:
        self.session.query(Calibration).filter(Calibration.lamp_pk == lamp.id).delete()
        self.session.query(ReferenceObservation).filter(
            ReferenceObservation.lamp_pk == lamp.id
        ).delete()
        self.session.delete(lamp)
        self.session.flush()


class CameraRepository:
    def __init__(self, session: Session) -> None:
        self.session = session

    def get(self, camera_id: str) -> CameraProfile | None:
        return self.session.scalar(
            select(CameraProfile).where(CameraProfile.camera_id == camera_id)
        )

    def list(self, *, limit: int, offset: int) -> tuple[Sequence[CameraProfile], int]:
        total = self.session.scalar(select(func.count()).select_from(CameraProfile)) or 0
        rows = self.session.scalars(
            select(CameraProfile).order_by(CameraProfile.camera_id).limit(limit).offset(offset)
        ).all()
        return rows, total

    def add(self, camera: CameraProfile) -> CameraProfile:
        self.session.add(camera)
        self.session.flush()
        return camera

    def delete(self, camera: CameraProfile) -> None:
        self.session.delete(camera)
        self.session.flush()


class ReferenceRepository:
    def __init__(self, session: Session) -> None:
        self.session = session

    def get(self, reference_id: str) -> ReferenceObservation | None:
        return self.session.scalar(
            select(ReferenceObservation)
            .options(
                selectinload(ReferenceObservation.lamp),
                selectinload(ReferenceObservation.camera),
                selectinload(ReferenceObservation.rotated_from),
            )
            .where(ReferenceObservation.reference_id == reference_id)
        )

    def list_for_lamp(
        self, lamp: Lamp, *, limit: int, offset: int
    ) -> tuple[Sequence[ReferenceObservation], int]:
        cond = ReferenceObservation.lamp_pk == lamp.id
        total = (
            self.session.scalar(select(func.count()).select_from(ReferenceObservation).where(cond))
            or 0
        )
        rows = self.session.scalars(
            select(ReferenceObservation)
            .options(
                selectinload(ReferenceObservation.camera),
                selectinload(ReferenceObservation.rotated_from),
            )
            .where(cond)
            .order_by(ReferenceObservation.created_at, ReferenceObservation.id)
            .limit(limit)
            .offset(offset)
        ).all()
        return rows, total

    def add(self, ref: ReferenceObservation) -> ReferenceObservation:
        ref.reference_id = ref.reference_id or new_public_id("ref")
        ref.created_at = ref.created_at or utcnow()
        self.session.add(ref)
        self.session.flush()
        return ref


class CalibrationRepository:
    def __init__(self, session: Session) -> None:
        self.session = session

    def add(self, cal: Calibration) -> Calibration:
        cal.calibration_id = cal.calibration_id or new_public_id("cal")
        cal.created_at = cal.created_at or utcnow()
        self.session.add(cal)
        self.session.flush()
        return cal

    def for_building(self, building_pk: int) -> list[tuple[str, str, Calibration]]:
        """Every calibration of the building's lamps as (lamp_id, camera_id, row), oldest first."""
        rows = self.session.execute(
            select(Lamp.lamp_id, CameraProfile.camera_id, Calibration)
            .join(Lamp, Calibration.lamp_pk == Lamp.id)
            .join(CameraProfile, Calibration.camera_pk == CameraProfile.id)
            .where(Lamp.building_pk == building_pk)
            .order_by(Calibration.created_at, Calibration.id)
        ).all()
        return [(r[0], r[1], r[2]) for r in rows]

    def list(
        self,
        *,
        building_id: str | None,
        lamp_id: str | None,
        camera_id: str | None,
        limit: int,
        offset: int,
        buildings: Collection[str] | None = None,
    ) -> tuple[Sequence[Calibration], int]:
        """A page of calibrations, newest first; ``buildings``: only those buildings'."""
        stmt = select(Calibration).join(Lamp, Calibration.lamp_pk == Lamp.id)
        stmt = stmt.join(CameraProfile, Calibration.camera_pk == CameraProfile.id)
        stmt = stmt.join(Building, Lamp.building_pk == Building.id)
        if building_id is not None:
            stmt = stmt.where(Building.building_id == building_id)
        if buildings is not None:
            stmt = stmt.where(Building.building_id.in_(sorted(buildings)))
        if lamp_id is not None:
            stmt = stmt.where(Lamp.lamp_id == lamp_id)
        if camera_id is not None:
            stmt = stmt.where(CameraProfile.camera_id == camera_id)
        total = self.session.scalar(select(func.count()).select_from(stmt.subquery())) or 0
        rows = self.session.scalars(
            stmt.options(
                selectinload(Calibration.lamp).selectinload(Lamp.building),
                selectinload(Calibration.camera),
            )
            .order_by(Calibration.created_at.desc(), Calibration.id.desc())
            .limit(limit)
            .offset(offset)
        ).all()
        return rows, total


class ApiKeyRepository:
    def __init__(self, session: Session) -> None:
        self.session = session

    def get(self, key_id: str) -> ApiKey | None:
        return self.session.scalar(select(ApiKey).where(ApiKey.key_id == key_id))

    def get_with_revocations(self, key_id: str) -> tuple[ApiKey, int, int | None] | None:
        """The key and, from the same snapshot, how many keys have been revoked so far (a
        count that only grows, as a revocation is never undone and keys are never deleted)
        and the locate inputs' change count (None before migration 0004's row exists)."""
        revoked = (
            select(func.count())
            .select_from(ApiKey)
            .where(ApiKey.revoked_at.is_not(None))
            .correlate(None)
            .scalar_subquery()
        )
        row = self.session.execute(
            select(ApiKey, revoked, _LOCATE_INPUTS_EPOCH).where(ApiKey.key_id == key_id)
        ).one_or_none()
        if row is None:
            return None
        return row[0], int(row[1]), None if row[2] is None else int(row[2])

    def list(self, *, limit: int, offset: int) -> tuple[Sequence[ApiKey], int]:
        total = self.session.scalar(select(func.count()).select_from(ApiKey)) or 0
        rows = self.session.scalars(
            select(ApiKey).order_by(ApiKey.created_at, ApiKey.id).limit(limit).offset(offset)
        ).all()
        return rows, total

    def add(self, key: ApiKey) -> ApiKey:
        self.session.add(key)
        self.session.flush()
        return key

    def revoke(self, key: ApiKey) -> None:
        self.session.execute(
            update(ApiKey)
            .where(ApiKey.id == key.id, ApiKey.revoked_at.is_(None))
            .values(revoked_at=utcnow())
        )
        self.session.refresh(key)


class SurveyRepository:
    """Reads of the survey workflows (checks, georeference on the locate path)."""

    def __init__(self, session: Session) -> None:
        self.session = session

    def georeference(self, building_id: str) -> dict[str, Any] | None:
        return self.session.scalar(
            select(Building.georeference).where(Building.building_id == building_id)
        )

    def all_cameras(self) -> Sequence[CameraProfile]:
        return self.session.scalars(select(CameraProfile).order_by(CameraProfile.camera_id)).all()
