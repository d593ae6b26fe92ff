"""Pinhole projection of points and lamp discs, image conics, and lens distortion helpers.

Conventions (docs/conventions.md#camera-frame-and-intrinsics): pixel origin at the top-left pixel's
centre, ``u`` right, ``v`` down; camera frame OpenCV (x right, y down, z out of the lens); ``R_wc``
maps camera vectors to world vectors, so a world point ``X`` is at ``P_c = R_wc^T (X - C)`` in the
camera frame of a camera with optical centre ``C``. An :class:`~server.positioning.types.Ellipse`
has full axis lengths and ``angle_rad`` = direction of the major axis measured from image ``+u``
toward ``+v`` (OpenCV's ``RotatedRect`` angle when its width is the major axis), in ``[0, pi)``.

Lens distortion: the positioning algorithms take *undistorted* pixel features. The service (or
the vision pipeline) removes OpenCV-model distortion with :func:`undistort_points` on the centre,
the beacon and, for ellipses, on the contour points before fitting (:func:`undistort_observation`
approximates that from a fitted ellipse when the contour is gone). No OpenCV is needed here.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
from numpy.typing import ArrayLike

from .types import CameraIntrinsics, Ellipse, FloatArray, Observation


def camera_point(X_w: ArrayLike, C: ArrayLike, R_wc: ArrayLike) -> FloatArray:
    """World point(s) ``X_w`` (..., 3) in the camera frame: ``R_wc^T (X_w - C)``."""
    X = np.asarray(X_w, dtype=float)
    return (X - np.asarray(C, dtype=float)) @ np.asarray(R_wc, dtype=float)


def project_points(
    X_w: ArrayLike, C: ArrayLike, R_wc: ArrayLike, camera: CameraIntrinsics
) -> FloatArray:
    """Pixel coordinates (..., 2) of world points; NaN where a point is not in front of the lens.

    Parameters
    ----------
    X_w : array_like, shape (..., 3)
        World points, metres.
    C : array_like, shape (3,)
        Camera optical centre in the world frame.
    R_wc : array_like, shape (3, 3)
        Camera-to-world rotation.
    camera : CameraIntrinsics
        Pinhole intrinsics (distortion is not applied; see :func:`distort_points`).
    """
    P = camera_point(X_w, C, R_wc)
    z = P[..., 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        u = camera.fx * P[..., 0] / z + camera.cx
        v = camera.fy * P[..., 1] / z + camera.cy
    out = np.stack([u, v], axis=-1)
    out[z <= 0] = np.nan
    return out


def project_point(
    X_w: ArrayLike, C: ArrayLike, R_wc: ArrayLike, camera: CameraIntrinsics
) -> FloatArray:
    """Pixel ``(u, v)`` of one world point.

    Raises
    ------
    ValueError
        If the point is not in front of the camera (``z_c <= 0``).
    """
    uv = project_points(np.asarray(X_w, dtype=float).reshape(3), C, R_wc, camera)
    if not np.all(np.isfinite(uv)):
        raise ValueError("point is behind the camera")
    return uv


def pixel_ray(uv: ArrayLike, camera: CameraIntrinsics) -> FloatArray:
    """``K^-1 [u, v, 1]^T``: the camera-frame ray through pixel(s) ``uv`` (z component 1)."""
    p = np.asarray(uv, dtype=float)
    x = (p[..., 0] - camera.cx) / camera.fx
    y = (p[..., 1] - camera.cy) / camera.fy
    return np.stack([x, y, np.ones_like(x)], axis=-1)


def disc_cone(P_c: ArrayLike, n_c: ArrayLike, radius: float) -> FloatArray:
    """Cone (3x3 quadric in camera coordinates) through the camera centre and a 3-D circle.

    A camera-frame direction ``X`` sees the circle (centre ``P``, unit normal ``n``, radius
    ``rho``) iff ``X^T Q X = 0`` with, for ``h = n . P``,

    ``Q = h^2 I - h (n P^T + P n^T) + (|P|^2 - rho^2) n n^T``

    (scale the ray onto the plane, ``h X / (n . X)``, and ask it to be ``rho`` from ``P``).
    The pixel conic is ``K^-T Q K^-1``. This exact form is what :mod:`.conic` inverts.
    """
    P = np.asarray(P_c, dtype=float)
    n = np.asarray(n_c, dtype=float)
    n = n / np.linalg.norm(n)
    h = float(n @ P)
    return (
        h * h * np.eye(3)
        - h * (np.outer(n, P) + np.outer(P, n))
        + (float(P @ P) - radius * radius) * np.outer(n, n)
    )


def disc_conic(
    center_w: ArrayLike,
    normal_w: ArrayLike,
    diameter: float,
    C: ArrayLike,
    R_wc: ArrayLike,
    camera: CameraIntrinsics,
) -> FloatArray:
    """Exact pixel conic (3x3, ``p^T M p = 0`` for ``p = [u, v, 1]``) of a lamp disc."""
    Rm = np.asarray(R_wc, dtype=float)
    P = camera_point(center_w, C, Rm)
    n = Rm.T @ np.asarray(normal_w, dtype=float)
    Q = disc_cone(P, n, 0.5 * diameter)
    Kinv = np.linalg.inv(camera.K)
    return Kinv.T @ Q @ Kinv


def conic_from_ellipse(e: Ellipse) -> FloatArray:
    """Pixel conic matrix of an ellipse, normalised so the value at the centre is -1."""
    a = 0.5 * e.major_px
    b = 0.5 * e.minor_px
    c, s = math.cos(e.angle_rad), math.sin(e.angle_rad)
    ia, ib = 1.0 / (a * a), 1.0 / (b * b)
    A = c * c * ia + s * s * ib
    B = c * s * (ia - ib)  # half the xy coefficient
    Cc = s * s * ia + c * c * ib
    u0, v0 = float(e.center[0]), float(e.center[1])
    D = -(A * u0 + B * v0)
    E = -(B * u0 + Cc * v0)
    F = A * u0 * u0 + 2 * B * u0 * v0 + Cc * v0 * v0 - 1.0
    return np.array([[A, B, D], [B, Cc, E], [D, E, F]])


def ellipse_from_conic(M: ArrayLike) -> Ellipse:
    """Centre, full axes and major-axis angle of a pixel conic.

    Raises
    ------
    ValueError
        If the conic is not a real ellipse (a lamp seen edge-on or crossing the horizon of the
        image plane projects to a parabola or hyperbola).
    """
    m = np.asarray(M, dtype=float)
    m = 0.5 * (m + m.T)
    A, B, Cc = float(m[0, 0]), float(m[0, 1]), float(m[1, 1])
    D, E, F = float(m[0, 2]), float(m[1, 2]), float(m[2, 2])
    det = A * Cc - B * B
    if not det > 0:
        raise ValueError("conic is not an ellipse")
    if A < 0:  # make the quadratic part positive definite
        A, B, Cc, D, E, F = -A, -B, -Cc, -D, -E, -F
    u0 = (B * E - Cc * D) / det
    v0 = (B * D - A * E) / det
    F0 = F + D * u0 + E * v0  # conic value at the centre
    if not F0 < 0:
        raise ValueError("conic is an imaginary or degenerate ellipse")
    # eigenvalues of [[A, B], [B, C]]: the smaller one belongs to the major axis
    tr_half = 0.5 * (A + Cc)
    disc = math.hypot(0.5 * (A - Cc), B)
    lam_small, lam_big = tr_half - disc, tr_half + disc
    major = 2.0 * math.sqrt(-F0 / lam_small)
    minor = 2.0 * math.sqrt(-F0 / lam_big)
    angle = 0.5 * math.atan2(-2.0 * B, Cc - A) if disc > 0 else 0.0
    return Ellipse(np.array([u0, v0]), major, minor, angle % math.pi)


def disc_ellipse(
    center_w: ArrayLike,
    normal_w: ArrayLike,
    diameter: float,
    C: ArrayLike,
    R_wc: ArrayLike,
    camera: CameraIntrinsics,
) -> Ellipse:
    """Exact image ellipse of a disc (diameter ``D``, normal ``n``) for any camera pose.

    Its centre is *not* the projected disc centre when the disc is not parallel to the image
    plane; see :func:`projected_disc_center`.
    """
    return ellipse_from_conic(disc_conic(center_w, normal_w, diameter, C, R_wc, camera))


def projected_disc_center(
    center_w: ArrayLike, C: ArrayLike, R_wc: ArrayLike, camera: CameraIntrinsics
) -> FloatArray:
    """Pixel of the disc's centre (what Chen's and Hou's methods call the lamp centre)."""
    return project_point(center_w, C, R_wc, camera)


