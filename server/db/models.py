"""SQLAlchemy models of the admin data (docs/api.md#data-model).

Public identifiers (``building_id``, ``lamp_id``, ``camera_id``, …) are the ones the API uses;
integer primary keys stay internal. Every row that an administrator can update carries a
``version`` that the API exposes as its ETag.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from datetime import datetime
from typing import Any

from sqlalchemy import (
    JSON,
    CheckConstraint,
    Float,
    ForeignKey,
    Integer,
    String,
    UniqueConstraint,
)
from sqlalchemy.orm import Mapped, mapped_column, relationship

from server.db.base import Base, TimestampMixin, UTCDateTime


class Building(TimestampMixin, Base):
    __tablename__ = "buildings"

    id: Mapped[int] = mapped_column(primary_key=True)
    building_id: Mapped[str] = mapped_column(String(64), unique=True)
    name: Mapped[str] = mapped_column(String(200))
    georeference: Mapped[dict[str, Any] | None] = mapped_column(JSON, nullable=True)
    # Opaque token that changes on every write to the building's lamps or levels; the
    # per-process lamp cache is keyed by it. Random, so a re-created building never
    # matches a stale cache entry.
    lamp_db_version: Mapped[str] = mapped_column(String(40))
    version: Mapped[int] = mapped_column(Integer)
    # Optimistic locking: UPDATE ... WHERE version = :seen, so racing writers cannot both win.
    __mapper_args__ = {"version_id_col": version}  # noqa: RUF012

    levels: Mapped[list[Level]] = relationship(
        back_populates="building", cascade="all, delete-orphan", passive_deletes=True
    )
    lamps: Mapped[list[Lamp]] = relationship(
        back_populates="building", cascade="all, delete-orphan", passive_deletes=True
    )


class Level(TimestampMixin, Base):
    __tablename__ = "levels"
    __table_args__ = (UniqueConstraint("building_pk", "ordinal"),)

    id: Mapped[int] = mapped_column(primary_key=True)
    building_pk: Mapped[int] = mapped_column(
        ForeignKey("buildings.id", ondelete="CASCADE"), index=True
    )
    ordinal: Mapped[int] = mapped_column(Integer)
    short_name: Mapped[str] = mapped_column(String(32))
    elevation_m: Mapped[float] = mapped_column(Float, default=0.0)
    version: Mapped[int] = mapped_column(Integer)
    # Optimistic locking: UPDATE ... WHERE version = :seen, so racing writers cannot both win.
    __mapper_args__ = {"version_id_col": version}  # noqa: RUF012

    building: Mapped[Building] = relationship(back_populates="levels")


class Lamp(TimestampMixin, Base):
    __tablename__ = "lamps"
    __table_args__ = (
        UniqueConstraint("building_pk", "lamp_id"),
        CheckConstraint("modulation_scheme IN ('pwm', 'itf')", name="modulation_scheme"),
        CheckConstraint("diameter_m IS NULL OR diameter_m > 0", name="diameter_positive"),
    )

    id: Mapped[int] = mapped_column(primary_key=True)
    building_pk: Mapped[int] = mapped_column(
        ForeignKey("buildings.id", ondelete="CASCADE"), index=True
    )
    level_pk: Mapped[int] = mapped_column(ForeignKey("levels.id", ondelete="RESTRICT"), index=True)
    lamp_id: Mapped[str] = mapped_column(String(64))

    x: Mapped[float] = mapped_column(Float)
    y: Mapped[float] = mapped_column(Float)
    z: Mapped[float] = mapped_column(Float)
    diameter_m: Mapped[float | None] = mapped_column(Float, nullable=True)
    normal_x: Mapped[float] = mapped_column(Float, default=0.0)
    normal_y: Mapped[float] = mapped_column(Float, default=0.0)
    normal_z: Mapped[float] = mapped_column(Float, default=-1.0)
    lambertian_order: Mapped[float | None] = mapped_column(Float, nullable=True)
    half_power_semi_angle_deg: Mapped[float | None] = mapped_column(Float, nullable=True)
    optical_power_w: Mapped[float | None] = mapped_column(Float, nullable=True)

    # Modulation as columns, so identification and survey checks can query them.
    modulation_scheme: Mapped[str] = mapped_column(String(8))
    pwm_frequency_hz: Mapped[float | None] = mapped_column(Float, nullable=True)
    pwm_duty: Mapped[float | None] = mapped_column(Float, nullable=True)
    itf_code: Mapped[str | None] = mapped_column(String(16), nullable=True, index=True)
    itf_unit_hz: Mapped[float | None] = mapped_column(Float, nullable=True)
    itf_wide_ratio: Mapped[int | None] = mapped_column(Integer, nullable=True)
    itf_quiet_units: Mapped[int | None] = mapped_column(Integer, nullable=True)

    beacon_dx: Mapped[float | None] = mapped_column(Float, nullable=True)
    beacon_dy: Mapped[float | None] = mapped_column(Float, nullable=True)
    beacon_diameter_m: Mapped[float | None] = mapped_column(Float, nullable=True)

    rss_model: Mapped[dict[str, Any] | None] = mapped_column(JSON, nullable=True)
    # How the stored rss_model was fitted (POST .../rss-model:fit): rows, residuals, errors.
    rss_fit: Mapped[dict[str, Any] | None] = mapped_column(JSON, nullable=True)

    surveyed_by: Mapped[str | None] = mapped_column(String(200), nullable=True)
    surveyed_at: Mapped[datetime | None] = mapped_column(UTCDateTime(), nullable=True)
    position_sigma_m: Mapped[float | None] = mapped_column(Float, nullable=True)

    version: Mapped[int] = mapped_column(Integer)
    # Optimistic locking: UPDATE ... WHERE version = :seen, so racing writers cannot both win.
    __mapper_args__ = {"version_id_col": version}  # noqa: RUF012

    building: Mapped[Building] = relationship(back_populates="lamps")
    level: Mapped[Level] = relationship()

    # The nested parts of the lamp as the API shows them (docs/api.md#data-model), so the
    # response model reads the row directly (server/buildings/schemas.LampOut).

    @property
    def position(self) -> dict[str, float]:
        return {"x": self.x, "y": self.y, "z": self.z}

    @property
    def normal(self) -> list[float]:
        return [self.normal_x, self.normal_y, self.normal_z]

    @property
    def modulation(self) -> dict[str, Any]:
        if self.modulation_scheme == "pwm":
            return {"scheme": "pwm", "frequency_hz": self.pwm_frequency_hz, "duty": self.pwm_duty}
        return {
            "scheme": "itf",
            "code": self.itf_code,
            "unit_hz": self.itf_unit_hz,
            "wide_ratio": self.itf_wide_ratio,
            "quiet_units": self.itf_quiet_units,
        }

    @property
    def beacon(self) -> dict[str, Any] | None:
        if self.beacon_dx is None or self.beacon_dy is None:
            return None
        return {
            "offset_m": {"x": self.beacon_dx, "y": self.beacon_dy},
            "diameter_m": self.beacon_diameter_m,
        }

    @property
    def survey(self) -> dict[str, Any] | None:
        if not (self.surveyed_by or self.surveyed_at or self.position_sigma_m is not None):
            return None
        return {
            "surveyed_by": self.surveyed_by,
            "surveyed_at": self.surveyed_at,
            "position_sigma_m": self.position_sigma_m,
        }


class LampRow:
    """A lamp row read as plain columns, for answers that only show lamps (the lamp list).

    Loading ORM objects costs most of a long list's answer (identity map, attribute
    instrumentation, the ``building`` relationship per row); this holds the same columns as
    plain attributes, with :class:`Lamp`'s own properties for the nested parts and the
    ``building`` and ``level`` references the response model reads, so ``LampOut`` is built
    from it exactly as from a :class:`Lamp` (one mapping: server/buildings/schemas.LampOut).
    """

    position = Lamp.position
    normal = Lamp.normal
    modulation = Lamp.modulation
    beacon = Lamp.beacon
    survey = Lamp.survey

    def __init__(self, columns: Mapping[str, Any], building: Building, level: LevelRef) -> None:
        self.__dict__.update(columns)
        self.building = building
        self.level = level


@dataclass(frozen=True, slots=True)
class LevelRef:
    """The part of a lamp's level a lamp row shows: its ordinal."""

    ordinal: int


