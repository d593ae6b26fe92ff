"""Least-squares ellipse fitting on sub-pixel edge points
(docs/algorithms.md#lamp-shape-and-beacon).

Halir & Flusser's numerically stable form of Fitzgibbon's direct least-squares fit (the
"least squares on edge points" of Cheng et al. 2024, section 3.3, eq. 7), in float64 on
centred, scaled coordinates, followed by a few rounds of outlier rejection on the Sampson
(first-order geometric) distance.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["EllipseFit", "fit_ellipse", "sampson_distance"]


@dataclass(frozen=True)
class EllipseFit:
    """An ellipse in pixel coordinates (docs/conventions.md#ellipses).

    Attributes
    ----------
    center : tuple of float
        ``(u, v)``: origin at the top-left pixel's centre, ``u`` right, ``v`` down.
    major_px, minor_px : float
        Full axis lengths in pixels.
    angle_deg : float
        Direction of the major axis measured from ``+u`` toward ``+v``, in ``[0, 180)``.
    rms_px : float
        Root-mean-square geometric residual of the inlier edge points.
    n_points : int
        Inlier edge points used.
    """

    center: tuple[float, float]
    major_px: float
    minor_px: float
    angle_deg: float
    rms_px: float = 0.0
    n_points: int = 0

    def as_dict(self) -> dict[str, object]:
        """The API's ``ellipse`` object (docs/api.md#locate)."""
        return {
            "center_px": [self.center[0], self.center[1]],
            "major_px": self.major_px,
            "minor_px": self.minor_px,
            "angle_deg": self.angle_deg,
        }

    def conic(self) -> np.ndarray:
        """Coefficients ``(A, B, C, D, E, F)`` of ``A u^2 + B uv + C v^2 + D u + E v + F = 0``."""
        a, b = self.major_px / 2.0, self.minor_px / 2.0
        t = math.radians(self.angle_deg)
        c, s = math.cos(t), math.sin(t)
        A = c * c / a**2 + s * s / b**2
        B = 2.0 * c * s * (1.0 / a**2 - 1.0 / b**2)
        C = s * s / a**2 + c * c / b**2
        u0, v0 = self.center
        D = -2.0 * A * u0 - B * v0
        E = -B * u0 - 2.0 * C * v0
        F = A * u0**2 + B * u0 * v0 + C * v0**2 - 1.0
        return np.array([A, B, C, D, E, F])

    def chord(self, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Left and right ``u`` of the ellipse on rows ``v`` (NaN where the row misses it)."""
        A, B, C, D, E, F = self.conic()
        v = np.asarray(v, dtype=float)
        b = B * v + D
        c = C * v * v + E * v + F
        disc = b * b - 4.0 * A * c
        with np.errstate(invalid="ignore"):
            r = np.sqrt(disc)
        return (-b - r) / (2.0 * A), (-b + r) / (2.0 * A)

    def transposed(self) -> EllipseFit:
        """The same ellipse with ``u`` and ``v`` swapped (a frame turned by 90 degrees)."""
        return EllipseFit(
            (self.center[1], self.center[0]),
            self.major_px,
            self.minor_px,
            (90.0 - self.angle_deg) % 180.0,
            self.rms_px,
            self.n_points,
        )

    def shifted(self, du: float, dv: float) -> EllipseFit:
        return EllipseFit(
            (self.center[0] + du, self.center[1] + dv),
            self.major_px,
            self.minor_px,
            self.angle_deg,
            self.rms_px,
            self.n_points,
        )


def _direct_fit(x: np.ndarray, y: np.ndarray) -> np.ndarray | None:
    """Halir-Flusser direct ellipse fit; conic coefficients or None."""
    d1 = np.column_stack([x * x, x * y, y * y])
    d2 = np.column_stack([x, y, np.ones_like(x)])
    s1, s2, s3 = d1.T @ d1, d1.T @ d2, d2.T @ d2
    try:
        t = -np.linalg.solve(s3, s2.T)
    except np.linalg.LinAlgError:
        return None
    m = s1 + s2 @ t
    m = np.array([m[2] / 2.0, -m[1], m[0] / 2.0])
    try:
        _w, v = np.linalg.eig(m)
    except np.linalg.LinAlgError:
        return None
    v = np.real(v)
    cond = 4.0 * v[0] * v[2] - v[1] ** 2
    ok = np.nonzero(cond > 0)[0]
    if ok.size == 0:
        return None
    a1 = v[:, ok[0]]
    return np.concatenate([a1, t @ a1])


def _params(coef: np.ndarray) -> tuple[float, float, float, float, float] | None:
    if coef[0] + coef[2] < 0:  # make the quadratic form positive definite
        coef = -coef
    A, B, C, D, E, F = (float(c) for c in coef)
    det = 4.0 * A * C - B * B
    if det <= 0:
        return None
    u0 = (B * E - 2.0 * C * D) / det
    v0 = (B * D - 2.0 * A * E) / det
    f0 = A * u0 * u0 + B * u0 * v0 + C * v0 * v0 + D * u0 + E * v0 + F
    lam, vec = np.linalg.eigh(np.array([[A, B / 2.0], [B / 2.0, C]]))
    if f0 == 0 or np.any(-f0 / lam <= 0):
        return None
    semi = np.sqrt(-f0 / lam)  # lam ascending -> semi descending
    major_vec = vec[:, 0]
    angle = math.degrees(math.atan2(major_vec[1], major_vec[0])) % 180.0
    return u0, v0, 2.0 * float(semi[0]), 2.0 * float(semi[1]), angle


def sampson_distance(coef: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """First-order geometric distance of points to the conic ``coef``."""
    A, B, C, D, E, F = coef
    q = A * x * x + B * x * y + C * y * y + D * x + E * y + F
    gx = 2.0 * A * x + B * y + D
    gy = B * x + 2.0 * C * y + E
    return q / np.maximum(np.hypot(gx, gy), 1e-12)


def fit_ellipse(
    x: np.ndarray, y: np.ndarray, *, iterations: int = 2, min_points: int = 6
) -> EllipseFit | None:
    """Fit an ellipse to edge points, rejecting outliers.

    Parameters
    ----------
    x, y : array_like
        Edge point coordinates (pixels).
    iterations : int
        Refits after dropping points farther than ``max(0.5 px, 3 sigma)`` (robust sigma
        from the median absolute Sampson distance).
    min_points : int
        Fewer inliers than this gives ``None``.

    Returns
    -------
    EllipseFit or None
        ``None`` when the points do not determine an ellipse.
    """
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    keep = np.isfinite(x) & np.isfinite(y)
    x, y = x[keep], y[keep]
    if x.size < min_points:
        return None
    mx, my = float(x.mean()), float(y.mean())
    scale = float(max(x.std(), y.std(), 1e-6))
    xn, yn = (x - mx) / scale, (y - my) / scale
    inl = np.ones(x.size, dtype=bool)
    coef = None
    dist = np.zeros(x.size)
    for _ in range(iterations + 1):
        if inl.sum() < min_points:
            return None
        c = _direct_fit(xn[inl], yn[inl])
        if c is None:
            return None
        coef = c
        dist = np.abs(sampson_distance(coef, xn, yn)) * scale
        sigma = 1.4826 * float(np.median(dist[inl]))
        new = dist <= max(0.5, 3.0 * sigma)
        if np.array_equal(new, inl):
            break
        inl = new
    assert coef is not None
    p = _params(coef)
    if p is None:
        return None
    u0, v0, major, minor, angle = p
    rms = float(np.sqrt(np.mean(dist[inl] ** 2))) if inl.any() else float("nan")
    return EllipseFit(
        (float(mx + scale * u0), float(my + scale * v0)),
        scale * major,
        scale * minor,
        float(angle),
        rms,
        int(inl.sum()),
    )
