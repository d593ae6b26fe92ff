"""Typed request and response models of the OneLamp v1 API, as the client sees them.

The client never imports the server: these models are written from the contract
(docs/api.md), not shared with it.

Three kinds of model, by how they treat fields they do not know:

* **Request models** (:class:`LocateRequest`, :class:`FrameMeta`, :class:`CalibrationReference`,
  …) forbid unknown fields, so a typo fails here rather than as a 422 from the server.
* **Response models** (:class:`LocateResponse`, :class:`ApiKey`, :class:`Calibration`, …)
  ignore unknown fields: the server may add fields without breaking old clients.
* **Resource models** (:class:`Building`, :class:`Level`, :class:`Lamp`, :class:`Camera`,
  :class:`Reference` and their parts) are both: a body you build and send, and what the server
  answers. They reject unknown fields when *you* build them and drop them when the client parses
  a server answer (validation context :data:`LENIENT`; this works on every pydantic 2.x, unlike
  ``model_validate(extra=...)`` which needs pydantic 2.12). Server-managed fields (``version``,
  ``created_at``, …) are read-only: :meth:`Resource.to_body` leaves them out, so a resource read
  from the server can be edited and sent back. ``etag`` holds the ``ETag`` header of the
  single-resource read or write that produced the object; it is never serialised.

Optional fields default to ``None``, which means "absent": bodies are sent without them and the
server applies its own default.
"""

from __future__ import annotations

from datetime import datetime
from enum import StrEnum
from typing import Annotated, Any, ClassVar, Generic, Literal, Self, TypeVar

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    ValidationInfo,
    model_validator,
)
from pydantic_core import PydanticCustomError

#: Validation context under which resource models drop unknown fields (server answers).
LENIENT: dict[str, bool] = {"onelamp_lenient": True}

#: Every algorithm a locate answer can name (``algorithm``, ``estimates[]``, ``failed[]``); a
#: request may name any of them or one of :data:`ALGORITHM_CHOICES`.
ALGORITHMS: tuple[str, ...] = (
    "beacon-linear",
    "ellipse-pinhole",
    "rss-aoa",
    "conic-pose",
    "fused-range",
    "multi-lamp",
)

#: Request values that let the server choose: ``auto`` (the first that succeeds) or ``all``.
ALGORITHM_CHOICES: tuple[str, ...] = ("auto", "all")


class Scope(StrEnum):
    """API key scopes: ``locate`` endpoints only; ``survey`` admin data; ``admin`` everything."""

    locate = "locate"
    survey = "survey"
    admin = "admin"


#: API key scopes, as strings.
SCOPES: tuple[str, ...] = tuple(scope.value for scope in Scope)

Pixel = tuple[float, float]
Vector3 = tuple[float, float, float]


class RequestModel(BaseModel):
    """A body the client sends: unknown fields are an error."""

    model_config = ConfigDict(extra="forbid")

    def to_body(self) -> dict[str, Any]:
        """JSON-ready body without absent (``None``) fields."""
        return self.model_dump(mode="json", exclude_none=True)


class ResponseModel(BaseModel):
    """A body the server sends: unknown fields are dropped (forward compatible)."""

    model_config = ConfigDict(extra="ignore")