class CameraProfile(TimestampMixin, Base):
    __tablename__ = "camera_profiles"
    __table_args__ = (
        CheckConstraint("rolling_axis IN ('rows', 'columns')", name="rolling_axis"),
        CheckConstraint("width > 0 AND height > 0", name="size_positive"),
    )

    id: Mapped[int] = mapped_column(primary_key=True)
    camera_id: Mapped[str] = mapped_column(String(64), unique=True)
    width: Mapped[int] = mapped_column(Integer)
    height: Mapped[int] = mapped_column(Integer)
    fx: Mapped[float] = mapped_column(Float)
    fy: Mapped[float] = mapped_column(Float)
    cx: Mapped[float] = mapped_column(Float)
    cy: Mapped[float] = mapped_column(Float)
    distortion: Mapped[list[float]] = mapped_column(JSON, default=list)
    row_time_s: Mapped[float | None] = mapped_column(Float, nullable=True)
    exposure_s: Mapped[float | None] = mapped_column(Float, nullable=True)
    rolling_axis: Mapped[str] = mapped_column(String(8), default="rows")
    photodiode: Mapped[dict[str, Any] | None] = mapped_column(JSON, nullable=True)
    # The checkerboard calibration that set the intrinsics (POST .../intrinsics:calibrate).
    intrinsics_calibration: Mapped[dict[str, Any] | None] = mapped_column(JSON, nullable=True)
    version: Mapped[int] = mapped_column(Integer)
    # Optimistic locking: UPDATE ... WHERE version = :seen, so racing writers cannot both win.
    __mapper_args__ = {"version_id_col": version}  # noqa: RUF012


