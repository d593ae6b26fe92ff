"""The calibrations' domain values: what each workflow takes and what it answers.

A request body becomes one of these through its schema (``server/calibrations/schemas.py``,
``….domain()``); the services take and return them and never see a body; a result becomes
its response model from these fields by name.
"""

from __future__ import annotations

from dataclasses import dataclass
from datetime import datetime
from typing import Any

from server.errors import OneLampError
from server.positioning.types import ChenReference
from server.vision.intrinsics import BoardSpec, Requirements

Point = tuple[float, float, float]
Pixel = tuple[float, float]


class CalibrationRejected(OneLampError):
    status, slug, title = 422, "calibration-rejected", "The views cannot calibrate the camera"


# --------------------------------------------------------------------------- Chen


@dataclass(frozen=True)
class ReferenceSpec:
    """A reference observation as stored: the camera, where it was (``receiver_position``,
    world metres), the lamp's centre and beacon in its image, and the reference it is
    ``rotated_from`` (Chen's third reference: the second turned 90 degrees)."""

    camera_id: str
    receiver_position: Point
    center_px: Pixel
    beacon_px: Pixel
    rotated_from: str | None = None


@dataclass(frozen=True)
class FrameReference:
    """A reference observation uploaded as a frame: a :class:`ReferenceSpec` but for the
    centre and beacon, which the frame pipeline measures."""

    camera_id: str
    receiver_position: Point
    rotated_from: str | None = None

    def measured(self, center_px: Pixel, beacon_px: Pixel) -> ReferenceSpec:
        return ReferenceSpec(
            camera_id=self.camera_id,
            receiver_position=self.receiver_position,
            center_px=center_px,
            beacon_px=beacon_px,
            rotated_from=self.rotated_from,
        )


@dataclass(frozen=True)
class StoredReference:
    """A calibration's reference named by the id of a stored observation."""

    reference_id: str


@dataclass(frozen=True)
class CalibrationRequest:
    """Chen's calibration of ``camera_id`` on one lamp from three references, in the paper's
    order: each given by its features or naming a stored observation."""

    building_id: str
    lamp_id: str
    camera_id: str
    references: tuple[ChenReference | StoredReference, ...]


# --------------------------------------------------------------------------- intrinsics


@dataclass(frozen=True)
class IntrinsicsRequest:
    """A checkerboard (or ChArUco) calibration: the board, the model fitted, what the views
    must offer, and whether the result replaces the profile's intrinsics."""

    board: BoardSpec
    distortion_coefficients: int
    fix_aspect_ratio: bool
    requirements: Requirements
    apply: bool


@dataclass(frozen=True)
class BoardView:
    """One uploaded view: whether the board was found in it, and how it fits."""

    index: int
    filename: str | None
    found: bool
    corners: int
    rms_px: float | None
    tilt_deg: float | None
    tilt_direction_deg: float | None
    reason: str | None


@dataclass(frozen=True)
class IntrinsicsCalibration:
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
    views: list[BoardView]
    coverage: float
    max_tilt_deg: float
    tilt_direction_spread_deg: float
    previous: dict[str, Any]
    applied: bool
    version: int
    calibrated_at: datetime


# --------------------------------------------------------------------------- row time


@dataclass(frozen=True)
class RowTimeRequest:
    """A row-time calibration: the known frequencies (a building's PWM lamps, or a list:
    exactly one), the nominal row time the frames are decoded at (default: the profile's), the
    search range and outlier tolerance, and whether the result replaces the profile's."""

    building_id: str | None
    frequencies_hz: tuple[float, ...] | None
    initial_row_time_s: float | None
    max_error: float | None
    outlier_tolerance: float
    apply: bool


@dataclass(frozen=True)
class RowTimeLamp:
    """One lamp of one frame: what was measured, what it was matched to, whether it counted
    (``reason`` says why not)."""

    frame: int
    center_px: list[float]
    decode_score: float
    measured_frequency_hz: float | None
    registered_frequency_hz: float | None
    ratio: float | None
    row_time_s: float | None
    periods: float | None
    span_rows: float | None
    weight: float
    used: bool
    reason: str | None


@dataclass
class RowTimeFrame:
    """One uploaded frame: its size, whether it was stored turned, and its lamps."""

    index: int
    filename: str | None
    width: int
    height: int
    turned: bool
    lamps_found: int
    lamps_decoded: int
    lamps_used: int = 0
    median_ratio: float | None = None


@dataclass(frozen=True)
class RowTimeResult:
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
