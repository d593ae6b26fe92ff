"""``multi-lamp``: one 6-DoF camera pose from several identified lamps in one frame.

The project's own method (docs/algorithms.md#multi-lamp).
Every measurement of every lamp enters one weighted least-squares problem, solved by
Levenberg-Marquardt (Marquardt 1963; Hartley and Zisserman, *Multiple View Geometry*, 2nd ed.,
appendix A6) from a closed-form start:

**Measurements** (each whitened by its own sigma of
:class:`~server.positioning.types.InputSigmas`):

* a lamp with an ellipse *and* a surveyed diameter: the five numbers of the outline, compared
  with the exact image of the disc (the conic ``K^-T Q K^-1`` of
  :func:`~server.positioning.projection.disc_cone`): ellipse centre (``pixel_px``), mean
  full axis (range, ``axis_px / sqrt 2``) and the shape vector
  ``(major - minor) / 2 (cos 2 theta, sin 2 theta)`` (tilt; ``axis_px / sqrt 2`` along it,
  ``(major - minor) ellipse_angle_rad`` across, floored at ``axis_px / sqrt 2``).
  The ellipse centre is modelled as what it is -- not the projected disc
  centre, which it is not under tilt -- so ``center_px`` is not used again for such a lamp;
* any other lamp: ``center_px`` as the projection of the lamp centre (a fitted ellipse's centre
  without a diameter is taken as that, flag ``ellipse-centre-as-lamp-centre``);
* a beacon pixel with a surveyed offset: the projection of ``lamp + offset``;
* an RSS reading with the lamp's model: ``ln RSS`` against the model at the photodiode's pose
  (sigma ``rss_rel``; the photodiode offset and normal of the camera profile apply);
* the IMU, when given: ``log(R R_imu^T)`` (world-frame rotation vector, the error model of
  :class:`~server.positioning.types.InputSigmas`) with sigmas
  ``tilt_rad, tilt_rad, yaw_rad`` -- a tilt and a yaw prior weighed against the image evidence;
* each lamp's survey error: the lamp positions are estimated too, with a prior of
  ``Lamp.position_sigma_m`` (or ``InputSigmas.lamp_position_m`` when that is 0) per axis.
  Every image quantity depends on ``L - C`` only, so ``d r / d L_i = - d r / d C`` on lamp
  ``i``'s rows (errors-in-variables least squares, the survey noise lands in the covariance).

**Unknowns**: camera centre ``C``, orientation ``R_wc = exp([w]_x) R`` (world-frame increments)
and the lamp offsets. Jacobian: central differences of the pose, all 12 perturbed poses in one
vectorised evaluation (:mod:`.residuals`).

**Start** (closed form):

* with an IMU: the lamp-centre (and beacon) rays ``R_imu K^-1 p`` intersected in the least-squares
  sense, ``sum (I - d d^T) C = sum (I - d d^T) X``; exact noise-free for two lamps;
* without: P3P on the three point features spanning the largest image triangle. The quartic is
  the Sylvester resultant of Grunert's two distance-ratio conics (Grunert 1841; Haralick et al.,
  IJCV 13(3), 1994, section 2), then the absolute orientation of the three points (Kabsch).
  Every admissible root gets a few Gauss-Newton steps; of those that converge the lowest cost
  wins. Only when none converges to a consistent fit is every root refined in full (the
  fallback search). With three centre-only lamps all roots fit exactly: the one whose optical
  axis is nearest the lamps' facing direction is kept (a phone looks up at a ceiling),
  flag ``pose-ambiguous`` with the alternative in the diagnostics.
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

**Layout**: :mod:`.model` (the measurement arrays, :class:`~.model.Model`), :mod:`.residuals`
(residuals and Jacobian), :mod:`.solve` (Levenberg-Marquardt), :mod:`.start` (closed-form
starts, P3P), :mod:`.search` (candidates, ambiguity, outlier search); this module assembles
the estimate.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from functools import partial

import numpy as np
from numpy.typing import ArrayLike
from scipy.special import chdtrc

from .._util import SolveError, rotation
from ..rotations import heading_from_R
from ..types import CameraIntrinsics, FloatArray, InputSigmas, Lamp, Observation, PoseEstimate
from . import search
from .model import Model, build_model
from .residuals import log_so3, pose_residuals
from .solve import Fit
from .start import Inconsistent, p3p

ALGORITHM = "multi-lamp"
_CYLINDER_MARGIN = 0.25  # flag a bare P3P fit this close (relative) to the danger cylinder
_INPUT_ORDER = ("center_px", "ellipse", "diameter", "beacon_px", "rss", "orientation")

__all__ = ["ALGORITHM", "multi_lamp"]

# P3P is also used on its own by tests of the closed-form start.
_p3p = p3p


def multi_lamp(
    pairs: Sequence[tuple[Observation, Lamp]],
    camera: CameraIntrinsics,
    R_wc: ArrayLike | None = None,
    *,
    sigmas: InputSigmas | None = None,
    reject_outliers: bool = True,
    use_rss: bool = True,
    alpha: float = 1e-3,
    starts: search.Starts = "all",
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
    starts : {"all", "plausible"}
        Which P3P roots of an exact three-point fit (three centre-only lamps, no IMU) are
        refined: ``"all"`` (every root; a root pair merged by noise may then take up to 50
        iterations) or ``"plausible"`` (roots whose reprojection already rules them out are
        refined only when the others give no consistent fit: 4-7x faster on the turned
        real frames, but the pose among indistinguishable candidates may differ;
        docs/algorithms.md#multi-lamp-solver-structure).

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
        return _multi_lamp(pairs, camera, R_wc, sigmas, reject_outliers, use_rss, alpha, starts)
    except SolveError as e:
        return PoseEstimate.failure(ALGORITHM, str(e), "best")


def _multi_lamp(
    pairs: Sequence[tuple[Observation, Lamp]],
    camera: CameraIntrinsics,
    R_wc: ArrayLike | None,
    sigmas: InputSigmas | None,
    reject: bool,
    use_rss: bool,
    alpha: float,
    starts: search.Starts,
) -> PoseEstimate:
    pairs = list(pairs)
    if len(pairs) < 2:
        raise SolveError(
            f"insufficient inputs: multi-lamp needs at least 2 lamps, got {len(pairs)}"
        )
    if not 0.0 < alpha < 1.0:
        raise SolveError("alpha must be in (0, 1)")
    if starts not in ("all", "plausible"):
        raise SolveError(f"starts must be 'all' or 'plausible', got {starts!r}")
    sig = sigmas if sigmas is not None else InputSigmas()
    R_imu = None if R_wc is None else rotation(R_wc)
    build = partial(_build_subset, pairs, camera, R_imu, sig, use_rss)
    full = build(list(range(len(pairs))))
    fit, rejected, verdict = _select(full, build, R_imu is not None, reject, alpha, starts)
    flags = [*full.flags, *verdict]
    if fit.ambiguous:
        flags.append("pose-ambiguous")
    if fit.cylinder_margin is not None and fit.cylinder_margin < _CYLINDER_MARGIN:
        flags.append("p3p-near-singular")
    C, R = fit.C, fit.R
    if not (np.all(np.isfinite(C)) and np.all(np.isfinite(R))):
        raise SolveError("non-finite result")
    diag = _fit_diagnostics(fit, R_imu)
    diag.update(_lamp_diagnostics(full, fit, rejected))
    cov = ocov = None
    if sigmas is not None:
        scale = _inconsistency_scale(fit, "lamps-inconsistent" in flags)
        blocks = _covariance(fit, scale)
        if blocks is None:
            flags.append("covariance-unavailable")
        else:
            cov, ocov = blocks
            diag["covariance_scale"] = scale
            diag["heading_sigma_rad"] = math.sqrt(max(float(ocov[2, 2]), 0.0))
            diag["tilt_sigma_rad"] = math.sqrt(max(float(ocov[0, 0] + ocov[1, 1]) / 2, 0.0))
    return PoseEstimate(
        algorithm=ALGORITHM,
        ok=True,
        position=np.array(C, dtype=float),
        covariance=cov,
        heading_rad=heading_from_R(R),
        R_wc=R,
        inputs_used=_inputs_used(fit.md, R_imu is not None),
        mode="best",
        quality_flags=tuple(flags),
        diagnostics=diag,
        orientation_covariance=ocov,
    )


def _build_subset(
    pairs: Sequence[tuple[Observation, Lamp]],
    camera: CameraIntrinsics,
    R_imu: FloatArray | None,
    sig: InputSigmas,
    use_rss: bool,
    idx: Sequence[int],
) -> Model:
    return build_model(pairs, idx, camera, R_imu, sig, use_rss)


def _select(
    full: Model, build: partial[Model], imu: bool, reject: bool, alpha: float, starts: search.Starts
) -> tuple[Fit, list[int], list[str]]:
    """The fit of all lamps, or (when it fails the test) of the lamps the outlier search
    keeps; the rejected input lamps and the verdict flag."""
    first: Fit | None = None
    error: SolveError | None = None
    try:
        first = search.fit_model(full, alpha, starts)
    except Inconsistent as e:
        if not reject or full.n < 3:
            raise
        error = e
    if first is not None and search.consistent(first, alpha):
        return first, [], []
    found = search.reject_outliers(full.n, build, imu, alpha, starts) if reject else None
    if found is not None:
        return found[1], found[0], ["outlier-lamp-rejected"]
    if first is None:
        assert error is not None
        raise error
    return first, [], ["lamps-inconsistent"]


def _fit_diagnostics(fit: Fit, R_imu: FloatArray | None) -> dict[str, float]:
    dof = fit.md.dof
    diag: dict[str, float] = {
        "chi2": fit.cost,
        "dof": float(dof),
        "chi2_p": float(chdtrc(dof, fit.cost)) if dof > 0 else 1.0,
        "iterations": float(fit.iterations),
        "lamps_used": float(fit.md.n),
    }
    if R_imu is not None:
        w = log_so3((fit.R @ R_imu.T)[None])[0]
        diag["imu_tilt_correction_rad"] = float(math.hypot(w[0], w[1]))
        diag["imu_yaw_correction_rad"] = float(w[2])
    if fit.cylinder_margin is not None:
        diag["p3p_cylinder_margin"] = fit.cylinder_margin
    if fit.alt is not None:
        diag.update({"alt_x": fit.alt[0][0], "alt_y": fit.alt[0][1], "alt_z": fit.alt[0][2]})
        diag["alt_heading_rad"] = heading_from_R(fit.alt[1])
    return diag


def _centre_residual_px(full: Model, rm: FloatArray, i: int) -> float:
    """Lamp ``i``'s centre residual (px): of its centre point, else of its outline's centre."""
    for k in np.flatnonzero((full.point_lamp == i) & ~full.point_is_beacon):
        return math.hypot(rm[2 * k], rm[2 * k + 1]) * float(full.point_sigma[k])
    npt = 2 * len(full.point_lamp)
    for k in np.flatnonzero(full.ellipse_lamp == i):
        W = full.ellipse_whitening[k][:2, :2]
        return math.hypot(*np.linalg.solve(W, rm[npt + 5 * k : npt + 5 * k + 2]))
    return float("nan")


def _lamp_diagnostics(full: Model, fit: Fit, rejected: list[int]) -> dict[str, float]:
    """Per-lamp residuals of every input lamp against the final pose (rejected ones included)."""
    dL_full = np.zeros((full.n, 3))
    for j, i in enumerate(fit.md.lamp_index):
        dL_full[i] = fit.dL[j]
    rp, _ = pose_residuals(full, fit.C[None], fit.R[None], dL_full)
    rm = rp[0, : full.n_meas]  # NaN where a rejected lamp cannot be imaged from this pose
    depth = ((full.lamp_xyz + dL_full - fit.C) @ fit.R)[:, 2]
    prior = (dL_full / full.lamp_sigma_m[:, None]) ** 2
    diag: dict[str, float] = {}
    for i in range(full.n):
        rows = full.row_lamp == i
        diag[f"lamp{i}.chi2"] = float(np.sum(rm[rows] ** 2) + prior[i].sum())
        diag[f"lamp{i}.dof"] = float(np.count_nonzero(rows))
        diag[f"lamp{i}.residual_px"] = float(_centre_residual_px(full, rm, i))
        diag[f"lamp{i}.outlier"] = 1.0 if i in rejected else 0.0
        if depth[i] <= 0:
            diag[f"lamp{i}.behind_camera"] = 1.0
    return diag


def _inputs_used(md: Model, imu: bool) -> tuple[str, ...]:
    used = set(md.inputs_used) | ({"orientation"} if imu else set())
    return (*(x for x in _INPUT_ORDER if x in used), "intrinsics", "lamp_position")


def _inconsistency_scale(fit: Fit, inconsistent: bool) -> float:
    """Covariance scale of a fit whose lamps disagree beyond their sigmas: the reduced
    chi-square (Birge ratio; Birge, Phys. Rev. 40, 1932), so the stated radius grows with
    the misfit instead of claiming the input sigmas' precision. 1 for a consistent fit."""
    if not inconsistent or fit.md.dof <= 0:
        return 1.0
    return max(1.0, fit.cost / fit.md.dof)


def _covariance(fit: Fit, scale: float) -> tuple[FloatArray, FloatArray] | None:
    """Position and orientation blocks of ``scale (J^T J)^-1`` from the solve's final Jacobian
    (Hartley and Zisserman, result 5.10); None when singular or not positive semi-definite."""
    try:
        Ainv = np.linalg.inv(fit.J.T @ fit.J) * scale
    except np.linalg.LinAlgError:
        return None
    cov = 0.5 * (Ainv[:3, :3] + Ainv[:3, :3].T)
    ocov = 0.5 * (Ainv[3:6, 3:6] + Ainv[3:6, 3:6].T)
    if not (np.all(np.isfinite(cov)) and np.all(np.linalg.eigvalsh(cov) >= 0)):
        return None
    return cov, ocov
