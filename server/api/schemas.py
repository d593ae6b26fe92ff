"""Pydantic request and response bodies of the v1 API (docs/api.md#stable-contract).

Requests forbid unknown fields and non-finite numbers; every number has the range that makes
physical sense. Responses are what the contract names, and may only grow.
"""

from __future__ import annotations

import math
import re
from datetime import UTC
from typing import Annotated, Any, Generic, Literal, TypeVar

from pydantic import (
    AfterValidator,
    AwareDatetime,
    BaseModel,
    ConfigDict,
    Field,
    PlainSerializer,
    StringConstraints,
    field_validator,
    model_validator,
)

from server.cameras.domain import CameraSpec

SLUG = r"^[A-Za-z0-9][A-Za-z0-9._:-]{0,63}$"
Slug = Annotated[str, StringConstraints(pattern=SLUG)]
PositiveFloat = Annotated[float, Field(gt=0)]
NonNegFloat = Annotated[float, Field(ge=0)]
# Coordinates within a building: generous, but bounded so nonsense is caught. Pixels and
# metres are strict numbers: "1" and true are not coordinates (lax floats took both).
Coordinate = Annotated[float, Field(ge=-1e5, le=1e5, strict=True)]
Pixel = Annotated[float, Field(ge=-1e5, le=1e5, strict=True)]
PixelPair = Annotated[list[Pixel], Field(min_length=2, max_length=2)]


def _rounded(places: int) -> PlainSerializer:
    """Serialise a float at a fixed precision (and never as -0.0): answers carry what the fix
    means, not 17 digits of solver noise."""

    def out(value: float) -> float:
        return round(value, places) + 0.0 if math.isfinite(value) else value

    return PlainSerializer(out, return_type=float)


# Answered positions: metres at 0.1 mm; WGS84 degrees at 1e-9 (~0.1 mm on the ground).
MetresOut = Annotated[float, _rounded(4)]
DegreesOut = Annotated[float, _rounded(9)]
# Timestamps must carry a zone; they are kept and shown in UTC.
UtcDatetime = Annotated[AwareDatetime, AfterValidator(lambda d: d.astimezone(UTC))]


class Request(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, str_strip_whitespace=True)

    @field_validator("*", mode="after")
    @classmethod
    def _no_nul(cls, value: Any) -> Any:
        # PostgreSQL cannot store NUL in text and SQLite can: refuse it alike on both.
        if isinstance(value, str) and "\x00" in value:
            raise ValueError("text must not contain NUL characters")
        return value


class Response(BaseModel):
    model_config = ConfigDict(from_attributes=True)


T = TypeVar("T")


class Page(BaseModel, Generic[T]):
    items: list[T]
    total: int


# --------------------------------------------------------------------------- geometry


class Point3(Request):
    x: Coordinate
    y: Coordinate
    z: Coordinate


class Offset2(Request):
    x: Annotated[float, Field(ge=-10, le=10, strict=True)]
    y: Annotated[float, Field(ge=-10, le=10, strict=True)]


def _unit_normal(v: list[float]) -> list[float]:
    n = math.sqrt(sum(c * c for c in v))
    if n < 1e-9:
        raise ValueError("normal must not be the zero vector")
    return [c / n for c in v]


UnitVector = Annotated[
    list[Annotated[float, Field(ge=-1e3, le=1e3)]],
    Field(min_length=3, max_length=3),
    AfterValidator(_unit_normal),
]


# --------------------------------------------------------------------------- signals


ITF_CODE = re.compile(r"^(?:\d\d){1,4}$")


def _itf_code(code: str) -> str:
    if not ITF_CODE.match(code):
        raise ValueError("ITF code must be a decimal string of even length, 2 to 8 digits")
    return code


ItfCode = Annotated[str, AfterValidator(_itf_code)]


# --------------------------------------------------------------------------- cameras
# The fields of a camera profile, shared by the profile's bodies (server/cameras/schemas.py) and
# the locate requests' inline camera, which is why they stay here with the locate bodies.


class PhotodiodeOffset(Request):
    x: Annotated[float, Field(ge=-1, le=1)]
    y: Annotated[float, Field(ge=-1, le=1)]
    z: Annotated[float, Field(ge=-1, le=1)]