class Resource(BaseModel):
    """Strict when built by hand, lenient when parsed from a server answer.

    ``extra="allow"`` only collects the unknown fields; the validator below then rejects them,
    unless the validation context is :data:`LENIENT`, in which case it discards them.
    """

    model_config = ConfigDict(extra="allow")

    #: Fields the server owns; never sent back in a body.
    read_only_fields: ClassVar[frozenset[str]] = frozenset()

    @model_validator(mode="after")
    def _reject_or_drop_unknown_fields(self, info: ValidationInfo) -> Self:
        unknown = self.__pydantic_extra__
        if unknown:
            if isinstance(info.context, dict) and info.context.get("onelamp_lenient"):
                unknown.clear()
            else:
                raise PydanticCustomError(
                    "extra_forbidden",
                    "Unknown field(s): {fields}",
                    {"fields": ", ".join(sorted(unknown))},
                )
        return self

    @classmethod
    def from_api(cls, data: Any, etag: str | None = None) -> Self:
        """Parse a server answer (unknown fields dropped) and attach its ``ETag``."""
        parsed = cls.model_validate(data, context=LENIENT)
        if etag is not None and "etag" in cls.model_fields:
            parsed.etag = etag  # type: ignore[attr-defined]
        return parsed

    def to_body(self) -> dict[str, Any]:
        """JSON-ready body: read-only and absent (``None``) fields left out."""
        return self.model_dump(mode="json", exclude_none=True, exclude=set(self.read_only_fields))


class _Stored(Resource):
    """A top-level resource the server stores and versions."""

    read_only_fields: ClassVar[frozenset[str]] = frozenset(
        {"version", "created_at", "updated_at", "etag"}
    )

    version: int | None = None
    created_at: datetime | None = None
    updated_at: datetime | None = None
    #: ``ETag`` header of the read or write that produced this object (pass it as ``if_match``).
    etag: str | None = Field(default=None, exclude=True)


# --- geometry ---------------------------------------------------------------------------------


class Position(Resource):
    """A point in a building's world frame, metres (x east, y north, z up)."""

    x: float
    y: float
    z: float


class Offset2(Resource):
    """A horizontal offset in the lamp plane, metres."""

    x: float
    y: float


# --- buildings and levels ---------------------------------------------------------------------


class Georeference(Resource):
    """Where a building's world frame sits on the Earth.

    ``rotation_deg`` is the building's rotation from north (see
    :func:`client.orientation.enu_to_building` for the sign convention the client assumes).
    """

    origin_lat: float
    origin_lon: float
    origin_alt_m: float | None = None
    rotation_deg: float | None = None


class Building(_Stored):
    """A building: ``POST /v1/buildings``."""

    read_only_fields = _Stored.read_only_fields | {"lamp_db_version"}

    building_id: str
    name: str
    georeference: Georeference | None = None
    lamp_db_version: str | None = None


class Level(_Stored):
    """A floor of a building, by ordinal (ground 0, below ground negative)."""

    read_only_fields = _Stored.read_only_fields | {"building_id"}

    ordinal: int
    short_name: str
    elevation_m: float = 0.0
    building_id: str | None = None


# --- lamps ------------------------------------------------------------------------------------


class PwmModulation(Resource):
    """Square wave of ``frequency_hz`` and ``duty`` (docs/conventions.md#pwm)."""

    scheme: Literal["pwm"] = "pwm"
    frequency_hz: float
    duty: float


class ItfModulation(Resource):
    """On-off keyed Interleaved 2-of-5 code (docs/conventions.md#itf)."""

    scheme: Literal["itf"] = "itf"
    code: str
    unit_hz: float
    wide_ratio: int = 3
    quiet_units: int = 10


Modulation = Annotated[PwmModulation | ItfModulation, Field(discriminator="scheme")]


class Beacon(Resource):
    """The non-flickering beacon LED beside a lamp (Chen et al.)."""

    offset_m: Offset2
    diameter_m: float


class ElectricalRssModel(Resource):
    """Hou et al. eq. 6: ``P = c cos^{2m} φ cos² ψ / d⁴``."""

    form: Literal["electrical"] = "electrical"
    c: float
    lambertian_order: float


class OpticalRssModel(Resource):
    """``RSS = a (m + 1) cos^m φ cos^M ψ / d²``."""

    form: Literal["optical"] = "optical"
    a: float
    lambertian_order: float
    receiver_exponent: float


RssModel = Annotated[ElectricalRssModel | OpticalRssModel, Field(discriminator="form")]


