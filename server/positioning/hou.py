"""``rss-aoa``: Hou et al., IEEE Photonics J. 2016 (docs/algorithms.md#papers), section 2.

The camera gives the bearing of the lamp (AOA), the photodiode the received signal strength
(RSS), the gyroscope the orientation. In this project's conventions:

* bearing, camera -> lamp, world frame: ``v = R_wc K^-1 [u, v, 1]^T / |...|`` (eq. 10-11, 14);
* irradiance and incidence angles (eq. 4-5): ``cos phi = n_t . (-v)``, ``cos psi = n_r . v``,
  ``n_r`` the photodiode normal (``R_wc`` times ``CameraIntrinsics.pd_normal_c``, default the
  optical axis ``R_wc[:, 2]``);
* distance from the RSS model, Hou eq. 6 (electrical, ``P = c cos^{2m} phi cos^2 psi / d^4``) or
  the optical form ``RSS = a (m + 1) cos^m phi cos^M psi / d^2``;
* ``C = L - s v`` with ``s`` the camera-lamp distance.

**Photodiode offset** (``CameraIntrinsics.pd_offset_c``, camera frame; eq. 15). The RSS gives the
distance ``d`` from the *photodiode*, which sits at ``C + R_wc o``.

* ``mode="paper"``: eq. 15-17 as the paper solves them with one bearing: the angles ``phi, psi``
  of eq. 16 are taken from the camera's bearing, the photodiode's distance to the lamp plane is
  ``d cos phi`` (eq. 4 for a ceiling lamp: ``z_t - z_r2 = d cos phi``), the camera's is that
  minus ``n_t . R_wc o``, and the camera sits on its bearing at that plane distance (eq. 14/17
  with ``tan theta_p = rho / (z_t - z_r1)``). Exact with no offset, biased by about
  ``|o| sin(theta)`` with one.
* ``mode="best"``: exact. ``s`` solves ``|s v - R_wc o| = d`` (a quadratic, larger root)
  with ``phi, psi`` re-evaluated along the photodiode's own line of sight, iterated to
  convergence (two or three passes for a 5 cm offset).

Reading of eq. 15: as printed, ``I_r1 = I_r + d1 (cos(a_r + w1) sin t_r, sin(a_r + w1) sin t_r,
cos t_r)`` puts the device offsets along the receiver's *normal* when the phone is level
(``t_r = 0`` gives ``d1 (0, 0, 1)``), which cannot be meant: the experiment has camera and PD
5 cm either side of the receiver centre in the phone's plane (``w1 = 0``, ``w2 = 180`` deg). The
intended offsets lie in the receiver plane at angle ``w`` from the receiver's axis, rotating with
the phone: ``d R_wc (cos w, sin w, 0)``, see :func:`hou_device_offset`, taking the receiver's axis
as the camera's ``x_c``. :func:`pd_offset_from_hou` converts ``d1, w1, d2, w2`` to
``pd_offset_c``.

Misprints noted (docs/algorithms.md#hou-misprints): eq. 14 and 17 print ``(z_t - z_r1)^2`` in the
denominator of ``tan theta_p``; the geometry says ``z_t - z_r1`` (the two agree only at 1 m
vertical distance), see :func:`hou_polar_angle`. Eq. 14 also writes
``alpha_p = atan((x_t - x_r1) / (y_t - y_r1))``, an angle from the y axis, while the text and
eq. 18 define it from the x axis; the bearing vector used here needs neither. Heading: this
method does not determine it; the IMU's yaw is
reported (``inputs_used`` says ``imu_yaw_as_heading``).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from ._util import SolveError, positive, rotation, unit3, vec2, vec3
from .rotations import heading_from_R, perturb_world
from .types import CameraIntrinsics, InputSigmas, Lamp, Observation, PoseEstimate, RssModel
from .uncertainty import Solved, with_covariance

ALGORITHM = "rss-aoa"


def lambertian_order_from_half_angle(phi_half_rad: float) -> float:
    """Lambertian order ``m = -ln 2 / ln cos(Phi_1/2)`` (Hou eq. 1).

    ``Phi_1/2`` is the semi-angle at half illuminance, radians, in (0, pi/2).
    62.5 deg (Cree XM-L, Hou section 3) gives m = 0.897.
    """
    if not 0.0 < phi_half_rad < 0.5 * math.pi:
        raise ValueError("half-power semi-angle must be in (0, pi/2) radians")
    return -math.log(2.0) / math.log(math.cos(phi_half_rad))


def _cosines(
    lamp_pos: ArrayLike, lamp_normal: ArrayLike, rx_pos: ArrayLike, rx_normal: ArrayLike
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    L = np.asarray(lamp_pos, dtype=float)
    X = np.asarray(rx_pos, dtype=float)
    nt = np.asarray(lamp_normal, dtype=float)
    nt = nt / np.linalg.norm(nt)
    nr = np.asarray(rx_normal, dtype=float)
    nr = nr / np.linalg.norm(nr, axis=-1, keepdims=True)
    dv = X - L
    d = np.linalg.norm(dv, axis=-1)
    cphi = (dv @ nt) / d  # eq. 4
    cpsi = -np.sum(dv * nr, axis=-1) / d  # eq. 5
    return d, cphi, cpsi


def rss_electrical(
    lamp_pos: ArrayLike,
    lamp_normal: ArrayLike,
    rx_pos: ArrayLike,
    rx_normal: ArrayLike,
    c: float,
    m: float,
) -> np.ndarray | float:
    """Hou eq. 6: ``P = c cos^{2m} phi cos^2 psi / d^4`` (0 outside either half-space).

    ``rx_pos`` (..., 3) is the photodiode position, ``rx_normal`` its normal (broadcast).
    """
    d, cphi, cpsi = _cosines(lamp_pos, lamp_normal, rx_pos, rx_normal)
    ok = (cphi > 0) & (cpsi > 0)
    p = np.where(ok, c * np.clip(cphi, 0, None) ** (2 * m) * cpsi**2 / d**4, 0.0)
    return float(p) if p.ndim == 0 else p


def rss_optical(
    lamp_pos: ArrayLike,
    lamp_normal: ArrayLike,
    rx_pos: ArrayLike,
    rx_normal: ArrayLike,
    a: float,
    m: float,
    M: float = 1.0,
) -> np.ndarray | float:
    """Optical-power form ``RSS = a (m + 1) cos^m phi cos^M psi / d^2`` (Hou eq. 1 family)."""
    d, cphi, cpsi = _cosines(lamp_pos, lamp_normal, rx_pos, rx_normal)
    ok = (cphi > 0) & (cpsi > 0)
    p = np.where(
        ok, a * (m + 1) * np.clip(cphi, 0, None) ** m * np.clip(cpsi, 0, None) ** M / d**2, 0.0
    )
    return float(p) if p.ndim == 0 else p


def rss_forward(
    model: RssModel,
    lamp_pos: ArrayLike,
    lamp_normal: ArrayLike,
    rx_pos: ArrayLike,
    rx_normal: ArrayLike,
) -> np.ndarray | float:
    """RSS predicted by a lamp's fitted :class:`RssModel` at a photodiode pose."""
    m = model.lambertian_order
    if model.form == "electrical":
        if model.c is None:
            raise ValueError("electrical RSS model needs c")
        return rss_electrical(lamp_pos, lamp_normal, rx_pos, rx_normal, model.c, m)
    if model.a is None:
        raise ValueError("optical RSS model needs a")
    return rss_optical(
        lamp_pos, lamp_normal, rx_pos, rx_normal, model.a, m, model.receiver_exponent
    )


