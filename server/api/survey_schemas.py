"""Request and response bodies of the survey workflows.

Georeference, RSS model fitting, survey checks and lamp export (the camera calibrations' bodies
are ``server/calibrations/schemas.py``). Same rules as :mod:`server.api.schemas`: requests
forbid unknown fields and non-finite numbers, every number has a physical range, every list a
bound.
"""

from __future__ import annotations

from datetime import datetime
from typing import Annotated, Any, Literal

from pydantic import BaseModel, Field, model_validator

from server.api.schemas import FixGeoOut, GeoOut, MetresOut, Point3, Request, UnitVector

Latitude = Annotated[float, Field(ge=-90, le=90)]
Longitude = Annotated[float, Field(ge=-180, le=180)]
EllipsoidalHeight = Annotated[float, Field(ge=-1e4, le=1e5)]

MAX_SURVEY_ROWS = 5000
MAX_TEST_POINTS = 1000
MAX_CONTROL_POINTS = 100


# --------------------------------------------------------------------------- georeference


class GeodeticPoint(Request):
    """WGS84 latitude and longitude (degrees) and height above the ellipsoid (metres)."""

    lat: Latitude
    lon: Longitude
    alt: EllipsoidalHeight = 0.0


class ControlPoint(Request):
    local: Point3
    wgs84: GeodeticPoint


class GeoreferenceSet(Request):
    """Either an origin and rotation, or control points to fit them from.

    ``rotation_deg`` is the compass bearing of the building's ``+y`` axis, clockwise from true
    north; ``origin_alt_m`` is the height of the building's ``(0, 0, 0)`` above the WGS84
    ellipsoid. With ``control_points`` (at least three, local ``x, y, z`` and WGS84), origin,
    rotation and (unless ``fit_scale`` is false) scale are fitted by least squares in the
    local East-North-Up tangent plane, and the residuals reported.
    """

    origin_lat: Latitude | None = None
    origin_lon: Longitude | None = None
    origin_alt_m: EllipsoidalHeight = 0.0
    rotation_deg: Annotated[float, Field(ge=-360, le=360)] = 0.0
    control_points: (
        Annotated[list[ControlPoint], Field(min_length=3, max_length=MAX_CONTROL_POINTS)] | None
    ) = None
    fit_scale: bool = True

    @model_validator(mode="after")
    def _one_form(self) -> GeoreferenceSet:
        has_origin = self.origin_lat is not None or self.origin_lon is not None
        if self.control_points is not None:
            if has_origin or "rotation_deg" in self.model_fields_set:
                raise ValueError(
                    "give control_points or origin_lat/origin_lon/rotation_deg, not both"
                )
        elif self.origin_lat is None or self.origin_lon is None:
            raise ValueError("give origin_lat and origin_lon, or at least three control_points")
        return self


class ControlPointResidual(BaseModel):
    local: dict[str, float]
    wgs84: GeoOut
    residual_m: dict[str, float]
    error_m: float


class GeoreferenceOut(BaseModel):
    building_id: str
    georeference: dict[str, Any]
    method: Literal["origin", "control-points"]
    control_points: list[ControlPointResidual] | None = None
    rms_m: float | None = None
    max_m: float | None = None
    version: int
    lamp_db_version: str


class GeoreferenceTest(Request):
    """Points to convert with the building's georeference (or a candidate ``georeference``,
    not stored): ``local`` to WGS84 and back, ``wgs84`` to local and back."""

    local: Annotated[list[Point3], Field(max_length=MAX_TEST_POINTS)] = Field(default_factory=list)
    wgs84: Annotated[list[GeodeticPoint], Field(max_length=MAX_TEST_POINTS)] = Field(
        default_factory=list
    )
    georeference: GeoreferenceSet | None = None

    @model_validator(mode="after")
    def _some_points(self) -> GeoreferenceTest:
        if not self.local and not self.wgs84:
            raise ValueError("give local and/or wgs84 points to convert")
        return self


class LocalToWgs84(BaseModel):
    # Converted points at the precision of an answered position (0.1 mm, 1e-9 degrees).
    local: dict[str, MetresOut]
    wgs84: FixGeoOut
    round_trip_m: float


class Wgs84ToLocal(BaseModel):
    wgs84: FixGeoOut
    local: dict[str, MetresOut]
    round_trip_m: float


class GeoreferenceTestOut(BaseModel):
    georeference: dict[str, Any]
    local_to_wgs84: list[LocalToWgs84]
    wgs84_to_local: list[Wgs84ToLocal]
    max_round_trip_m: float