class Survey(Resource):
    """Who surveyed a lamp, when, and how well its position is known."""

    surveyed_by: str | None = None
    surveyed_at: str | None = None
    position_sigma_m: float | None = None


class Lamp(_Stored):
    """A surveyed ceiling (or wall) lamp; the body of ``POST …/lamps``."""

    read_only_fields = _Stored.read_only_fields | {"building_id"}

    lamp_id: str
    level: int
    position: Position
    modulation: Modulation
    diameter_m: float | None = None
    normal: Vector3 | None = None
    lambertian_order: float | None = None
    half_power_semi_angle_deg: float | None = None
    optical_power_w: float | None = None
    beacon: Beacon | None = None
    rss_model: RssModel | None = None
    survey: Survey | None = None
    building_id: str | None = None


# --- cameras ----------------------------------------------------------------------------------


class Photodiode(Resource):
    """A photodiode beside the camera: an offset in the camera frame, or Hou's eq. 15 terms."""

    offset_m: Position | None = None
    d1_m: float | None = None
    d2_m: float | None = None
    omega1_deg: float | None = None
    omega2_deg: float | None = None
    normal: Vector3 | None = None


class Camera(_Stored):
    """A camera profile: intrinsics of the image as the sensor reads it out."""

    camera_id: str
    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    distortion: list[float] = Field(default_factory=list)
    row_time_s: float | None = None
    exposure_s: float | None = None
    rolling_axis: Literal["rows", "columns"] = "rows"
    photodiode: Photodiode | None = None


# --- references and calibrations --------------------------------------------------------------


class Reference(Resource):
    """A reference observation of a lamp from a known receiver position (Chen calibration)."""

    read_only_fields: ClassVar[frozenset[str]] = frozenset(
        {"reference_id", "building_id", "lamp_id", "created_at"}
    )

    camera_id: str
    receiver_position: Position
    center_px: Pixel | None = None
    beacon_px: Pixel | None = None
    rotated_from: str | None = None
    reference_id: str | None = None
    building_id: str | None = None
    lamp_id: str | None = None
    created_at: datetime | None = None


class CalibrationReference(RequestModel):
    """One of Chen's three references: features at a known position, or a stored reference."""

    receiver_position: Position | None = None
    center_px: Pixel | None = None
    beacon_px: Pixel | None = None
    reference_id: str | None = None

    @model_validator(mode="after")
    def _features_or_reference(self) -> Self:
        has_features = None not in (self.receiver_position, self.center_px, self.beacon_px)
        if has_features == (self.reference_id is not None):
            raise ValueError(
                "give either reference_id or receiver_position, center_px and beacon_px"
            )
        return self


class Calibration(ResponseModel):
    """Result of ``POST /v1/calibrations``."""

    calibration_id: str
    building_id: str
    lamp_id: str
    camera_id: str
    optical_center_px: Pixel
    k: tuple[float, float]
    b: tuple[float, float]
    vertical_distance_m: float
    residuals: dict[str, Any]
    principal_point_offset_px: Pixel
    effective_focal_px: float
    created_at: datetime


# --- keys -------------------------------------------------------------------------------------


class ApiKey(ResponseModel):
    """An API key as listed (never with its secret)."""

    key_id: str
    name: str
    scopes: list[str]
    # The building ids the key may touch; None: every building.
    buildings: list[str] | None = None
    created_at: datetime
    revoked_at: datetime | None


class CreatedKey(ApiKey):
    """A freshly created key: the only time the server shows the ``secret``."""

    secret: str


# --- problems and reports ---------------------------------------------------------------------


class ProblemError(ResponseModel):
    """One entry of a problem's ``errors[]`` (or of an import row's ``errors``)."""

    loc: list[str | int] = Field(default_factory=list)
    msg: str = ""
    type: str | None = None


