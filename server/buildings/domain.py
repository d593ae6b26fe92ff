"""The buildings aggregate's domain objects, and the one mapping from a lamp row to the models
the locate path uses.

A lamp row (``server/db/models.Lamp``) is read three ways: as the API's ``LampOut`` straight
from its attributes (``from_attributes``; the row's ``position``, ``modulation``, ``beacon``
and ``survey`` properties give the nested parts), as the positioning model
(:func:`positioning_lamp`) and as the cache's lamp (:func:`cached_lamp`). It is written from a
:class:`LampSpec`, which the request schemas build (``server/buildings/schemas.py``) and the
service stores column by column (docs/architecture.md#adding-a-lamp-field).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from datetime import datetime
from typing import Any

import numpy as np

from server.db.models import Lamp
from server.positioning.types import Lamp as PositioningLamp
from server.positioning.types import RssModel
from server.services.cache import CachedLamp

# The ordinals a level may have; a lookup outside them is a 404 without a query.
LEVEL_ORDINALS = (-50, 200)
# The upper bounds of a lamp's RSS model parameters, each in (0, bound] (the lamp body's
# ``rss_model``, and a fitted model before it is stored).
RSS_BOUNDS = {"c": 1e12, "a": 1e12, "lambertian_order": 1000.0, "receiver_exponent": 1000.0}
# The largest relative RSS error a model may state.
RSS_SIGMA_REL_MAX = 10.0


@dataclass(frozen=True)
class LampSpec:
    """A lamp as surveyed, in the lamp table's columns: everything a create, a replace or an
    import row writes but the lamp's building, id and version. ``level`` is the level's
    ordinal; every other field is the column of the same name."""

    level: int
    x: float
    y: float
    z: float
    modulation_scheme: str
    diameter_m: float | None = None
    normal_x: float = 0.0
    normal_y: float = 0.0
    normal_z: float = -1.0
    lambertian_order: float | None = None
    half_power_semi_angle_deg: float | None = None
    optical_power_w: float | None = None
    pwm_frequency_hz: float | None = None
    pwm_duty: float | None = None
    itf_code: str | None = None
    itf_unit_hz: float | None = None
    itf_wide_ratio: int | None = None
    itf_quiet_units: int | None = None
    beacon_dx: float | None = None
    beacon_dy: float | None = None
    beacon_diameter_m: float | None = None
    rss_model: dict[str, Any] | None = None
    surveyed_by: str | None = None
    surveyed_at: datetime | None = None
    position_sigma_m: float | None = None

    def columns(self) -> dict[str, Any]:
        """The lamp table's columns (the level is a relationship, set apart)."""
        cols = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        del cols["level"]
        return cols


@dataclass(frozen=True)
class BuildingChange:
    """A partial update of a building: ``name`` when given; the georeference when
    ``sets_georeference`` (``None`` then removes it)."""

    name: str | None = None
    georeference: dict[str, Any] | None = None
    sets_georeference: bool = False


@dataclass(frozen=True)
class ImportItem:
    """One row of a bulk import, read and checked against the lamp body: ``named`` is the
    lamp id the row names (for the report, even when the row is bad), ``lamp_id`` and
    ``spec`` the lamp when the row is a good body (``None`` otherwise), ``errors`` what is
    wrong with it."""

    row: int
    named: str | None
    lamp_id: str | None = None
    spec: LampSpec | None = None
    errors: tuple[dict[str, Any], ...] = ()


@dataclass
class ImportRowOutcome:
    """What became of one import row: ``ok`` (checked, nothing written: the import was
    rejected), ``created``, ``updated`` or ``error``, with its errors."""

    row: int
    lamp_id: str | None
    status: str
    errors: list[dict[str, Any]] = field(default_factory=list)


@dataclass(frozen=True)
class ImportOutcome:
    """A bulk import written: the counts, every row's outcome, the new lamp database."""

    created: int
    updated: int
    rows: list[ImportRowOutcome]
    lamp_db_version: str


def _rss_model(stored: dict[str, Any] | None) -> RssModel | None:
    if not stored:
        return None
    return RssModel(
        form=stored["form"],
        lambertian_order=float(stored["lambertian_order"]),
        c=stored.get("c"),
        a=stored.get("a"),
        receiver_exponent=float(stored.get("receiver_exponent") or 1.0),
        sigma_rel=stored.get("sigma_rel"),
    )


def positioning_lamp(row: Lamp) -> PositioningLamp:
    """The lamp as the positioning package takes it (``server/positioning/types.py``)."""
    beacon = None
    if row.beacon_dx is not None and row.beacon_dy is not None:
        beacon = np.array([row.beacon_dx, row.beacon_dy], dtype=float)
    return PositioningLamp(
        position=np.array([row.x, row.y, row.z], dtype=float),
        diameter_m=row.diameter_m,
        normal=np.array([row.normal_x, row.normal_y, row.normal_z], dtype=float),
        lambertian_order=row.lambertian_order,
        rss_model=_rss_model(row.rss_model),
        beacon_offset=beacon,
        beacon_diameter_m=row.beacon_diameter_m,
        position_sigma_m=row.position_sigma_m or 0.0,
    )


def cached_lamp(row: Lamp) -> CachedLamp:
    """The lamp as the per-process cache keeps it for identification and locate."""
    return CachedLamp(
        pk=row.id,
        lamp_id=row.lamp_id,
        level_ordinal=row.level.ordinal,
        level_short_name=row.level.short_name,
        scheme=row.modulation_scheme,
        pwm_frequency_hz=row.pwm_frequency_hz,
        pwm_duty=row.pwm_duty,
        itf_code=row.itf_code,
        model=positioning_lamp(row),
        modulation=row.modulation,
    )