class Photodiode(Request):
    """Where the photodiode sits relative to the camera.

    Either ``offset_m`` in the camera frame, or Hou et al.'s eq. 15 description: the camera at
    ``d1_m`` and the photodiode at ``d2_m`` from the receiver centre, at angles ``omega1_deg`` and
    ``omega2_deg`` from the receiver's axis (taken as the camera's +x, in the sensor plane).
    ``normal`` is the photodiode's normal in the camera frame (default: the optical axis).
    """

    offset_m: PhotodiodeOffset | None = None
    d1_m: Annotated[float, Field(ge=0, le=1)] | None = None
    d2_m: Annotated[float, Field(ge=0, le=1)] | None = None
    omega1_deg: Annotated[float, Field(ge=-360, le=360)] | None = None
    omega2_deg: Annotated[float, Field(ge=-360, le=360)] | None = None
    normal: UnitVector | None = None

    @model_validator(mode="after")
    def _one_form(self) -> Photodiode:
        hou = [self.d1_m, self.d2_m, self.omega1_deg, self.omega2_deg]
        if self.offset_m is not None and any(v is not None for v in hou):
            raise ValueError("give either offset_m or d1_m/d2_m/omega1_deg/omega2_deg")
        if any(v is not None for v in hou) and not all(v is not None for v in hou):
            raise ValueError("d1_m, d2_m, omega1_deg and omega2_deg go together")
        return self


class CameraFields(Request):
    width: Annotated[int, Field(gt=0, le=100_000)]
    height: Annotated[int, Field(gt=0, le=100_000)]
    # A focal length is at least a pixel; OpenCV's models have at most 14 coefficients.
    fx: Annotated[float, Field(ge=1, le=1e6)]
    fy: Annotated[float, Field(ge=1, le=1e6)]
    cx: Annotated[float, Field(ge=-1e5, le=1e5)]
    cy: Annotated[float, Field(ge=-1e5, le=1e5)]
    distortion: Annotated[list[Annotated[float, Field(ge=-1e3, le=1e3)]], Field(max_length=14)] = (
        Field(default_factory=list)
    )
    row_time_s: Annotated[float, Field(gt=0, le=1)] | None = None
    exposure_s: Annotated[float, Field(gt=0, le=10)] | None = None
    rolling_axis: Literal["rows", "columns"] = "rows"
    photodiode: Photodiode | None = None

    @field_validator("distortion")
    @classmethod
    def _distortion_len(cls, v: list[float]) -> list[float]:
        if len(v) not in (0, 4, 5, 8):
            raise ValueError("distortion takes 0, 4, 5 or 8 OpenCV coefficients")
        return v

    def spec(self) -> CameraSpec:
        """The profile's columns as the domain takes them (the photodiode's set fields)."""
        fields = self.model_dump(exclude={"camera_id", "photodiode"})
        fields["distortion"] = tuple(self.distortion)
        photodiode = self.photodiode.model_dump(exclude_none=True) if self.photodiode else None
        return CameraSpec(**fields, photodiode=photodiode)


class InlineCamera(CameraFields):
    camera_id: Slug | None = None


# --------------------------------------------------------------------------- locate


class EulerDeg(Request):
    yaw: Annotated[float, Field(ge=-720, le=720)]
    pitch: Annotated[float, Field(ge=-720, le=720)]
    roll: Annotated[float, Field(ge=-720, le=720)]


def _unit_quaternion(q: list[float]) -> list[float]:
    n = math.sqrt(sum(c * c for c in q))
    if abs(n - 1.0) > 1e-3:
        raise ValueError(f"quaternion must be a unit quaternion [w, x, y, z] (norm {n:.6g})")
    return [c / n for c in q]


class Orientation(Request):
    """``R_wc`` as a unit quaternion ``[w, x, y, z]`` or Euler angles
    (docs/conventions.md#orientation)."""

    quaternion: (
        Annotated[
            list[Annotated[float, Field(ge=-1.001, le=1.001)]],
            Field(min_length=4, max_length=4),
            AfterValidator(_unit_quaternion),
        ]
        | None
    ) = None
    euler_deg: EulerDeg | None = None

    @model_validator(mode="after")
    def _exactly_one(self) -> Orientation:
        if (self.quaternion is None) == (self.euler_deg is None):
            raise ValueError("give exactly one of quaternion or euler_deg")
        return self