# --------------------------------------------------------------------------- RSS model fit


class ReceiverTilt(Request):
    """The photodiode normal leans ``angle_deg`` from straight up, towards the building
    azimuth ``azimuth_deg`` (counter-clockwise from ``+x``): normal
    ``(sin a cos az, sin a sin az, cos a)``."""

    angle_deg: Annotated[float, Field(ge=0, le=180)]
    azimuth_deg: Annotated[float, Field(ge=-360, le=360)] = 0.0


class RssSurveyRow(Request):
    """One survey reading: photodiode position, its normal (default straight up; or a tilt),
    and the RSS in the receiver's own linear units."""

    position: Point3
    normal: UnitVector | None = None
    tilt: ReceiverTilt | None = None
    rss: Annotated[float, Field(gt=0, le=1e12)]

    @model_validator(mode="after")
    def _one_orientation(self) -> RssSurveyRow:
        if self.normal is not None and self.tilt is not None:
            raise ValueError("give normal or tilt, not both")
        return self


class RssFitFixed(Request):
    lambertian_order: Annotated[float, Field(gt=0, le=1000)] | None = None
    receiver_exponent: Annotated[float, Field(gt=0, le=1000)] | None = None


class RssFitRequest(Request):
    """Survey rows to fit the lamp's RSS model to, in log space
    (docs/algorithms.md#rss-model-fitting).

    ``validation_rows`` are not fitted, only evaluated (held-out error). ``fixed`` holds
    parameters at given values. ``loss`` is the robust loss on log residuals and
    ``loss_scale`` its scale (0.1: about 10 %). ``apply: false`` fits and reports without
    storing (no If-Match needed then).
    """

    form: Literal["optical", "electrical"] = "optical"
    rows: Annotated[list[RssSurveyRow], Field(min_length=3, max_length=MAX_SURVEY_ROWS)]
    validation_rows: Annotated[list[RssSurveyRow], Field(max_length=MAX_SURVEY_ROWS)] = Field(
        default_factory=list
    )
    fixed: RssFitFixed | None = None
    loss: Literal["linear", "soft_l1", "huber", "cauchy"] = "soft_l1"
    loss_scale: Annotated[float, Field(ge=1e-3, le=10)] = 0.1
    apply: bool = True
    include_rows: bool = True

    @model_validator(mode="after")
    def _form_parameters(self) -> RssFitRequest:
        if (
            self.form == "electrical"
            and self.fixed is not None
            and self.fixed.receiver_exponent is not None
        ):
            raise ValueError("the electrical form has no receiver_exponent (cos^2 psi is fixed)")
        return self


class ErrorStats(BaseModel):
    median: float
    p90: float
    rms: float
    max: float


class RssRowOut(BaseModel):
    index: int
    rss: float
    predicted_rss: float
    residual_log: float
    distance_m: float
    distance_rss_m: float
    distance_error_m: float


class RssFitStats(BaseModel):
    rows: int
    rms_residual_log: float
    distance_error_m: ErrorStats
    relative_distance_error: ErrorStats
    per_row: list[RssRowOut] | None = None


class RssParameter(BaseModel):
    value: float
    stderr: float | None = None
    fixed: bool = False


class RssFitOut(BaseModel):
    building_id: str
    lamp_id: str
    form: str
    rss_model: dict[str, Any]
    parameters: dict[str, RssParameter]
    notes: list[str]
    fit: RssFitStats
    validation: RssFitStats | None
    applied: bool
    lamp_version: int
    lamp_db_version: str
    fitted_at: datetime


# --------------------------------------------------------------------------- survey check


class SurveyIssue(BaseModel):
    kind: str = Field(examples=["pwm-ambiguous", "itf-duplicate-code", "itf-packet-too-long"])
    severity: Literal["error", "warning", "info"]
    lamp_ids: list[str]
    level: int | None = None
    detail: str
    data: dict[str, Any] = Field(default_factory=dict)


class LampAlgorithms(BaseModel):
    lamp_id: str
    available: list[str]
    missing: dict[str, list[str]]


class SurveyCheckOut(BaseModel):
    building_id: str
    lamp_db_version: str
    lamps: int
    cameras: list[str]
    parameters: dict[str, Any]
    ok: bool
    counts: dict[str, int]
    issues: list[SurveyIssue]
    algorithms: list[LampAlgorithms]
