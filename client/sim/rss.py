"""Photodiode received signal strength: Lambertian line of sight plus first-order reflections.

Line of sight (Hou et al. eq. 1; docs/simulator.md#photodiode-rss). Per square metre of detector,
the optical channel gain of a lamp of Lambertian order ``m`` is::

    g_LoS = (m + 1) / (2π) · cos^m φ · cos^M ψ / d²

with ``φ`` the irradiance angle at the lamp (from its normal), ``ψ`` the incidence angle at the
photodiode (from the PD normal) and ``M`` the receiver exponent (1 for a bare PD; Hou's set-up
has no filter or concentrator). The two model forms of the lamp record follow from it:

- optical: ``RSS = a · 2π · g = a (m + 1) cos^m φ cos^M ψ / d²``;
- electrical (Hou eq. 6-7, the RF power of the photocurrent, proportional to the square of the
  received optical power): ``P = c · (2π g / (m + 1))² = c cos^{2m} φ cos² ψ / d⁴``.

First-order reflections (the standard Lambertian reflector model of Barry et al., as used by
Komine & Nakagawa, Hou's ref. [13]): every wall and ceiling patch ``dA`` of reflectivity ``ρ``
re-radiates what it receives as a first-order Lambertian source::

    dg_NLoS = (m + 1) / (2π² d₁² d₂²) · ρ dA · cos^m φ · cos α · cos β · cos^M ψ

(``φ`` at the lamp toward the patch, ``α`` incidence at the patch, ``β`` irradiance from the
patch toward the PD, ``ψ`` incidence at the PD). The reflected light carries the same
modulation (path delays are nanoseconds), so it adds to the optical amplitude before the
electrical form squares it. The floor is not a reflector here: an upward-facing PD cannot see it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from client.sim.models import Lamp, RssModel

FloatArray = NDArray[np.float64]

__all__ = [
    "Room",
    "RssNoise",
    "RssReading",
    "electrical_closed_form",
    "los_gain",
    "nlos_gain",
    "optical_closed_form",
    "rss",
]


def _unit(v: ArrayLike) -> FloatArray:
    a = np.asarray(v, dtype=float)
    return a / np.linalg.norm(a, axis=-1, keepdims=True)


def los_gain(
    lamp_pos: ArrayLike,
    lamp_normal: ArrayLike,
    m: float,
    rx_pos: ArrayLike,
    rx_normal: ArrayLike,
    receiver_exponent: float = 1.0,
    fov_deg: float = 90.0,
) -> FloatArray:
    """Line-of-sight optical gain per m² of detector (see the module docstring).

    Parameters
    ----------
    lamp_pos, lamp_normal : array_like, shape (3,)
        Lamp centre and unit normal of its emitting side.
    m : float
        Lambertian order.
    rx_pos : array_like, shape (..., 3)
        Receiver position(s).
    rx_normal : array_like, shape (3,) or (..., 3)
        Receiver normal(s).
    receiver_exponent : float
        ``M`` in ``cos^M ψ``.
    fov_deg : float
        Receiver field of view (half-angle); no light beyond it.

    Returns
    -------
    ndarray
        Gain, zero where the lamp faces away or the receiver cannot see it.
    """
    L = np.asarray(lamp_pos, dtype=float)
    n_t = _unit(lamp_normal)
    n_r = _unit(rx_normal)
    v = np.asarray(rx_pos, dtype=float) - L
    d = np.linalg.norm(v, axis=-1)
    cos_phi = (v @ n_t) / d
    cos_psi = -np.sum(v * n_r, axis=-1) / d
    ok = (cos_phi > 0) & (cos_psi > math.cos(math.radians(fov_deg)))
    cp = np.clip(cos_phi, 0.0, None)
    cs = np.clip(cos_psi, 0.0, None)
    g = (m + 1.0) / (2.0 * math.pi) * cp**m * cs**receiver_exponent / d**2
    return np.where(ok, g, 0.0)


@dataclass(frozen=True)
class Room:
    """A rectangular room whose walls and ceiling reflect diffusely.

    Parameters
    ----------
    x_min, x_max, y_min, y_max, z_min, z_max : float
        Extent in world metres (``z_min`` is the floor, ``z_max`` the ceiling).
    reflectivity : float
        Diffuse reflectivity ``ρ`` of walls and ceiling (0.8: painted plaster, Komine & Nakagawa).
    patch_m : float
        Side length of the square patches the surfaces are discretised into.
    ceiling : bool
        Whether the ceiling reflects.
    """

    x_min: float
    x_max: float
    y_min: float
    y_max: float
    z_min: float
    z_max: float
    reflectivity: float = 0.8
    patch_m: float = 0.1
    ceiling: bool = True

    def to_body(self) -> dict[str, Any]:
        """JSON record (``scenario.json`` ``room``)."""
        return {
            "x": [self.x_min, self.x_max],
            "y": [self.y_min, self.y_max],
            "z": [self.z_min, self.z_max],
            "reflectivity": self.reflectivity,
            "patch_m": self.patch_m,
            "ceiling": self.ceiling,
        }

    def patches(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Patch centres ``(N, 3)``, inward unit normals ``(N, 3)`` and areas ``(N,)``."""
        cs: list[FloatArray] = []
        ns: list[FloatArray] = []
        ar: list[FloatArray] = []

        def grid(
            a0: float, a1: float, b0: float, b1: float
        ) -> tuple[FloatArray, FloatArray, float]:
            na = max(1, round((a1 - a0) / self.patch_m))
            nb = max(1, round((b1 - b0) / self.patch_m))
            da, db = (a1 - a0) / na, (b1 - b0) / nb
            a = a0 + (np.arange(na) + 0.5) * da
            b = b0 + (np.arange(nb) + 0.5) * db
            A, B = np.meshgrid(a, b, indexing="ij")
            return A.ravel(), B.ravel(), da * db

        def add(pts: FloatArray, normal: tuple[float, float, float], area: float) -> None:
            cs.append(pts)
            ns.append(np.tile(np.asarray(normal, float), (len(pts), 1)))
            ar.append(np.full(len(pts), area))

        # walls x = const
        Y, Z, a = grid(self.y_min, self.y_max, self.z_min, self.z_max)
        add(np.column_stack([np.full_like(Y, self.x_min), Y, Z]), (1.0, 0.0, 0.0), a)
        add(np.column_stack([np.full_like(Y, self.x_max), Y, Z]), (-1.0, 0.0, 0.0), a)
        # walls y = const
        X, Z, a = grid(self.x_min, self.x_max, self.z_min, self.z_max)
        add(np.column_stack([X, np.full_like(X, self.y_min), Z]), (0.0, 1.0, 0.0), a)
        add(np.column_stack([X, np.full_like(X, self.y_max), Z]), (0.0, -1.0, 0.0), a)
        if self.ceiling:
            X, Y, a = grid(self.x_min, self.x_max, self.y_min, self.y_max)
            add(np.column_stack([X, Y, np.full_like(X, self.z_max)]), (0.0, 0.0, -1.0), a)
        return np.concatenate(cs), np.concatenate(ns), np.concatenate(ar)


