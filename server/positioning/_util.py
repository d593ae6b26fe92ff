"""Small internal helpers shared by the solvers: input checks that fail with a readable reason."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from .types import Lamp


class SolveError(Exception):
    """A solver cannot produce a fix; the message is the user-facing reason."""


def vec2(x: ArrayLike | None, name: str) -> tuple[float, float]:
    """Two finite floats, or :class:`SolveError` naming the input."""
    if x is None:
        raise SolveError(f"missing input: {name}")
    try:
        a = np.asarray(x, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise SolveError(f"{name} is not numeric") from None
    if a.shape != (2,):
        raise SolveError(f"{name} must have 2 components")
    u, v = float(a[0]), float(a[1])
    if not (math.isfinite(u) and math.isfinite(v)):
        raise SolveError(f"{name} is not finite")
    return u, v


def vec3(x: ArrayLike | None, name: str) -> tuple[float, float, float]:
    """Three finite floats, or :class:`SolveError` naming the input."""
    if x is None:
        raise SolveError(f"missing input: {name}")
    try:
        a = np.asarray(x, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise SolveError(f"{name} is not numeric") from None
    if a.shape != (3,):
        raise SolveError(f"{name} must have 3 components")
    x0, y0, z0 = float(a[0]), float(a[1]), float(a[2])
    if not (math.isfinite(x0) and math.isfinite(y0) and math.isfinite(z0)):
        raise SolveError(f"{name} is not finite")
    return x0, y0, z0


def unit3(x: ArrayLike | None, name: str) -> tuple[float, float, float]:
    """A unit 3-vector (normalised), or :class:`SolveError`."""
    a, b, c = vec3(x, name)
    n = math.sqrt(a * a + b * b + c * c)
    if n < 1e-12:
        raise SolveError(f"{name} is a zero vector")
    return a / n, b / n, c / n


def rotation(R: ArrayLike | None, name: str = "orientation") -> np.ndarray:
    """A finite proper rotation matrix, or :class:`SolveError`."""
    if R is None:
        raise SolveError(f"missing input: {name}")
    m = np.asarray(R, dtype=float)
    if m.shape != (3, 3):
        raise SolveError(f"{name} must be a finite 3x3 rotation")
    a, b, c, d, e, f, g, h, i = m.ravel().tolist()
    if not all(map(math.isfinite, (a, b, c, d, e, f, g, h, i))):
        raise SolveError(f"{name} must be a finite 3x3 rotation")
    # scalar orthonormality and determinant check: np.allclose costs more than a whole solve
    err = max(
        abs(a * a + d * d + g * g - 1.0),
        abs(b * b + e * e + h * h - 1.0),
        abs(c * c + f * f + i * i - 1.0),
        abs(a * b + d * e + g * h),
        abs(a * c + d * f + g * i),
        abs(b * c + e * f + h * i),
        abs(a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g) - 1.0),
    )
    if err > 1e-5:
        raise SolveError(f"{name} is not a rotation matrix")
    return m


def positive(x: float | None, name: str) -> float:
    """A finite positive float, or :class:`SolveError`."""
    if x is None:
        raise SolveError(f"missing input: {name}")
    v = float(x)
    if not (math.isfinite(v) and v > 0):
        raise SolveError(f"{name} must be a finite positive number")
    return v


def beacon_offset3(lamp: Lamp) -> tuple[float, float, float]:
    """The beacon's world offset from the lamp centre as a 3-vector (z = 0 if given as x, y)."""
    if lamp.beacon_offset is None:
        raise SolveError("missing input: lamp beacon offset")
    a = np.asarray(lamp.beacon_offset, dtype=float).reshape(-1)
    if a.shape == (2,):
        a = np.array([a[0], a[1], 0.0])
    out = vec3(a, "lamp beacon offset")
    if math.hypot(*out) < 1e-9:
        raise SolveError("lamp beacon offset is zero")
    return out


def wrap_angle(a: float) -> float:
    """Angle wrapped to (-pi, pi]."""
    w = math.remainder(a, 2.0 * math.pi)
    return math.pi if w == -math.pi else w