def distance_from_rss(model: RssModel, rss: float, cos_phi: float, cos_psi: float) -> float:
    """Invert the RSS model for the lamp-photodiode distance (eq. 16)."""
    if not (cos_phi > 0):
        raise SolveError("receiver is outside the lamp's emitting half-space")
    if not (cos_psi > 0):
        raise SolveError("photodiode faces away from the lamp")
    m = model.lambertian_order
    if model.form == "electrical":
        c = model.c
        if c is None or not c > 0:
            raise SolveError("electrical RSS model needs a positive c")
        return (c * cos_phi ** (2 * m) * cos_psi * cos_psi / rss) ** 0.25
    a = model.a
    if a is None or not a > 0:
        raise SolveError("optical RSS model needs a positive a")
    return math.sqrt(a * (m + 1) * cos_phi**m * cos_psi**model.receiver_exponent / rss)


def hou_polar_angle(rho: float, dz: float, *, printed: bool = False) -> float:
    """Incident polar angle ``theta_p`` from horizontal and vertical offsets (eq. 14/17).

    ``printed=True`` evaluates the misprinted ``atan(rho / dz^2)``; geometry is ``atan(rho / dz)``.
    """
    return math.atan2(rho, dz * dz if printed else dz)


def hou_device_offset(d: float, omega: float, R_wc: ArrayLike) -> np.ndarray:
    """Eq. 15 as meant: a device ``d`` from the receiver centre at angle ``omega`` in its plane.

    World offset ``d R_wc (cos omega, sin omega, 0)``; the receiver's axis is camera ``x_c``.
    """
    return d * (np.asarray(R_wc, dtype=float) @ np.array([math.cos(omega), math.sin(omega), 0.0]))


