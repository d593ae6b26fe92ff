"""Request and response bodies of the calibrations (docs/api.md#references-and-calibrations): Chen's
reference observations and calibrations, a camera's intrinsics from views of a board, its
rolling-shutter row time from frames of PWM lamps.

Same rules as :mod:`server.api.schemas`: requests forbid unknown fields and non-finite
numbers, every number has a physical range, every list a bound. A request becomes the
domain's value (``server/calibrations/domain.py``) through its ``spec()`` / ``request()`` /
``reference()``; a row or a result becomes its response model here (``….of``, or the
result's fields by name).
"""

from __future__ import annotations

from datetime import datetime
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import BaseModel, Field, StringConstraints, model_validator

from server.api.schemas import PixelPair, Point3, Request, Response, Slug
from server.calibrations.domain import (
    CalibrationRequest,
    FrameReference,
    IntrinsicsRequest,
    ReferenceSpec,
    RowTimeRequest,
    StoredReference,
)
from server.db.models import Calibration, ReferenceObservation
from server.positioning.types import ChenReference
from server.vision.intrinsics import BoardSpec, Requirements

# --------------------------------------------------------------------------- Chen


class ReferenceFeatures(Request):
    receiver_position: Point3
    center_px: PixelPair
    beacon_px: PixelPair

    def chen(self) -> ChenReference:
        """The features as Chen's calibration takes them."""
        p = self.receiver_position
        return ChenReference(
            receiver_position=np.array([p.x, p.y, p.z]),
            center_px=np.array(self.center_px, dtype=float),
            beacon_px=np.array(self.beacon_px, dtype=float),
        )


class ReferenceById(Request):
    reference_id: Annotated[str, StringConstraints(min_length=1, max_length=40)]

    def chen(self) -> StoredReference:
        return StoredReference(self.reference_id)


class ReferenceCreate(ReferenceFeatures):
    camera_id: Slug
    rotated_from: Annotated[str, StringConstraints(min_length=1, max_length=40)] | None = None

    def spec(self) -> ReferenceSpec:
        """The reference as the service stores it."""
        p = self.receiver_position
        return ReferenceSpec(
            camera_id=self.camera_id,
            receiver_position=(p.x, p.y, p.z),
            center_px=(self.center_px[0], self.center_px[1]),
            beacon_px=(self.beacon_px[0], self.beacon_px[1]),
            rotated_from=self.rotated_from,
        )


class ReferenceOut(Response):
    reference_id: str
    building_id: str
    lamp_id: str
    camera_id: str
    receiver_position: dict[str, float]
    center_px: list[float]
    beacon_px: list[float]
    rotated_from: str | None
    created_at: datetime

    @classmethod
    def of(cls, r: ReferenceObservation, building_id: str) -> ReferenceOut:
        return cls(
            reference_id=r.reference_id,
            building_id=building_id,
            lamp_id=r.lamp.lamp_id,
            camera_id=r.camera.camera_id,
            receiver_position={"x": r.receiver_x, "y": r.receiver_y, "z": r.receiver_z},
            center_px=[r.center_u, r.center_v],
            beacon_px=[r.beacon_u, r.beacon_v],
            rotated_from=r.rotated_from.reference_id if r.rotated_from else None,
            created_at=r.created_at,
        )


class CalibrationCreate(Request):
    building_id: Slug
    lamp_id: Slug
    camera_id: Slug
    references: Annotated[
        list[ReferenceFeatures | ReferenceById], Field(min_length=3, max_length=3)
    ]

    def request(self) -> CalibrationRequest:
        return CalibrationRequest(
            building_id=self.building_id,
            lamp_id=self.lamp_id,
            camera_id=self.camera_id,
            references=tuple(r.chen() for r in self.references),
        )