class Problem(BaseModel):
    """An RFC 9457 problem document.

    Extension members (``rows``, ``candidates``, …) are kept: read them from ``model_extra``.
    """

    model_config = ConfigDict(extra="allow")

    type: str = "about:blank"
    title: str | None = None
    status: int | None = None
    detail: str | None = None
    instance: str | None = None
    #: Per-field errors (validation problems); the server may send null for none.
    errors: list[ProblemError] | None = None
    request_id: str | None = None

    @property
    def slug(self) -> str | None:
        """The ``<slug>`` of a ``/problems/<slug>`` type (relative or absolute URI), else None."""
        _, sep, slug = self.type.rstrip("/").rpartition("/problems/")
        return slug if sep and "/" not in slug else None


class ImportRow(ResponseModel):
    """The outcome of one row of a bulk import (1-based ``row``)."""

    row: int
    lamp_id: str | None
    status: str
    errors: list[ProblemError] = Field(default_factory=list)


class ImportReport(ResponseModel):
    """Result of ``POST …/lamps:import``."""

    created: int
    updated: int
    rows: list[ImportRow]
    lamp_db_version: str


ItemT = TypeVar("ItemT")


class Page(BaseModel, Generic[ItemT]):
    """One page of a list endpoint: ``{"items": [...], "total": N}``."""

    model_config = ConfigDict(extra="ignore")

    items: list[ItemT]
    total: int
    limit: int | None = None
    offset: int | None = None


# --- locate: request --------------------------------------------------------------------------


class PwmSignal(RequestModel):
    """A decoded PWM identity."""

    scheme: Literal["pwm"] = "pwm"
    frequency_hz: float
    duty: float


class ItfSignal(RequestModel):
    """A decoded ITF identity."""

    scheme: Literal["itf"] = "itf"
    code: str


Signal = Annotated[PwmSignal | ItfSignal, Field(discriminator="scheme")]


class Ellipse(RequestModel):
    """The imaged lamp outline: full axis lengths in pixels, major-axis angle in degrees."""

    center_px: Pixel
    major_px: float
    minor_px: float
    angle_deg: float = 0.0


class Observation(RequestModel):
    """One lamp seen in the image, named by ``lamp_id`` or by a decoded ``signal``."""

    center_px: Pixel
    lamp_id: str | None = None
    signal: Signal | None = None
    ellipse: Ellipse | None = None
    beacon_px: Pixel | None = None
    rss: float | None = None
    #: This centre's own one-sigma (px) when less certain than the request's pixel sigma (a
    #: lamp cut by the frame's edge, as the frame path echoes it).
    center_sigma_px: float | None = None

    @model_validator(mode="after")
    def _names_a_lamp(self) -> Self:
        if self.lamp_id is None and self.signal is None:
            raise ValueError("an observation needs lamp_id or signal")
        return self


class EulerDeg(RequestModel):
    """``R_wc = Rz(yaw) · Ry(pitch) · Rx(roll)``, degrees."""

    yaw: float = 0.0
    pitch: float = 0.0
    roll: float = 0.0


class QuaternionOrientation(RequestModel):
    """``R_wc`` as a unit quaternion ``[w, x, y, z]``."""

    quaternion: tuple[float, float, float, float]


class EulerOrientation(RequestModel):
    """``R_wc`` as Euler angles in degrees."""

    euler_deg: EulerDeg


Orientation = QuaternionOrientation | EulerOrientation


class LocateOptions(RequestModel):
    """Overrides of the mode's defaults for ``beacon-linear``."""

    scale_with_height: bool | None = None
    imu_derotation: bool | None = None


class Sigmas(RequestModel):
    """Input uncertainties the covariance is propagated from."""

    pixel_px: float | None = None
    axis_px: float | None = None
    tilt_deg: float | None = None
    yaw_deg: float | None = None
    rss_rel: float | None = None
    receiver_height_m: float | None = None