def nlos_gain(
    lamp_pos: ArrayLike,
    lamp_normal: ArrayLike,
    m: float,
    rx_pos: ArrayLike,
    rx_normal: ArrayLike,
    room: Room,
    receiver_exponent: float = 1.0,
    fov_deg: float = 90.0,
) -> float:
    """First-order reflected optical gain per m² of detector for one receiver position."""
    P, N, A = room.patches()
    L = np.asarray(lamp_pos, dtype=float)
    n_t = _unit(lamp_normal)
    R = np.asarray(rx_pos, dtype=float)
    n_r = _unit(rx_normal)
    v1 = P - L  # lamp -> patch
    d1 = np.linalg.norm(v1, axis=1)
    cos_phi = (v1 @ n_t) / d1
    cos_alpha = -np.sum(v1 * N, axis=1) / d1
    v2 = R - P  # patch -> receiver
    d2 = np.linalg.norm(v2, axis=1)
    cos_beta = np.sum(v2 * N, axis=1) / d2
    cos_psi = -(v2 @ n_r) / d2
    ok = (
        (cos_phi > 0)
        & (cos_alpha > 0)
        & (cos_beta > 0)
        & (cos_psi > math.cos(math.radians(fov_deg)))
    )
    g = (
        (m + 1.0)
        / (2.0 * math.pi**2 * d1**2 * d2**2)
        * room.reflectivity
        * A
        * np.clip(cos_phi, 0, None) ** m
        * np.clip(cos_alpha, 0, None)
        * np.clip(cos_beta, 0, None)
        * np.clip(cos_psi, 0, None) ** receiver_exponent
    )
    return float(np.sum(np.where(ok, g, 0.0)))


