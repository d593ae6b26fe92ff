"""``multi-lamp``: one 6-DoF camera pose from several identified lamps in one frame.

The project's own method (docs/algorithms.md#multi-lamp).
Every measurement of every lamp enters one weighted least-squares problem, solved by
Levenberg-Marquardt (Marquardt 1963; Hartley and Zisserman, *Multiple View Geometry*, 2nd ed.,
appendix A6) from a closed-form start:

**Measurements** (each whitened by its own sigma of :class:`~.types.InputSigmas`):

* a lamp with an ellipse *and* a surveyed diameter: the five numbers of the outline, compared
  with the exact image of the disc (the conic ``K^-T Q K^-1`` of
  :func:`~.projection.disc_cone`): ellipse centre (``pixel_px``), mean full axis (range,
  ``axis_px / sqrt 2``) and the shape vector ``(major - minor) / 2 (cos 2 theta, sin 2 theta)``
  (tilt; ``axis_px / sqrt 2`` along it, ``(major - minor) ellipse_angle_rad`` across, floored at
  ``axis_px / sqrt 2``). The ellipse centre is modelled as what it is -- not the projected disc
  centre, which it is not under tilt -- so ``center_px`` is not used again for such a lamp;
* any other lamp: ``center_px`` as the projection of the lamp centre (a fitted ellipse's centre
  without a diameter is taken as that, flag ``ellipse-centre-as-lamp-centre``);
* a beacon pixel with a surveyed offset: the projection of ``lamp + offset``;
* an RSS reading with the lamp's model: ``ln RSS`` against the model at the photodiode's pose
  (sigma ``rss_rel``; the photodiode offset and normal of the camera profile apply);
* the IMU, when given: ``log(R R_imu^T)`` (world-frame rotation vector, the error model of
  :class:`~.types.InputSigmas`) with sigmas ``tilt_rad, tilt_rad, yaw_rad`` -- a tilt and a yaw
  prior weighed against the image evidence;
* each lamp's survey error: the lamp positions are estimated too, with a prior of
  ``Lamp.position_sigma_m`` (or ``InputSigmas.lamp_position_m`` when that is 0) per axis.
  Every image quantity depends on ``L - C`` only, so ``d r / d L_i = - d r / d C`` on lamp
  ``i``'s rows (errors-in-variables least squares, the survey noise lands in the covariance).

**Unknowns**: camera centre ``C``, orientation ``R_wc = exp([w]_x) R`` (world-frame increments)
and the lamp offsets. Jacobian: central differences of the pose, all 12 perturbed poses in one
vectorised evaluation.

**Start** (closed form):

* with an IMU: the lamp-centre (and beacon) rays ``R_imu K^-1 p`` intersected in the least-squares
  sense, ``sum (I - d d^T) C = sum (I - d d^T) X``; exact noise-free for two lamps;
* without: P3P on the three point features spanning the largest image triangle. The quartic is
  the Sylvester resultant of Grunert's two distance-ratio conics (Grunert 1841; Haralick et al.,
  IJCV 13(3), 1994, section 2), then the absolute orientation of the three points (Kabsch).
  Every admissible root is refined; the lowest cost wins. With three centre-only lamps all roots
  fit exactly: the one whose optical axis is nearest the lamps' facing direction is kept (a
  phone looks up at a ceiling), flag ``pose-ambiguous`` with the alternative in the diagnostics.
  Such a bare three-point fit is also singular near the P3P *danger cylinder* (through the three
  lamps, axis normal to their plane): the roots merge and swap under noise, and the linearised
  covariance no longer describes the error. ``p3p_cylinder_margin`` (relative distance from it)
  is reported and below 0.25 flagged ``p3p-near-singular``.

**Uncertainty**: the Gauss-Newton covariance ``(J^T J)^-1`` of the whitened problem at the
solution (Hartley and Zisserman, result 5.10); the position block is ``covariance``, the rotation
block (world-frame increments, rad^2) ``orientation_covariance``. A fit kept although it fails
the consistency test (``lamps-inconsistent``) has both scaled by its reduced chi-square
(``covariance_scale`` in the diagnostics): the inputs disagree by more than their sigmas say,
so the answer is less certain than they say.

**Outliers** (a misidentified lamp): no robust loss is used -- a plain least-squares fit, then a
chi-square test of the whole fit at ``alpha``. When it fails, every lamp is left out in turn;
the lamp whose removal leaves the most consistent fit (that must itself pass, with at least one
degree of freedom left to show it) is rejected and the test repeated (flag
``outlier-lamp-rejected``; ``lamp{i}.outlier = 1`` in the diagnostics). When no single lamp
explains the misfit, or too few lamps remain to show it, the fit is kept and flagged
``lamps-inconsistent``. Identification needs redundancy: without an IMU, five centre-only lamps
(or ellipses); with one, three.

**Degenerate inputs** fail with a reason: fewer than two lamps; no IMU and fewer than three
point features or all of them on one line (the rotation about the line is free); a lamp behind
the camera or a camera behind a lamp's emitting face.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike
from scipy.special import chdtrc, chdtri

from ._util import SolveError, beacon_offset3, positive, rotation, unit3, vec2, vec3
from .rotations import heading_from_R, rotvec_to_R
from .types import (
    CameraIntrinsics,
    Ellipse,
    FloatArray,
    InputSigmas,
    Lamp,
    Observation,
    PoseEstimate,
)

ALGORITHM = "multi-lamp"

# Central-difference steps of the pose Jacobian (metres, radians).
_H_C = 1e-6
_H_W = 1e-6
_ROT_STEPS = np.stack(
    [rotvec_to_R(s * _H_W * e) for e in np.eye(3) for s in (1.0, -1.0)]
)  # (6, 3, 3): +x, -x, +y, -y, +z, -z
_C_STEPS = np.stack([s * _H_C * e for e in np.eye(3) for s in (1.0, -1.0)])
_STEP_2H = 2.0 * np.array([_H_C] * 3 + [_H_W] * 3)[:, None]
_MIN_SIGMA = 1e-9
_COLLINEAR_REL = 1e-3  # second singular value / first of the point features' world positions
_AMBIGUOUS_DCHI2 = 9.0  # candidates this close in cost are indistinguishable by the image
_CYLINDER_MARGIN = 0.25  # flag a bare P3P fit this close (relative) to the danger cylinder


class _Inconsistent(SolveError):
    """The lamps cannot all be seen from one pose: a misidentified lamp, or a wrong IMU."""


@dataclass
class _Model:
    """Arrays of one problem (a subset of the input lamps)."""

    lamps: tuple[int, ...]  # input indices of the lamps in this model
    L: FloatArray  # (n, 3)
    normal: FloatArray  # (n, 3)
    sig_L: FloatArray  # (n,)
    pt_lamp: np.ndarray  # (P,) model lamp index
    pt_off: FloatArray  # (P, 3) world offset from the lamp centre (beacon) or 0
    pt_px: FloatArray  # (P, 2)
    pt_beacon: np.ndarray  # (P,) bool
    el_lamp: np.ndarray  # (E,)
    el_rho: FloatArray  # (E,)
    el_meas: FloatArray  # (E, 5) centre u, v, mean full axis, shape vector (2)
    el_W: FloatArray  # (E, 5, 5) whitening
    rs_lamp: np.ndarray  # (S,)
    rs_log: FloatArray  # (S,) ln RSS measured
    rs_coef: FloatArray  # (S, 4) ln K, exponent of cos phi, of cos psi, of d
    cam: tuple[float, float, float, float]
    T: FloatArray  # K^-1
    G: FloatArray  # (6, 6) cone -> pixel conic, see _conic_map
    fxy: FloatArray  # (2,)
    cxy: FloatArray  # (2,)
    inv_sig_L3: FloatArray  # (3 n,) 1 / lamp survey sigma per coordinate
    pd_o: FloatArray  # photodiode offset, camera frame
    pd_n: FloatArray  # photodiode normal, camera frame
    sig_px: float
    sig_rss: float
    R_imu: FloatArray | None
    imu_sig: FloatArray  # (3,)
    row_lamp: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))  # (M_meas,)
    flags: list[str] = field(default_factory=list)
    used: set[str] = field(default_factory=set)

    @property
    def n(self) -> int:
        return len(self.lamps)

    @property
    def n_meas(self) -> int:
        return 2 * len(self.pt_lamp) + 5 * len(self.el_lamp) + len(self.rs_lamp)

    @property
    def n_rows(self) -> int:
        return self.n_meas + (3 if self.R_imu is not None else 0) + 3 * self.n

    @property
    def dof(self) -> int:
        return self.n_rows - 6 - 3 * self.n


def _build(
    pairs: Sequence[tuple[Observation, Lamp]],
    idx: Sequence[int],
    camera: CameraIntrinsics,
    R_imu: FloatArray | None,
    sig: InputSigmas,
    use_rss: bool,
) -> _Model:
    fx, fy = positive(camera.fx, "fx"), positive(camera.fy, "fy")
    cx, cy = float(camera.cx), float(camera.cy)
    if not (math.isfinite(cx) and math.isfinite(cy)):
        raise SolveError("principal point is not finite")
    sp = max(float(sig.pixel_px), _MIN_SIGMA)
    sa = max(float(sig.axis_px), _MIN_SIGMA)
    sth = max(float(sig.ellipse_angle_rad), 0.0)
    L, N, sL = [], [], []
    pt_lamp, pt_off, pt_px, pt_beacon = [], [], [], []
    el_lamp, el_rho, el_meas, el_W = [], [], [], []
    rs_lamp, rs_log, rs_coef = [], [], []
    flags: list[str] = []
    used: set[str] = set()
    for j, i in enumerate(idx):
        obs, lamp = pairs[i]
        tag = f"lamp {i}"
        L.append(vec3(lamp.position, f"{tag} position"))
        N.append(unit3(lamp.normal, f"{tag} normal"))
        s_l = float(lamp.position_sigma_m or 0.0)
        sL.append(max(s_l if s_l > 0 else float(sig.lamp_position_m), _MIN_SIGMA))
        ell: Ellipse | None = obs.ellipse
        if ell is not None and lamp.diameter_m is not None:
            cu, cv = vec2(ell.center, f"{tag} ellipse centre")
            major = positive(ell.major_px, f"{tag} ellipse major axis")
            minor = positive(ell.minor_px, f"{tag} ellipse minor axis")
            ang = float(ell.angle_rad)
            if not math.isfinite(ang):
                raise SolveError(f"{tag}: ellipse angle is not finite")
            rho = 0.5 * positive(lamp.diameter_m, f"{tag} diameter")
            dlt = 0.5 * (major - minor)
            c2, s2 = math.cos(2 * ang), math.sin(2 * ang)
            s_par = sa / math.sqrt(2.0)
            s_perp = max(abs(major - minor) * sth, s_par)
            W = np.zeros((5, 5))
            W[0, 0] = W[1, 1] = 1.0 / sp
            W[2, 2] = 1.0 / s_par
            W[3, 3:] = (c2 / s_par, s2 / s_par)
            W[4, 3:] = (-s2 / s_perp, c2 / s_perp)
            el_lamp.append(j)
            el_rho.append(rho)
            el_meas.append((cu, cv, 0.5 * (major + minor), dlt * c2, dlt * s2))
            el_W.append(W)
            used.update(("ellipse", "diameter"))
        else:
            if obs.center_px is not None:
                u, v = vec2(obs.center_px, f"{tag} center_px")
            elif ell is not None:
                u, v = vec2(ell.center, f"{tag} ellipse centre")
            else:
                raise SolveError(f"missing input: {tag} center_px")
            if ell is not None and "ellipse-centre-as-lamp-centre" not in flags:
                flags.append("ellipse-centre-as-lamp-centre")
            pt_lamp.append(j)
            pt_off.append((0.0, 0.0, 0.0))
            pt_px.append((u, v))
            pt_beacon.append(False)
            used.add("center_px")
        if obs.beacon_px is not None and lamp.beacon_offset is not None:
            pt_lamp.append(j)
            pt_off.append(beacon_offset3(lamp))
            pt_px.append(vec2(obs.beacon_px, f"{tag} beacon_px"))
            pt_beacon.append(True)
            used.add("beacon_px")
        if use_rss and obs.rss is not None and lamp.rss_model is not None:
            rss = positive(obs.rss, f"{tag} rss")
            mdl = lamp.rss_model
            m = float(mdl.lambertian_order)
            if mdl.form == "electrical":
                k = positive(mdl.c, f"{tag} rss_model c")
                coef = (math.log(k), 2.0 * m, 2.0, 4.0)
            else:
                k = positive(mdl.a, f"{tag} rss_model a") * positive(m + 1.0, "m + 1")
                coef = (math.log(k), m, float(mdl.receiver_exponent), 2.0)
            rs_lamp.append(j)
            rs_log.append(math.log(rss))
            rs_coef.append(coef)
            used.add("rss")
    T = np.array([[1.0 / fx, 0.0, -cx / fx], [0.0, 1.0 / fy, -cy / fy], [0.0, 0.0, 1.0]])
    pd_n = (0.0, 0.0, 1.0) if camera.pd_normal_c is None else unit3(camera.pd_normal_c, "pd normal")
    md = _Model(
        lamps=tuple(idx),
        L=np.array(L, dtype=float).reshape(-1, 3),
        normal=np.array(N, dtype=float).reshape(-1, 3),
        sig_L=np.array(sL, dtype=float),
        pt_lamp=np.array(pt_lamp, dtype=int),
        pt_off=np.array(pt_off, dtype=float).reshape(-1, 3),
        pt_px=np.array(pt_px, dtype=float).reshape(-1, 2),
        pt_beacon=np.array(pt_beacon, dtype=bool),
        el_lamp=np.array(el_lamp, dtype=int),
        el_rho=np.array(el_rho, dtype=float),
        el_meas=np.array(el_meas, dtype=float).reshape(-1, 5),
        el_W=np.array(el_W, dtype=float).reshape(-1, 5, 5),
        rs_lamp=np.array(rs_lamp, dtype=int),
        rs_log=np.array(rs_log, dtype=float),
        rs_coef=np.array(rs_coef, dtype=float).reshape(-1, 4),
        cam=(fx, fy, cx, cy),
        T=T,
        G=_conic_map_cached(fx, fy, cx, cy),
        fxy=np.array([fx, fy]),
        cxy=np.array([cx, cy]),
        inv_sig_L3=1.0 / np.repeat(np.array(sL, dtype=float), 3),
        pd_o=np.array(vec3(camera.pd_offset_c, "pd_offset_c")),
        pd_n=np.array(pd_n),
        sig_px=sp,
        sig_rss=max(float(sig.rss_rel), _MIN_SIGMA),
        R_imu=R_imu,
        imu_sig=np.array(
            [max(float(sig.tilt_rad), _MIN_SIGMA)] * 2 + [max(float(sig.yaw_rad), _MIN_SIGMA)]
        ),
        flags=flags,
        used=used,
    )
    md.row_lamp = np.concatenate(
        [np.repeat(md.pt_lamp, 2), np.repeat(md.el_lamp, 5), md.rs_lamp]
    ).astype(int)
    return md


# ------------------------------------------------------------------------------- model


def _log_so3(M: FloatArray) -> FloatArray:
    """Rotation vectors (B, 3) of rotation matrices (B, 3, 3) with angles below pi."""
    v = 0.5 * np.stack(
        [M[:, 2, 1] - M[:, 1, 2], M[:, 0, 2] - M[:, 2, 0], M[:, 1, 0] - M[:, 0, 1]], axis=1
    )
    s = np.sqrt(np.sum(v * v, axis=1))
    th = np.arctan2(s, 0.5 * (M[:, 0, 0] + M[:, 1, 1] + M[:, 2, 2] - 1.0))
    return v * (th / np.maximum(s, 1e-300) + (s <= 1e-12))[:, None]


# Unique entries of a symmetric 3x3 as (00, 11, 22, 01, 02, 12).
_SYM_I = np.array([0, 1, 2, 0, 0, 1])
_SYM_J = np.array([0, 1, 2, 1, 2, 2])
_SYM_DIAG = np.array([1.0, 1.0, 1.0, 0.0, 0.0, 0.0])[:, None, None]


@functools.lru_cache(maxsize=64)
def _conic_map_cached(fx: float, fy: float, cx: float, cy: float) -> FloatArray:
    T = np.array([[1.0 / fx, 0.0, -cx / fx], [0.0, 1.0 / fy, -cy / fy], [0.0, 0.0, 1.0]])
    G = _conic_map(T)
    G.setflags(write=False)
    return G


def _conic_map(T: FloatArray) -> FloatArray:
    """6x6 ``G`` with ``sym(T^T Q T) = G sym(Q)`` (linear in ``Q``)."""
    G = np.zeros((6, 6))
    for c in range(6):
        Q = np.zeros((3, 3))
        Q[_SYM_I[c], _SYM_J[c]] = Q[_SYM_J[c], _SYM_I[c]] = 1.0
        G[:, c] = (T.T @ Q @ T)[_SYM_I, _SYM_J]
    return G


def _ellipse_features(md: _Model, P: FloatArray, n: FloatArray) -> tuple[FloatArray, np.ndarray]:
    """Predicted (centre u, v, mean full axis, shape vector) of discs; and validity.

    ``P``, ``n``: (B, E, 3) disc centres and unit normals in the camera frame. The cone of
    :func:`~.projection.disc_cone`, ``q_ij = h^2 d_ij - h (n_i P_j + P_i n_j) + k n_i n_j`` with
    ``k = |P|^2 - rho^2``, becomes the pixel conic ``K^-T Q K^-1``; centre, semi-axes ``a >= b``
    and angle follow as in :func:`~.projection.ellipse_from_conic`. The shape vector
    ``(a - b) (cos 2t, sin 2t)`` is written without dividing by the axis difference, so it is
    smooth through a circular outline.
    """
    h = np.sum(n * P, axis=-1)
    k = np.sum(P * P, axis=-1) - md.el_rho * md.el_rho
    nt, pt = n.transpose(2, 0, 1), P.transpose(2, 0, 1)
    ni, nj = nt[_SYM_I], nt[_SYM_J]
    q = (h * h) * _SYM_DIAG - h * (ni * pt[_SYM_J] + pt[_SYM_I] * nj) + k * (ni * nj)
    m = (md.G @ q.reshape(6, -1)).reshape(q.shape)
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


def _pose_residuals(
    md: _Model, C: FloatArray, R: FloatArray, dL: FloatArray
) -> tuple[FloatArray, np.ndarray]:
    """Whitened measurement rows (+ IMU prior rows) for a batch of poses.

    ``C`` (B, 3), ``R`` (B, 3, 3), ``dL`` (n, 3) lamp offsets. Returns (B, M) and validity (B,).
    """
    Lw = md.L + dL
    Bn = C.shape[0]
    valid = np.ones(Bn, dtype=bool)
    parts = []
    with np.errstate(all="ignore"):
        if len(md.pt_lamp):
            Pc = ((Lw[md.pt_lamp] + md.pt_off)[None, :, :] - C[:, None, :]) @ R
            z = Pc[..., 2]
            valid &= np.all(z > 1e-9, axis=1)
            uv = Pc[..., :2] / z[..., None] * md.fxy + md.cxy - md.pt_px
            parts.append(uv.reshape(Bn, -1) / md.sig_px)
        if len(md.el_lamp):
            P = (Lw[md.el_lamp][None, :, :] - C[:, None, :]) @ R
            n = md.normal[md.el_lamp][None, :, :] @ R
            feat, ok = _ellipse_features(md, P, n)
            valid &= ok
            res = np.einsum("eij,bej->bei", md.el_W, feat - md.el_meas)
            parts.append(res.reshape(Bn, -1))
        if len(md.rs_lamp):
            pd = C + R @ md.pd_o
            nr = R @ md.pd_n
            dv3 = pd[:, None, :] - Lw[md.rs_lamp][None, :, :]
            d = np.sqrt(np.sum(dv3 * dv3, axis=-1))
            cphi = np.sum(dv3 * md.normal[md.rs_lamp][None], axis=-1) / d
            cpsi = -np.sum(dv3 * nr[:, None, :], axis=-1) / d
            valid &= np.all((cphi > 1e-9) & (cpsi > 1e-9), axis=1)
            k = md.rs_coef
            logp = k[:, 0] + k[:, 1] * np.log(cphi) + k[:, 2] * np.log(cpsi) - k[:, 3] * np.log(d)
            parts.append((md.rs_log - logp) / md.sig_rss)
        if md.R_imu is not None:
            parts.append(_log_so3(R @ md.R_imu.T) / md.imu_sig)
        r = np.concatenate(parts, axis=1)
    return r, valid & np.all(np.isfinite(r), axis=1)


def _evaluate(
    md: _Model, C: FloatArray, R: FloatArray, dL: FloatArray
) -> tuple[FloatArray, FloatArray] | None:
    """Residual vector and its Jacobian at one state (None where the model is invalid).

    One batched evaluation of the state and its 12 central-difference pose perturbations;
    ``d r / d L_i = - d r / d C`` on lamp ``i``'s rows, the lamp priors are linear.
    """
    Cb = np.repeat(C[None], 13, axis=0)
    Cb[1:7] += _C_STEPS
    Rb = np.concatenate([np.repeat(R[None], 7, axis=0), _ROT_STEPS @ R], axis=0)
    rp, ok = _pose_residuals(md, Cb, Rb, dL)
    if not ok[0]:
        return None
    if not np.all(ok):
        raise SolveError("the pose is at the edge of a lamp's visibility (degenerate geometry)")
    Jp = ((rp[1:13:2] - rp[2:13:2]) / _STEP_2H).T  # (Mp, 6)
    n, Mm, Mp = md.n, md.n_meas, rp.shape[1]
    J = np.zeros((Mp + 3 * n, 6 + 3 * n))
    J[:Mp, :6] = Jp
    rows = np.arange(Mm)
    cols = 6 + 3 * md.row_lamp
    for k in range(3):
        J[rows, cols + k] = -Jp[:Mm, k]
    j = np.arange(3 * n)
    J[Mp + j, 6 + j] = md.inv_sig_L3
    r = np.concatenate([rp[0], dL.ravel() * md.inv_sig_L3])
    return r, J


@dataclass
class _Fit:
    C: FloatArray
    R: FloatArray
    dL: FloatArray
    r: FloatArray
    J: FloatArray
    cost: float
    iterations: int
    md: _Model
    alt: tuple[FloatArray, FloatArray, float] | None = None  # an indistinguishable other pose
    ambiguous: bool = False
    cylinder_margin: float | None = None  # P3P danger-cylinder margin (no redundancy only)


def _lm(md: _Model, C0: FloatArray, R0: FloatArray, max_iter: int = 50) -> _Fit | None:
    """Levenberg-Marquardt with Marquardt's diagonal scaling; None if the start is invalid.

    Stops when the Gauss-Newton step would lower the cost (chi-square units) by less than
    1e-6, or the step is far below any uncertainty.
    """
    C, R = np.array(C0, dtype=float), np.array(R0, dtype=float)
    dL = np.zeros((md.n, 3))
    ev = _evaluate(md, C, R, dL)
    if ev is None:
        return None
    r, J = ev
    cost = float(r @ r)
    lam = 1e-4
    it = 0
    while it < max_iter:
        A = J.T @ J
        g = J.T @ r
        dA = np.diag(A).copy()
        dA[dA <= 0] = 1.0
        try:
            gn = np.linalg.solve(A, -g)
            if -float(g @ gn) < 1e-6:
                break  # converged: the Gauss-Newton decrease is negligible
        except np.linalg.LinAlgError:
            pass
        it += 1
        accepted = False
        while lam < 1e12:
            try:
                step = np.linalg.solve(A + lam * np.diag(dA), -g)
            except np.linalg.LinAlgError:
                lam *= 10.0
                continue
            Cn = C + step[:3]
            Rn = rotvec_to_R(step[3:6]) @ R
            dLn = dL + step[6:].reshape(-1, 3)
            evn = _evaluate(md, Cn, Rn, dLn)
            if evn is not None:
                cn = float(evn[0] @ evn[0])
                if cn <= cost:
                    accepted = True
                    break
            lam *= 10.0
        if not accepted:
            break
        small = np.linalg.norm(step[:3]) < 1e-9 and np.linalg.norm(step[3:6]) < 1e-10
        C, R, dL, cost = Cn, Rn, dLn, cn
        assert evn is not None
        r, J = evn
        lam = max(lam * 0.1, 1e-9)
        if small:
            break
    # re-orthonormalise (products of many small rotations drift at 1e-16 per step)
    U, _, Vt = np.linalg.svd(R)
    return _Fit(C, U @ Vt, dL, r, J, cost, it, md)


# ------------------------------------------------------------------------------ starts


def _point_world(md: _Model) -> tuple[FloatArray, FloatArray]:
    """World points and pixels of every point-like feature (ellipse centres approximately)."""
    X = [md.L[md.pt_lamp] + md.pt_off, md.L[md.el_lamp]]
    p = [md.pt_px, md.el_meas[:, :2]]
    return np.concatenate(X, axis=0), np.concatenate(p, axis=0)


def _rays(md: _Model, px: FloatArray) -> FloatArray:
    h = np.concatenate([px, np.ones((len(px), 1))], axis=1) @ md.T.T
    return h / np.linalg.norm(h, axis=1, keepdims=True)


def _collinear(X: FloatArray) -> bool:
    if len(X) < 3:
        return True
    s = np.linalg.svd(X - X.mean(axis=0), compute_uv=False)
    return bool(s[1] <= _COLLINEAR_REL * s[0])


def _start_imu(md: _Model, R: FloatArray) -> FloatArray:
    X, px = _point_world(md)
    d = _rays(md, px) @ R.T  # world directions
    A = np.zeros((3, 3))
    b = np.zeros(3)
    for Xi, di in zip(X, d, strict=True):
        Pm = np.eye(3) - np.outer(di, di)
        A += Pm
        b += Pm @ Xi
    if np.linalg.cond(A) > 1e10:
        raise SolveError("the lamps' rays are parallel: the position is undetermined")
    C = np.asarray(np.linalg.solve(A, b), dtype=np.float64)
    depth = np.sum((X - C) * d, axis=1)
    lamp_of = np.concatenate([md.pt_lamp, md.el_lamp])
    bad = [md.lamps[lamp_of[k]] for k in np.flatnonzero(depth <= 0)]
    if bad:
        raise _Inconsistent(
            f"lamp {bad[0]} would be behind the camera for the given orientation "
            "(check the orientation and the lamp's identity)"
        )
    return C


def _p3p(X: FloatArray, f: FloatArray) -> list[tuple[FloatArray, FloatArray]]:
    """All camera poses ``(R_wc, C)`` seeing world points ``X`` (3, 3) along unit rays ``f``.

    Grunert's formulation: distances ``s_i`` along the rays, ``s2 = u s1``, ``s3 = v s1``; the
    two conics in ``(u, v)`` from the law of cosines share the ``u^2`` coefficient, their
    Sylvester resultant is a quartic in ``v``, and ``u`` follows linearly.
    """
    a2 = float(np.sum((X[1] - X[2]) ** 2))
    b2 = float(np.sum((X[0] - X[2]) ** 2))
    c2 = float(np.sum((X[0] - X[1]) ** 2))
    ca, cb, cg = float(f[1] @ f[2]), float(f[0] @ f[2]), float(f[0] @ f[1])
    if min(a2, b2, c2) < 1e-18:
        return []
    # coefficients in u (polynomials in v, highest power first)
    p_b1 = np.array([-2.0 * b2 * cg])
    p_c1 = np.array([-c2, 2.0 * c2 * cb, b2 - c2])
    p_b2 = np.array([-2.0 * b2 * ca, 0.0])
    p_c2 = np.array([b2 - a2, 2.0 * a2 * cb, -a2])
    dc = np.polysub(p_c2, p_c1)
    db = np.polysub(p_b2, p_b1)
    res = np.polysub(
        b2 * np.polymul(dc, dc),
        np.polymul(db, np.polysub(np.polymul(p_b1, p_c2), np.polymul(p_b2, p_c1))),
    )
    scale = np.max(np.abs(res))
    if not scale > 0:
        return []
    roots = np.roots(res / scale)
    out = []
    for vc in roots:
        # Near the danger cylinder two real roots merge, and noise turns them into a complex
        # pair: keep a nearly real pair's real part as a start (the refinement fixes it).
        near = abs(vc.imag) > 1e-6 * (1.0 + abs(vc.real))
        if near and abs(vc.imag) > 0.05 * abs(vc.real):
            continue
        v = float(vc.real)
        if v <= 0:
            continue
        den = np.polyval(p_b1, v) - np.polyval(p_b2, v)
        if abs(den) < 1e-15 * b2:
            continue
        u = (np.polyval(p_c2, v) - np.polyval(p_c1, v)) / den
        q = 1.0 + u * u - 2.0 * u * cg
        if u <= 0 or q <= 0:
            continue
        s1 = math.sqrt(c2 / q)
        s = np.array([s1, u * s1, v * s1])
        Y = s[:, None] * f
        # the third law of cosines must hold (the resultant may admit spurious roots)
        if abs(np.sum((Y[1] - Y[2]) ** 2) - a2) > (0.05 if near else 1e-6) * a2 + 1e-12:
            continue
        # absolute orientation X = R Y + C (Kabsch)
        Xm, Ym = X.mean(axis=0), Y.mean(axis=0)
        H = (Y - Ym).T @ (X - Xm)
        U, _, Vt = np.linalg.svd(H)
        dfix = np.diag([1.0, 1.0, float(np.sign(np.linalg.det(Vt.T @ U.T)) or 1.0)])
        Rw = Vt.T @ dfix @ U.T
        out.append((Rw, Xm - Rw @ Ym))
    return out


def _starts_p3p(md: _Model) -> list[tuple[FloatArray, FloatArray]]:
    X, px = _point_world(md)
    f = _rays(md, px)
    xy = f[:, :2] / f[:, 2:3]
    n = len(X)
    best, best_area = None, 0.0
    for i in range(n):
        for j in range(i + 1, n):
            for k in range(j + 1, n):
                e1, e2 = xy[j] - xy[i], xy[k] - xy[i]
                a = 0.5 * abs(float(e1[0] * e2[1] - e1[1] * e2[0]))
                if a <= best_area:
                    continue
                g1, g2 = X[j] - X[i], X[k] - X[i]
                cx = g1[1] * g2[2] - g1[2] * g2[1]
                cy = g1[2] * g2[0] - g1[0] * g2[2]
                cz = g1[0] * g2[1] - g1[1] * g2[0]
                if cx * cx + cy * cy + cz * cz > 1e-18:
                    best, best_area = (i, j, k), a
    if best is None:
        return []
    t = list(best)
    return _p3p(X[t], f[t])


def _facing_angle(md: _Model, R: FloatArray) -> float:
    """Angle between the optical axis and the lamps' mean facing direction (minus normal)."""
    up = -md.normal.mean(axis=0)
    nu = float(np.linalg.norm(up))
    if nu < 1e-9:
        return 0.0
    return math.acos(max(-1.0, min(1.0, float(R[:, 2] @ up) / nu)))