class _LocateInputs(RequestModel):
    """What both locate endpoints share (everything but the image or the observations)."""

    building_id: str
    camera_id: str | None = None
    camera: Camera | None = None
    orientation: Orientation | None = None
    receiver_height_m: float | None = None
    algorithm: str = "auto"
    mode: Literal["paper", "best"] | None = None
    options: LocateOptions | None = None
    sigmas: Sigmas | None = None
    level: int | None = None

    @model_validator(mode="after")
    def _names_a_camera(self) -> Self:
        if self.camera_id is None and self.camera is None:
            raise ValueError("give camera_id or an inline camera profile")
        return self

    def to_body(self) -> dict[str, Any]:
        body = super().to_body()
        if self.camera is not None:  # an inline camera is a body: no read-only fields
            body["camera"] = self.camera.to_body()
        return body


class LocateRequest(_LocateInputs):
    """Body of ``POST /v1/locate``: features the phone extracted."""

    observations: list[Observation] = Field(min_length=1)


class FrameMeta(_LocateInputs):
    """The ``meta`` part of ``POST /v1/locate/frame``."""

    rss: float | None = None
    lamp_hint: str | None = None
    rolling_axis: Literal["rows", "columns"] | None = None


# --- locate: response -------------------------------------------------------------------------


class FixPosition(ResponseModel):
    """A position fix, in the frame it names (``building:<id>``)."""

    x: float
    y: float
    z: float
    frame: str
    unit: str = "m"


class LevelRef(ResponseModel):
    """The level a fix is on."""

    ordinal: int
    short_name: str


class Accuracy(ResponseModel):
    """Stated accuracy: ``horizontal_m`` is the radius holding the truth with ``confidence``."""

    horizontal_m: float | None
    vertical_m: float | None = None
    confidence: float = 0.95


class Covariance(ResponseModel):
    """Position covariance, m², rows and columns in ``order``."""

    order: list[str] = Field(default_factory=lambda: ["x", "y", "z"])
    matrix: list[list[float]]


class Estimate(ResponseModel):
    """One algorithm's answer (``"algorithm": "all"``)."""

    algorithm: str
    #: Which variant of the method ran: ``paper`` or ``best``.
    mode: str
    #: The lamp a single-lamp estimate used (null for multi-lamp), and every lamp it used.
    lamp_id: str | None = None
    lamp_ids: list[str] = Field(default_factory=list)
    position: FixPosition
    accuracy: Accuracy
    covariance: Covariance | None = None
    heading_deg: float | None = None
    #: ``{"quaternion": [w, x, y, z]}`` when the method determines the whole orientation.
    orientation: dict[str, list[float]] | None = None
    inputs_used: list[str] = Field(default_factory=list)
    quality_flags: list[str] = Field(default_factory=list)


class FailedEstimate(ResponseModel):
    """An algorithm that had its inputs but gave no position, and why."""

    algorithm: str
    lamp_id: str | None = None
    reason: str


class LampMatch(ResponseModel):
    """A lamp the server identified and used."""

    lamp_id: str
    center_px: Pixel
    decode_score: float | None = None
    #: Frame path: nats by which the best reading beat the runner-up; None on /v1/locate or
    #: when no second registered signal competed.
    decode_margin: float | None = None


class LampCandidate(ResponseModel):
    """A lamp an unidentified detection may be, and how much less likely than the best (nats)."""

    lamp_id: str
    log_likelihood_below_best: float


class UnidentifiedLamp(ResponseModel):
    """A detection of the frame that the fix does not use, and why (``reason``)."""

    center_px: Pixel
    reason: str
    signal: dict[str, Any] | None = None
    decode_score: float | None = None
    #: As in :class:`LampMatch`.
    decode_margin: float | None = None
    candidates: list[LampCandidate] = Field(default_factory=list)


class GeoPoint(ResponseModel):
    """WGS84 latitude and longitude (degrees), height above the ellipsoid (metres)."""

    lat: float
    lon: float
    alt: float


