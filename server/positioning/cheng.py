"""``ellipse-pinhole``: Cheng et al., Photonics 2024 (docs/algorithms.md#papers), section 3.3.

Paper-faithful: the lamp's distance along the optical axis from its imaged size,
``Z_c = f D / d`` with ``d`` the mean of the fitted ellipse's full major and minor axes
(eq. 8-10), the lamp centre in the camera frame ``P_C = Z_c K^-1 [u, v, 1]^T`` through the
*ellipse centre* ``(u, v)``, and the camera ``C = L - R_wc P_C`` (eq. 11-12, written with this
project's ``R_wc``; the paper's eq. 2 uses its own axis order).

Both approximations are kept on purpose, because they are the method: for a tilted camera the
mean axis is not ``f D / Z_c`` and the ellipse centre is not the projected disc centre; that is
where the paper's error growth with tilt comes from. :func:`server.positioning.conic.conic_pose`
is the exact replacement.

Focal length: the paper has one ``f`` (``f/dx`` with square pixels). Here ``f = sqrt(fx fy)``
by default (the ellipse's axes lie along arbitrary directions, so neither ``fx`` nor ``fy`` is
preferable), or ``fx`` with ``focal="fx"``; identical for square pixels.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from ._util import SolveError, positive, rotation, unit3, vec2, vec3
from .rotations import heading_from_R, perturb_world, tilt_angle
from .types import (
    CameraIntrinsics,
    Ellipse,
    FloatArray,
    InputSigmas,
    Lamp,
    Observation,
    PoseEstimate,
)
from .uncertainty import Solved, with_covariance

ALGORITHM = "ellipse-pinhole"


def _solve(
    u: float,
    v: float,
    major: float,
    minor: float,
    R: tuple[float, ...],
    L: tuple[float, float, float],
    D: float,
    fx: float,
    fy: float,
    cx: float,
    cy: float,
    f: float,
) -> tuple[float, float, float, float]:
    d = 0.5 * (major + minor)  # eq. 10: mean of the axes as the imaged diameter
    if not d > 0:
        raise SolveError("ellipse axes must be positive")
    Z = f * D / d  # eq. 9
    px, py, pz = Z * (u - cx) / fx, Z * (v - cy) / fy, Z  # P_C = Z K^-1 [u, v, 1]
    # eq. 12: C = L - R_wc P_C
    x = L[0] - (R[0] * px + R[1] * py + R[2] * pz)
    y = L[1] - (R[3] * px + R[4] * py + R[5] * pz)
    z = L[2] - (R[6] * px + R[7] * py + R[8] * pz)
    return x, y, z, Z


def ellipse_pinhole(
    obs: Observation,
    lamp: Lamp,
    camera: CameraIntrinsics,
    R_wc: ArrayLike | None,
    *,
    focal: str = "geometric",
    sigmas: InputSigmas | None = None,
    model_error: bool = True,
) -> PoseEstimate:
    """Cheng et al.'s fix from the lamp ellipse, its diameter and the IMU orientation.

    Parameters
    ----------
    obs : Observation
        ``ellipse`` required (its centre is the paper's ``(u, v)``).
    lamp : Lamp
        ``position`` and ``diameter_m`` required.
    camera : CameraIntrinsics
    R_wc : array_like, shape (3, 3)
        Camera orientation (IMU); the heading reported is its yaw.
    focal : {"geometric", "fx"}
        Single focal length of eq. 9 (module docstring).
    sigmas : InputSigmas, optional
        Propagate ellipse centre / axis noise, IMU tilt and yaw, and the lamp survey.
    model_error : bool
        With ``sigmas``: also add ``b b^T``, ``b`` = this fix minus the exact conic pose from the
        same inputs, so the stated accuracy covers the method's own tilt bias (the covariance
        would otherwise describe noise only and be dishonest for tilted phones).
    """
    try:
        est, fun, x0, sig = _ellipse_pinhole(obs, lamp, camera, R_wc, focal, sigmas)
    except SolveError as e:
        return PoseEstimate.failure(ALGORITHM, str(e))
    if fun is None or x0 is None or sig is None:
        return est
    extra = None
    if model_error and est.R_wc is None:
        extra = _model_error(obs, lamp, camera, R_wc, est)
    return with_covariance(est, fun, x0, sig, extra)


def _model_error(
    obs: Observation,
    lamp: Lamp,
    camera: CameraIntrinsics,
    R_wc: ArrayLike | None,
    est: PoseEstimate,
) -> FloatArray | None:
    from .conic import conic_pose  # local: conic is the project's own method, not a dependency

    exact = conic_pose(obs, lamp, camera, R_wc, beacon_yaw=False)
    if not exact.ok or exact.position is None or est.position is None:
        return None
    b = est.position - exact.position
    return np.outer(b, b)


def _ellipse_pinhole(
    obs: Observation,
    lamp: Lamp,
    camera: CameraIntrinsics,
    R_wc: ArrayLike | None,
    focal: str,
    sigmas: InputSigmas | None,
) -> Solved:
    ell: Ellipse | None = obs.ellipse
    if ell is None:
        raise SolveError("missing input: ellipse")
    u, v = vec2(ell.center, "ellipse centre")
    major, minor = positive(ell.major_px, "ellipse major axis"), positive(ell.minor_px, "minor")
    D = positive(lamp.diameter_m, "lamp diameter")
    L = vec3(lamp.position, "lamp position")
    n = unit3(lamp.normal, "lamp normal")
    Rm = rotation(R_wc)
    if focal == "geometric":
        f = math.sqrt(camera.fx * camera.fy)
    elif focal == "fx":
        f = float(camera.fx)
    else:
        raise SolveError(f"unknown focal choice {focal!r}")
    R = tuple(Rm.ravel().tolist())
    x, y, z, Z = _solve(u, v, major, minor, R, L, D, camera.fx, camera.fy, camera.cx, camera.cy, f)
    if not all(map(math.isfinite, (x, y, z))):
        raise SolveError("non-finite result")
    if n[0] * (x - L[0]) + n[1] * (y - L[1]) + n[2] * (z - L[2]) <= 0:
        raise SolveError("camera would be behind the lamp's emitting side")
    flags = []
    if math.degrees(tilt_angle(Rm)) > 10.0:
        flags.append("tilt-approximation")  # the paper's mean-axis / ellipse-centre model
    est = PoseEstimate(
        algorithm=ALGORITHM,
        ok=True,
        position=np.array([x, y, z]),
        heading_rad=heading_from_R(Rm),
        inputs_used=("ellipse", "diameter", "orientation", "intrinsics", "imu_yaw_as_heading"),
        mode="paper",
        quality_flags=tuple(flags),
        diagnostics={"z_c_m": Z},
    )
    if sigmas is None:
        return est, None, None, None
    x_in = np.array([u, v, major, minor, 0.0, 0.0, 0.0, *L])
    s_in = np.array(
        [sigmas.pixel_px] * 2
        + [sigmas.axis_px] * 2
        + [sigmas.tilt_rad] * 2
        + [sigmas.yaw_rad]
        + [sigmas.lamp_position_m] * 3
    )
    cam = (camera.fx, camera.fy, camera.cx, camera.cy, f)

    def fun(p: np.ndarray) -> np.ndarray:
        Rp = tuple(perturb_world(Rm, p[4], p[5], p[6]).ravel().tolist())
        return np.array(_solve(p[0], p[1], p[2], p[3], Rp, (p[7], p[8], p[9]), D, *cam)[:3])

    return est, fun, x_in, s_in