def _check_front(md: _Model, C: FloatArray, R: FloatArray, dL: FloatArray) -> None:
    Lw = md.L + dL
    side = np.sum((C - Lw) * md.normal, axis=1)
    if np.any(side <= 0):
        i = md.lamps[int(np.flatnonzero(side <= 0)[0])]
        raise _Inconsistent(f"the camera would be behind lamp {i}'s emitting face")
    z = ((Lw - C) @ R)[:, 2]
    if np.any(z <= 0):
        i = md.lamps[int(np.flatnonzero(z <= 0)[0])]
        raise _Inconsistent(f"lamp {i} would be behind the camera")


def _fit(md: _Model) -> _Fit:
    """Closed-form start(s), refinement, choice among candidates; SolveError if none works."""
    if md.R_imu is not None:
        fit = _lm(md, _start_imu(md, md.R_imu), md.R_imu)
        if fit is None:
            raise _Inconsistent("the lamps are not all in front of the camera for this orientation")
        _check_front(md, fit.C, fit.R, fit.dL)
        return fit
    X, _ = _point_world(md)
    if len(X) < 3:
        raise SolveError(
            "insufficient inputs: without an orientation, multi-lamp needs three lamp centres "
            "or beacons (or give the IMU orientation)"
        )
    if _collinear(X):
        raise SolveError(
            "the lamps (and beacons) are collinear: the rotation about their line is "
            "undetermined without an orientation (give the IMU orientation or a third lamp)"
        )
    starts: list[tuple[FloatArray, FloatArray]] = []
    for Rw, C in _starts_p3p(md):  # a merged (complex) pair gives one start twice
        if all(np.linalg.norm(C - c) > 1e-9 for _, c in starts):
            starts.append((Rw, C))
    if len(starts) > 1 and md.dof > 0:
        # refine only the starts the other measurements do not already rule out
        rs, ok = _pose_residuals(
            md,
            np.array([c for _, c in starts]),
            np.array([r for r, _ in starts]),
            np.zeros((md.n, 3)),
        )
        c0 = np.where(ok, np.sum(rs * rs, axis=1), np.inf)
        keep = np.flatnonzero(c0 <= 10.0 * np.min(c0) + 100.0)
        starts = (
            [starts[i] for i in keep[np.argsort(c0[keep])]] if np.isfinite(np.min(c0)) else starts
        )
    fits: list[_Fit] = []
    for Rw, C in starts:
        f = _lm(md, C, Rw)
        if f is None:
            continue
        try:
            _check_front(md, f.C, f.R, f.dL)
        except SolveError:
            continue
        fits.append(f)
    if not fits:
        raise _Inconsistent("no camera pose sees these lamps in front of it (check their identity)")
    fits.sort(key=lambda f: f.cost)
    best = fits[0]
    twins = [
        f
        for f in fits[1:]
        if f.cost - best.cost < _AMBIGUOUS_DCHI2
        and (
            np.linalg.norm(f.C - best.C) > 0.01
            or np.linalg.norm(_log_so3((f.R @ best.R.T)[None])[0]) > math.radians(1.0)
        )
    ]
    chosen = best
    if twins:
        group = [best, *twins]
        group.sort(key=lambda f: _facing_angle(md, f.R))
        chosen, other = group[0], group[1]
        chosen.alt = (other.C, other.R, other.cost)
        chosen.ambiguous = True
    if md.dof <= 0 and len(X) == 3:
        chosen.cylinder_margin = _cylinder_margin(X, chosen.C)
    return chosen