class LocateResponse(ResponseModel):
    """Answer of both locate endpoints."""

    position: FixPosition
    #: The position in WGS84, when the building has a georeference.
    geo: GeoPoint | None = None
    algorithm: str
    #: The mode asked for: ``paper`` or ``best``.
    mode: str
    level: LevelRef | None
    heading_deg: float | None
    #: The heading as a compass bearing, clockwise from true north (W3C Geolocation's
    #: ``heading``), when the building is georeferenced and the heading is known.
    bearing_deg: float | None = None
    #: ``{"quaternion": [w, x, y, z]}`` when the chosen method determines the orientation.
    orientation: dict[str, list[float]] | None = None
    accuracy: Accuracy
    covariance: Covariance | None
    estimates: list[Estimate] = Field(default_factory=list)
    failed: list[FailedEstimate] = Field(default_factory=list)
    lamps: list[LampMatch]
    #: What the frame pipeline extracted (frame path), ready to re-submit to ``/v1/locate``.
    features: dict[str, Any] | None = None
    #: Frame path: the detections the fix does not use, each with its reason.
    unidentified: list[UnidentifiedLamp] = Field(default_factory=list)
    quality_flags: list[str] = Field(default_factory=list)
    timing_ms: dict[str, float]
    lamp_db_version: str
    request_id: str


# --- survey workflows -------------------------------------------------------------------------


class TaggedResponse(ResponseModel):
    """A write's answer that carries the written resource's new ``ETag``."""

    #: ``ETag`` of the resource after the write (pass it as ``if_match`` next time).
    etag: str | None = Field(default=None, exclude=True)


class SurveyIssue(ResponseModel):
    """One finding of ``GET …/survey:check``."""

    kind: str
    severity: Literal["error", "warning", "info"]
    lamp_ids: list[str]
    level: int | None = None
    detail: str
    data: dict[str, Any] = Field(default_factory=dict)


class LampAlgorithms(ResponseModel):
    """Which algorithms a lamp's record allows, and what the others lack."""

    lamp_id: str
    available: list[str]
    missing: dict[str, list[str]]


class SurveyCheck(ResponseModel):
    """Result of ``GET /v1/buildings/{id}/survey:check``; ``ok`` means no error-level issue."""

    building_id: str
    ok: bool
    lamps: int
    cameras: list[str]
    counts: dict[str, int]
    issues: list[SurveyIssue]
    algorithms: list[LampAlgorithms]
    parameters: dict[str, Any]
    lamp_db_version: str


class ControlPointResidual(ResponseModel):
    """How far a control point's local position lands from its WGS84 one (metres)."""

    local: dict[str, float]
    wgs84: GeoPoint
    residual_m: dict[str, float]
    error_m: float


class GeoreferenceResult(TaggedResponse):
    """Result of ``PUT /v1/buildings/{id}/georeference`` (residuals for control points)."""

    building_id: str
    georeference: dict[str, Any]
    method: str
    control_points: list[ControlPointResidual] | None = None
    rms_m: float | None = None
    max_m: float | None = None
    version: int
    lamp_db_version: str


class LocalToWgs84(ResponseModel):
    """A local point converted to WGS84, and how far converting it back lands."""

    local: dict[str, float]
    wgs84: GeoPoint
    round_trip_m: float


class Wgs84ToLocal(ResponseModel):
    """A WGS84 point converted to local metres, and how far converting it back lands."""

    wgs84: GeoPoint
    local: dict[str, float]
    round_trip_m: float


class GeoreferenceTestResult(ResponseModel):
    """Result of ``POST /v1/buildings/{id}/georeference:test``."""

    georeference: dict[str, Any]
    local_to_wgs84: list[LocalToWgs84]
    wgs84_to_local: list[Wgs84ToLocal]
    max_round_trip_m: float


class ErrorStats(ResponseModel):
    median: float
    p90: float
    rms: float
    max: float