class PwmSignal(Request):
    scheme: Literal["pwm"]
    frequency_hz: Annotated[float, Field(gt=0, le=1e6)]
    duty: Annotated[float, Field(gt=0, lt=1)] | None = None


class ItfSignal(Request):
    scheme: Literal["itf"]
    code: ItfCode


Signal = Annotated[PwmSignal | ItfSignal, Field(discriminator="scheme")]


# An outline below half a pixel across cannot be measured (and 1e-100 px divided by zero).
MIN_AXIS_PX = 0.5


class EllipseIn(Request):
    center_px: PixelPair
    major_px: Annotated[float, Field(ge=MIN_AXIS_PX, le=1e5, strict=True)]
    minor_px: Annotated[float, Field(ge=MIN_AXIS_PX, le=1e5, strict=True)]
    angle_deg: Annotated[float, Field(ge=-360, le=360, strict=True)] = 0.0

    @model_validator(mode="after")
    def _axes(self) -> EllipseIn:
        if self.minor_px > self.major_px:
            raise ValueError("minor_px must not exceed major_px")
        return self


class ObservationIn(Request):
    lamp_id: Slug | None = None
    signal: Signal | None = None
    center_px: PixelPair
    ellipse: EllipseIn | None = None
    beacon_px: PixelPair | None = None
    rss: Annotated[float, Field(gt=0, le=1e12)] | None = None
    decode_score: Annotated[float, Field(ge=0, le=1)] | None = None
    center_sigma_px: (
        Annotated[
            float,
            Field(
                gt=0,
                le=1e4,
                strict=True,
                description=(
                    "This centre's own one-sigma, pixels, when it is less certain than "
                    "sigmas.pixel_px (a lamp cut by the frame's edge); the larger of the two "
                    "is used."
                ),
            ),
        ]
        | None
    ) = None

    @model_validator(mode="after")
    def _identity(self) -> ObservationIn:
        if self.lamp_id is None and self.signal is None:
            raise ValueError("an observation names its lamp by lamp_id or by a decoded signal")
        return self


class LocateOptions(Request):
    scale_with_height: bool | None = None
    imu_derotation: bool | None = None


class Sigmas(Request):
    pixel_px: Annotated[float, Field(ge=0, le=1e3)] | None = None
    axis_px: Annotated[float, Field(ge=0, le=1e3)] | None = None
    tilt_deg: Annotated[float, Field(ge=0, le=90)] | None = None
    yaw_deg: Annotated[float, Field(ge=0, le=180)] | None = None
    rss_rel: Annotated[float, Field(ge=0, le=10)] | None = None
    receiver_height_m: Annotated[float, Field(ge=0, le=100)] | None = None


AlgorithmName = Literal[
    "auto",
    "all",
    "beacon-linear",
    "ellipse-pinhole",
    "rss-aoa",
    "conic-pose",
    "fused-range",
    "multi-lamp",
]


class LocateCommon(Request):
    building_id: Slug
    camera_id: Slug | None = None
    camera: InlineCamera | None = None
    orientation: Orientation | None = None
    receiver_height_m: Annotated[float, Field(ge=-1e3, le=1e4, strict=True)] | None = None
    algorithm: AlgorithmName = "auto"
    mode: Literal["paper", "best"] = "best"
    options: LocateOptions | None = None
    sigmas: Sigmas | None = None
    level: Annotated[int, Field(ge=-50, le=200)] | None = None

    @model_validator(mode="after")
    def _one_camera(self) -> LocateCommon:
        if (self.camera_id is None) == (self.camera is None):
            raise ValueError("give exactly one of camera_id or camera (an inline profile)")
        return self


class LocateRequest(LocateCommon):
    observations: Annotated[list[ObservationIn], Field(min_length=1, max_length=64)]


class PositionOut(BaseModel):
    x: MetresOut
    y: MetresOut
    z: MetresOut
    frame: str
    unit: Literal["m"] = "m"


class GeoOut(BaseModel):
    """WGS84: degrees, and metres above the WGS84 ellipsoid (through the building's
    georeference)."""

    lat: float
    lon: float
    alt: float


