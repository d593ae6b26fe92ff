"""Tracking between lamps: an EKF with pedestrian dead reckoning and tight lamp measurements.

Pure numpy/scipy (no web, database or settings imports). See ``docs/tracking.md``.
"""

from .ekf import EpochResult, FilterConfig, TrackFilter, estimate_of
from .measurement import MeasurementError, linearise
from .pdr import DetectorState, StepDetector, process_batch
from .smoother import rts_smooth
from .types import (
    N_STATE,
    STATE_NAMES,
    BarometerReading,
    ImuBatch,
    LampMeasurement,
    MeasurementOutcome,
    MotionNoise,
    Node,
    StepEvent,
    TrackEstimate,
)

__all__ = [
    "N_STATE",
    "STATE_NAMES",
    "BarometerReading",
    "DetectorState",
    "EpochResult",
    "FilterConfig",
    "ImuBatch",
    "LampMeasurement",
    "MeasurementError",
    "MeasurementOutcome",
    "MotionNoise",
    "Node",
    "StepDetector",
    "StepEvent",
    "TrackEstimate",
    "TrackFilter",
    "estimate_of",
    "linearise",
    "process_batch",
    "rts_smooth",
]