def hou_eq15_printed(d: float, omega: float, alpha_r: float, theta_r: float) -> np.ndarray:
    """Eq. 15 exactly as printed (for comparison only: vertical offsets for a level phone)."""
    return d * np.array(
        [
            math.cos(alpha_r + omega) * math.sin(theta_r),
            math.sin(alpha_r + omega) * math.sin(theta_r),
            math.cos(theta_r),
        ]
    )


def pd_offset_from_hou(d1: float, omega1: float, d2: float, omega2: float) -> tuple[float, ...]:
    """``pd_offset_c`` (photodiode minus camera, camera frame) from Hou's ``d1, w1, d2, w2``."""
    return (
        d2 * math.cos(omega2) - d1 * math.cos(omega1),
        d2 * math.sin(omega2) - d1 * math.sin(omega1),
        0.0,
    )


def _solve(
    u: float,
    v: float,
    R: tuple[float, ...],
    L: tuple[float, float, float],
    rss: float,
    model: RssModel,
    nt: tuple[float, float, float],
    o: tuple[float, float, float],
    nrc: tuple[float, float, float],
    cam: tuple[float, float, float, float],
    best_mode: bool,
) -> tuple[float, float, float, float]:
    """``(x, y, z, s)``; ``s`` is the camera-lamp distance."""
    fx, fy, cx, cy = cam
    a, b = (u - cx) / fx, (v - cy) / fy
    vx = R[0] * a + R[1] * b + R[2]
    vy = R[3] * a + R[4] * b + R[5]
    vz = R[6] * a + R[7] * b + R[8]
    k = 1.0 / math.sqrt(vx * vx + vy * vy + vz * vz)
    vx, vy, vz = vx * k, vy * k, vz * k
    # photodiode normal and offset in the world
    nx = R[0] * nrc[0] + R[1] * nrc[1] + R[2] * nrc[2]
    ny = R[3] * nrc[0] + R[4] * nrc[1] + R[5] * nrc[2]
    nz = R[6] * nrc[0] + R[7] * nrc[1] + R[8] * nrc[2]
    wx = R[0] * o[0] + R[1] * o[1] + R[2] * o[2]
    wy = R[3] * o[0] + R[4] * o[1] + R[5] * o[2]
    wz = R[6] * o[0] + R[7] * o[1] + R[8] * o[2]
    cphi = -(nt[0] * vx + nt[1] * vy + nt[2] * vz)  # bearing is camera -> lamp
    cpsi = nx * vx + ny * vy + nz * vz
    d = distance_from_rss(model, rss, cphi, cpsi)
    if not best_mode:
        s = d - (nt[0] * wx + nt[1] * wy + nt[2] * wz) / cphi
    else:
        vw = vx * wx + vy * wy + vz * wz
        ww = wx * wx + wy * wy + wz * wz
        s = math.inf
        for _ in range(30):
            disc = vw * vw - ww + d * d
            if disc < 0:
                raise SolveError("RSS distance is shorter than the photodiode offset allows")
            s_new = vw + math.sqrt(disc)  # larger root of |s v - w| = d
            if ww == 0.0 or abs(s_new - s) < 1e-12 * s_new:
                s = s_new
                break
            s = s_new
            # re-evaluate eq. 16's angles along the photodiode's own line of sight
            px, py, pz = s * vx - wx, s * vy - wy, s * vz - wz
            kp = 1.0 / math.sqrt(px * px + py * py + pz * pz)
            px, py, pz = px * kp, py * kp, pz * kp
            d = distance_from_rss(
                model, rss, -(nt[0] * px + nt[1] * py + nt[2] * pz), nx * px + ny * py + nz * pz
            )
    if not s > 0:
        raise SolveError("negative camera-lamp distance")
    return L[0] - s * vx, L[1] - s * vy, L[2] - s * vz, s