class FixGeoOut(GeoOut):
    """A fix (or a converted point) in WGS84, at the precision of a position (1e-9 degrees,
    0.1 mm)."""

    lat: DegreesOut
    lon: DegreesOut
    alt: MetresOut


class AccuracyOut(BaseModel):
    horizontal_m: float | None
    vertical_m: float | None = None
    confidence: float = 0.95


class CovarianceOut(BaseModel):
    order: list[str] = Field(default_factory=lambda: ["x", "y", "z"])
    matrix: list[list[float]]


class LevelRef(BaseModel):
    ordinal: int
    short_name: str


class EstimateOut(BaseModel):
    algorithm: str
    mode: str
    # The lamp a single-lamp estimate used (null for multi-lamp), and every lamp it used.
    lamp_id: str | None = None
    lamp_ids: list[str] = Field(default_factory=list)
    position: PositionOut
    accuracy: AccuracyOut
    covariance: CovarianceOut | None = None
    heading_deg: float | None = None
    # R_wc when the method determines the whole orientation (multi-lamp, conic-pose).
    orientation: dict[str, list[float]] | None = None
    inputs_used: list[str] = Field(default_factory=list)
    quality_flags: list[str] = Field(default_factory=list)


class FailedEstimate(BaseModel):
    algorithm: str
    # The lamp it was tried on ("A+B" for a multi-lamp attempt on lamps A and B).
    lamp_id: str | None = None
    reason: str


class LampUsed(BaseModel):
    lamp_id: str
    center_px: list[float]
    decode_score: float | None = None
    # Frame path: how much likelier the best reading is than the runner-up (nats); null on
    # /v1/locate, or when no second registered signal competed.
    decode_margin: float | None = None


class LampCandidate(BaseModel):
    lamp_id: str
    # How much less likely than the detection's best reading this lamp's signal is (nats).
    log_likelihood_below_best: float


class UnidentifiedLamp(BaseModel):
    """A lamp the frame shows that the fix does not use, and why: ``not-identified``,
    ``ambiguous`` (two registered signals explain the stripes about equally),
    ``stripes-unclear``, ``unregistered-signal``, ``duplicate-of:<lamp>`` (a second image of
    a lamp already used: reflection, halo), ``not-on-a-lamp`` (no plausible lamp is there
    from the solved pose), ``inconsistent-with-pose``, ``unverified`` (too few lamps for a
    pose to check it against), ``signal-shared-by-lamps``."""

    center_px: list[float]
    reason: str
    signal: dict[str, Any] | None = None
    decode_score: float | None = None
    # How much likelier the best reading is than the runner-up (nats); null as in LampUsed.
    decode_margin: float | None = None
    candidates: list[LampCandidate] = Field(default_factory=list)


class LocateResponse(BaseModel):
    position: PositionOut
    # The position in WGS84 when the building has a georeference, else null.
    geo: FixGeoOut | None = None
    level: LevelRef | None
    # Counter-clockwise from the building's +x axis (the convention of euler_deg.yaw).
    heading_deg: float | None
    # The same direction as a compass bearing, clockwise from true north (W3C Geolocation's
    # heading); only when the building is georeferenced and the heading is known.
    bearing_deg: float | None = None
    orientation: dict[str, list[float]] | None = None
    accuracy: AccuracyOut
    covariance: CovarianceOut | None
    algorithm: str
    mode: str
    estimates: list[EstimateOut] = Field(default_factory=list)
    failed: list[FailedEstimate] = Field(default_factory=list)
    lamps: list[LampUsed]
    features: dict[str, Any] | None = None
    # Frame path: detections left out of the fix, each with its reason (empty otherwise).
    unidentified: list[UnidentifiedLamp] = Field(default_factory=list)
    quality_flags: list[str] = Field(default_factory=list)
    timing_ms: dict[str, float]
    lamp_db_version: str
    request_id: str


class FrameMeta(LocateCommon):
    """The ``meta`` part of ``POST /v1/locate/frame``: a locate request without observations."""

    rss: Annotated[float, Field(gt=0, le=1e12)] | None = None
    lamp_hint: Slug | None = None
    rolling_axis: Literal["rows", "columns"] | None = None