def disc_points(
    center_w: ArrayLike, normal_w: ArrayLike, diameter: float, n: int = 64
) -> FloatArray:
    """``n`` world points on the rim of a disc (for tests and contour simulation)."""
    nrm = np.asarray(normal_w, dtype=float)
    nrm = nrm / np.linalg.norm(nrm)
    helper = np.array([1.0, 0.0, 0.0]) if abs(nrm[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(nrm, helper)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(nrm, e1)
    t = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    r = 0.5 * diameter
    return np.asarray(center_w, dtype=float) + r * (
        np.cos(t)[:, None] * e1 + np.sin(t)[:, None] * e2
    )


def fit_ellipse(points: ArrayLike) -> Ellipse:
    """Direct least-squares ellipse fit (Fitzgibbon et al. 1999, Halir-Flusser's stable form).

    Raises
    ------
    ValueError
        For fewer than 5 points or a fit that is not an ellipse.
    """
    p = np.asarray(points, dtype=float).reshape(-1, 2)
    if len(p) < 5:
        raise ValueError("need at least 5 points to fit an ellipse")
    mu = p.mean(axis=0)
    sc = float(np.sqrt(((p - mu) ** 2).sum(axis=1).mean())) or 1.0
    x, y = ((p - mu) / sc).T  # conditioning
    D1 = np.stack([x * x, x * y, y * y], axis=1)
    D2 = np.stack([x, y, np.ones_like(x)], axis=1)
    S1, S2, S3 = D1.T @ D1, D1.T @ D2, D2.T @ D2
    T = -np.linalg.solve(S3, S2.T)
    Mred = S1 + S2 @ T
    Mred = np.array([Mred[2] / 2.0, -Mred[1], Mred[0] / 2.0])
    _, v = np.linalg.eig(Mred)
    v = np.real(v)
    cond = 4 * v[0] * v[2] - v[1] ** 2
    idx = np.flatnonzero(cond > 0)
    if idx.size == 0:
        raise ValueError("points do not fit an ellipse")
    a1 = v[:, idx[0]]
    A, Bxy, Cc = (float(x) for x in a1)
    D, E, F = (float(x) for x in T @ a1)
    Mn = np.array([[A, Bxy / 2, D / 2], [Bxy / 2, Cc, E / 2], [D / 2, E / 2, F]])
    # undo the conditioning: x_n = S (p - mu)
    Sm = np.array([[1 / sc, 0, -mu[0] / sc], [0, 1 / sc, -mu[1] / sc], [0, 0, 1]])
    return ellipse_from_conic(Sm.T @ Mn @ Sm)


def _dist_coeffs(camera: CameraIntrinsics) -> tuple[float, float, float, float, float]:
    d = [*camera.distortion, 0.0, 0.0, 0.0, 0.0, 0.0][:5]
    return d[0], d[1], d[2], d[3], d[4]


def distort_points(pts: ArrayLike, camera: CameraIntrinsics) -> FloatArray:
    """Apply OpenCV's radial-tangential model ``(k1, k2, p1, p2, k3)`` to ideal pixels."""
    k1, k2, p1, p2, k3 = _dist_coeffs(camera)
    p = np.asarray(pts, dtype=float)
    x = (p[..., 0] - camera.cx) / camera.fx
    y = (p[..., 1] - camera.cy) / camera.fy
    r2 = x * x + y * y
    rad = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
    xd = x * rad + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
    yd = y * rad + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
    return np.stack([xd * camera.fx + camera.cx, yd * camera.fy + camera.cy], axis=-1)


def undistort_points(pts: ArrayLike, camera: CameraIntrinsics, iterations: int = 20) -> FloatArray:
    """Remove OpenCV-model distortion from pixels (fixed-point iteration, as cv2.undistortPoints).

    Returns pixels of the ideal pinhole camera with the same ``K``. With no distortion
    coefficients the input is returned unchanged (as float).
    """
    p = np.asarray(pts, dtype=float)
    k1, k2, p1, p2, k3 = _dist_coeffs(camera)
    if not any((k1, k2, p1, p2, k3)):
        return p.copy()
    xd = (p[..., 0] - camera.cx) / camera.fx
    yd = (p[..., 1] - camera.cy) / camera.fy
    x, y = xd.copy(), yd.copy()
    for _ in range(iterations):
        r2 = x * x + y * y
        rad = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
        dx = 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
        dy = p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
        x = (xd - dx) / rad
        y = (yd - dy) / rad
    return np.stack([x * camera.fx + camera.cx, y * camera.fy + camera.cy], axis=-1)


def ellipse_points(e: Ellipse, n: int = 32) -> FloatArray:
    """``n`` pixel points on an ellipse's outline."""
    t = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    c, s = math.cos(e.angle_rad), math.sin(e.angle_rad)
    a, b = 0.5 * e.major_px, 0.5 * e.minor_px
    x, y = a * np.cos(t), b * np.sin(t)
    return np.stack([e.center[0] + c * x - s * y, e.center[1] + s * x + c * y], axis=1)


def undistort_observation(obs: Observation, camera: CameraIntrinsics) -> Observation:
    """Observation with centre, beacon and ellipse moved to the undistorted pinhole image.

    The ellipse is resampled on its outline, undistorted and refitted: exact for the outline's
    points, an approximation of what refitting the raw contour would give.

    Raises
    ------
    UndistortionError
        When the distortion model does not invert at the observation's pixels.
    """
    if not camera.distortion or not any(camera.distortion):
        return obs
    center = _undistorted(obs.center_px, camera, "center_px")
    beacon = None if obs.beacon_px is None else _undistorted(obs.beacon_px, camera, "beacon_px")
    ell = obs.ellipse
    if ell is not None:
        outline = _undistorted(ellipse_points(ell, 48), camera, "the ellipse")
        try:
            ell = fit_ellipse(outline)
        except ValueError:  # also LinAlgError: the outline collapsed
            raise UndistortionError(
                "the ellipse is no ellipse once undistorted with the camera's distortion"
            ) from None
    return replace(obs, center_px=center, beacon_px=beacon, ellipse=ell)


class UndistortionError(ValueError):
    """The camera's distortion model does not invert at an observation's pixels: the fixed
    point iteration diverged or left the pixels more than :data:`UNDISTORT_TOLERANCE_PX` from
    where the model sends them back (coefficients far outside a real lens's)."""


#: Largest re-distortion residual of an undistorted pixel that still counts as inverted.
UNDISTORT_TOLERANCE_PX = 1.0


def _undistorted(pts: ArrayLike, camera: CameraIntrinsics, what: str) -> FloatArray:
    p = np.asarray(pts, dtype=float)
    with np.errstate(all="ignore"):
        out = undistort_points(p, camera)
        back = distort_points(out, camera)
        residual = np.abs(back - p)
    if not (np.isfinite(out).all() and (residual <= UNDISTORT_TOLERANCE_PX).all()):
        raise UndistortionError(
            f"{what} cannot be undistorted with the camera's distortion coefficients (the "
            "model does not invert there)"
        )
    return out
