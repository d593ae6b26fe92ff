"""WGS84 georeference of a building's world frame: ellipsoidal geodetic <-> ECEF <-> ENU.

Conventions (docs/conventions.md#georeference):

* The building frame is metres, ``x`` east, ``y`` north, ``z`` up *when the building is aligned
  with the compass*; in general it is turned about the vertical. ``rotation_deg`` is the compass
  bearing of the building's ``+y`` axis, clockwise from true north (so 90 means the building's
  ``+y`` points east and its ``+x`` south). The client's ``enu_to_building`` uses the same.
* ``origin_lat``/``origin_lon`` (degrees, WGS84) and ``origin_alt_m`` (metres above the WGS84
  *ellipsoid*, not the geoid) locate the building's ``(0, 0, 0)``.
* ``scale`` (default 1) multiplies local metres into ENU metres; only control-point fits set it.

So ``ENU = scale * M(rotation) @ local`` in the local tangent plane (East-North-Up) at the
origin, with ``M`` the rotation about up taking building axes to ENU::

    e =  cos(b) x + sin(b) y
    n = -sin(b) x + cos(b) y
    u =  z

and ENU goes to geodetic through Earth-centred Earth-fixed (ECEF) coordinates on the WGS84
ellipsoid, exactly (no flat-earth approximation): round trips are at the micrometre level.

Pure numpy; no web or database imports.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]

# WGS84 defining constants.
WGS84_A = 6378137.0
WGS84_F = 1.0 / 298.257223563
WGS84_E2 = WGS84_F * (2.0 - WGS84_F)
WGS84_B = WGS84_A * (1.0 - WGS84_F)

__all__ = [
    "WGS84_A",
    "WGS84_B",
    "ControlPointFit",
    "Georeference",
    "GeoreferenceError",
    "ecef_to_enu",
    "ecef_to_geodetic",
    "enu_rotation",
    "enu_to_ecef",
    "fit_control_points",
    "geodetic_to_ecef",
]


class GeoreferenceError(ValueError):
    """Control points that cannot define a georeference (too few, coincident, ...)."""


def geodetic_to_ecef(geodetic: ArrayLike) -> FloatArray:
    """``(..., 3)`` latitude (deg), longitude (deg), ellipsoidal height (m) -> ECEF metres."""
    g = np.asarray(geodetic, dtype=float)
    lat = np.radians(g[..., 0])
    lon = np.radians(g[..., 1])
    h = g[..., 2]
    sl, cl = np.sin(lat), np.cos(lat)
    n = WGS84_A / np.sqrt(1.0 - WGS84_E2 * sl * sl)
    return np.stack(
        [(n + h) * cl * np.cos(lon), (n + h) * cl * np.sin(lon), (n * (1.0 - WGS84_E2) + h) * sl],
        axis=-1,
    )


def ecef_to_geodetic(ecef: ArrayLike) -> FloatArray:
    """ECEF metres ``(..., 3)`` -> latitude (deg), longitude (deg), ellipsoidal height (m).

    Fixed-point iteration on ``tan(lat) = (z + e^2 N sin(lat)) / p`` from Bowring's start; the
    height uses ``p cos(lat) + z sin(lat) - a sqrt(1 - e^2 sin^2(lat))``, stable at the poles.
    Converges to below 1e-14 rad within a few passes anywhere near the Earth's surface.
    """
    x = np.asarray(ecef, dtype=float)
    X, Y, Z = x[..., 0], x[..., 1], x[..., 2]
    p = np.hypot(X, Y)
    lon = np.arctan2(Y, X)
    ep2 = WGS84_E2 / (1.0 - WGS84_E2)
    beta = np.arctan2(Z * WGS84_A, p * WGS84_B)
    lat = np.arctan2(
        Z + ep2 * WGS84_B * np.sin(beta) ** 3, p - WGS84_E2 * WGS84_A * np.cos(beta) ** 3
    )
    for _ in range(8):
        s = np.sin(lat)
        n = WGS84_A / np.sqrt(1.0 - WGS84_E2 * s * s)
        new = np.arctan2(Z + WGS84_E2 * n * s, p)
        done = bool(np.all(np.abs(new - lat) < 1e-15))
        lat = new
        if done:
            break
    s, c = np.sin(lat), np.cos(lat)
    h = p * c + Z * s - WGS84_A * np.sqrt(1.0 - WGS84_E2 * s * s)
    return np.stack([np.degrees(lat), np.degrees(lon), h], axis=-1)


def enu_rotation(lat_deg: float, lon_deg: float) -> FloatArray:
    """Rows are the local east, north and up unit vectors in ECEF at ``(lat, lon)``."""
    lat, lon = math.radians(lat_deg), math.radians(lon_deg)
    sl, cl, so, co = math.sin(lat), math.cos(lat), math.sin(lon), math.cos(lon)
    return np.array([[-so, co, 0.0], [-sl * co, -sl * so, cl], [cl * co, cl * so, sl]])


def ecef_to_enu(ecef: ArrayLike, origin_geodetic: ArrayLike) -> FloatArray:
    """ECEF points ``(..., 3)`` in the ENU tangent frame at ``origin_geodetic`` (lat, lon, h)."""
    o = np.asarray(origin_geodetic, dtype=float)
    R = enu_rotation(float(o[0]), float(o[1]))
    return (np.asarray(ecef, dtype=float) - geodetic_to_ecef(o)) @ R.T


def enu_to_ecef(enu: ArrayLike, origin_geodetic: ArrayLike) -> FloatArray:
    """Inverse of :func:`ecef_to_enu`."""
    o = np.asarray(origin_geodetic, dtype=float)
    R = enu_rotation(float(o[0]), float(o[1]))
    return np.asarray(enu, dtype=float) @ R + geodetic_to_ecef(o)


def _building_to_enu(rotation_deg: float) -> FloatArray:
    b = math.radians(rotation_deg)
    cb, sb = math.cos(b), math.sin(b)
    return np.array([[cb, sb, 0.0], [-sb, cb, 0.0], [0.0, 0.0, 1.0]])


@dataclass(frozen=True)
class Georeference:
    """Where a building's world frame sits on the WGS84 ellipsoid (module docstring)."""

    origin_lat: float
    origin_lon: float
    origin_alt_m: float = 0.0
    rotation_deg: float = 0.0
    scale: float = 1.0

    def bearing_deg(self, heading_deg: float) -> float:
        """Compass bearing (clockwise from true north, degrees in [0, 360)) of the horizontal
        direction ``heading_deg`` counter-clockwise from the building's ``+x`` axis.

        The building's ``+x`` has bearing ``rotation_deg + 90``; turning counter-clockwise
        lowers a bearing. True north is the origin's: the meridians' convergence across one
        building is far below a heading's uncertainty.
        """
        return (self.rotation_deg + 90.0 - heading_deg) % 360.0

    @property
    def origin(self) -> FloatArray:
        return np.array([self.origin_lat, self.origin_lon, self.origin_alt_m])

    def local_to_enu(self, local: ArrayLike) -> FloatArray:
        return self.scale * (np.asarray(local, dtype=float) @ _building_to_enu(self.rotation_deg).T)

    def enu_to_local(self, enu: ArrayLike) -> FloatArray:
        return (np.asarray(enu, dtype=float) @ _building_to_enu(self.rotation_deg)) / self.scale

    def local_to_geodetic(self, local: ArrayLike) -> FloatArray:
        """Building ``(..., 3)`` metres -> ``(..., 3)`` latitude, longitude (deg), height (m)."""
        return ecef_to_geodetic(enu_to_ecef(self.local_to_enu(local), self.origin))

    def geodetic_to_local(self, geodetic: ArrayLike) -> FloatArray:
        """Latitude, longitude (deg), ellipsoidal height (m) ``(..., 3)`` -> building metres."""
        return self.enu_to_local(ecef_to_enu(geodetic_to_ecef(geodetic), self.origin))