def rss_aoa(
    obs: Observation,
    lamp: Lamp,
    camera: CameraIntrinsics,
    R_wc: ArrayLike | None,
    *,
    mode: str = "paper",
    sigmas: InputSigmas | None = None,
) -> PoseEstimate:
    """Hou et al.'s RSS/AOA hybrid fix from one lamp (section 2.3, eq. 15-18).

    Parameters
    ----------
    obs : Observation
        ``center_px`` (lamp centre) and ``rss`` (in the units of the lamp's model) required.
    lamp : Lamp
        ``position``, ``normal`` and ``rss_model`` required.
    camera : CameraIntrinsics
        Intrinsics (Hou: ``fx = fy = z1 = 1230`` px), photodiode offset and normal.
    R_wc : array_like, shape (3, 3)
        Gyroscope orientation; its yaw is the reported heading.
    mode : {"paper", "best"}
        Photodiode-offset handling (module docstring); identical without an offset.
    sigmas : InputSigmas, optional
        Propagate pixel, IMU tilt / yaw, relative RSS and lamp survey noise.
    """
    if mode not in ("paper", "best"):
        return PoseEstimate.failure(ALGORITHM, f"unknown mode {mode!r}")
    try:
        est, fun, x0, sig = _rss_aoa(obs, lamp, camera, R_wc, mode, sigmas)
    except SolveError as e:
        return PoseEstimate.failure(ALGORITHM, str(e), mode)
    if fun is None or x0 is None or sig is None:
        return est
    return with_covariance(est, fun, x0, sig)


def _rss_aoa(
    obs: Observation,
    lamp: Lamp,
    camera: CameraIntrinsics,
    R_wc: ArrayLike | None,
    mode: str,
    sigmas: InputSigmas | None,
) -> Solved:
    u, v = vec2(obs.center_px, "center_px")
    rss = positive(obs.rss, "rss")
    L = vec3(lamp.position, "lamp position")
    nt = unit3(lamp.normal, "lamp normal")
    model: RssModel | None = lamp.rss_model
    if model is None:
        raise SolveError("missing input: lamp rss_model")
    positive(model.lambertian_order + 1.0, "lambertian order + 1")
    Rm = rotation(R_wc)
    R = tuple(Rm.ravel().tolist())
    o = vec3(camera.pd_offset_c, "pd_offset_c")
    nrc = (0.0, 0.0, 1.0) if camera.pd_normal_c is None else unit3(camera.pd_normal_c, "pd normal")
    cam = (float(camera.fx), float(camera.fy), float(camera.cx), float(camera.cy))
    best_mode = mode == "best"
    x, y, z, s = _solve(u, v, R, L, rss, model, nt, o, nrc, cam, best_mode)
    if not all(map(math.isfinite, (x, y, z))):
        raise SolveError("non-finite result")
    flags = []
    if not (-0.5 <= u <= camera.width - 0.5 and -0.5 <= v <= camera.height - 0.5):
        flags.append("center-outside-image")
    est = PoseEstimate(
        algorithm=ALGORITHM,
        ok=True,
        position=np.array([x, y, z]),
        heading_rad=heading_from_R(Rm),
        inputs_used=(
            "center_px",
            "rss",
            "rss_model",
            "orientation",
            "intrinsics",
            "imu_yaw_as_heading",
        ),
        mode=mode,
        quality_flags=tuple(flags),
        diagnostics={"range_m": s},
    )
    if sigmas is None:
        return est, None, None, None
    x_in = np.array([u, v, 0.0, 0.0, 0.0, 0.0, *L])
    s_in = np.array(
        [sigmas.pixel_px] * 2
        + [sigmas.tilt_rad] * 2
        + [sigmas.yaw_rad, sigmas.rss_rel]
        + [sigmas.lamp_position_m] * 3
    )

    def fun(p: np.ndarray) -> np.ndarray:
        Rp = tuple(perturb_world(Rm, p[2], p[3], p[4]).ravel().tolist())
        res = _solve(
            p[0],
            p[1],
            Rp,
            (p[6], p[7], p[8]),
            rss * (1.0 + p[5]),
            model,
            nt,
            o,
            nrc,
            cam,
            best_mode,
        )
        return np.array(res[:3])

    return est, fun, x_in, s_in
