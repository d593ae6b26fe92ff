"""``fused-range``: one lamp, two ranges -- from its imaged size and from the photodiode's RSS.

The project's own method (docs/algorithms.md#fused-range). A phone
that has both a camera outline of the lamp and a photodiode reading measures the camera-lamp
distance twice, with independent noise sources:

* **size** -- the exact conic pose with the IMU tilt (:mod:`.conic`, known-normal solve): the disc
  centre ``P`` in the camera frame, range ``s_size = |P|``; its error comes from the outline's
  axes (relative range error ~ ``axis_px / (sqrt 2 d_px)`` for an imaged diameter ``d_px``) and
  grows linearly with distance;
* **RSS** -- Hou et al.'s model inverted along the same bearing (:func:`.hou._solve`,
  ``best`` mode: exact photodiode offset), ``s_rss``; relative error ``rss_rel / 4`` for the
  electrical form ``P ~ 1 / d^4`` (Hou eq. 6), ``rss_rel / 2`` for the optical form, independent
  of distance.

The bearing is the conic's projected disc centre (exact under tilt), so both ranges are measured
along one ray and fuse as a scalar, inverse-variance weighted (the minimum-variance combination
of two independent unbiased estimates): ``s = w s_size + (1 - w) s_rss`` with
``w = var_rss / (var_size + var_rss)``. The variances are each range's own noise: ``var_size``
from a one-sided difference of the known-normal solve with both axes moved by ``axis_px``
(half its square: exact when the two axes weigh alike, as for a near-circular outline),
``var_rss = (s_rss rss_rel / k)^2`` with ``k = 4`` (electrical) or ``2`` (optical). The IMU tilt
moves both ranges as well (correlation up to ~0.7 at close range); to first order a tilt that
moves them alike cancels from the weights, and on the test set-ups the full correlated
generalised-least-squares weight (Aitken) changed the fused error by under 1 %, at ten times the
cost -- so it is not used. The camera is ``C = L - s v`` with ``v`` the world bearing. The
heading and orientation are those of :func:`.conic.conic_pose` (beacon yaw when present).

**Covariance** (with ``sigmas``): every input -- outline, IMU tilt and yaw, beacon, relative
RSS, lamp survey -- propagated through the fused estimator with its weight fixed (central
differences, :func:`.uncertainty.numerical_jacobian`); the ranges' correlation is reported.

**Consistency**: ``z = (s_size - s_rss) / sqrt(var_size + var_rss)``. Beyond ``reject_sigma``
(default 4) the two ranges disagree far more than their noise allows -- typically reflections
(NLoS) or a stale RSS model, which bias the RSS; the geometric size range is then used alone
(flag ``rss-range-rejected``).

Needs the IMU orientation (the 6-DoF conic pose without one is too poorly conditioned in tilt for
the range bearing to be worth fusing; use ``conic-pose`` there).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
from numpy.typing import ArrayLike

from ._util import SolveError, beacon_offset3, positive, rotation, unit3, vec2, vec3
from .conic import _centre_known_normal, _cone, _solve_imu
from .hou import _solve as _hou_solve
from .rotations import heading_from_R, perturb_world
from .types import CameraIntrinsics, Ellipse, InputSigmas, Lamp, Observation, PoseEstimate
from .uncertainty import numerical_jacobian

ALGORITHM = "fused-range"

Vec = tuple[float, float, float]


def fused_range(
    obs: Observation,
    lamp: Lamp,
    camera: CameraIntrinsics,
    R_wc: ArrayLike | None,
    *,
    beacon_yaw: bool = True,
    sigmas: InputSigmas | None = None,
    reject_sigma: float = 4.0,
) -> PoseEstimate:
    """Camera position from one lamp with the size and RSS ranges fused (module docstring).

    Parameters
    ----------
    obs : Observation
        ``ellipse`` and ``rss`` required; ``beacon_px`` for the heading.
    lamp : Lamp
        ``position``, ``diameter_m``, ``normal`` and ``rss_model``; ``beacon_offset``.
    camera : CameraIntrinsics
        Intrinsics, photodiode offset and normal.
    R_wc : array_like, shape (3, 3)
        IMU orientation (tilt; yaw unless the beacon gives it).
    beacon_yaw : bool
        Take the heading from the beacon, as :func:`.conic.conic_pose` does.
    sigmas : InputSigmas, optional
        Input sigmas. ``axis_px`` and ``rss_rel`` set the fusion weights in any case (defaults
        when ``None``); when given, the covariance is propagated too.
    reject_sigma : float
        Consistency threshold (module docstring); ``inf`` always fuses.

    Returns
    -------
    PoseEstimate
        ``mode="best"``. Diagnostics: ``range_size_m``, ``range_rss_m``, their own sigmas
        ``range_size_sigma_m`` and ``range_rss_sigma_m``, ``weight_size``, ``range_m`` (fused),
        ``range_disagreement_sigma`` (``z``) and, with ``sigmas``, ``range_correlation``.
    """
    try:
        return _fused_range(obs, lamp, camera, R_wc, beacon_yaw, sigmas, float(reject_sigma))
    except SolveError as e:
        return PoseEstimate.failure(ALGORITHM, str(e), "best")


def _fused_range(
    obs: Observation,
    lamp: Lamp,
    camera: CameraIntrinsics,
    R_wc: ArrayLike | None,
    beacon_yaw: bool,
    sigmas: InputSigmas | None,
    reject_sigma: float,
) -> PoseEstimate:
    ell: Ellipse | None = obs.ellipse
    if ell is None:
        raise SolveError("missing input: ellipse")
    cu, cv = vec2(ell.center, "ellipse centre")
    major = positive(ell.major_px, "ellipse major axis")
    minor = positive(ell.minor_px, "ellipse minor axis")
    ang = float(ell.angle_rad)
    if not math.isfinite(ang):
        raise SolveError("ellipse angle is not finite")
    rho = 0.5 * positive(lamp.diameter_m, "lamp diameter")
    rss = positive(obs.rss, "rss")
    model = lamp.rss_model
    if model is None:
        raise SolveError("missing input: lamp rss_model")
    positive(model.lambertian_order + 1.0, "lambertian order + 1")
    if R_wc is None:
        raise SolveError("missing input: orientation (fused-range needs the IMU tilt)")
    Rm = rotation(R_wc)
    L = vec3(lamp.position, "lamp position")
    n_w = unit3(lamp.normal, "lamp normal")
    cam = (float(camera.fx), float(camera.fy), float(camera.cx), float(camera.cy))
    o = vec3(camera.pd_offset_c, "pd_offset_c")
    nrc = (0.0, 0.0, 1.0) if camera.pd_normal_c is None else unit3(camera.pd_normal_c, "pd normal")
    beacon = None
    b_w = None
    if beacon_yaw and obs.beacon_px is not None and lamp.beacon_offset is not None:
        beacon = vec2(obs.beacon_px, "beacon_px")
        b_w = beacon_offset3(lamp)
    sig = sigmas if sigmas is not None else InputSigmas()

    def ranges(
        p: np.ndarray | list[float], bp: tuple[float, float] | None
    ) -> tuple[float, float, Vec, np.ndarray, bool]:
        """Size range, RSS range, world bearing, orientation, beacon used."""
        q = _cone(p[0], p[1], p[2], p[3], p[4], cam)
        r = Rm if p[5] == p[6] == p[7] == 0.0 else perturb_world(Rm, p[5], p[6], p[7])
        Lp = (float(p[11]), float(p[12]), float(p[13]))
        C, _, Rout, _, used_b = _solve_imu(q, r, n_w, rho, Lp, bp, b_w, cam)
        d = (Lp[0] - C[0], Lp[1] - C[1], Lp[2] - C[2])
        s_size = math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
        v = (d[0] / s_size, d[1] / s_size, d[2] / s_size)
        # pixel of the disc centre (the exact bearing) for the RSS inversion along the same ray
        Rt = tuple(Rout.ravel().tolist())
        pz = Rt[2] * v[0] + Rt[5] * v[1] + Rt[8] * v[2]  # (R^T v)_z
        if not pz > 0:
            raise SolveError("lamp would be behind the camera")
        u = cam[0] * (Rt[0] * v[0] + Rt[3] * v[1] + Rt[6] * v[2]) / pz + cam[2]
        w = cam[1] * (Rt[1] * v[0] + Rt[4] * v[1] + Rt[7] * v[2]) / pz + cam[3]
        *_, s_rss = _hou_solve(u, w, Rt, Lp, rss * (1.0 + p[10]), model, n_w, o, nrc, cam, True)
        return s_size, float(s_rss), v, Rout, used_b

    bu, bv = beacon if beacon is not None else (0.0, 0.0)
    x_in = [cu, cv, major, minor, ang, 0.0, 0.0, 0.0, bu, bv, 0.0, *L]
    s_size, s_rss, v, Rout, used_b = ranges(x_in, beacon)
    have_b = used_b and beacon is not None

    # Fusion weights from each range's own noise: the outline's axes for the size range (one-
    # sided differences of the known-normal solve, which gives |P| directly) and the relative RSS
    # error for the RSS range (d ~ RSS^(-1/4) electrical, RSS^(-1/2) optical).
    R9 = Rm.ravel().tolist()
    n_c = tuple(R9[i] * n_w[0] + R9[3 + i] * n_w[1] + R9[6 + i] * n_w[2] for i in range(3))

    def size_only(a: float, b: float) -> float:
        P, _, _ = _centre_known_normal(_cone(cu, cv, a, b, ang, cam), n_c, rho)
        return math.sqrt(P[0] * P[0] + P[1] * P[1] + P[2] * P[2])

    # both axes moved by one sigma: (d_M + d_m) sigma; the variance (d_M^2 + d_m^2) sigma^2 is
    # half its square when the two partials are alike (exact for a circular outline)
    sa = float(sig.axis_px)
    var_size = 0.5 * (size_only(major + sa, minor + sa) - s_size) ** 2
    var_rss = (s_rss * float(sig.rss_rel) / (4.0 if model.form == "electrical" else 2.0)) ** 2
    den = var_size + var_rss
    flags: list[str] = []
    if den > 0:
        w = var_rss / den
        z = (s_size - s_rss) / math.sqrt(den)
    else:
        w, z = 0.5, 0.0
    if abs(z) > reject_sigma:
        w = 1.0
        flags.append("rss-range-rejected")
    s = float(w * s_size + (1.0 - w) * s_rss)
    C = (L[0] - s * v[0], L[1] - s * v[1], L[2] - s * v[2])
    if not all(map(math.isfinite, C)):
        raise SolveError("non-finite result")
    used = ["ellipse", "diameter", "intrinsics", "orientation.tilt"]
    used.append("beacon_px" if have_b else "orientation.yaw")
    if not have_b:
        used.append("imu_yaw_as_heading")
    if w < 1.0:
        used += ["rss", "rss_model"]
    if beacon_yaw and obs.beacon_px is not None and lamp.beacon_offset is not None and not used_b:
        flags.append("beacon-yaw-unavailable")
    est = PoseEstimate(
        algorithm=ALGORITHM,
        ok=True,
        position=np.array(C),
        heading_rad=heading_from_R(Rout),
        R_wc=Rout,
        inputs_used=tuple(used),
        mode="best",
        quality_flags=tuple(flags),
        diagnostics={
            "range_size_m": s_size,
            "range_rss_m": s_rss,
            "range_size_sigma_m": math.sqrt(var_size),
            "range_rss_sigma_m": math.sqrt(var_rss),
            "weight_size": w,
            "range_m": s,
            "range_disagreement_sigma": z,
        },
    )
    if sigmas is None:
        return est

    # Covariance: first-order propagation of every input (outline, IMU tilt and yaw, beacon,
    # RSS, survey) through the fused estimator with its weight fixed. The IMU tilt moves both
    # ranges (their correlation is reported); a tilt that moves them alike cancels from the
    # weights, which is why each range's own noise sets them.
    s_in = np.array(
        [sig.pixel_px] * 2
        + [sig.axis_px] * 2
        + [sig.ellipse_angle_rad]
        + [sig.tilt_rad] * 2
        + [0.0 if have_b else sig.yaw_rad]
        + [sig.pixel_px if have_b else 0.0] * 2
        + [sig.rss_rel]
        + [sig.lamp_position_m] * 3
    )

    def g(p: np.ndarray) -> np.ndarray:
        bp = (float(p[8]), float(p[9])) if have_b else None
        a, b, vv, _, _ = ranges(p, bp)
        return np.array([a, b, *vv])

    Jg = numerical_jacobian(g, np.array(x_in), s_in)
    Js = Jg[:2] * s_in
    S = Js @ Js.T
    if S[0, 0] * S[1, 1] > 0:
        est.diagnostics["range_correlation"] = float(S[0, 1] / math.sqrt(S[0, 0] * S[1, 1]))
    # C = L - (w s_size + (1 - w) s_rss) v
    Jc = -np.outer(v, w * Jg[0] + (1.0 - w) * Jg[1]) - s * Jg[2:5]
    Jc[:, 11:14] += np.eye(3)
    Jcs = Jc * s_in
    cov = Jcs @ Jcs.T
    return replace(est, covariance=0.5 * (cov + cov.T))