class CalibrationOut(Response):
    calibration_id: str
    building_id: str
    lamp_id: str
    camera_id: str
    optical_center_px: list[float]
    k: list[float]
    b: list[float]
    vertical_distance_m: float
    residuals: dict[str, Any]
    principal_point_offset_px: list[float]
    effective_focal_px: float
    created_at: datetime

    @classmethod
    def of(cls, cal: Calibration, building_id: str) -> CalibrationOut:
        cam = cal.camera
        return cls(
            calibration_id=cal.calibration_id,
            building_id=building_id,
            lamp_id=cal.lamp.lamp_id,
            camera_id=cam.camera_id,
            optical_center_px=[cal.optical_center_x, cal.optical_center_y],
            k=[cal.k1, cal.k2],
            b=[cal.b1, cal.b2],
            vertical_distance_m=cal.vertical_distance_m,
            residuals=dict(cal.residuals or {}),
            principal_point_offset_px=[
                cal.optical_center_x - cam.cx,
                cal.optical_center_y - cam.cy,
            ],
            effective_focal_px=cal.focal_eff_px or _focal_from_scale(cal),
            created_at=cal.created_at,
        )


def _focal_from_scale(cal: Calibration) -> float:
    """A level camera's map has ``|k| = H / f``, so ``f_eff = H / mean |k|``."""
    if not (cal.k1 and cal.k2):
        return 0.0
    return 2.0 * cal.vertical_distance_m / (abs(cal.k1) + abs(cal.k2))


# --------------------------------------------------------------------------- intrinsics

ArucoDictionary = Literal[
    "DICT_4X4_50",
    "DICT_4X4_100",
    "DICT_4X4_250",
    "DICT_5X5_50",
    "DICT_5X5_100",
    "DICT_5X5_250",
    "DICT_6X6_50",
    "DICT_6X6_100",
    "DICT_6X6_250",
    "DICT_ARUCO_ORIGINAL",
]


class IntrinsicsMeta(Request):
    """The ``meta`` part of an intrinsics calibration upload.

    ``columns`` x ``rows`` are the chessboard's *inner corners*, or the ChArUco board's
    *squares*. The requirements (``min_*``, ``max_rms_px``) may be tightened or, within
    bounds, relaxed.
    """

    pattern: Literal["chessboard", "charuco"] = "chessboard"
    columns: Annotated[int, Field(ge=3, le=50)]
    rows: Annotated[int, Field(ge=3, le=50)]
    square_size_m: Annotated[float, Field(gt=0, le=1)]
    marker_size_m: Annotated[float, Field(gt=0, le=1)] | None = None
    dictionary: ArucoDictionary = "DICT_5X5_100"
    distortion_coefficients: Literal[0, 4, 5, 8] = 5
    fix_aspect_ratio: bool = False
    min_views: Annotated[int, Field(ge=3, le=100)] = 5
    min_coverage: Annotated[float, Field(ge=0.05, le=1)] = 0.3
    min_tilt_deg: Annotated[float, Field(ge=5, le=80)] = 15.0
    min_tilt_direction_spread_deg: Annotated[float, Field(ge=0, le=90)] = 30.0
    max_rms_px: Annotated[float, Field(gt=0, le=100)] = 2.0
    apply: bool = True

    @model_validator(mode="after")
    def _board(self) -> IntrinsicsMeta:
        if self.pattern == "charuco":
            if self.marker_size_m is None:
                raise ValueError("a ChArUco board needs marker_size_m")
            if self.marker_size_m >= self.square_size_m:
                raise ValueError("marker_size_m must be smaller than square_size_m")
        elif self.marker_size_m is not None:
            raise ValueError("marker_size_m belongs to ChArUco boards")
        return self

    def request(self) -> IntrinsicsRequest:
        return IntrinsicsRequest(
            board=BoardSpec(
                pattern=self.pattern,
                columns=self.columns,
                rows=self.rows,
                square_size_m=self.square_size_m,
                marker_size_m=self.marker_size_m,
                dictionary=self.dictionary,
            ),
            distortion_coefficients=self.distortion_coefficients,
            fix_aspect_ratio=self.fix_aspect_ratio,
            requirements=Requirements(
                min_views=self.min_views,
                min_coverage=self.min_coverage,
                min_max_tilt_deg=self.min_tilt_deg,
                min_tilt_direction_spread_deg=self.min_tilt_direction_spread_deg,
                max_rms_px=self.max_rms_px,
            ),
            apply=self.apply,
        )