class RssFitStats(ResponseModel):
    """How a fitted RSS model holds a set of rows; ``distance_error_m`` is the error of the
    range each row's RSS implies at its true angles."""

    rows: int
    rms_residual_log: float
    distance_error_m: ErrorStats
    relative_distance_error: ErrorStats
    per_row: list[RssFitRow] | None = None


class RssFitRow(ResponseModel):
    """One row of a fit: its RSS, the model's, and the ranges they imply."""

    index: int
    rss: float
    predicted_rss: float
    residual_log: float
    distance_m: float
    distance_rss_m: float
    distance_error_m: float


class RssParameter(ResponseModel):
    """A fitted (or fixed) parameter of the RSS model, with its standard error."""

    value: float
    stderr: float | None = None
    fixed: bool = False


class RssFitReport(TaggedResponse):
    """Result of ``POST …/lamps/{lamp_id}/rss-model:fit``."""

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


class BoardView(ResponseModel):
    """One view of an intrinsics calibration: whether the board was found, how it fits."""

    index: int
    filename: str | None = None
    found: bool
    corners: int = 0
    rms_px: float | None = None
    tilt_deg: float | None = None
    tilt_direction_deg: float | None = None
    reason: str | None = None


class IntrinsicsCalibration(TaggedResponse):
    """Result of ``POST /v1/cameras/{id}/intrinsics:calibrate``."""

    camera_id: str
    fx: float
    fy: float
    cx: float
    cy: float
    distortion: list[float]
    reprojection_error_px: float
    views_used: int
    views: list[BoardView]
    coverage: float
    max_tilt_deg: float
    tilt_direction_spread_deg: float
    stddev_px: dict[str, float]
    previous: dict[str, Any]
    applied: bool
    version: int
    width: int
    height: int
    calibrated_at: datetime


class RowTimeLamp(ResponseModel):
    """One lamp of one frame in a row-time calibration (``reason``: why it was left out)."""

    frame: int
    center_px: list[float]
    decode_score: float
    measured_frequency_hz: float | None = None
    registered_frequency_hz: float | None = None
    ratio: float | None = None
    row_time_s: float | None = None
    periods: float | None = None
    span_rows: float | None = None
    weight: float = 0.0
    used: bool = False
    reason: str | None = None


class RowTimeFrame(ResponseModel):
    """One frame of a row-time calibration: its size, whether it was stored turned by 90°,
    and how many of its lamps were found, decoded and used."""

    index: int
    filename: str | None = None
    width: int
    height: int
    turned: bool
    lamps_found: int
    lamps_decoded: int
    lamps_used: int
    median_ratio: float | None = None


class RowTimeCalibration(TaggedResponse):
    """Result of ``POST /v1/cameras/{id}/row-time:calibrate``."""

    camera_id: str
    row_time_s: float
    standard_error_s: float
    relative_standard_error: float
    spread_standard_error_s: float | None
    resolution_floor_s: float
    initial_row_time_s: float
    relative_change: float
    frequencies_hz: list[float]
    max_error: float
    lamps_used: int
    frames_used: int
    lamps: list[RowTimeLamp]
    frames: list[RowTimeFrame]
    previous: dict[str, Any]
    applied: bool
    version: int
    calibrated_at: datetime


# --- tracks (docs/tracking.md#api-scope-locate) ---------------------------------------------------


class TrackObservation(Observation):
    """A lamp observation of a track epoch: an :class:`Observation` with its time (s, the
    phone's clock) and the IMU orientation of its frame."""

    t: float
    orientation: Orientation
    sigmas: Sigmas | None = None


class ImuSamples(RequestModel):
    """Raw IMU samples in device axes, one row per sample, times strictly increasing:
    accelerometer (m/s², specific force) and gyroscope (rad/s)."""

    t: list[float] = Field(min_length=1)
    accel: list[Vector3] = Field(min_length=1)
    gyro: list[Vector3] = Field(min_length=1)