def _cylinder_margin(X: FloatArray, C: FloatArray) -> float:
    """Relative distance of ``C`` from the P3P danger cylinder of the points ``X`` (3, 3).

    The cylinder through the three points, its axis normal to their plane (Thompson 1966;
    Wolfe, Mathis, Sklair and Magee, IEEE PAMI 13(1), 1991): on it the P3P solutions merge and
    the pose is singular to first order. ``| rho - R_c | / R_c`` with ``R_c`` the circumradius
    and ``rho`` the camera's distance from the axis.
    """
    a, b = X[1] - X[0], X[2] - X[0]
    m = np.cross(a, b)
    mm = float(m @ m)
    if mm <= 0:
        return 0.0
    # circumcentre of the triangle (standard vector formula)
    ctr = X[0] + (np.cross(m, a) * float(b @ b) + np.cross(b, m) * float(a @ a)) / (2.0 * mm)
    Rc = float(np.linalg.norm(X[0] - ctr))
    d = C - ctr
    d = d - (float(d @ m) / mm) * m
    return abs(float(np.linalg.norm(d)) - Rc) / Rc


# ------------------------------------------------------------------------------ driver


def _inconsistency_scale(fit: _Fit, inconsistent: bool) -> float:
    """Covariance scale of a fit whose lamps disagree beyond their sigmas: the reduced
    chi-square (Birge ratio; Birge, Phys. Rev. 40, 1932), so the stated radius grows with
    the misfit instead of claiming the input sigmas' precision. 1 for a consistent fit."""
    if not inconsistent or fit.md.dof <= 0:
        return 1.0
    return max(1.0, fit.cost / fit.md.dof)


