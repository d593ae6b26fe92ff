"""Request and response bodies of buildings, levels and lamps (docs/api.md#data-model).

Requests forbid unknown fields and non-finite numbers (``server/api/schemas.Request``); a
lamp body becomes the domain's :class:`~server.buildings.domain.LampSpec` through
:meth:`LampFields.spec`, and a lamp row becomes :class:`LampOut` from its attributes.
"""

from __future__ import annotations

import dataclasses
import math
from datetime import datetime
from typing import Annotated, Any, Literal

from pydantic import (
    AliasPath,
    BaseModel,
    Field,
    StringConstraints,
    ValidationError,
    field_validator,
    model_validator,
)
from pydantic_core import to_jsonable_python

from server.api.schemas import (
    ItfCode,
    Offset2,
    Point3,
    Request,
    Response,
    Slug,
    UnitVector,
    UtcDatetime,
)
from server.buildings.domain import LEVEL_ORDINALS, RSS_BOUNDS, RSS_SIGMA_REL_MAX, LampSpec
from server.errors import ValidationFailed

_SPEC_FIELDS = frozenset(f.name for f in dataclasses.fields(LampSpec))


class Georeference(Request):
    origin_lat: Annotated[float, Field(ge=-90, le=90)]
    origin_lon: Annotated[float, Field(ge=-180, le=180)]
    origin_alt_m: Annotated[float, Field(ge=-1e4, le=1e5)] = 0.0
    rotation_deg: Annotated[float, Field(ge=-360, le=360)] = 0.0


class BuildingCreate(Request):
    building_id: Slug
    name: Annotated[str, StringConstraints(min_length=1, max_length=200)]
    georeference: Georeference | None = None


class BuildingPatch(Request):
    name: Annotated[str, StringConstraints(min_length=1, max_length=200)] | None = None
    georeference: Georeference | None = None


class BuildingOut(Response):
    building_id: str
    name: str
    georeference: dict[str, Any] | None
    lamp_db_version: str
    version: int
    created_at: datetime
    updated_at: datetime


class LevelCreate(Request):
    ordinal: Annotated[int, Field(ge=LEVEL_ORDINALS[0], le=LEVEL_ORDINALS[1])]
    short_name: Annotated[str, StringConstraints(min_length=1, max_length=32)]
    elevation_m: Annotated[float, Field(ge=-1e3, le=1e4)] = 0.0


class LevelPatch(Request):
    short_name: Annotated[str, StringConstraints(min_length=1, max_length=32)] | None = None
    elevation_m: Annotated[float, Field(ge=-1e3, le=1e4)] | None = None


class LevelOut(Response):
    building_id: str = Field(validation_alias=AliasPath("building", "building_id"))
    ordinal: int
    short_name: str
    elevation_m: float
    version: int


# --------------------------------------------------------------------------- lamps


class PwmModulation(Request):
    scheme: Literal["pwm"]
    frequency_hz: Annotated[float, Field(gt=0, le=1e6)]
    duty: Annotated[float, Field(gt=0, lt=1)]


class ItfModulation(Request):
    scheme: Literal["itf"]
    code: ItfCode
    unit_hz: Annotated[float, Field(gt=0, le=1e7)] = 20_000.0
    wide_ratio: Annotated[int, Field(ge=2, le=5)] = 3
    quiet_units: Annotated[int, Field(ge=1, le=1000)] = 10


Modulation = Annotated[PwmModulation | ItfModulation, Field(discriminator="scheme")]


class Beacon(Request):
    offset_m: Offset2
    diameter_m: Annotated[float, Field(gt=0, le=1)]


class ElectricalRss(Request):
    """Hou et al. eq. 6: ``P = c cos^{2m} phi cos^2 psi / d^4``."""

    form: Literal["electrical"]
    c: Annotated[float, Field(gt=0, le=RSS_BOUNDS["c"])]
    lambertian_order: Annotated[float, Field(gt=0, le=RSS_BOUNDS["lambertian_order"])]
    # The model's own relative RSS error (1 sigma; e.g. a fit's RMS log residual, which
    # reflections dominate); it widens the stated accuracy of RSS-based fixes.
    sigma_rel: Annotated[float, Field(ge=0, le=RSS_SIGMA_REL_MAX)] | None = None


