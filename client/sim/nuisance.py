"""Realistic nuisance: what separates the phone's view of the world from the truth.

Defaults (docs/simulator.md#nuisance-model): the true principal point is off the nominal one by up
to ±1.5 % of the image size, the focal length by ±1 %, the row time by ±0.5 % (uniform, drawn once
per data set: one phone); IMU roll/pitch σ 0.5° and yaw σ 2° (Gaussian, per frame); lamp survey
σ 3 mm per axis (per lamp, once); plus pixel noise on the ideal features (per feature, per frame).

The "nominal" camera profile is what the phone reports (and what the request names); the
"true" camera is the one that rendered the frame and projected the features.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields, replace
from typing import Any

import numpy as np

from client.sim.geometry import Ellipse, Pose
from client.sim.models import Camera, ItfModulation, Lamp, Modulation, PwmModulation
from client.sim.rss import RssNoise

__all__ = ["Nuisance"]


def _wrap180(a: float) -> float:
    """Angle in degrees wrapped to ``(-180, 180]``."""
    w = (a + 180.0) % 360.0 - 180.0
    return 180.0 if w == -180.0 else w


@dataclass(frozen=True)
class Nuisance:
    """Named, seedable nuisance parameters (every draw takes a ``numpy.random.Generator``).

    Parameters
    ----------
    principal_point_frac : float
        True ``cx`` (``cy``) is nominal ± up to this fraction of the width (height), uniform.
    focal_rel : float
        True ``fx`` and ``fy`` are nominal × (1 ± up to this), uniform, one factor for both.
    imu_tilt_sigma_deg : float
        Gaussian error of the reported roll and pitch.
    imu_yaw_sigma_deg : float
        Gaussian error of the reported yaw (heading).
    lamp_survey_sigma_m : float
        Gaussian error of each surveyed lamp coordinate.
    row_time_rel : float
        True row time is nominal × (1 ± up to this), uniform.
    pixel_sigma_px : float
        Gaussian error of each measured image point coordinate (lamp and beacon centres).
    axis_sigma_px : float
        Gaussian error of each measured ellipse axis length.
    angle_sigma_deg : float
        Gaussian error of the measured ellipse angle.
    rss_rel_sigma, rss_shot_coefficient, rss_thermal_sigma : float
        Photodiode reading noise (see :class:`client.sim.rss.RssNoise`).
    pwm_frequency_rel_sigma : float
        Relative Gaussian error of a decoded PWM frequency (on top of the row-time error, which
        biases it by ``true_row_time / nominal_row_time``).
    pwm_duty_sigma : float
        Gaussian error of a decoded PWM duty.
    true_distortion : tuple of float
        Lens distortion of the true camera that the nominal profile does not report (empty:
        the true camera has the nominal profile's distortion).
    """

    principal_point_frac: float = 0.015
    focal_rel: float = 0.01
    imu_tilt_sigma_deg: float = 0.5
    imu_yaw_sigma_deg: float = 2.0
    lamp_survey_sigma_m: float = 0.003
    row_time_rel: float = 0.005
    pixel_sigma_px: float = 0.3
    axis_sigma_px: float = 0.3
    angle_sigma_deg: float = 0.5
    rss_rel_sigma: float = 0.02
    rss_shot_coefficient: float = 0.0
    rss_thermal_sigma: float = 0.0
    pwm_frequency_rel_sigma: float = 0.002
    pwm_duty_sigma: float = 0.005
    true_distortion: tuple[float, ...] = ()

    @classmethod
    def ideal(cls) -> Nuisance:
        """No nuisance at all: the phone knows the truth and measures perfectly."""
        zeros: dict[str, Any] = {f.name: 0.0 for f in fields(cls) if f.name != "true_distortion"}
        return cls(**zeros)

    def to_dict(self) -> dict[str, Any]:
        """JSON record (``scenario.json`` ``nuisance``)."""
        d = asdict(self)
        d["true_distortion"] = list(self.true_distortion)
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Nuisance:
        """Inverse of :meth:`to_dict` (unknown keys are ignored)."""
        names = {f.name for f in fields(cls)}
        kw = {k: v for k, v in d.items() if k in names}
        if "true_distortion" in kw:
            kw["true_distortion"] = tuple(kw["true_distortion"])
        return cls(**kw)

    @property
    def rss_noise(self) -> RssNoise:
        """The photodiode noise model."""
        return RssNoise(self.rss_rel_sigma, self.rss_shot_coefficient, self.rss_thermal_sigma)

    # ------------------------------------------------------------------ per data set

    def true_camera(self, nominal: Camera, rng: np.random.Generator) -> Camera:
        """The camera that actually takes the pictures, drawn around the ``nominal`` profile.

        Always draws four uniforms from ``rng`` (cx, cy, focal, row time), in that order.
        """
        du, dv, df, dr = rng.uniform(-1.0, 1.0, size=4)
        s = 1.0 + df * self.focal_rel
        return replace(
            nominal,
            camera_id=f"{nominal.camera_id}-true",
            cx=nominal.cx + du * self.principal_point_frac * nominal.width,
            cy=nominal.cy + dv * self.principal_point_frac * nominal.height,
            fx=nominal.fx * s,
            fy=nominal.fy * s,
            row_time_s=nominal.row_time_s * (1.0 + dr * self.row_time_rel),
            distortion=self.true_distortion or nominal.distortion,
        )

    def surveyed_lamp(self, lamp: Lamp, rng: np.random.Generator) -> Lamp:
        """The lamp record as surveyed: true position plus survey error (three normals)."""
        err = rng.normal(0.0, 1.0, size=3) * self.lamp_survey_sigma_m
        p = np.asarray(lamp.position) + err
        return replace(
            lamp,
            position=(float(p[0]), float(p[1]), float(p[2])),
            position_sigma_m=self.lamp_survey_sigma_m,
        )

    # ------------------------------------------------------------------ per frame

    def imu_euler(self, pose: Pose, rng: np.random.Generator) -> dict[str, float]:
        """Orientation the IMU reports: true Euler angles plus noise (three normals)."""
        e = pose.euler_deg()
        n = rng.normal(0.0, 1.0, size=3)
        return {
            "yaw": _wrap180(e["yaw"] + n[0] * self.imu_yaw_sigma_deg),
            "pitch": e["pitch"] + n[1] * self.imu_tilt_sigma_deg,
            "roll": _wrap180(e["roll"] + n[2] * self.imu_tilt_sigma_deg),
        }

    def measure_point(self, uv: tuple[float, float], rng: np.random.Generator) -> list[float]:
        """A measured image point (two normals)."""
        n = rng.normal(0.0, 1.0, size=2) * self.pixel_sigma_px
        return [float(uv[0] + n[0]), float(uv[1] + n[1])]

    def measure_ellipse(self, e: Ellipse, center: list[float], rng: np.random.Generator) -> Ellipse:
        """A measured ellipse around the already measured ``center`` (three normals)."""
        n = rng.normal(0.0, 1.0, size=3)
        major = e.major_px + n[0] * self.axis_sigma_px
        minor = e.minor_px + n[1] * self.axis_sigma_px
        angle = e.angle_deg + n[2] * self.angle_sigma_deg
        if minor > major:
            major, minor, angle = minor, major, angle + 90.0
        return Ellipse((center[0], center[1]), float(major), float(minor), float(angle % 180.0))

    def measure_signal(
        self,
        mod: Modulation | None,
        true_camera: Camera,
        nominal: Camera,
        rng: np.random.Generator,
    ) -> dict[str, Any] | None:
        """The decoded signal body the phone would send (two normals, always drawn).

        A PWM frequency is measured as a stripe period in rows converted with the NOMINAL row
        time, so it is off by ``true_row_time / nominal_row_time`` besides the decoding noise.
        """
        n = rng.normal(0.0, 1.0, size=2)
        if isinstance(mod, PwmModulation):
            f = mod.frequency_hz * true_camera.row_time_s / nominal.row_time_s
            f *= 1.0 + n[0] * self.pwm_frequency_rel_sigma
            duty = min(0.99, max(0.01, mod.duty + n[1] * self.pwm_duty_sigma))
            return {"scheme": "pwm", "frequency_hz": float(f), "duty": float(duty)}
        if isinstance(mod, ItfModulation):
            return {"scheme": "itf", "code": mod.code}
        return None