def _can_solve(md_pts: FloatArray, n_lamps: int, imu: bool) -> bool:
    if n_lamps < 2:
        return False
    if imu:
        return True
    return len(md_pts) >= 3 and not _collinear(md_pts)


def multi_lamp(
    pairs: Sequence[tuple[Observation, Lamp]],
    camera: CameraIntrinsics,
    R_wc: ArrayLike | None = None,
    *,
    sigmas: InputSigmas | None = None,
    reject_outliers: bool = True,
    use_rss: bool = True,
    alpha: float = 1e-3,
) -> PoseEstimate:
    """Camera pose from several lamps seen in one frame (module docstring).

    Parameters
    ----------
    pairs : sequence of (Observation, Lamp)
        At least two identified lamps. Per lamp: ``center_px``, or ``ellipse`` (used as the exact
        disc outline when the lamp has ``diameter_m``); optional ``beacon_px`` (with the lamp's
        ``beacon_offset``) and ``rss`` (with its ``rss_model``). Features are undistorted pixels.
    camera : CameraIntrinsics
        Intrinsics; the photodiode offset and normal for RSS.
    R_wc : array_like, shape (3, 3), optional
        IMU orientation: a prior of ``sigmas.tilt_rad`` (world x, y) and ``sigmas.yaw_rad``
        (world z). Without it the pose comes from the image alone (P3P start), which needs three
        point features not on one line.
    sigmas : InputSigmas, optional
        Measurement sigmas; they weight the fit in any case (defaults when ``None``), and when
        given the covariance is reported.
    reject_outliers : bool
        Leave out lamps that fail the consistency test (module docstring); otherwise only flag.
    use_rss : bool
        Include photodiode readings as range measurements.
    alpha : float
        False-alarm probability of the chi-square consistency test.

    Returns
    -------
    PoseEstimate
        ``mode="best"``; full ``R_wc`` and heading; ``covariance`` (position) and
        ``orientation_covariance`` when ``sigmas`` is given. Diagnostics: ``chi2``, ``dof``,
        ``chi2_p``, ``iterations``, ``lamps_used`` and per input lamp ``i``:
        ``lamp{i}.residual_px`` (centre residual), ``lamp{i}.chi2``, ``lamp{i}.dof``,
        ``lamp{i}.outlier``.
    """
    try:
        return _multi_lamp(pairs, camera, R_wc, sigmas, reject_outliers, use_rss, alpha)
    except SolveError as e:
        return PoseEstimate.failure(ALGORITHM, str(e), "best")


