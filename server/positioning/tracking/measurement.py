"""The tight lamp measurement: one lamp's pixel centre (and outline size) given the camera pose.

The filter's state holds the camera centre and yaw; the IMU gives the tilt (pitch, roll) of the
frame. The predicted measurement is exactly what the service's single-fix solvers invert: the
centre of the projected disc's image ellipse (:func:`server.positioning.projection.disc_cone`,
the conic of a circle, not the projection of its centre, which differs off-axis) and the mean
of its full axes. With no diameter, the projected lamp centre.

Noise (the ``/v1/locate`` model, :class:`~server.positioning.types.InputSigmas`): pixel sigma on
each centre coordinate, axis sigma on each axis (so ``axis / sqrt 2`` on their mean), the IMU
tilt as a world-frame rotation about x and y (left of ``R_wc``), the lamp survey sigma per axis.
Tilt and survey errors are mapped into pixels by their Jacobians and added to the pixel noise;
the IMU yaw is a separate measurement of the state's heading. Jacobians are central
differences of one vectorised batch (19 poses).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..types import FloatArray
from .types import IPSI, IX, IY, IZ, N_STATE, LampMeasurement

# Central-difference steps: metres for positions, radians for angles.
_STEPS = np.array([1e-4, 1e-4, 1e-4, 1e-5, 1e-5, 1e-5, 1e-4, 1e-4, 1e-4])
_N_PARAM = 9


@lru_cache(maxsize=16)
def _k_inverse(fx: float, fy: float, cx: float, cy: float) -> FloatArray:
    return np.array([[1.0 / fx, 0.0, -cx / fx], [0.0, 1.0 / fy, -cy / fy], [0.0, 0.0, 1.0]])


class MeasurementError(ValueError):
    """The lamp cannot be predicted from this state (e.g. it is behind the camera)."""


@dataclass(frozen=True)
class Linearised:
    """A lamp measurement linearised at a state: ``z ~ h + H dx``, noise ``R``."""

    z: FloatArray
    h: FloatArray
    H: FloatArray
    R: FloatArray


def _rotations(params: FloatArray, pitch: float, roll: float) -> FloatArray:
    """``R_wc = Exp([ex, ey, 0]) Rz(psi) Ry(pitch) Rx(roll)`` for each row of ``params``."""
    psi, ex, ey = params[:, 3], params[:, 4], params[:, 5]
    cp, sp, cr, sr = math.cos(pitch), math.sin(pitch), math.cos(roll), math.sin(roll)
    tilt = np.array([[cp, sp * sr, sp * cr], [0.0, cr, -sr], [-sp, cp * sr, cp * cr]])
    c, s = np.cos(psi), np.sin(psi)
    k = psi.shape[0]
    rz = np.zeros((k, 3, 3))
    rz[:, 0, 0], rz[:, 0, 1], rz[:, 1, 0], rz[:, 1, 1], rz[:, 2, 2] = c, -s, s, c, 1.0
    # Rodrigues for the small world-frame tilt error about x and y.
    theta = np.hypot(ex, ey)
    safe = np.where(theta > 0, theta, 1.0)
    kx, ky = np.where(theta > 0, ex / safe, 1.0), np.where(theta > 0, ey / safe, 0.0)
    st, vt = np.sin(theta), 1.0 - np.cos(theta)
    e = np.zeros((k, 3, 3))
    e[:, 0, 0] = 1.0 - vt * ky * ky
    e[:, 0, 1] = vt * kx * ky
    e[:, 0, 2] = st * ky
    e[:, 1, 0] = vt * kx * ky
    e[:, 1, 1] = 1.0 - vt * kx * kx
    e[:, 1, 2] = -st * kx
    e[:, 2, 0] = -st * ky
    e[:, 2, 1] = st * kx
    e[:, 2, 2] = 1.0 - vt
    out: FloatArray = e @ rz @ tilt
    return out


def predict_batch(params: FloatArray, m: LampMeasurement, use_axis: bool) -> FloatArray:
    """Predicted ``[u, v(, mean_axis)]`` for each row ``[x, y, z, psi, ex, ey, Lx, Ly, Lz]``.

    Raises
    ------
    MeasurementError
        When the lamp is not in front of the camera for some row.
    """
    R = _rotations(params, m.pitch, m.roll)
    d = params[:, 6:9] - params[:, 0:3]
    P = np.einsum("kji,kj->ki", R, d)  # R^T d, camera frame
    if np.any(P[:, 2] <= 1e-6):
        raise MeasurementError("lamp-behind-camera")
    cam = m.camera
    if m.diameter_m is None:
        u = cam.fx * P[:, 0] / P[:, 2] + cam.cx
        v = cam.fy * P[:, 1] / P[:, 2] + cam.cy
        return np.stack([u, v], axis=1)
    n = np.einsum("kji,j->ki", R, m.lamp_normal)
    rho = 0.5 * m.diameter_m
    h = np.einsum("ki,ki->k", n, P)
    pp = np.einsum("ki,ki->k", P, P)
    eye = np.eye(3)[None]
    Q = (
        (h * h)[:, None, None] * eye
        - h[:, None, None] * (n[:, :, None] * P[:, None, :] + P[:, :, None] * n[:, None, :])
        + (pp - rho * rho)[:, None, None] * (n[:, :, None] * n[:, None, :])
    )
    kinv = _k_inverse(cam.fx, cam.fy, cam.cx, cam.cy)
    M = kinv.T[None] @ Q @ kinv[None]
    # The 2x2 algebra in closed form: batched LAPACK calls cost more than the arithmetic.
    a, b2, c2 = M[:, 0, 0], 0.5 * (M[:, 0, 1] + M[:, 1, 0]), M[:, 1, 1]
    bu, bv, c = M[:, 0, 2], M[:, 1, 2], M[:, 2, 2]
    det = a * c2 - b2 * b2
    with np.errstate(invalid="ignore", divide="ignore"):
        u0 = -(c2 * bu - b2 * bv) / det
        v0 = -(a * bv - b2 * bu) / det
        centre = np.stack([u0, v0], axis=1)
        k0 = c + bu * u0 + bv * v0
        mean, half = 0.5 * (a + c2), np.hypot(0.5 * (a - c2), b2)
        lam = np.stack([mean - half, mean + half], axis=1)
        axes = 2.0 * np.sqrt(-k0[:, None] / lam)
    if not np.all(np.isfinite(axes)):
        raise MeasurementError("lamp-outline-degenerate")
    cols = [centre[:, 0], centre[:, 1]]
    if use_axis:
        cols.append(axes.mean(axis=1))
    return np.stack(cols, axis=1)


def linearise(x: FloatArray, m: LampMeasurement) -> Linearised:
    """Measurement, prediction, Jacobian in the state and total noise at state ``x``.

    Raises
    ------
    MeasurementError
        When the lamp cannot be predicted (behind the camera, degenerate outline).
    """
    use_axis = m.mean_axis_px is not None and m.diameter_m is not None
    p0 = np.concatenate([x[[IX, IY, IZ, IPSI]], [0.0, 0.0], m.lamp_position])
    rows = np.repeat(p0[None], 2 * _N_PARAM + 1, axis=0)
    idx = np.arange(_N_PARAM)
    rows[1 + idx, idx] += _STEPS
    rows[1 + _N_PARAM + idx, idx] -= _STEPS
    y = predict_batch(rows, m, use_axis)
    J = (y[1 : 1 + _N_PARAM] - y[1 + _N_PARAM :]).T / (2.0 * _STEPS)
    H = np.zeros((y.shape[1], N_STATE))
    H[:, [IX, IY, IZ, IPSI]] = J[:, 0:4]
    s = m.sigmas
    lamp_sigma = s.lamp_position_m if m.lamp_sigma_m is None else m.lamp_sigma_m
    noise = [s.pixel_px**2, s.pixel_px**2]
    z = [float(m.center_px[0]), float(m.center_px[1])]
    if use_axis:
        assert m.mean_axis_px is not None
        noise.append(0.5 * s.axis_px**2)
        z.append(float(m.mean_axis_px))
    Jt, Jl = J[:, 4:6], J[:, 6:9]
    R = np.diag(noise) + (s.tilt_rad**2) * (Jt @ Jt.T) + (lamp_sigma**2) * (Jl @ Jl.T)
    return Linearised(z=np.asarray(z), h=y[0], H=H, R=R)