class OpticalRss(Request):
    """``RSS = a (m + 1) cos^m phi cos^M psi / d^2``."""

    form: Literal["optical"]
    a: Annotated[float, Field(gt=0, le=RSS_BOUNDS["a"])]
    lambertian_order: Annotated[float, Field(gt=0, le=RSS_BOUNDS["lambertian_order"])]
    receiver_exponent: Annotated[float, Field(gt=0, le=RSS_BOUNDS["receiver_exponent"])] = 1.0
    sigma_rel: Annotated[float, Field(ge=0, le=RSS_SIGMA_REL_MAX)] | None = None


RssModelBody = Annotated[ElectricalRss | OpticalRss, Field(discriminator="form")]


class Survey(Request):
    surveyed_by: Annotated[str, StringConstraints(max_length=200)] | None = None
    surveyed_at: UtcDatetime | None = None
    position_sigma_m: Annotated[float, Field(ge=0, le=10)] | None = None


class LampFields(Request):
    level: Annotated[int, Field(ge=LEVEL_ORDINALS[0], le=LEVEL_ORDINALS[1])]
    position: Point3
    diameter_m: Annotated[float, Field(gt=0, le=20)] | None = None
    normal: UnitVector | None = None
    lambertian_order: Annotated[float, Field(gt=0, le=1000)] | None = None
    half_power_semi_angle_deg: Annotated[float, Field(gt=0, lt=90)] | None = None
    optical_power_w: Annotated[float, Field(gt=0, le=1e5)] | None = None
    modulation: Modulation
    beacon: Beacon | None = None
    rss_model: RssModelBody | None = None
    survey: Survey | None = None

    @field_validator("half_power_semi_angle_deg")
    @classmethod
    def _semi_angle_in_range(cls, deg: float | None) -> float | None:
        # Below ~2.13 deg the Lambertian order passes its own bound (1000); near 0 it diverges.
        if deg is not None and not lambertian_order_from_semi_angle(deg) <= 1000:
            raise ValueError("half_power_semi_angle_deg is too small (Lambertian order > 1000)")
        return deg

    @model_validator(mode="after")
    def _lambertian(self) -> LampFields:
        if self.lambertian_order is not None and self.half_power_semi_angle_deg is not None:
            m = lambertian_order_from_semi_angle(self.half_power_semi_angle_deg)
            if abs(m - self.lambertian_order) > 1e-3 * max(1.0, m):
                raise ValueError(
                    "lambertian_order and half_power_semi_angle_deg disagree; give one"
                )
        return self

    def spec(self) -> LampSpec:
        """The lamp's columns: a field named as a column is copied, the nested parts are
        flattened, a missing Lambertian order is derived from the semi-angle."""
        own = {name: getattr(self, name) for name in type(self).model_fields}
        cols = {k: v for k, v in own.items() if k in _SPEC_FIELDS and not isinstance(v, BaseModel)}
        normal = self.normal or [0.0, 0.0, -1.0]
        cols.update(zip(("normal_x", "normal_y", "normal_z"), normal, strict=True))
        cols.update(x=self.position.x, y=self.position.y, z=self.position.z)
        if self.lambertian_order is None and self.half_power_semi_angle_deg is not None:
            cols["lambertian_order"] = lambertian_order_from_semi_angle(
                self.half_power_semi_angle_deg
            )
        mod = self.modulation
        cols["modulation_scheme"] = mod.scheme
        if isinstance(mod, PwmModulation):
            cols.update(pwm_frequency_hz=mod.frequency_hz, pwm_duty=mod.duty)
        else:
            cols.update(
                itf_code=mod.code,
                itf_unit_hz=mod.unit_hz,
                itf_wide_ratio=mod.wide_ratio,
                itf_quiet_units=mod.quiet_units,
            )
        if self.beacon is not None:
            cols.update(
                beacon_dx=self.beacon.offset_m.x,
                beacon_dy=self.beacon.offset_m.y,
                beacon_diameter_m=self.beacon.diameter_m,
            )
        cols["rss_model"] = self.rss_model.model_dump() if self.rss_model else None
        if self.survey is not None:
            cols.update(self.survey.model_dump())
        return LampSpec(**cols)


