"""Frozen records of the things the simulator renders: lamps, their signals, cameras.

Each record converts to and from the JSON body of the admin API (``openapi.yaml``,
docs/api.md#data-model), so a scenario written by the simulator can be POSTed as it is and a
captured data set in the same layout can be read back into the same objects.

Conventions (docs/conventions.md): world frame in metres, x east, y north, z up; pixel origin at
the top-left pixel's centre; camera frame OpenCV (x right, y down, z out of the lens).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any, Literal

__all__ = [
    "Beacon",
    "Camera",
    "ItfModulation",
    "Lamp",
    "Modulation",
    "Photodiode",
    "PwmModulation",
    "RssModel",
    "modulation_from_body",
]


def _f(x: Any) -> float:
    return float(x)


@dataclass(frozen=True)
class PwmModulation:
    """Square wave of ``frequency_hz`` with ``duty`` (fraction of the period the LED is on).

    Parameters
    ----------
    frequency_hz : float
        Switching frequency in hertz.
    duty : float
        On fraction of each period, in (0, 1).
    """

    frequency_hz: float
    duty: float = 0.5

    scheme = "pwm"

    def to_body(self) -> dict[str, Any]:
        """Return the API ``modulation`` body."""
        return {"scheme": "pwm", "frequency_hz": self.frequency_hz, "duty": self.duty}


@dataclass(frozen=True)
class ItfModulation:
    """On-off keying of an Interleaved 2-of-5 code (Chen et al.; docs/conventions.md#itf).

    Parameters
    ----------
    code : str
        Decimal string of even length (2-8 digits).
    unit_hz : float
        Elementary units per second (Chen: 20 kHz).
    wide_ratio : int
        Width of a wide element in units; a narrow element is one unit.
    quiet_units : int
        Off units before each packet.
    """

    code: str
    unit_hz: float = 20_000.0
    wide_ratio: int = 3
    quiet_units: int = 10

    scheme = "itf"

    def __post_init__(self) -> None:
        if not (self.code.isdigit() and len(self.code) % 2 == 0 and 2 <= len(self.code) <= 8):
            raise ValueError(f"ITF code must be 2-8 digits of even length, got {self.code!r}")
        if self.wide_ratio < 2 or self.quiet_units < 1 or self.unit_hz <= 0:
            raise ValueError("ITF needs wide_ratio >= 2, quiet_units >= 1 and unit_hz > 0")

    def to_body(self) -> dict[str, Any]:
        """Return the API ``modulation`` body."""
        return {
            "scheme": "itf",
            "code": self.code,
            "unit_hz": self.unit_hz,
            "wide_ratio": self.wide_ratio,
            "quiet_units": self.quiet_units,
        }


Modulation = PwmModulation | ItfModulation


def modulation_from_body(body: dict[str, Any] | None) -> Modulation | None:
    """Parse an API ``modulation`` body (``None`` stays ``None``)."""
    if body is None:
        return None
    scheme = body.get("scheme")
    if scheme == "pwm":
        return PwmModulation(_f(body["frequency_hz"]), _f(body.get("duty", 0.5)))
    if scheme == "itf":
        return ItfModulation(
            str(body["code"]),
            _f(body.get("unit_hz", 20_000.0)),
            int(body.get("wide_ratio", 3)),
            int(body.get("quiet_units", 10)),
        )
    raise ValueError(f"unknown modulation scheme {scheme!r}")


@dataclass(frozen=True)
class Beacon:
    """The small, constantly lit LED at a lamp's rim (Chen et al.).

    Parameters
    ----------
    offset_m : tuple of float
        World ``(x, y)`` offset of the beacon centre from the lamp centre, in the lamp plane.
    diameter_m : float
        Diameter of the beacon's luminous disc.
    """

    offset_m: tuple[float, float]
    diameter_m: float

    def to_body(self) -> dict[str, Any]:
        """Return the API ``beacon`` body."""
        return {
            "offset_m": {"x": self.offset_m[0], "y": self.offset_m[1]},
            "diameter_m": self.diameter_m,
        }

    @classmethod
    def from_body(cls, body: dict[str, Any]) -> Beacon:
        """Parse an API ``beacon`` body."""
        off = body["offset_m"]
        return cls((_f(off["x"]), _f(off["y"])), _f(body["diameter_m"]))


@dataclass(frozen=True)
class RssModel:
    """A lamp's received-signal-strength model (docs/conventions.md#rss-model-forms).

    ``electrical`` is Hou et al. eq. 6-7, ``P = c cos^{2m} phi cos^2 psi / d^4``;
    ``optical`` is ``RSS = a (m + 1) cos^m phi cos^M psi / d^2``.
    """

    form: Literal["electrical", "optical"]
    lambertian_order: float
    c: float | None = None
    a: float | None = None
    receiver_exponent: float = 1.0

    def to_body(self) -> dict[str, Any]:
        """Return the API ``rss_model`` body."""
        if self.form == "electrical":
            return {"form": "electrical", "c": self.c, "lambertian_order": self.lambertian_order}
        return {
            "form": "optical",
            "a": self.a,
            "lambertian_order": self.lambertian_order,
            "receiver_exponent": self.receiver_exponent,
        }

    @classmethod
    def from_body(cls, body: dict[str, Any]) -> RssModel:
        """Parse an API ``rss_model`` body."""
        form = body["form"]
        if form == "electrical":
            return cls("electrical", _f(body["lambertian_order"]), c=_f(body["c"]))
        return cls(
            "optical",
            _f(body["lambertian_order"]),
            a=_f(body["a"]),
            receiver_exponent=_f(body.get("receiver_exponent", 1.0)),
        )


@dataclass(frozen=True)
class Lamp:
    """A lamp as surveyed (or as it truly is, for ``true_lamps``).

    Parameters
    ----------
    lamp_id : str
        Identifier unique in the building.
    position : tuple of float
        World position of the centre of the luminous disc, metres.
    diameter_m : float
        Diameter of the luminous disc; a point-like LED has a few millimetres.
    level : int
        Level ordinal the lamp belongs to.
    normal : tuple of float
        Unit normal of the emitting side (ceiling lamps ``(0, 0, -1)``).
    lambertian_order : float
        Lambertian order ``m`` of the radiation pattern.
    optical_power_w : float or None
        Emitted power (informational).
    modulation : PwmModulation or ItfModulation or None
        The identity signal.
    beacon : Beacon or None
        Optional non-flickering beacon LED at the rim.
    rss_model : RssModel or None
        Fitted RSS model for photodiode ranging.
    position_sigma_m : float or None
        Survey one-sigma per axis, when known.
    """

    lamp_id: str
    position: tuple[float, float, float]
    diameter_m: float
    level: int = 0
    normal: tuple[float, float, float] = (0.0, 0.0, -1.0)
    lambertian_order: float = 1.0
    optical_power_w: float | None = None
    modulation: Modulation | None = None
    beacon: Beacon | None = None
    rss_model: RssModel | None = None
    position_sigma_m: float | None = None

    def __post_init__(self) -> None:
        n = self.normal
        norm = math.sqrt(sum(c * c for c in n))
        if norm <= 0:
            raise ValueError("lamp normal must be non-zero")
        if abs(norm - 1.0) > 1e-12:
            object.__setattr__(self, "normal", tuple(float(c) / norm for c in n))

    def moved(self, position: tuple[float, float, float]) -> Lamp:
        """Return a copy at another position (a survey error, for instance)."""
        return replace(self, position=tuple(float(c) for c in position))  # type: ignore[arg-type]

    def to_body(self) -> dict[str, Any]:
        """Return the lamp body for ``POST /v1/buildings/{b}/lamps``."""
        body: dict[str, Any] = {
            "lamp_id": self.lamp_id,
            "level": self.level,
            "position": {"x": self.position[0], "y": self.position[1], "z": self.position[2]},
            "diameter_m": self.diameter_m,
            "normal": list(self.normal),
            "lambertian_order": self.lambertian_order,
        }
        if self.optical_power_w is not None:
            body["optical_power_w"] = self.optical_power_w
        if self.modulation is not None:
            body["modulation"] = self.modulation.to_body()
        if self.beacon is not None:
            body["beacon"] = self.beacon.to_body()
        if self.rss_model is not None:
            body["rss_model"] = self.rss_model.to_body()
        if self.position_sigma_m is not None:
            body["survey"] = {
                "surveyed_by": "onelamp simulate",
                "position_sigma_m": self.position_sigma_m,
            }
        return body

    @classmethod
    def from_body(cls, body: dict[str, Any]) -> Lamp:
        """Parse a lamp body (as written by :meth:`to_body` or returned by the API)."""
        p = body["position"]
        m = body.get("lambertian_order")
        if m is None and body.get("half_power_semi_angle_deg") is not None:
            m = -math.log(2.0) / math.log(math.cos(math.radians(body["half_power_semi_angle_deg"])))
        survey = body.get("survey") or {}
        return cls(
            lamp_id=str(body["lamp_id"]),
            position=(_f(p["x"]), _f(p["y"]), _f(p["z"])),
            diameter_m=_f(body.get("diameter_m") or 0.0),
            level=int(body.get("level", 0)),
            normal=tuple(_f(c) for c in body.get("normal") or (0.0, 0.0, -1.0)),  # type: ignore[arg-type]
            lambertian_order=_f(m if m is not None else 1.0),
            optical_power_w=body.get("optical_power_w"),
            modulation=modulation_from_body(body.get("modulation")),
            beacon=Beacon.from_body(body["beacon"]) if body.get("beacon") else None,
            rss_model=RssModel.from_body(body["rss_model"]) if body.get("rss_model") else None,
            position_sigma_m=survey.get("position_sigma_m"),
        )


@dataclass(frozen=True)
class Photodiode:
    """A photodiode mounted rigidly beside the camera (Hou et al.).

    Parameters
    ----------
    offset_m : tuple of float
        Position of the PD in the camera frame, metres.
    normal : tuple of float
        PD normal in the camera frame (default: along the optical axis).
    """

    offset_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    normal: tuple[float, float, float] = (0.0, 0.0, 1.0)

    def to_body(self) -> dict[str, Any]:
        """Return the camera body's ``photodiode`` part."""
        return {
            "offset_m": {"x": self.offset_m[0], "y": self.offset_m[1], "z": self.offset_m[2]},
            "normal": list(self.normal),
        }

    @classmethod
    def from_body(cls, body: dict[str, Any]) -> Photodiode:
        """Parse a ``photodiode`` body (the ``offset_m`` form; Hou's ``d1, d2, ω`` are not read)."""
        off = body.get("offset_m") or {"x": 0.0, "y": 0.0, "z": 0.0}
        normal = body.get("normal") or (0.0, 0.0, 1.0)
        return cls(
            (_f(off["x"]), _f(off["y"]), _f(off.get("z", 0.0))),
            tuple(_f(c) for c in normal),  # type: ignore[arg-type]
        )


@dataclass(frozen=True)
class Camera:
    """A camera profile: pinhole intrinsics, lens distortion and rolling-shutter timing.

    Parameters
    ----------
    camera_id : str
        Profile identifier.
    width, height : int
        Sensor size in pixels (sensor orientation: rows are read one after another).
    fx, fy, cx, cy : float
        Intrinsics in pixels, origin at the top-left pixel's centre.
    distortion : tuple of float
        OpenCV ``k1 k2 p1 p2 k3`` (empty: none).
    row_time_s : float
        Time between the starts of two consecutive rows' exposures.
    exposure_s : float
        Exposure time of one row.
    rolling_axis : {"rows", "columns"}
        Which pixel index the readout time follows.
    photodiode : Photodiode or None
        Optional photodiode beside the camera.
    """

    camera_id: str
    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    distortion: tuple[float, ...] = ()
    row_time_s: float = 10e-6
    exposure_s: float = 100e-6
    rolling_axis: Literal["rows", "columns"] = "rows"
    photodiode: Photodiode | None = None

    def __post_init__(self) -> None:
        if self.rolling_axis not in ("rows", "columns"):
            raise ValueError("rolling_axis must be 'rows' or 'columns'")
        if len(self.distortion) not in (0, 4, 5, 8):
            raise ValueError("distortion takes 0, 4, 5 or 8 values")

    @property
    def dist5(self) -> tuple[float, float, float, float, float]:
        """Distortion as exactly ``(k1, k2, p1, p2, k3)`` (zeros when absent)."""
        d = [*self.distortion[:5], 0.0, 0.0, 0.0, 0.0, 0.0][:5]
        return (d[0], d[1], d[2], d[3], d[4])

    @property
    def has_distortion(self) -> bool:
        """Whether any distortion coefficient is non-zero."""
        return any(abs(c) > 0.0 for c in self.distortion)

    def to_body(self) -> dict[str, Any]:
        """Return the camera body for ``POST /v1/cameras``."""
        body: dict[str, Any] = {
            "camera_id": self.camera_id,
            "width": self.width,
            "height": self.height,
            "fx": self.fx,
            "fy": self.fy,
            "cx": self.cx,
            "cy": self.cy,
            "distortion": list(self.distortion),
            "row_time_s": self.row_time_s,
            "exposure_s": self.exposure_s,
            "rolling_axis": self.rolling_axis,
        }
        if self.photodiode is not None:
            body["photodiode"] = self.photodiode.to_body()
        return body

    @classmethod
    def from_body(cls, body: dict[str, Any]) -> Camera:
        """Parse a camera body."""
        return cls(
            camera_id=str(body["camera_id"]),
            width=int(body["width"]),
            height=int(body["height"]),
            fx=_f(body["fx"]),
            fy=_f(body["fy"]),
            cx=_f(body["cx"]),
            cy=_f(body["cy"]),
            distortion=tuple(_f(c) for c in body.get("distortion") or ()),
            row_time_s=_f(body.get("row_time_s") or 10e-6),
            exposure_s=_f(body.get("exposure_s") or 100e-6),
            rolling_axis=body.get("rolling_axis", "rows"),
            photodiode=Photodiode.from_body(body["photodiode"]) if body.get("photodiode") else None,
        )
