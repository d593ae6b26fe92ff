"""Camera orientation ``R_wc`` (camera-frame vectors -> world-frame vectors),
docs/conventions.md#orientation.

Euler convention: ``R_wc = Rz(yaw) @ Ry(pitch) @ Rx(roll)`` with the elementary right-handed
rotations about the *world* axes. All angles zero is a camera looking straight up: the camera's
optical axis ``z_c`` is world ``+z``, image ``+u`` (camera ``x_c``) is world ``+x`` and image ``+v``
(camera ``y_c``) is world ``+y``. Yaw is therefore the azimuth of image ``+u``, counter-clockwise
from world ``+x`` (east) toward ``+y`` (north), the same yaw a request's ``euler_deg`` carries.

Quaternions are ``[w, x, y, z]`` (scalar first) and describe the same ``R_wc``.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from .types import FloatArray

# A quaternion further than this from unit norm is an input error, not rounding.
QUATERNION_NORM_TOL = 1e-3


def rot_x(a: float) -> FloatArray:
    """Rotation by ``a`` radians about +x."""
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(a: float) -> FloatArray:
    """Rotation by ``a`` radians about +y."""
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(a: float) -> FloatArray:
    """Rotation by ``a`` radians about +z."""
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def R_from_euler(yaw: float, pitch: float, roll: float) -> FloatArray:
    """``R_wc = Rz(yaw) Ry(pitch) Rx(roll)``, angles in radians.

    Parameters
    ----------
    yaw, pitch, roll : float
        Radians. ``(0, 0, 0)`` is a level camera looking up with image +u along world +x.

    Returns
    -------
    ndarray, shape (3, 3)
    """
    cy, sy = math.cos(yaw), math.sin(yaw)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cr, sr = math.cos(roll), math.sin(roll)
    # Written out: three matrix products cost more than the whole Chen solve.
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def R_from_euler_deg(yaw: float, pitch: float, roll: float) -> FloatArray:
    """:func:`R_from_euler` with angles in degrees (the API's unit)."""
    return R_from_euler(math.radians(yaw), math.radians(pitch), math.radians(roll))


def euler_from_R(R: ArrayLike) -> tuple[float, float, float]:
    """Decompose ``R = Rz(yaw) Ry(pitch) Rx(roll)``.

    Returns
    -------
    (yaw, pitch, roll) : tuple of float
        Radians; ``pitch`` in [-pi/2, pi/2]. At gimbal lock (``|pitch| = pi/2``, the camera's x
        axis vertical) only ``yaw - roll`` (or ``yaw + roll``) is defined: roll is set to 0.
    """
    r00, r01, _, r10, r11, _, r20, r21, r22 = np.asarray(R, dtype=float).ravel().tolist()
    pitch = math.atan2(-r20, math.hypot(r21, r22))
    if math.hypot(r00, r10) < 1e-9:
        return math.atan2(-r01, r11), pitch, 0.0
    return math.atan2(r10, r00), pitch, math.atan2(r21, r22)


def heading_from_R(R: ArrayLike) -> float:
    """Heading of a camera: the yaw of :func:`euler_from_R`.

    Counter-clockwise from world +x (east) toward +y (north), radians in (-pi, pi]; it is the
    direction of image +u for a level camera and the same yaw a request's ``euler_deg`` uses.
    """
    return euler_from_R(R)[0]


def tilt_from_R(R: ArrayLike) -> tuple[float, float]:
    """``(pitch, roll)`` of :func:`euler_from_R`: the part of ``R`` that is not heading."""
    _, pitch, roll = euler_from_R(R)
    return pitch, roll


def tilt_matrix(R: ArrayLike) -> FloatArray:
    """Tilt-only rotation ``R_t = Ry(pitch) Rx(roll) = Rz(yaw)^T R``.

    ``R_t`` maps camera vectors into the frame of a *level* camera with the same heading, which
    is what de-rotating an image by the IMU's roll and pitch means.
    """
    m = np.asarray(R, dtype=float)
    yaw = heading_from_R(m)
    c, s = math.cos(yaw), math.sin(yaw)
    # Rz(-yaw) @ m, written out
    return np.array([c * m[0] + s * m[1], c * m[1] - s * m[0], m[2]])


def tilt_angle(R: ArrayLike) -> float:
    """Angle between the optical axis and world +z, radians (0 = looking straight up)."""
    m = np.asarray(R, dtype=float)
    return math.acos(max(-1.0, min(1.0, float(m[2, 2]))))


def with_yaw(R: ArrayLike, yaw: float) -> FloatArray:
    """``R`` with its heading replaced by ``yaw`` (tilt kept)."""
    return rot_z(yaw) @ tilt_matrix(R)


def R_from_quaternion(q: ArrayLike) -> FloatArray:
    """``R_wc`` from a unit quaternion ``[w, x, y, z]``.

    Raises
    ------
    ValueError
        If ``q`` is not 4 finite numbers of norm 1 (within :data:`QUATERNION_NORM_TOL`).
        Small rounding is renormalised away.
    """
    a = np.asarray(q, dtype=float).reshape(-1)
    if a.shape != (4,) or not np.all(np.isfinite(a)):
        raise ValueError("quaternion must be 4 finite numbers [w, x, y, z]")
    n = float(np.linalg.norm(a))
    if abs(n - 1.0) > QUATERNION_NORM_TOL:
        raise ValueError(f"quaternion [w, x, y, z] must have unit norm, got norm {n:.6g}")
    w, x, y, z = (a / n).tolist()
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def quaternion_from_R(R: ArrayLike) -> FloatArray:
    """Unit quaternion ``[w, x, y, z]`` (with ``w >= 0``) of a rotation matrix (Shepperd)."""
    m = np.asarray(R, dtype=float)
    tr = float(m[0, 0] + m[1, 1] + m[2, 2])
    if tr > 0:
        s = 2.0 * math.sqrt(tr + 1.0)
        q = [0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s]
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        q = [(m[2, 1] - m[1, 2]) / s, 0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s]
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        q = [(m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s]
    else:
        s = 2.0 * math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        q = [(m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s]
    out = np.array(q, dtype=float)
    out /= np.linalg.norm(out)
    return -out if out[0] < 0 else out


def rotvec_to_R(w: ArrayLike) -> FloatArray:
    """Rodrigues: rotation by ``|w|`` radians about ``w / |w|``."""
    # R = cos(th) I + sin(th) [k]x + (1 - cos(th)) k k^T, in scalars: the covariance's
    # differences call this for every tilt step, where numpy's per-call overhead dominated.
    wx, wy, wz = np.asarray(w, dtype=float).tolist()
    th = math.sqrt(wx * wx + wy * wy + wz * wz)
    if th < 1e-15:
        return np.eye(3)
    kx, ky, kz = wx / th, wy / th, wz / th
    c, s = math.cos(th), math.sin(th)
    v = 1.0 - c
    return np.array(
        [
            [c + v * kx * kx, v * kx * ky - s * kz, v * kx * kz + s * ky],
            [v * ky * kx + s * kz, c + v * ky * ky, v * ky * kz - s * kx],
            [v * kz * kx - s * ky, v * kz * ky + s * kx, c + v * kz * kz],
        ]
    )


def perturb_world(R: ArrayLike, dx: float, dy: float, dz: float) -> FloatArray:
    """``exp([dx, dy, dz]) @ R``: a small rotation about the *world* axes applied to ``R_wc``.

    This is how :class:`~server.positioning.types.InputSigmas` defines IMU tilt (dx, dy) and yaw
    (dz) errors; tests draw their noise with it too.
    """
    return rotvec_to_R((dx, dy, dz)) @ np.asarray(R, dtype=float)


def is_rotation(R: ArrayLike, tol: float = 1e-6) -> bool:
    """True when ``R`` is a finite proper rotation matrix within ``tol``."""
    m = np.asarray(R, dtype=float)
    if m.shape != (3, 3) or not np.all(np.isfinite(m)):
        return False
    return bool(np.allclose(m.T @ m, np.eye(3), atol=tol) and abs(np.linalg.det(m) - 1.0) < tol)