def lambertian_order_from_semi_angle(deg: float) -> float:
    """``m = -ln 2 / ln cos(Phi_1/2)`` (docs/conventions.md#rss-model-forms); ``inf`` where
    ``cos`` rounds to 1."""
    c = math.cos(math.radians(deg))
    if not 0.0 < c < 1.0:
        return math.inf if c >= 1.0 else 0.0
    return -math.log(2.0) / math.log(c)


class LampCreate(LampFields):
    lamp_id: Slug


class LampPut(LampFields):
    lamp_id: Slug | None = None


class LampPatch(Request):
    # LampFields' fields, all optional (tests/api/test_admin.py checks the two agree); null
    # removes an optional field.
    level: Annotated[int, Field(ge=LEVEL_ORDINALS[0], le=LEVEL_ORDINALS[1])] | None = None
    position: Point3 | None = None
    diameter_m: Annotated[float, Field(gt=0, le=20)] | None = None
    normal: UnitVector | None = None
    lambertian_order: Annotated[float, Field(gt=0, le=1000)] | None = None
    half_power_semi_angle_deg: Annotated[float, Field(gt=0, lt=90)] | None = None
    optical_power_w: Annotated[float, Field(gt=0, le=1e5)] | None = None
    modulation: Modulation | None = None
    beacon: Beacon | None = None
    rss_model: RssModelBody | None = None
    survey: Survey | None = None

    def merged_over(self, current: LampOut) -> LampFields:
        """The whole lamp after this patch: set fields replace the current ones, ``null``
        removes one, and the Lambertian order and the semi-angle replace each other."""
        merged = current.as_create()
        del merged["lamp_id"]
        changes = self.model_dump(exclude_unset=True, mode="json")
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
            return LampFields.model_validate(merged)
        except ValueError as exc:
            raise ValidationFailed(f"The patched lamp is not valid: {exc}") from None


class LampOut(Response):
    # A lamp row as the API shows it, read from the row's attributes (and its properties).
    building_id: str = Field(validation_alias=AliasPath("building", "building_id"))
    lamp_id: str
    level: int = Field(validation_alias=AliasPath("level", "ordinal"))
    position: dict[str, float]
    diameter_m: float | None
    normal: list[float]
    lambertian_order: float | None
    half_power_semi_angle_deg: float | None
    optical_power_w: float | None
    modulation: dict[str, Any]
    beacon: dict[str, Any] | None
    rss_model: dict[str, Any] | None
    survey: dict[str, Any] | None
    version: int
    updated_at: datetime

    def as_create(self) -> dict[str, Any]:
        """The lamp as the create body that makes it again: absent fields left out, the
        Lambertian order left out where the semi-angle gives it."""
        body: dict[str, Any] = {"lamp_id": self.lamp_id}
        for name in LampFields.model_fields:
            if (value := getattr(self, name)) is not None:
                body[name] = value
        for part in ("survey", "modulation"):
            if body.get(part):
                body[part] = {k: v for k, v in body[part].items() if v is not None}
        if body.get("lambertian_order") is not None and body.get("half_power_semi_angle_deg"):
            body.pop("lambertian_order")
        return body

    def exported(self) -> dict[str, Any]:
        """:meth:`as_create`, JSON-ready, as an import takes it back.

        A row stored before a rule tightened may not validate any more: it is exported as it
        is (and an import of it reports the row), rather than failing the whole export.
        """
        raw = self.as_create()
        try:
            body = LampCreate.model_validate(raw)
        except ValidationError:
            return dict(to_jsonable_python(raw))
        return body.model_dump(mode="json", exclude_none=True)


class ImportRow(BaseModel):
    row: int
    lamp_id: str | None
    status: Literal["created", "updated", "ok", "error"]
    errors: list[dict[str, Any]] = Field(default_factory=list)


class ImportReport(BaseModel):
    created: int
    updated: int
    rows: list[ImportRow]
    lamp_db_version: str
