"""Camera geometry for the simulator: rotations, pinhole projection, disc conics.

Conventions (docs/conventions.md):

- ``R_wc`` takes camera-frame vectors to world-frame vectors; from Euler degrees
  ``R_wc = Rz(yaw) · Ry(pitch) · Rx(roll)``. All zero: the camera looks straight up with image
  ``+u`` along world ``+x`` and ``+v`` along world ``+y`` (so ``R_wc = I``).
- Camera frame is OpenCV's: ``x`` right, ``y`` down, ``z`` out of the lens.
- Pixels: origin at the top-left pixel's centre, ``u`` right, ``v`` down; OpenCV's
  ``k1 k2 p1 p2 k3`` distortion model.
- Ellipses: centre, *full* axis lengths in pixels, ``angle_deg`` of the major axis measured from
  ``+u`` toward ``+v``, in ``[0, 180)``.

This duplicates a little of ``server/positioning`` on purpose: the client never imports the
server. Everything here is plain numpy.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]

__all__ = [
    "Ellipse",
    "Intrinsics",
    "Pose",
    "beacon_center",
    "camera_matrix",
    "conic_to_ellipse",
    "disc_basis",
    "disc_boundary",
    "disc_conic",
    "disc_visibility",
    "distort_normalized",
    "ellipse_to_conic",
    "euler_to_matrix",
    "fit_conic",
    "image_ellipse",
    "matrix_to_euler",
    "matrix_to_quat",
    "pixel_rays",
    "project_points",
    "quat_to_matrix",
    "rot_x",
    "rot_y",
    "rot_z",
    "undistort_normalized",
    "undistorted_radius_limit",
]


class Intrinsics(Protocol):
    """Anything with pinhole intrinsics (``client.sim.models.Camera`` fits)."""

    @property
    def fx(self) -> float: ...
    @property
    def fy(self) -> float: ...
    @property
    def cx(self) -> float: ...
    @property
    def cy(self) -> float: ...
    @property
    def distortion(self) -> tuple[float, ...]: ...


# --------------------------------------------------------------------------- rotations


def rot_x(a: float) -> FloatArray:
    """Rotation by ``a`` radians about the x axis."""
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(a: float) -> FloatArray:
    """Rotation by ``a`` radians about the y axis."""
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(a: float) -> FloatArray:
    """Rotation by ``a`` radians about the z axis."""
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def euler_to_matrix(yaw_deg: float, pitch_deg: float, roll_deg: float) -> FloatArray:
    """``R_wc = Rz(yaw) · Ry(pitch) · Rx(roll)`` from angles in degrees."""
    return (
        rot_z(math.radians(yaw_deg))
        @ rot_y(math.radians(pitch_deg))
        @ rot_x(math.radians(roll_deg))
    )


def matrix_to_euler(R: ArrayLike) -> tuple[float, float, float]:
    """Inverse of :func:`euler_to_matrix`: ``(yaw, pitch, roll)`` in degrees.

    Pitch is in ``[-90, 90]``; at the gimbal lock (pitch ±90°) roll is set to zero.
    """
    M = np.asarray(R, dtype=float)
    sp = -M[2, 0]
    sp = min(1.0, max(-1.0, sp))
    pitch = math.asin(sp)
    if abs(sp) < 1.0 - 1e-12:
        yaw = math.atan2(M[1, 0], M[0, 0])
        roll = math.atan2(M[2, 1], M[2, 2])
    else:  # gimbal lock
        yaw = math.atan2(-M[0, 1], M[1, 1])
        roll = 0.0
    return math.degrees(yaw), math.degrees(pitch), math.degrees(roll)


def quat_to_matrix(q: ArrayLike) -> FloatArray:
    """Rotation matrix of a unit quaternion ``[w, x, y, z]`` (normalised first)."""
    w, x, y, z = np.asarray(q, dtype=float) / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def matrix_to_quat(R: ArrayLike) -> FloatArray:
    """Unit quaternion ``[w, x, y, z]`` (with ``w >= 0``) of a rotation matrix."""
    M = np.asarray(R, dtype=float)
    tr = M[0, 0] + M[1, 1] + M[2, 2]
    if tr > 0:
        s = 2.0 * math.sqrt(tr + 1.0)
        q = [0.25 * s, (M[2, 1] - M[1, 2]) / s, (M[0, 2] - M[2, 0]) / s, (M[1, 0] - M[0, 1]) / s]
    elif M[0, 0] > M[1, 1] and M[0, 0] > M[2, 2]:
        s = 2.0 * math.sqrt(1.0 + M[0, 0] - M[1, 1] - M[2, 2])
        q = [(M[2, 1] - M[1, 2]) / s, 0.25 * s, (M[0, 1] + M[1, 0]) / s, (M[0, 2] + M[2, 0]) / s]
    elif M[1, 1] > M[2, 2]:
        s = 2.0 * math.sqrt(1.0 + M[1, 1] - M[0, 0] - M[2, 2])
        q = [(M[0, 2] - M[2, 0]) / s, (M[0, 1] + M[1, 0]) / s, 0.25 * s, (M[1, 2] + M[2, 1]) / s]
    else:
        s = 2.0 * math.sqrt(1.0 + M[2, 2] - M[0, 0] - M[1, 1])
        q = [(M[1, 0] - M[0, 1]) / s, (M[0, 2] + M[2, 0]) / s, (M[1, 2] + M[2, 1]) / s, 0.25 * s]
    qa = np.asarray(q)
    qa /= np.linalg.norm(qa)
    return -qa if qa[0] < 0 else qa


@dataclass(frozen=True)
class Pose:
    """A camera pose: optical-centre position and orientation ``R_wc`` as a quaternion.

    Parameters
    ----------
    position : tuple of float
        World position of the optical centre, metres.
    quaternion : tuple of float
        ``[w, x, y, z]`` of ``R_wc``.
    """

    position: tuple[float, float, float]
    quaternion: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)

    @classmethod
    def from_euler(
        cls,
        position: Sequence[float],
        yaw_deg: float = 0.0,
        pitch_deg: float = 0.0,
        roll_deg: float = 0.0,
    ) -> Pose:
        """Pose from a position and Euler angles in degrees."""
        return cls.from_matrix(position, euler_to_matrix(yaw_deg, pitch_deg, roll_deg))

    @classmethod
    def from_matrix(cls, position: Sequence[float], R_wc: ArrayLike) -> Pose:
        """Pose from a position and a rotation matrix ``R_wc``."""
        q = matrix_to_quat(R_wc)
        return cls(
            (float(position[0]), float(position[1]), float(position[2])),
            (float(q[0]), float(q[1]), float(q[2]), float(q[3])),
        )

    @property
    def R_wc(self) -> FloatArray:
        """Camera-to-world rotation matrix."""
        return quat_to_matrix(self.quaternion)

    @property
    def C(self) -> FloatArray:
        """Optical centre as an array."""
        return np.asarray(self.position, dtype=float)

    def euler_deg(self) -> dict[str, float]:
        """``{"yaw", "pitch", "roll"}`` in degrees."""
        y, p, r = matrix_to_euler(self.R_wc)
        return {"yaw": y, "pitch": p, "roll": r}

    def to_camera(self, points_w: ArrayLike) -> FloatArray:
        """World points ``(N, 3)`` into the camera frame: ``R_wcᵀ (X - C)``."""
        P = np.atleast_2d(np.asarray(points_w, dtype=float))
        return (P - self.C) @ self.R_wc

    def to_body(self) -> dict[str, Any]:
        """Truth record: ``position``, ``quaternion``, ``euler_deg``."""
        return {
            "position": {"x": self.position[0], "y": self.position[1], "z": self.position[2]},
            "quaternion": list(self.quaternion),
            "euler_deg": self.euler_deg(),
        }


# --------------------------------------------------------------------------- projection


def camera_matrix(cam: Intrinsics) -> FloatArray:
    """The 3×3 matrix ``K``."""
    return np.array([[cam.fx, 0.0, cam.cx], [0.0, cam.fy, cam.cy], [0.0, 0.0, 1.0]])


def _dist5(distortion: Sequence[float]) -> tuple[float, float, float, float, float]:
    d = [*list(distortion)[:5], 0.0, 0.0, 0.0, 0.0, 0.0][:5]
    return d[0], d[1], d[2], d[3], d[4]


def distort_normalized(
    x: ArrayLike, y: ArrayLike, distortion: Sequence[float]
) -> tuple[FloatArray, FloatArray]:
    """Apply OpenCV's radial/tangential model to normalised coordinates."""
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    k1, k2, p1, p2, k3 = _dist5(distortion)
    r2 = x * x + y * y
    radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
    xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x)
    yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y
    return xd, yd


