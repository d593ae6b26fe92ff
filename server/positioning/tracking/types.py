"""Inputs, noise parameters and results of the tracking filter (plain frozen dataclasses).

State vector (index constants below): camera optical centre ``x, y, z`` (world, metres), the
phone's yaw ``psi`` (rad, the ``R_wc`` yaw of docs/conventions.md#orientation, which is also the
walking direction of a phone held in front of the walker, up to the offset ``delta``), the gyro's
bias about the world vertical ``b_g`` (rad/s), the step length ``L`` (m) at the reference cadence,
``delta`` (rad), the walking direction minus the phone's yaw (how the hand holds the phone), and
``b_h`` (m), the barometric altitude minus the camera height (the unknown sea-level pressure of the
day and its drift, see :mod:`.barometer`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..types import CameraIntrinsics, FloatArray, InputSigmas

IX, IY, IZ, IPSI, IBG, IL, IDL, IBH = range(8)
N_STATE = 8
STATE_NAMES = (
    "x", "y", "z", "heading", "gyro_bias", "step_length", "walk_offset", "baro_offset",
)  # fmt: skip


@dataclass(frozen=True)
class MotionNoise:
    """Pedestrian dead-reckoning and IMU noise (one sigma; rates per square-root second).

    Parameters
    ----------
    gyro_arw : float
        Angle random walk of the vertical rate, rad/sqrt(s) (white rate noise).
    gyro_bias_walk : float
        Random walk of the gyro bias, rad/s/sqrt(s).
    gyro_bias_sigma0 : float
        Prior sigma of the gyro bias, rad/s (a phone's factory-calibrated gyro).
    gyro_scale_rel : float
        Relative scale-factor error of an integrated turn (turns grow the heading variance).
    heading_walk_no_gyro : float
        Heading random walk while no gyro samples arrive, rad/sqrt(s).
    step_length0, step_length_sigma0 : float
        Prior step length at the reference cadence and its sigma, metres.
    cadence_ref_hz, cadence_slope : float
        Step length model ``L (1 - slope + slope f / f_ref)`` at cadence ``f``: people take
        longer steps when they step faster (a linear cadence model, cf. Weinberg-type PDR
        models); ``slope = 0`` is a constant length.
    step_length_walk : float
        Random walk of the step length per step, metres.
    step_along : float
        Step-to-step length variability, metres per step.
    step_cross_rad : float
        Walking direction versus the phone's yaw and offset per step (white), rad.
    walk_offset_sigma0, walk_offset_walk : float
        Prior sigma of the walking-direction offset (rad) and its random walk (rad/sqrt(s)).
    step_miss_rate : float
        Probability of a missed, false or short (starting, stopping) step; adds ``rate * L^2``
        along the track. 0.06 was chosen on walk seeds 1-4 (coverage), see docs/tracking.md.
    transient_steps, transient_along_rel : int, float
        The first ``transient_steps`` steps of a walk (after a stop or a gap) are shorter than
        the cadence model says (the walker sets off); each adds ``(rel * L)^2`` along the
        track. ``0`` is off; 3 and 0.5 were chosen on office walk seeds 1-6 (coverage), see
        docs/tracking.md#measured-2026-12-20.
    stopping_steps : int
        A walker brakes with as many short steps as he sets off with: when the detector
        confirms a stop, the last ``stopping_steps`` steps add ``(transient_along_rel * L)^2``
        each along the track (the starting steps' figure, not tuned again). ``0`` is off.
    position_walk : float
        Horizontal motion no step explains (sway, shuffling), m/sqrt(s).
    height_walk : float
        Random walk of the camera height, m/sqrt(s).
    baro_offset_walk : float
        Random walk of the barometric offset ``b_h``, m/sqrt(s): weather (about 1 hPa in 3 h,
        8 m) and ventilation (2 Pa wandering over a minute is about 0.03 m/sqrt(s)).
    level_change_after, level_change_span_s : int, float
        A vertical move (stairs, a lift): after this many consecutive barometer readings
        beyond the gate, over at least this span, the height restarts from the barometer.
    """

    gyro_arw: float = 0.005
    gyro_bias_walk: float = 2e-4
    gyro_bias_sigma0: float = math.radians(0.5)
    gyro_scale_rel: float = 0.02
    heading_walk_no_gyro: float = 0.2
    step_length0: float = 0.7
    step_length_sigma0: float = 0.15
    cadence_ref_hz: float = 1.8
    cadence_slope: float = 1.0
    step_length_walk: float = 0.01
    step_along: float = 0.05
    step_cross_rad: float = math.radians(2.0)
    walk_offset_sigma0: float = math.radians(5.0)
    walk_offset_walk: float = math.radians(0.8)
    step_miss_rate: float = 0.06
    transient_steps: int = 3
    transient_along_rel: float = 0.5
    stopping_steps: int = 3
    position_walk: float = 0.01
    height_walk: float = 0.02
    baro_offset_walk: float = 0.03
    level_change_after: int = 5
    level_change_span_s: float = 2.0


@dataclass(frozen=True)
class LampMeasurement:
    """One lamp seen in one frame, with the camera orientation the IMU reported for it.

    ``yaw``, ``pitch`` and ``roll`` decompose the reported ``R_wc``
    (docs/conventions.md#orientation, radians).
    ``center_px`` is the measured (undistorted) blob/ellipse centre; ``mean_axis_px`` the mean of
    the ellipse's full axes when an outline was measured.
    """

    t: float
    lamp_id: str
    lamp_position: FloatArray  # (3,) surveyed centre of the luminous disc
    lamp_normal: FloatArray  # (3,) unit normal of the emitting side
    diameter_m: float | None
    center_px: FloatArray  # (2,)
    mean_axis_px: float | None
    yaw: float
    pitch: float
    roll: float
    camera: CameraIntrinsics
    sigmas: InputSigmas = field(default_factory=InputSigmas)
    lamp_sigma_m: float | None = None  # the lamp's survey sigma; None: sigmas.lamp_position_m


@dataclass(frozen=True)
class StepEvent:
    """A step the phone detected itself: time, optional heading and length."""

    t: float
    heading: float | None = None  # rad, the phone's yaw estimate at the step
    heading_sigma: float = math.radians(5.0)
    length_m: float | None = None
    length_sigma_m: float = 0.1


@dataclass(frozen=True)
class BarometerReading:
    """One barometer reading: time (s), static pressure (Pa) and its noise (Pa, one sigma;
    phone barometers resolve about 1-2 Pa, 0.1-0.2 m)."""

    t: float
    pressure_pa: float
    sigma_pa: float = 1.5


@dataclass(frozen=True)
class ImuBatch:
    """Raw inertial samples: times (s), accelerometer (m/s^2) and gyro (rad/s) in device axes.

    The accelerometer measures specific force (``+g`` up at rest), as Android and iOS report it.
    """

    t: FloatArray  # (n,)
    accel: FloatArray  # (n, 3)
    gyro: FloatArray  # (n, 3)


@dataclass(frozen=True)
class MeasurementOutcome:
    """What the filter did with one measurement."""

    kind: str  # "lamp", "heading", "step" or "barometer"
    t: float
    used: bool
    lamp_id: str | None = None
    reason: str | None = None
    mahalanobis_d2: float | None = None
    gate_d2: float | None = None


@dataclass(frozen=True)
class Node:
    """A stored filter epoch: what a fixed-interval smoother needs.

    ``F`` is the Jacobian of the transition from the previous node, ``x_pred``/``P_pred`` the
    prior at this node's time and ``x``/``P`` the posterior after its measurements. ``reset``
    marks a node where the track (re)started, which the smoother does not cross.
    """

    t: float
    F: FloatArray
    x_pred: FloatArray
    P_pred: FloatArray
    x: FloatArray
    P: FloatArray
    walking: bool = False
    reset: bool = False


@dataclass(frozen=True)
class TrackEstimate:
    """The state at one time, in the API's units (metres, radians)."""

    t: float
    position: FloatArray  # (3,)
    covariance: FloatArray  # (3, 3) of x, y, z
    heading: float
    heading_sigma: float
    velocity: FloatArray  # (2,) m/s
    velocity_covariance: FloatArray  # (2, 2)
    step_length: float
    gyro_bias: float
    horizontal_radius_95: float


def as_float_array(a: object) -> FloatArray:
    """``np.asarray(a, float)`` with a precise type."""
    return np.asarray(a, dtype=float)