class StepEvent(RequestModel):
    """A step the phone detected itself, with its heading (degrees, world frame) and length
    when it has them."""

    t: float
    heading_deg: float | None = None
    heading_sigma_deg: float | None = None
    length_m: float | None = None
    length_sigma_m: float | None = None


class BarometerReading(RequestModel):
    """One barometer reading, pascals, and its noise (one sigma; the server's default 1.5)."""

    t: float
    pressure_pa: float
    sigma_pa: float | None = None


class TrackEpoch(RequestModel):
    """Body of ``POST /v1/tracks/{id}/epochs``: one ordered batch; ``sequence`` is the
    previous epoch's plus one."""

    sequence: int
    observations: list[TrackObservation] = Field(default_factory=list)
    imu: ImuSamples | None = None
    steps: list[StepEvent] = Field(default_factory=list)
    barometer: list[BarometerReading] = Field(default_factory=list)

    def to_body(self) -> dict[str, Any]:
        """JSON-ready body without absent fields and empty lists."""
        return {k: v for k, v in super().to_body().items() if v != []}


class TrackFrame(RequestModel):
    """One camera frame of an epoch (``POST /v1/tracks/{id}/epochs:frames``): its time, the
    IMU orientation, and the frame path's options of ``/v1/locate/frame``."""

    t: float
    orientation: Orientation
    sigmas: Sigmas | None = None
    lamp_hint: str | None = None
    rolling_axis: Literal["rows", "columns"] | None = None


class TrackLevel(ResponseModel):
    """The level a track is on (from the lamps it used)."""

    ordinal: int
    short_name: str | None = None


class TrackAccuracy(ResponseModel):
    """The radius (m) holding the true horizontal position with ``confidence``."""

    horizontal_m: float
    confidence: float = 0.95


class TrackCovariance(ResponseModel):
    """Position covariance, m², rows and columns in ``order``."""

    order: list[str]
    matrix: list[list[float]]


class TrackState(ResponseModel):
    """The filtered state at ``t``: position, velocity (m/s, ``x``/``y``), heading (degrees,
    counter-clockwise from +x as in docs/conventions.md), level and uncertainty."""

    t: float
    position: FixPosition
    velocity: dict[str, float]
    speed_m_s: float
    heading_deg: float
    heading_sigma_deg: float
    level: TrackLevel | None
    accuracy: TrackAccuracy
    covariance: TrackCovariance
    step_length_m: float


class TrackMeasurement(ResponseModel):
    """What became of one measurement of an epoch: ``used``, or the ``reason`` it was not
    (a gated lamp also gives its Mahalanobis distance² and the gate)."""

    kind: str
    t: float
    used: bool
    lamp_id: str | None = None
    reason: str | None = None
    mahalanobis_d2: float | None = None
    gate_d2: float | None = None


class TrackEpochResult(ResponseModel):
    """Answer of ``POST /v1/tracks/{id}/epochs``: the state at the epoch's last stamp."""

    track_id: str
    sequence: int
    state: TrackState | None
    measurements: list[TrackMeasurement]


class Track(ResponseModel):
    """A track: its building, camera profile, last applied ``sequence`` and current state."""

    track_id: str
    building_id: str
    camera_id: str
    sequence: int
    created_at: datetime
    expires_at: datetime
    state: TrackState | None


class TrajectoryPoint(ResponseModel):
    """One node of a trajectory with its 95 % horizontal radius."""

    t: float
    position: FixPosition
    horizontal_m: float


class TrackDetail(Track):
    """Answer of ``GET /v1/tracks/{id}``: the track and its trajectory, filtered (causal)
    and smoothed (fixed-interval, over the stored epochs)."""

    filtered: list[TrajectoryPoint]
    smoothed: list[TrajectoryPoint]


class DeviceErased(ResponseModel):
    """Answer of ``DELETE /v1/devices/{id}/fixes``: the fix log rows (``deleted``) and the
    tracks (``tracks_deleted``) of the device that were deleted."""

    device_id: str
    deleted: int
    tracks_deleted: int = 0