def _multi_lamp(
    pairs: Sequence[tuple[Observation, Lamp]],
    camera: CameraIntrinsics,
    R_wc: ArrayLike | None,
    sigmas: InputSigmas | None,
    reject_outliers: bool,
    use_rss: bool,
    alpha: float,
) -> PoseEstimate:
    pairs = list(pairs)
    if len(pairs) < 2:
        raise SolveError(
            f"insufficient inputs: multi-lamp needs at least 2 lamps, got {len(pairs)}"
        )
    if not 0.0 < alpha < 1.0:
        raise SolveError("alpha must be in (0, 1)")
    sig = sigmas if sigmas is not None else InputSigmas()
    R_imu = None if R_wc is None else rotation(R_wc)
    full = _build(pairs, range(len(pairs)), camera, R_imu, sig, use_rss)
    flags = list(full.flags)
    imu = R_imu is not None

    def consistent(f: _Fit) -> bool:
        return f.md.dof <= 0 or f.cost <= float(chdtri(f.md.dof, alpha))

    first: _Fit | None = None
    error: SolveError | None = None
    try:
        first = _fit(full)
    except _Inconsistent as e:
        if not reject_outliers or len(pairs) < 3:
            raise
        error = e
    fit = first
    rejected: list[int] = []
    if fit is None or not consistent(fit):
        # backward elimination: leave out the lamp whose removal leaves the most consistent
        # fit, until a fit passes the test or no redundancy is left to show it
        active = list(range(len(pairs)))
        path: list[tuple[list[int], _Fit]] = []
        while reject_outliers:
            best: tuple[float, float, int, _Fit] | None = None
            for k in active:
                sub = [i for i in active if i != k]
                md = _build(pairs, sub, camera, R_imu, sig, use_rss)
                if md.dof < 1 or not _can_solve(_point_world(md)[0], md.n, imu):
                    continue
                try:
                    f = _fit(md)
                except SolveError:
                    continue
                key = (float(chdtrc(md.dof, f.cost)), -f.cost / md.dof)
                if best is None or key > best[:2]:
                    best = (*key, k, f)
            if best is None:
                break
            active.remove(best[2])
            path.append(([i for i in range(len(pairs)) if i not in active], best[3]))
            if consistent(best[3]):
                break
        good = [(rej, f) for rej, f in path if consistent(f)]
        if good:
            rejected, fit = good[0]
            flags.append("outlier-lamp-rejected")
        elif fit is None:
            assert error is not None
            raise error
        else:
            flags.append("lamps-inconsistent")
    assert fit is not None
    if fit.ambiguous:
        flags.append("pose-ambiguous")
    if fit.cylinder_margin is not None and fit.cylinder_margin < _CYLINDER_MARGIN:
        flags.append("p3p-near-singular")

    C, R = fit.C, fit.R
    if not (np.all(np.isfinite(C)) and np.all(np.isfinite(R))):
        raise SolveError("non-finite result")
    diag: dict[str, float] = {
        "chi2": fit.cost,
        "dof": float(fit.md.dof),
        "chi2_p": float(chdtrc(fit.md.dof, fit.cost)) if fit.md.dof > 0 else 1.0,
        "iterations": float(fit.iterations),
        "lamps_used": float(fit.md.n),
    }
    if R_imu is not None:
        w = _log_so3((R @ R_imu.T)[None])[0]
        diag["imu_tilt_correction_rad"] = float(math.hypot(w[0], w[1]))
        diag["imu_yaw_correction_rad"] = float(w[2])
    if fit.cylinder_margin is not None:
        diag["p3p_cylinder_margin"] = fit.cylinder_margin
    if fit.alt is not None:
        diag.update({"alt_x": fit.alt[0][0], "alt_y": fit.alt[0][1], "alt_z": fit.alt[0][2]})
        diag["alt_heading_rad"] = heading_from_R(fit.alt[1])
    # per-lamp residuals of every input lamp against the final pose (rejected ones included)
    dL_full = np.zeros((full.n, 3))
    for j, i in enumerate(fit.md.lamps):
        dL_full[i] = fit.dL[j]
    rp, _ = _pose_residuals(full, C[None], R[None], dL_full)
    rm = rp[0, : full.n_meas]  # NaN where a rejected lamp cannot be imaged from this pose
    depth = ((full.L + dL_full - C) @ R)[:, 2]
    prior = (dL_full / full.sig_L[:, None]) ** 2
    npt = 2 * len(full.pt_lamp)
    for i in range(full.n):
        rows = full.row_lamp == i
        diag[f"lamp{i}.chi2"] = float(np.sum(rm[rows] ** 2) + prior[i].sum())
        diag[f"lamp{i}.dof"] = float(np.count_nonzero(rows))
        centre = [
            math.hypot(rm[2 * k], rm[2 * k + 1]) * full.sig_px
            for k in np.flatnonzero((full.pt_lamp == i) & ~full.pt_beacon)
        ]
        centre += [
            math.hypot(*np.linalg.solve(full.el_W[k][:2, :2], rm[npt + 5 * k : npt + 5 * k + 2]))
            for k in np.flatnonzero(full.el_lamp == i)
        ]
        diag[f"lamp{i}.residual_px"] = float(centre[0]) if centre else float("nan")
        diag[f"lamp{i}.outlier"] = 1.0 if i in rejected else 0.0
        if depth[i] <= 0:
            diag[f"lamp{i}.behind_camera"] = 1.0

    used = set(fit.md.used) | {"intrinsics", "lamp_position"}
    if R_imu is not None:
        used.add("orientation")
    order = ("center_px", "ellipse", "diameter", "beacon_px", "rss", "orientation")
    inputs = (*(x for x in order if x in used), "intrinsics", "lamp_position")
    cov = ocov = None
    if sigmas is not None:
        try:
            A = fit.J.T @ fit.J
            scale = _inconsistency_scale(fit, "lamps-inconsistent" in flags)
            Ainv = np.linalg.inv(A) * scale
            diag["covariance_scale"] = scale
            cov = 0.5 * (Ainv[:3, :3] + Ainv[:3, :3].T)
            ocov = 0.5 * (Ainv[3:6, 3:6] + Ainv[3:6, 3:6].T)
            if not (np.all(np.isfinite(cov)) and np.all(np.linalg.eigvalsh(cov) >= 0)):
                raise np.linalg.LinAlgError
            diag["heading_sigma_rad"] = math.sqrt(max(float(ocov[2, 2]), 0.0))
            diag["tilt_sigma_rad"] = math.sqrt(max(float(ocov[0, 0] + ocov[1, 1]) / 2, 0.0))
        except np.linalg.LinAlgError:
            cov = ocov = None
            flags.append("covariance-unavailable")
    return PoseEstimate(
        algorithm=ALGORITHM,
        ok=True,
        position=np.array(C, dtype=float),
        covariance=cov,
        heading_rad=heading_from_R(R),
        R_wc=R,
        inputs_used=inputs,
        mode="best",
        quality_flags=tuple(flags),
        diagnostics=diag,
        orientation_covariance=ocov,
    )
