"""Whitened residuals of the multi-lamp model and their Jacobian (docs/algorithms.md#multi-lamp).

:func:`pose_residuals` evaluates every measurement row for a batch of poses;
:func:`evaluate` gives the full residual vector (with the lamp priors) at one state and,
from the same batched evaluation of the pose and its 12 central-difference perturbations,
its Jacobian on demand.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._util import SolveError
from ..rotations import rotvec_to_R
from ..types import FloatArray
from .model import SYM_I, SYM_J, Model

# Central-difference steps of the pose Jacobian (metres, radians).
_H_C = 1e-6
_H_W = 1e-6
_ROT_STEPS = np.stack(
    [rotvec_to_R(s * _H_W * e) for e in np.eye(3) for s in (1.0, -1.0)]
)  # (6, 3, 3): +x, -x, +y, -y, +z, -z
_C_STEPS = np.stack([s * _H_C * e for e in np.eye(3) for s in (1.0, -1.0)])
_STEP_2H = 2.0 * np.array([_H_C] * 3 + [_H_W] * 3)[:, None]
_SYM_DIAG = np.array([1.0, 1.0, 1.0, 0.0, 0.0, 0.0])[:, None, None]


def log_so3(M: FloatArray) -> FloatArray:
    """Rotation vectors (B, 3) of rotation matrices (B, 3, 3) with angles below pi."""
    v = 0.5 * np.stack(
        [M[:, 2, 1] - M[:, 1, 2], M[:, 0, 2] - M[:, 2, 0], M[:, 1, 0] - M[:, 0, 1]], axis=1
    )
    s = np.sqrt(np.sum(v * v, axis=1))
    th = np.arctan2(s, 0.5 * (M[:, 0, 0] + M[:, 1, 1] + M[:, 2, 2] - 1.0))
    return v * (th / np.maximum(s, 1e-300) + (s <= 1e-12))[:, None]


def ellipse_features(md: Model, P: FloatArray, n: FloatArray) -> tuple[FloatArray, np.ndarray]:
    """Predicted (centre u, v, mean full axis, shape vector) of discs; and validity.

    ``P``, ``n``: (B, E, 3) disc centres and unit normals in the camera frame. The cone of
    :func:`server.positioning.projection.disc_cone`,
    ``q_ij = h^2 d_ij - h (n_i P_j + P_i n_j) + k n_i n_j`` with ``k = |P|^2 - rho^2``, becomes
    the pixel conic ``K^-T Q K^-1``; centre, semi-axes ``a >= b`` and angle follow as in
    :func:`server.positioning.projection.ellipse_from_conic`. The shape vector
    ``(a - b) (cos 2t, sin 2t)`` is written without dividing by the axis difference, so it is
    smooth through a circular outline.
    """
    h = np.sum(n * P, axis=-1)
    k = np.sum(P * P, axis=-1) - md.ellipse_radius_m * md.ellipse_radius_m
    nt, pt = n.transpose(2, 0, 1), P.transpose(2, 0, 1)
    ni, nj = nt[SYM_I], nt[SYM_J]
    q = (h * h) * _SYM_DIAG - h * (ni * pt[SYM_J] + pt[SYM_I] * nj) + k * (ni * nj)
    m = (md.conic_map @ q.reshape(6, -1)).reshape(q.shape)
    m = m * np.where(m[0] < 0, -1.0, 1.0)  # positive-definite quadratic part
    A, Cc, F, B, D, E = m
    det = A * Cc - B * B
    u0 = (B * E - Cc * D) / det
    v0 = (B * D - A * E) / det
    mF = -(F + D * u0 + E * v0)
    half = 0.5 * (A + Cc)
    dd = np.sqrt(0.25 * (A - Cc) ** 2 + B * B)
    ls, lb = half - dd, half + dd
    rs, rb = np.sqrt(ls), np.sqrt(lb)
    sq = np.sqrt(mF)
    g = sq / (rs * rb * (rs + rb))
    feat = np.stack([u0, v0, sq / rs + sq / rb, g * (Cc - A), -2.0 * g * B], axis=-1)
    ok = (det > 0) & (mF > 0) & (ls > 0) & (pt[2] > 0)
    return feat, np.all(ok, axis=-1) & np.all(np.isfinite(feat), axis=(-1, -2))


def pose_residuals(
    md: Model, C: FloatArray, R: FloatArray, dL: FloatArray
) -> tuple[FloatArray, np.ndarray]:
    """Whitened measurement rows (+ IMU prior rows) for a batch of poses.

    ``C`` (B, 3), ``R`` (B, 3, 3), ``dL`` (n, 3) lamp offsets. Returns (B, M) and validity (B,).
    """
    Lw = md.lamp_xyz + dL
    Bn = C.shape[0]
    valid = np.ones(Bn, dtype=bool)
    parts = []
    with np.errstate(all="ignore"):
        if len(md.point_lamp):
            Pc = ((Lw[md.point_lamp] + md.point_offset)[None, :, :] - C[:, None, :]) @ R
            z = Pc[..., 2]
            valid &= np.all(z > 1e-9, axis=1)
            uv = Pc[..., :2] / z[..., None] * md.focal_px + md.principal_px - md.point_px
            parts.append((uv / md.point_sigma[:, None]).reshape(Bn, -1))
        if len(md.ellipse_lamp):
            P = (Lw[md.ellipse_lamp][None, :, :] - C[:, None, :]) @ R
            n = md.lamp_normal[md.ellipse_lamp][None, :, :] @ R
            feat, ok = ellipse_features(md, P, n)
            valid &= ok
            res = np.einsum("eij,bej->bei", md.ellipse_whitening, feat - md.ellipse_meas)
            parts.append(res.reshape(Bn, -1))
        if len(md.rss_lamp):
            pd = C + R @ md.pd_offset_c
            nr = R @ md.pd_normal_c
            dv3 = pd[:, None, :] - Lw[md.rss_lamp][None, :, :]
            d = np.sqrt(np.sum(dv3 * dv3, axis=-1))
            cphi = np.sum(dv3 * md.lamp_normal[md.rss_lamp][None], axis=-1) / d
            cpsi = -np.sum(dv3 * nr[:, None, :], axis=-1) / d
            valid &= np.all((cphi > 1e-9) & (cpsi > 1e-9), axis=1)
            k = md.rss_coef
            logp = k[:, 0] + k[:, 1] * np.log(cphi) + k[:, 2] * np.log(cpsi) - k[:, 3] * np.log(d)
            parts.append((md.rss_log - logp) / md.rss_sigma)
        if md.R_imu is not None:
            parts.append(log_so3(R @ md.R_imu.T) / md.imu_sigma)
        r = np.concatenate(parts, axis=1)
    return r, valid & np.all(np.isfinite(r), axis=1)


@dataclass(frozen=True)
class Evaluation:
    """The residuals at one state, and what its Jacobian is assembled from on demand.

    Attributes
    ----------
    r : ndarray, shape (n_rows,)
        Whitened residual vector (measurements, IMU prior, lamp priors).
    batch : ndarray, shape (13, n_meas + IMU rows)
        Pose rows of the state and of its 12 central-difference perturbations.
    """

    r: FloatArray
    batch: FloatArray

    def jacobian(self, md: Model) -> FloatArray:
        """``d r / d (C, w, dL)``: central differences of the pose; ``d r / d L_i = - d r / d C``
        on lamp ``i``'s rows; the lamp priors are linear."""
        rp = self.batch
        Jp = ((rp[1:13:2] - rp[2:13:2]) / _STEP_2H).T  # (Mp, 6)
        n, Mm, Mp = md.n, md.n_meas, rp.shape[1]
        J = np.zeros((Mp + 3 * n, 6 + 3 * n))
        J[:Mp, :6] = Jp
        rows = np.arange(Mm)
        cols = 6 + 3 * md.row_lamp
        for k in range(3):
            J[rows, cols + k] = -Jp[:Mm, k]
        j = np.arange(3 * n)
        J[Mp + j, 6 + j] = md.lamp_weight
        return J


def evaluate(md: Model, C: FloatArray, R: FloatArray, dL: FloatArray) -> Evaluation | None:
    """Residuals at one state (None where the model is invalid), with its Jacobian's inputs.

    One batched evaluation of the state and its 12 central-difference pose perturbations; the
    Jacobian (:meth:`Evaluation.jacobian`) is assembled only for states the solver keeps.
    """
    Cb = np.repeat(C[None], 13, axis=0)
    Cb[1:7] += _C_STEPS
    Rb = np.concatenate([np.repeat(R[None], 7, axis=0), _ROT_STEPS @ R], axis=0)
    rp, ok = pose_residuals(md, Cb, Rb, dL)
    if not ok[0]:
        return None
    if not np.all(ok):
        raise SolveError("the pose is at the edge of a lamp's visibility (degenerate geometry)")
    return Evaluation(np.concatenate([rp[0], dL.ravel() * md.lamp_weight]), rp)