class ReferenceObservation(Base):
    """One of Chen's reference observations: features (given, or measured in an uploaded frame) at a
    known pose."""

    __tablename__ = "reference_observations"

    id: Mapped[int] = mapped_column(primary_key=True)
    reference_id: Mapped[str] = mapped_column(String(40), unique=True)
    lamp_pk: Mapped[int] = mapped_column(ForeignKey("lamps.id", ondelete="CASCADE"), index=True)
    camera_pk: Mapped[int] = mapped_column(
        ForeignKey("camera_profiles.id", ondelete="CASCADE"), index=True
    )
    receiver_x: Mapped[float] = mapped_column(Float)
    receiver_y: Mapped[float] = mapped_column(Float)
    receiver_z: Mapped[float] = mapped_column(Float)
    center_u: Mapped[float] = mapped_column(Float)
    center_v: Mapped[float] = mapped_column(Float)
    beacon_u: Mapped[float] = mapped_column(Float)
    beacon_v: Mapped[float] = mapped_column(Float)
    rotated_from_pk: Mapped[int | None] = mapped_column(
        ForeignKey("reference_observations.id", ondelete="SET NULL"), nullable=True
    )
    created_at: Mapped[datetime] = mapped_column(UTCDateTime())

    lamp: Mapped[Lamp] = relationship()
    camera: Mapped[CameraProfile] = relationship()
    rotated_from: Mapped[ReferenceObservation | None] = relationship(remote_side=[id])


class Calibration(Base):
    """Chen calibration result for one (camera, lamp, vertical distance)."""

    __tablename__ = "calibrations"

    id: Mapped[int] = mapped_column(primary_key=True)
    calibration_id: Mapped[str] = mapped_column(String(40), unique=True)
    lamp_pk: Mapped[int] = mapped_column(ForeignKey("lamps.id", ondelete="CASCADE"), index=True)
    camera_pk: Mapped[int] = mapped_column(
        ForeignKey("camera_profiles.id", ondelete="CASCADE"), index=True
    )
    optical_center_x: Mapped[float] = mapped_column(Float)
    optical_center_y: Mapped[float] = mapped_column(Float)
    k1: Mapped[float] = mapped_column(Float)
    k2: Mapped[float] = mapped_column(Float)
    b1: Mapped[float] = mapped_column(Float)
    b2: Mapped[float] = mapped_column(Float)
    vertical_distance_m: Mapped[float] = mapped_column(Float)
    focal_eff_px: Mapped[float | None] = mapped_column(Float, nullable=True)
    # World azimuth of the beacon offset when calibrated (Chen's map assumes it along +x).
    beacon_azimuth_rad: Mapped[float] = mapped_column(Float, default=0.0)
    residuals: Mapped[dict[str, Any]] = mapped_column(JSON, default=dict)
    references: Mapped[list[dict[str, Any]]] = mapped_column(JSON, default=list)
    created_at: Mapped[datetime] = mapped_column(UTCDateTime())

    lamp: Mapped[Lamp] = relationship()
    camera: Mapped[CameraProfile] = relationship()


class ApiKey(Base):
    __tablename__ = "api_keys"

    id: Mapped[int] = mapped_column(primary_key=True)
    key_id: Mapped[str] = mapped_column(String(32), unique=True)
    name: Mapped[str] = mapped_column(String(200))
    scopes: Mapped[list[str]] = mapped_column(JSON)
    # SHA-256 of the whole secret: secrets are 256-bit random tokens, so a fast hash is
    # enough (no password stretching needed) and keeps the per-request check cheap.
    secret_hash: Mapped[str] = mapped_column(String(64))
    created_at: Mapped[datetime] = mapped_column(UTCDateTime())
    revoked_at: Mapped[datetime | None] = mapped_column(UTCDateTime(), nullable=True)
    # The building ids the key may touch (migration 0005); null: every building.
    buildings: Mapped[list[str] | None] = mapped_column(JSON, nullable=True)


class ChangeCounter(Base):
    """A named counter that only grows. ``locate-inputs`` counts every committed change to
    what a locate reads besides its lamps' snapshot (a building's ``lamp_db_version``, a
    building or camera profile row): the key lookup reads it in the same statement, so a
    worker that saw no change since its last read of a building and camera skips that read
    (``server.services.identify.load_for_locate``)."""

    __tablename__ = "change_counters"

    name: Mapped[str] = mapped_column(String(32), primary_key=True)
    value: Mapped[int] = mapped_column(Integer)


# Reliability and privacy tables (idempotency, fix log, building privacy), kept in their own
# module; imported here so Base.metadata always holds them.
from server.db.floorplan_models import FloorPlanRecord  # noqa: E402, F401
from server.db.ops_models import (  # noqa: E402, F401
    AuditRecord,
    BuildingPrivacy,
    FixRecord,
    IdempotencyRecord,
)
from server.db.report_models import EvalReportRecord  # noqa: E402, F401
from server.db.track_models import TrackEpochRecord, TrackRecord  # noqa: E402, F401
