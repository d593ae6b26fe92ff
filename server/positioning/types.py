"""Plain, frozen inputs and results of the positioning algorithms.

Conventions (docs/conventions.md): world frame in metres, x east, y north, z up; pixel origin at
the top-left pixel's centre, u right, v down; camera frame is OpenCV's (x right, y down, z out of
the lens); ``R_wc`` takes camera-frame vectors to world-frame vectors. Angles are radians here.

Nothing in this package imports the web or database layers: the service converts its records
into these dataclasses.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class CameraIntrinsics:
    """Pinhole intrinsics of the image as it is measured (after any 90° storage turn)."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    distortion: tuple[float, ...] = ()
    # Photodiode position in the camera frame, metres (Hou's receiver offsets, eq. 15).
    pd_offset_c: tuple[float, float, float] = (0.0, 0.0, 0.0)
    # Photodiode normal in the camera frame; None means along the optical axis (+z_c).
    pd_normal_c: tuple[float, float, float] | None = None

    @property
    def K(self) -> FloatArray:
        return np.array(
            [[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]], dtype=float
        )


@dataclass(frozen=True)
class RssModel:
    """A lamp's fitted received-signal-strength model (docs/conventions.md#rss-model-forms).

    ``electrical`` is Hou et al. eq. 6-7, ``P = c cos^{2m} phi cos^2 psi / d^4``.
    ``optical`` is ``RSS = a (m + 1) cos^m phi cos^M psi / d^2``.
    """

    form: Literal["electrical", "optical"]
    lambertian_order: float
    c: float | None = None
    a: float | None = None
    receiver_exponent: float = 1.0
    # Relative RSS error of the model itself (1 sigma), e.g. from its fit's residuals.
    sigma_rel: float | None = None


@dataclass(frozen=True)
class Lamp:
    """A surveyed lamp in the world frame."""

    position: FloatArray  # (3,) centre of the luminous disc
    diameter_m: float | None = None
    normal: FloatArray = field(default_factory=lambda: np.array([0.0, 0.0, -1.0]))
    lambertian_order: float | None = None
    rss_model: RssModel | None = None
    # World offset of the beacon LED from the lamp centre, in the lamp plane (x, y).
    beacon_offset: FloatArray | None = None
    beacon_diameter_m: float | None = None
    position_sigma_m: float = 0.0


@dataclass(frozen=True)
class Ellipse:
    """Imaged lamp outline: centre, full axis lengths in pixels, major-axis angle (rad)."""

    center: FloatArray  # (2,)
    major_px: float
    minor_px: float
    angle_rad: float = 0.0


@dataclass(frozen=True)
class Observation:
    """What the phone measured of one lamp."""

    center_px: FloatArray  # (2,) projected lamp centre (or the ellipse/blob centre)
    ellipse: Ellipse | None = None
    beacon_px: FloatArray | None = None
    rss: float | None = None
    #: The centre's own one-sigma (px) when it is less certain than the request's
    #: ``InputSigmas.pixel_px``: a lamp cut by the frame's edge, whose visible part's centre
    #: is not the lamp's.
    center_sigma_px: float | None = None


@dataclass(frozen=True)
class ChenReference:
    """One of Chen et al.'s reference observations (section II.C)."""

    receiver_position: FloatArray  # (3,) world position of the camera
    center_px: FloatArray  # (2,) lamp centre
    beacon_px: FloatArray  # (2,) beacon centre


@dataclass(frozen=True)
class ChenCalibration:
    """Result of Chen et al.'s optical-centre and scale calibration (eq. 2-6, 13-16)."""

    optical_center: FloatArray  # (2,) pixels (x0, y0)
    k: FloatArray  # (2,) metres per pixel (k1, k2)
    b: FloatArray  # (2,) metres (B1, B2)
    vertical_distance_m: float  # lamp height above the references' receiver
    residuals: dict[str, float] = field(default_factory=dict)
    ok: bool = True
    reason: str | None = None
    # What the calibration implies about the camera (added; defaults keep old callers working).
    # Effective focal length in pixels, vertical distance / pixel scale, rotation invariant.
    focal_eff_px: float | None = None
    # Calibrated optical centre minus the profile's nominal (cx, cy), pixels.
    principal_point_offset_px: FloatArray | None = None
    # World azimuth (rad, from +x toward +y) of the beacon offset the map was fitted with.
    beacon_azimuth_rad: float = 0.0


@dataclass(frozen=True)
class InputSigmas:
    """One-sigma input uncertainties used to propagate a fix's covariance.

    ``pixel_px`` applies to each coordinate of the lamp centre, the ellipse centre and the beacon;
    ``axis_px`` to each full ellipse axis; ``ellipse_angle_rad`` to the ellipse orientation.
    Orientation noise is a small rotation in the *world* frame applied on the left of ``R_wc``:
    ``tilt_rad`` about world x and about world y, ``yaw_rad`` about world z (well defined for any
    pose, unlike Euler-angle noise near pitch = 90 deg). ``rss_rel`` is the relative RSS error,
    ``lamp_position_m`` the survey sigma per axis, ``receiver_height_m`` that of a given height.
    """

    pixel_px: float = 0.5
    axis_px: float = 0.5
    tilt_rad: float = np.deg2rad(0.5)
    yaw_rad: float = np.deg2rad(2.0)
    rss_rel: float = 0.05
    lamp_position_m: float = 0.003
    receiver_height_m: float = 0.01
    ellipse_angle_rad: float = np.deg2rad(1.0)


@dataclass(frozen=True)
class PoseEstimate:
    """A fix, or a clear failure (``ok=False`` with ``reason``)."""

    algorithm: str
    ok: bool
    position: FloatArray | None = None  # (3,) camera optical centre, world frame
    covariance: FloatArray | None = None  # (3, 3) m^2
    heading_rad: float | None = None  # yaw of the camera, from +x toward +y
    R_wc: FloatArray | None = None  # full orientation when the method determines it
    inputs_used: tuple[str, ...] = ()
    mode: str = "paper"
    reason: str | None = None
    quality_flags: tuple[str, ...] = ()
    # Method-specific numbers worth logging (residuals, intermediate distances), SI units.
    diagnostics: dict[str, float] = field(default_factory=dict)
    # (3, 3) rad^2: covariance of the orientation as world-frame rotation increments (the error
    # model of InputSigmas), for methods that estimate the full R_wc (multi-lamp).
    orientation_covariance: FloatArray | None = None

    @classmethod
    def failure(cls, algorithm: str, reason: str, mode: str = "paper") -> PoseEstimate:
        return cls(algorithm=algorithm, ok=False, reason=reason, mode=mode)