class CalibrationView(BaseModel):
    index: int
    filename: str | None = None
    found: bool
    corners: int = 0
    rms_px: float | None = None
    tilt_deg: float | None = None
    tilt_direction_deg: float | None = None
    reason: str | None = None


class IntrinsicsOut(BaseModel):
    camera_id: str
    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    distortion: list[float]
    reprojection_error_px: float
    stddev_px: dict[str, float]
    views_used: int
    views: list[CalibrationView]
    coverage: float
    max_tilt_deg: float
    tilt_direction_spread_deg: float
    previous: dict[str, Any]
    applied: bool
    version: int
    calibrated_at: datetime


# --------------------------------------------------------------------------- row time

MAX_FREQUENCIES = 64

Frequency = Annotated[float, Field(ge=1, le=1e6)]


class RowTimeMeta(Request):
    """The ``meta`` part of ``POST /v1/cameras/{camera_id}/row-time:calibrate``.

    The known lamp frequencies come from ``building_id`` (its PWM lamps' registered
    ``frequency_hz``) or from an explicit ``frequencies_hz`` list: one of the two.
    ``initial_row_time_s`` is the nominal row time the frames are decoded at (default: the
    profile's ``row_time_s``). ``max_error`` bounds the relative error of that nominal value the
    search allows for (default: the largest the registered frequencies can tell apart, at
    most 0.2); ``outlier_tolerance`` is how far a lamp's ratio may stray from its frame's (and
    all frames') median before it is left out. ``"apply": false`` is a dry run.
    """

    building_id: Slug | None = None
    frequencies_hz: (
        Annotated[list[Frequency], Field(min_length=1, max_length=MAX_FREQUENCIES)] | None
    ) = None
    initial_row_time_s: Annotated[float, Field(ge=1e-8, le=0.01)] | None = None
    max_error: Annotated[float, Field(gt=0, le=1.0)] | None = None
    outlier_tolerance: Annotated[float, Field(ge=0.002, le=0.2)] = 0.03
    apply: bool = True

    @model_validator(mode="after")
    def _one_source(self) -> RowTimeMeta:
        if (self.building_id is None) == (self.frequencies_hz is None):
            raise ValueError("give building_id or frequencies_hz (exactly one)")
        return self

    def request(self) -> RowTimeRequest:
        freqs = None if self.frequencies_hz is None else tuple(self.frequencies_hz)
        return RowTimeRequest(
            building_id=self.building_id,
            frequencies_hz=freqs,
            initial_row_time_s=self.initial_row_time_s,
            max_error=self.max_error,
            outlier_tolerance=self.outlier_tolerance,
            apply=self.apply,
        )


class RowTimeLamp(BaseModel):
    """One lamp of one frame: what was measured, what it was matched to, whether it counted.

    ``center_px`` is in the profile's sensor frame (a frame stored turned by 90° is turned
    back first). ``reason`` says why an unused lamp was left out: ``no-signal`` (no PWM signal
    read), ``out-of-range`` (no registered frequency within ``max_error``), ``frame-outlier``
    (its ratio strays from its frame's median), ``outlier`` (from all frames' median).
    """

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


class RowTimeFrame(BaseModel):
    index: int
    filename: str | None = None
    width: int
    height: int
    turned: bool
    lamps_found: int
    lamps_decoded: int
    lamps_used: int
    median_ratio: float | None = None


class RowTimeOut(BaseModel):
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


class ReferenceFrameMeta(Request):
    """The ``meta`` part of a reference uploaded as a frame (multipart ``image`` + ``meta``):
    the JSON reference body without ``center_px`` and ``beacon_px``, which the frame pipeline
    measures."""

    camera_id: Slug
    receiver_position: Point3
    rotated_from: Annotated[str, StringConstraints(min_length=1, max_length=40)] | None = None

    def reference(self) -> FrameReference:
        p = self.receiver_position
        return FrameReference(self.camera_id, (p.x, p.y, p.z), self.rotated_from)