def undistort_normalized(
    xd: ArrayLike, yd: ArrayLike, distortion: Sequence[float], iterations: int = 20
) -> tuple[FloatArray, FloatArray]:
    """Invert :func:`distort_normalized` by fixed-point iteration (as ``cv2.undistortPoints``)."""
    xd = np.asarray(xd, dtype=float)
    yd = np.asarray(yd, dtype=float)
    k1, k2, p1, p2, k3 = _dist5(distortion)
    if not any((k1, k2, p1, p2, k3)):
        return xd.copy(), yd.copy()
    x, y = xd.copy(), yd.copy()
    for _ in range(iterations):
        r2 = x * x + y * y
        radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
        dx = 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x)
        dy = p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y
        x = (xd - dx) / radial
        y = (yd - dy) / radial
    return x, y


def project_points(
    points_w: ArrayLike, pose: Pose, cam: Intrinsics, distort: bool = True
) -> tuple[FloatArray, FloatArray]:
    """Project world points to pixels.

    Parameters
    ----------
    points_w : array_like, shape (N, 3)
        World points.
    pose : Pose
        Camera pose.
    cam : Intrinsics
        Camera intrinsics (and distortion).
    distort : bool
        Apply the lens distortion (when the camera has any).

    Returns
    -------
    uv : ndarray, shape (N, 2)
        Pixel coordinates (meaningless where ``depth <= 0``).
    depth : ndarray, shape (N,)
        ``z`` in the camera frame.
    """
    Pc = pose.to_camera(points_w)
    z = Pc[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        x = Pc[:, 0] / z
        y = Pc[:, 1] / z
    if distort and any(abs(c) > 0 for c in cam.distortion):
        x, y = distort_normalized(x, y, cam.distortion)
    uv = np.stack([cam.fx * x + cam.cx, cam.fy * y + cam.cy], axis=1)
    return uv, z


def pixel_rays(
    u: ArrayLike, v: ArrayLike, pose: Pose, cam: Intrinsics
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """World-frame ray directions (not normalised, camera ``z`` component 1) through pixels."""
    x = (np.asarray(u, dtype=float) - cam.cx) / cam.fx
    y = (np.asarray(v, dtype=float) - cam.cy) / cam.fy
    if any(abs(c) > 0 for c in cam.distortion):
        x, y = undistort_normalized(x, y, cam.distortion)
    R = pose.R_wc
    dx = R[0, 0] * x + R[0, 1] * y + R[0, 2]
    dy = R[1, 0] * x + R[1, 1] * y + R[1, 2]
    dz = R[2, 0] * x + R[2, 1] * y + R[2, 2]
    return dx, dy, dz


# --------------------------------------------------------------------------- discs and conics


def disc_basis(normal: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Orthonormal in-plane axes ``(e1, e2)`` of a disc with unit ``normal``.

    ``e1`` is world ``+x`` projected into the plane (world ``+y`` when the normal is along x).
    """
    n = np.asarray(normal, dtype=float)
    n = n / np.linalg.norm(n)
    ref = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = ref - n * (ref @ n)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(n, e1)
    return e1, e2


def disc_boundary(
    center: ArrayLike, normal: ArrayLike, diameter: float, n: int = 256
) -> FloatArray:
    """``n`` world points on the rim of a disc."""
    c = np.asarray(center, dtype=float)
    e1, e2 = disc_basis(normal)
    t = np.linspace(0.0, 2.0 * math.pi, n, endpoint=False)
    r = diameter / 2.0
    return c + r * np.cos(t)[:, None] * e1 + r * np.sin(t)[:, None] * e2


def beacon_center(
    lamp_center: ArrayLike, normal: ArrayLike, offset_xy: Sequence[float]
) -> FloatArray:
    """World centre of a beacon given its world ``(x, y)`` offset in the lamp plane.

    The horizontal offset vector is projected along the normal onto the lamp plane (exact for
    ceiling lamps; for a wall lamp the component along the normal is dropped).
    """
    n = np.asarray(normal, dtype=float)
    n = n / np.linalg.norm(n)
    o = np.array([offset_xy[0], offset_xy[1], 0.0])
    return np.asarray(lamp_center, dtype=float) + o - n * (o @ n)


def disc_homography(
    center: ArrayLike, normal: ArrayLike, pose: Pose, cam: Intrinsics
) -> FloatArray:
    """Homography from in-plane metric coordinates ``(x, y, 1)`` (axes of :func:`disc_basis`)
    to undistorted pixels."""
    e1, e2 = disc_basis(normal)
    Rcw = pose.R_wc.T
    t = Rcw @ (np.asarray(center, dtype=float) - pose.C)
    return camera_matrix(cam) @ np.column_stack([Rcw @ e1, Rcw @ e2, t])


def disc_conic(
    center: ArrayLike, normal: ArrayLike, diameter: float, pose: Pose, cam: Intrinsics
) -> FloatArray:
    """Exact image conic ``C`` (``pᵀ C p = 0``, ``p = [u, v, 1]``) of a disc's rim.

    Undistorted pinhole; the disc's inside maps to ``pᵀ C p < 0``. Scaled to unit Frobenius norm.
    """
    H = disc_homography(center, normal, pose, cam)
    Hi = np.linalg.inv(H)
    r = diameter / 2.0
    Q = np.diag([1.0, 1.0, -r * r])
    C = Hi.T @ Q @ Hi
    C = 0.5 * (C + C.T)
    return C / np.linalg.norm(C)


@dataclass(frozen=True)
class Ellipse:
    """An image ellipse: centre, full axis lengths, major-axis angle (from +u toward +v)."""

    center_px: tuple[float, float]
    major_px: float
    minor_px: float
    angle_deg: float = 0.0

    def to_body(self) -> dict[str, Any]:
        """API ``ellipse`` body."""
        return {
            "center_px": [self.center_px[0], self.center_px[1]],
            "major_px": self.major_px,
            "minor_px": self.minor_px,
            "angle_deg": self.angle_deg,
        }

    @classmethod
    def from_body(cls, body: dict[str, Any]) -> Ellipse:
        """Parse an API ``ellipse`` body."""
        c = body["center_px"]
        return cls(
            (float(c[0]), float(c[1])),
            float(body["major_px"]),
            float(body["minor_px"]),
            float(body.get("angle_deg", 0.0)),
        )


def conic_to_ellipse(C: ArrayLike) -> Ellipse:
    """Centre, full axes and angle of the ellipse ``pᵀ C p = 0``.

    Raises
    ------
    ValueError
        When the conic is not a real ellipse.
    """
    C = np.asarray(C, dtype=float)
    M = C[:2, :2]
    b = C[:2, 2]
    if np.linalg.det(M) <= 0:
        raise ValueError("conic is not an ellipse")
    centre = -np.linalg.solve(M, b)
    f = C[2, 2] + b @ centre  # value of the form at the centre
    w, V = np.linalg.eigh(M)  # ascending eigenvalues
    if w[0] < 0:  # negative definite: flip the sign of the whole form
        w, f = -w[::-1], -f
        V = V[:, ::-1]
    if f >= 0:
        raise ValueError("conic has no real points")
    semi = np.sqrt(-f / w)  # semi[0] is the major semi-axis (smallest eigenvalue)
    ex, ey = V[:, 0]
    angle = math.degrees(math.atan2(ey, ex)) % 180.0
    if angle >= 180.0 - 1e-12:
        angle = 0.0
    return Ellipse(
        (float(centre[0]), float(centre[1])), float(2.0 * semi[0]), float(2.0 * semi[1]), angle
    )


def ellipse_to_conic(e: Ellipse) -> FloatArray:
    """Conic matrix of an :class:`Ellipse` (inside negative)."""
    a, b = e.major_px / 2.0, e.minor_px / 2.0
    t = math.radians(e.angle_deg)
    R = np.array([[math.cos(t), -math.sin(t)], [math.sin(t), math.cos(t)]])
    M = R @ np.diag([1.0 / (a * a), 1.0 / (b * b)]) @ R.T
    c = np.asarray(e.center_px, dtype=float)
    C = np.zeros((3, 3))
    C[:2, :2] = M
    C[:2, 2] = C[2, :2] = -M @ c
    C[2, 2] = c @ M @ c - 1.0
    return C


def fit_conic(points: ArrayLike) -> FloatArray:
    """Algebraic least-squares conic through 2-D points (normalised for conditioning)."""
    P = np.asarray(points, dtype=float)
    m = P.mean(axis=0)
    s = np.sqrt(((P - m) ** 2).sum(axis=1).mean() / 2.0)
    x, y = ((P - m) / s).T
    D = np.column_stack([x * x, x * y, y * y, x, y, np.ones_like(x)])
    _, _, Vt = np.linalg.svd(D, full_matrices=False)
    A, B, Cc, Dd, E, F = Vt[-1]
    Cn = np.array([[A, B / 2, Dd / 2], [B / 2, Cc, E / 2], [Dd / 2, E / 2, F]])
    T = np.array([[1 / s, 0, -m[0] / s], [0, 1 / s, -m[1] / s], [0, 0, 1]])
    C = T.T @ Cn @ T
    return C / np.linalg.norm(C)


def image_ellipse(
    center: ArrayLike, normal: ArrayLike, diameter: float, pose: Pose, cam: Intrinsics
) -> Ellipse:
    """The image ellipse of a disc.

    Exact (from :func:`disc_conic`) when the camera has no distortion; with distortion the image
    is not an ellipse any more, and this is the least-squares ellipse through 360 distorted rim
    points, which is what an ellipse fit on the frame measures.
    """
    if not any(abs(c) > 0 for c in cam.distortion):
        return conic_to_ellipse(disc_conic(center, normal, diameter, pose, cam))
    rim = disc_boundary(center, normal, diameter, 360)
    uv, _ = project_points(rim, pose, cam, distort=True)
    return conic_to_ellipse(fit_conic(uv))


def undistorted_radius_limit(cam: Intrinsics, width: int, height: int) -> float | None:
    """Undistorted normalised radius a little beyond the image corners (None: no distortion).

    Points farther out than this are outside the image; the distortion polynomial must not be
    evaluated there (it can fold them back into the frame).
    """
    if not any(abs(c) > 0 for c in cam.distortion):
        return None
    u = np.array([-0.5, width - 0.5, -0.5, width - 0.5])
    v = np.array([-0.5, -0.5, height - 0.5, height - 0.5])
    x, y = undistort_normalized((u - cam.cx) / cam.fx, (v - cam.cy) / cam.fy, cam.distortion)
    return float(np.max(np.hypot(x, y))) * 1.05


def disc_visibility(
    center: ArrayLike,
    normal: ArrayLike,
    diameter: float,
    pose: Pose,
    cam: Intrinsics,
    width: int,
    height: int,
    margin_px: float = 1.0,
) -> str:
    """Whether a disc's image is ``"full"`` (inside the frame by ``margin_px``), ``"partial"``
    (cut by the frame edge) or ``"none"`` (out of view, behind the camera, or seen from behind).

    A disc that straddles the camera's focal plane counts as ``"none"``.
    """
    c = np.asarray(center, dtype=float)
    n = np.asarray(normal, dtype=float)
    if n @ (pose.C - c) <= 0:
        return "none"
    rim = disc_boundary(c, n, diameter, 128)
    Pc = pose.to_camera(rim)
    if np.any(Pc[:, 2] <= 1e-6):
        return "none"
    x, y = Pc[:, 0] / Pc[:, 2], Pc[:, 1] / Pc[:, 2]
    rlim = undistorted_radius_limit(cam, width, height)
    far = np.zeros(len(x), bool) if rlim is None else np.hypot(x, y) > rlim
    if rlim is not None:
        x, y = distort_normalized(x, y, cam.distortion)
    u = cam.fx * x + cam.cx
    v = cam.fy * y + cam.cy
    inside = (
        ~far
        & (u >= margin_px)
        & (u <= width - 1 - margin_px)
        & (v >= margin_px)
        & (v <= height - 1 - margin_px)
    )
    if inside.all():
        return "full"
    near = ~far & (u > -0.5) & (u < width - 0.5) & (v > -0.5) & (v < height - 0.5)
    if near.any():
        return "partial"
    # the disc may cover the whole frame: test the image centre's ray
    cu, cv = cam.cx, cam.cy
    dx, dy, dz = pixel_rays(np.array([cu]), np.array([cv]), pose, cam)
    d = np.array([dx[0], dy[0], dz[0]])
    den = n @ d
    if abs(den) > 1e-12:
        t = n @ (c - pose.C) / den
        if t > 0 and np.linalg.norm(pose.C + t * d - c) < diameter / 2.0:
            return "partial"
    return "none"