def electrical_closed_form(
    c: float, m: float, cos_phi: ArrayLike, cos_psi: ArrayLike, d: ArrayLike
) -> FloatArray:
    """Hou et al. eq. 6: ``P = c cos^{2m} φ cos² ψ / d⁴``."""
    return c * np.asarray(cos_phi) ** (2 * m) * np.asarray(cos_psi) ** 2 / np.asarray(d) ** 4


def optical_closed_form(
    a: float, m: float, M: float, cos_phi: ArrayLike, cos_psi: ArrayLike, d: ArrayLike
) -> FloatArray:
    """``RSS = a (m + 1) cos^m φ cos^M ψ / d²``."""
    return a * (m + 1) * np.asarray(cos_phi) ** m * np.asarray(cos_psi) ** M / np.asarray(d) ** 2


@dataclass(frozen=True)
class RssReading:
    """A photodiode reading in the lamp model's units.

    Attributes
    ----------
    los : float
        What the line of sight alone gives (the model's closed form).
    total : float
        Line of sight plus reflections, before noise.
    measured : float
        ``total`` with noise (equal to ``total`` when no noise was asked for).
    """

    los: float
    total: float
    measured: float

    @property
    def nlos(self) -> float:
        """The part the reflections add (``total - los``)."""
        return self.total - self.los


@dataclass(frozen=True)
class RssNoise:
    """Noise of a photodiode reading: relative Gaussian, shot-like and thermal-like terms.

    The reading is ``total + N(0, σ²)`` with
    ``σ² = (relative_sigma · total)² + shot_coefficient · total + thermal_sigma²``, clipped at
    zero. ``shot_coefficient`` (units of the reading) models shot noise, whose variance grows
    linearly with the signal; ``thermal_sigma`` is a signal-independent floor.
    """

    relative_sigma: float = 0.0
    shot_coefficient: float = 0.0
    thermal_sigma: float = 0.0

    def sigma(self, value: float) -> float:
        """Standard deviation at a reading of ``value``."""
        return math.sqrt(
            (self.relative_sigma * value) ** 2
            + self.shot_coefficient * max(value, 0.0)
            + self.thermal_sigma**2
        )

    def apply(self, value: float, rng: np.random.Generator | None) -> float:
        """Add noise to ``value`` (unchanged without an ``rng`` or when all terms are zero)."""
        s = self.sigma(value)
        if rng is None or s == 0.0:
            return value
        return max(0.0, value + s * float(rng.standard_normal()))


def rss(
    lamp: Lamp,
    rx_pos: ArrayLike,
    rx_normal: ArrayLike = (0.0, 0.0, 1.0),
    room: Room | None = None,
    noise: RssNoise | None = None,
    rng: np.random.Generator | None = None,
    model: RssModel | None = None,
) -> RssReading:
    """What a photodiode at ``rx_pos`` facing ``rx_normal`` reads from ``lamp``.

    Parameters
    ----------
    lamp : Lamp
        Lamp (true position) with an ``rss_model`` (or pass ``model``).
    rx_pos, rx_normal : array_like, shape (3,)
        PD position and unit normal (world frame).
    room : Room, optional
        Adds first-order reflections from its walls and ceiling.
    noise : RssNoise, optional
        Measurement noise, drawn from ``rng``.
    rng : numpy.random.Generator, optional
        Source of the noise.
    model : RssModel, optional
        Overrides ``lamp.rss_model``.

    Returns
    -------
    RssReading
    """
    mdl = model or lamp.rss_model
    if mdl is None:
        raise ValueError(f"lamp {lamp.lamp_id} has no rss_model")
    m = mdl.lambertian_order
    M = 1.0 if mdl.form == "electrical" else mdl.receiver_exponent
    g_los = float(los_gain(lamp.position, lamp.normal, m, rx_pos, rx_normal, M))
    g_nlos = 0.0
    if room is not None:
        g_nlos = nlos_gain(lamp.position, lamp.normal, m, rx_pos, rx_normal, room, M)
    if mdl.form == "electrical":
        assert mdl.c is not None
        k = 2.0 * math.pi / (m + 1.0)
        los = mdl.c * (k * g_los) ** 2
        total = mdl.c * (k * (g_los + g_nlos)) ** 2
    else:
        assert mdl.a is not None
        los = mdl.a * 2.0 * math.pi * g_los
        total = mdl.a * 2.0 * math.pi * (g_los + g_nlos)
    measured = noise.apply(total, rng) if noise is not None else total
    return RssReading(los=los, total=total, measured=measured)
