"""Request and response bodies of ``/v1/tracks`` (extends the contract of docs/api.md)."""

from __future__ import annotations

from datetime import datetime
from typing import Annotated, Literal

from pydantic import BaseModel, Field, model_validator

from server.api.schemas import ObservationIn, Orientation, Request, Sigmas, Slug
from server.services.fixlog import DEVICE_ID_PATTERN

# Seconds on the phone's clock; any origin, one per track.
Stamp = Annotated[float, Field(ge=-1e9, le=1e9, strict=False)]
Vec3 = Annotated[list[Annotated[float, Field(ge=-1e4, le=1e4)]], Field(min_length=3, max_length=3)]
MAX_IMU_SAMPLES = 4000
MAX_TRACK_OBSERVATIONS = 64
MAX_STEPS = 64
# Frames per epoch: a 0.5 s epoch at the 10 Hz the walking scenario's camera reaches at most.
MAX_EPOCH_FRAMES = 8


class TrackCreate(Request):
    building_id: Slug
    camera_id: Slug
    # The X-Device-ID of the locate routes: the same id erases both (docs/tracking.md#retention).
    device_id: Annotated[str, Field(pattern=DEVICE_ID_PATTERN)] | None = None


class TrackObservation(ObservationIn):
    """A ``/v1/locate`` observation with its time and the IMU orientation of its frame."""

    t: Stamp
    orientation: Orientation
    sigmas: Sigmas | None = None


class ImuSamples(Request):
    """Raw samples in device axes: times (s), accelerometer (m/s^2, specific force) and
    gyroscope (rad/s), one row per sample, times strictly increasing."""

    t: Annotated[list[Stamp], Field(min_length=1, max_length=MAX_IMU_SAMPLES)]
    accel: Annotated[list[Vec3], Field(min_length=1, max_length=MAX_IMU_SAMPLES)]
    gyro: Annotated[list[Vec3], Field(min_length=1, max_length=MAX_IMU_SAMPLES)]

    @model_validator(mode="after")
    def _shape(self) -> ImuSamples:
        if not len(self.t) == len(self.accel) == len(self.gyro):
            raise ValueError("t, accel and gyro must have one row per sample")
        if any(b <= a for a, b in zip(self.t, self.t[1:], strict=False)):
            raise ValueError("IMU sample times must increase strictly")
        return self


class StepIn(Request):
    """A step the phone detected itself, with its heading estimate and step length if any."""

    t: Stamp
    heading_deg: Annotated[float, Field(ge=-360, le=360)] | None = None
    heading_sigma_deg: Annotated[float, Field(gt=0, le=180)] = 5.0
    length_m: Annotated[float, Field(gt=0, le=3)] | None = None
    length_sigma_m: Annotated[float, Field(gt=0, le=3)] = 0.1


class BarometerIn(Request):
    """A static pressure reading; its noise (one sigma) defaults to a phone barometer's."""

    t: Stamp
    pressure_pa: Annotated[float, Field(gt=30_000, le=120_000)]
    sigma_pa: Annotated[float, Field(gt=0, le=1_000)] = 1.5


class EpochIn(Request):
    """One ordered batch; ``sequence`` is the previous epoch's plus one."""

    sequence: Annotated[int, Field(ge=1, le=2**31 - 1)]
    observations: Annotated[
        list[TrackObservation], Field(default_factory=list, max_length=MAX_TRACK_OBSERVATIONS)
    ]
    imu: ImuSamples | None = None
    steps: Annotated[list[StepIn], Field(default_factory=list, max_length=MAX_STEPS)]
    barometer: Annotated[list[BarometerIn], Field(default_factory=list, max_length=64)]


class FrameIn(Request):
    """One frame of an epoch with frames: its time and IMU orientation, and the frame path's
    options of ``/v1/locate/frame``; the image is the epoch's ``frame`` part of the same
    index."""

    t: Stamp
    orientation: Orientation
    sigmas: Sigmas | None = None
    lamp_hint: Slug | None = None
    rolling_axis: Literal["rows", "columns"] | None = None


class FramedEpochIn(EpochIn):
    """The ``epoch`` part of ``POST /v1/tracks/{id}/epochs:frames``: an epoch whose lamp
    observations come (also) from frames, one ``frames`` entry per ``frame`` part."""

    frames: Annotated[list[FrameIn], Field(min_length=1, max_length=MAX_EPOCH_FRAMES)]


class Position(BaseModel):
    x: float
    y: float
    z: float
    frame: str
    unit: Literal["m"] = "m"


class Level(BaseModel):
    ordinal: int
    short_name: str | None = None


class Accuracy(BaseModel):
    horizontal_m: float
    confidence: float = 0.95


class Covariance(BaseModel):
    order: list[str]
    matrix: list[list[float]]


class TrackState(BaseModel):
    t: float
    position: Position
    velocity: dict[str, float]
    speed_m_s: float
    heading_deg: float
    heading_sigma_deg: float
    level: Level | None
    accuracy: Accuracy
    covariance: Covariance
    step_length_m: float


class MeasurementOut(BaseModel):
    # "frame": a frame in which no lamp was identified (its reason is the problem's slug).
    kind: Literal["lamp", "heading", "step", "barometer", "frame"]
    t: float
    used: bool
    lamp_id: str | None = None
    reason: str | None = None
    mahalanobis_d2: float | None = None
    gate_d2: float | None = None


class EpochOut(BaseModel):
    track_id: str
    sequence: int
    state: TrackState | None
    measurements: list[MeasurementOut]


class TrackOut(BaseModel):
    track_id: str
    building_id: str
    camera_id: str
    sequence: int
    created_at: datetime
    expires_at: datetime
    state: TrackState | None


class TrajectoryPoint(BaseModel):
    t: float
    position: Position
    horizontal_m: float


class TrackDetail(TrackOut):
    filtered: list[TrajectoryPoint]
    smoothed: list[TrajectoryPoint]