@dataclass(frozen=True)
class ControlPointFit:
    """A georeference fitted to control points, and how well it holds them.

    ``residuals_m`` are ``given local - local of the given geodetic point``, per point, in the
    building frame (metres).
    """

    georeference: Georeference
    residuals_m: FloatArray
    rms_m: float
    max_m: float


def fit_control_points(
    local: ArrayLike, geodetic: ArrayLike, *, fit_scale: bool = True
) -> ControlPointFit:
    """Least-squares similarity (rotation about up, optional scale, translation) from control
    points: building ``(N, 3)`` metres <-> ``(N, 3)`` latitude, longitude (deg), height (m).

    The fit is linear in the ENU tangent plane: horizontally ``[e, n] = [[a, b], [-b, a]] [x, y]
    + t`` with ``a = s cos(rot)``, ``b = s sin(rot)``; vertically ``u = s z + t_u``. The plane is
    first the control points' mean, then the fitted origin's own (two refits make the stored
    origin + rotation exact in the origin's plane, as :class:`Georeference` applies it).
    Without ``fit_scale`` the rotation is the orthogonal Procrustes solution with ``s = 1``.
    """
    p = np.asarray(local, dtype=float)
    g = np.asarray(geodetic, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3 or g.shape != p.shape:
        raise GeoreferenceError("control points need matching (N, 3) local and geodetic arrays")
    if len(p) < 3:
        raise GeoreferenceError("at least three control points are needed")
    if not (np.all(np.isfinite(p)) and np.all(np.isfinite(g))):
        raise GeoreferenceError("control points must be finite")
    spread = float(np.max(np.linalg.norm(p[:, :2] - p[:, :2].mean(axis=0), axis=1)))
    if spread < 0.5:
        raise GeoreferenceError(
            "control points must spread at least 0.5 m horizontally to fix the rotation"
        )
    ecef = geodetic_to_ecef(g)
    plane = ecef_to_geodetic(ecef.mean(axis=0))
    geo = Georeference(float(plane[0]), float(plane[1]), float(plane[2]))
    for _ in range(3):
        enu = ecef_to_enu(ecef, plane)
        geo = _fit_in_plane(p, enu, plane, fit_scale)
        plane = geo.origin
    res = p - geo.geodetic_to_local(g)
    norms = np.linalg.norm(res, axis=1)
    return ControlPointFit(
        georeference=geo,
        residuals_m=res,
        rms_m=float(np.sqrt(np.mean(norms**2))),
        max_m=float(norms.max()),
    )


def _fit_in_plane(
    p: FloatArray, enu: FloatArray, plane: FloatArray, fit_scale: bool
) -> Georeference:
    x, y, z = p[:, 0], p[:, 1], p[:, 2]
    n = len(p)
    A = np.zeros((2 * n, 4))
    A[0::2] = np.column_stack([x, y, np.ones(n), np.zeros(n)])
    A[1::2] = np.column_stack([y, -x, np.zeros(n), np.ones(n)])
    rhs = np.empty(2 * n)
    rhs[0::2], rhs[1::2] = enu[:, 0], enu[:, 1]
    (a, b, te, tn), *_ = np.linalg.lstsq(A, rhs, rcond=None)
    rot = math.atan2(b, a)
    s = math.hypot(a, b) if fit_scale else 1.0
    if not fit_scale:
        M = _building_to_enu(math.degrees(rot))[:2, :2]
        t_h = (enu[:, :2] - p[:, :2] @ M.T).mean(axis=0)
        te, tn = float(t_h[0]), float(t_h[1])
    tu = float(np.mean(enu[:, 2] - s * z))
    origin = ecef_to_geodetic(enu_to_ecef(np.array([te, tn, tu]), plane))
    return Georeference(
        origin_lat=float(origin[0]),
        origin_lon=float(origin[1]),
        origin_alt_m=float(origin[2]),
        rotation_deg=math.degrees(rot) % 360.0,
        scale=s,
    )
