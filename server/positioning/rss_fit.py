"""Fitting a lamp's RSS model to a photodiode survey (docs/algorithms.md#rss-model-fitting).

The two model forms are linear in their parameters once logarithms are taken:

* optical, ``RSS = a (m + 1) cos^m(phi) cos^M(psi) / d^2``::

      log RSS + 2 log d = log(a (m + 1)) + m log cos(phi) + M log cos(psi)

* electrical (Hou eq. 6), ``P = c cos^{2m}(phi) cos^2(psi) / d^4``::

      log P + 4 log d - 2 log cos(psi) = log c + 2 m log cos(phi)

so the fit is a least-squares problem in log space, where a multiplicative error (the
photodiode's gain, reflections adding a fraction of the light) is one residual unit
everywhere. It is solved by ``scipy.optimize.least_squares`` with a robust loss (``soft_l1``
by default, scale 0.1 = about 10 %) and bounds ``m, M`` in ``[1e-3, 1000]``, started from the
plain linear solution; ``loss="linear"`` is plain least squares.

**Identifiability.** A parameter whose column carries no information the others do not is
fixed rather than fitted, and the fit says so in ``notes``: a photodiode parallel to a lamp
facing it (normal up under a lamp facing down) has ``psi = phi`` on every row, so only
``m + M`` is measurable and ``M`` is held at its default (1, a bare photodiode); a survey at
one angle alone cannot tell ``m`` either.

**Distance errors.** The figure of merit of a fitted model for positioning is how well one
lamp's RSS gives the range. For each row, the model is inverted for ``d`` at the row's *true*
angles and compared with the true distance.

Pure numpy/scipy; no web or database imports.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import least_squares

from .types import RssModel

FloatArray = NDArray[np.float64]
Form = Literal["optical", "electrical"]
Loss = Literal["linear", "soft_l1", "huber", "cauchy"]

EXPONENT_BOUNDS = (1e-3, 1000.0)
# Relative singular value below which a parameter column is taken as not measurable.
_RANK_TOL = 1e-6
# Logarithms are clipped to this before exp, so extreme inputs give large, finite numbers.
_MAX_LOG = 700.0

__all__ = [
    "RssFit",
    "RssGeometry",
    "RssRowEvaluation",
    "evaluate_rows",
    "fit_rss_model",
    "survey_geometry",
]


@dataclass(frozen=True)
class RssGeometry:
    """Per row: lamp-photodiode distance, cosines at the lamp (phi) and at the photodiode (psi)."""

    distance_m: FloatArray
    cos_phi: FloatArray
    cos_psi: FloatArray

    def invalid_rows(self) -> list[tuple[int, str]]:
        """Rows the model cannot describe: (index, reason)."""
        out: list[tuple[int, str]] = []
        for i, (d, cp, cs) in enumerate(
            zip(self.distance_m, self.cos_phi, self.cos_psi, strict=True)
        ):
            if not d > 1e-6:
                out.append((i, "the receiver is at the lamp's position"))
            elif not cp > 1e-6:
                out.append((i, "the receiver is outside the lamp's emitting half-space"))
            elif not cs > 1e-6:
                out.append((i, "the receiver faces away from the lamp"))
        return out


def survey_geometry(
    lamp_position: ArrayLike,
    lamp_normal: ArrayLike,
    rx_positions: ArrayLike,
    rx_normals: ArrayLike,
) -> RssGeometry:
    """Distances and angle cosines of survey rows (``rx_*`` of shape ``(N, 3)``)."""
    L = np.asarray(lamp_position, dtype=float)
    nt = np.asarray(lamp_normal, dtype=float)
    nt = nt / np.linalg.norm(nt)
    X = np.asarray(rx_positions, dtype=float).reshape(-1, 3)
    nr = np.asarray(rx_normals, dtype=float).reshape(-1, 3)
    nr = nr / np.linalg.norm(nr, axis=1, keepdims=True)
    v = X - L
    d = np.linalg.norm(v, axis=1)
    safe = np.where(d > 0, d, 1.0)
    return RssGeometry(
        distance_m=d,
        cos_phi=(v @ nt) / safe,
        cos_psi=-np.sum(v * nr, axis=1) / safe,
    )


@dataclass(frozen=True)
class RssFit:
    """A fitted model and what the fit knows about it.

    ``stderr`` holds the standard error of each *fitted* parameter (``lambertian_order``,
    ``receiver_exponent``) and the relative standard error of the constant (``c`` or ``a``);
    fixed parameters are in ``fixed``. ``residual_log`` is ``log(measured / predicted)`` per row.
    """

    model: RssModel
    stderr: dict[str, float]
    fixed: tuple[str, ...]
    notes: tuple[str, ...]
    residual_log: FloatArray
    at_bound: tuple[str, ...] = field(default=())


def _design(form: Form, geom: RssGeometry, rss: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Columns [1, log cos phi, log cos psi] and the target of the log-linear model."""
    ld = np.log(geom.distance_m)
    lc = np.log(geom.cos_phi)
    ls = np.log(geom.cos_psi)
    ly = np.log(rss)
    if form == "optical":
        return np.column_stack([np.ones_like(ly), lc, ls]), ly + 2.0 * ld
    # electrical: the psi exponent is 2 by the model's form; m enters as 2 m.
    return np.column_stack([np.ones_like(ly), 2.0 * lc]), ly + 4.0 * ld - 2.0 * ls


def fit_rss_model(
    form: Form,
    geom: RssGeometry,
    rss: ArrayLike,
    *,
    lambertian_order: float | None = None,
    receiver_exponent: float | None = None,
    default_lambertian_order: float = 1.0,
    default_receiver_exponent: float = 1.0,
    loss: Loss = "soft_l1",
    loss_scale: float = 0.1,
) -> RssFit:
    """Fit ``form`` to survey rows (geometry from :func:`survey_geometry`, RSS > 0).

    ``lambertian_order`` / ``receiver_exponent`` given: held fixed. Otherwise fitted, unless
    the survey cannot measure them, in which case the ``default_*`` value is used and a note
    says why. ``receiver_exponent`` belongs to the optical form only.
    """
    r = np.asarray(rss, dtype=float)
    if form == "electrical" and receiver_exponent is not None:
        raise ValueError("the electrical form has no receiver exponent (cos^2 psi is fixed)")
    X, y = _design(form, geom, r)
    names = ["log_k", "lambertian_order"] + (["receiver_exponent"] if form == "optical" else [])
    given = {"lambertian_order": lambertian_order, "receiver_exponent": receiver_exponent}
    defaults = {
        "lambertian_order": default_lambertian_order,
        "receiver_exponent": default_receiver_exponent,
    }
    fixed_values: dict[str, float] = {k: float(v) for k, v in given.items() if v is not None}
    notes: list[str] = []

    # Drop columns the survey cannot measure, the receiver exponent first.
    for name in reversed(names[1:]):
        if name in fixed_values:
            continue
        free = [n for n in names[1:] if n not in fixed_values]
        cols = X[:, [names.index(n) for n in free]]
        centred = cols - cols.mean(axis=0)
        sv = np.linalg.svd(centred, compute_uv=False)
        if sv.size and sv[-1] > _RANK_TOL * max(sv[0], 1.0) and sv[0] > 1e-9:
            break
        fixed_values[name] = defaults[name]
        notes.append(_unmeasurable_note(name, defaults[name]))

    free = [n for n in names if n not in fixed_values]
    idx = [names.index(n) for n in free]
    offset = np.zeros_like(y)
    for name, value in fixed_values.items():
        if name in names:
            offset += value * X[:, names.index(name)]
    A = X[:, idx]
    t = y - offset
    x0, *_ = np.linalg.lstsq(A, t, rcond=None)
    lo = np.array([-np.inf] + [EXPONENT_BOUNDS[0]] * (len(free) - 1))
    hi = np.array([np.inf] + [EXPONENT_BOUNDS[1]] * (len(free) - 1))
    x0 = np.clip(x0, lo + 1e-9, hi - 1e-9)
    sol = least_squares(
        lambda q: A @ q - t,
        x0,
        jac=lambda q: A,
        bounds=(lo, hi),
        loss=loss,
        f_scale=loss_scale,
        x_scale="jac",
        xtol=1e-12,
        ftol=1e-12,
        gtol=1e-12,
    )
    q = sol.x
    values = dict(fixed_values)
    for name, v in zip(free, q, strict=True):
        values[name] = float(v)
    at_bound = tuple(
        n
        for n in free[1:]
        if min(abs(values[n] - EXPONENT_BOUNDS[0]), abs(values[n] - EXPONENT_BOUNDS[1]))
        < 1e-6 * max(1.0, abs(values[n]))
    )
    for n in at_bound:
        notes.append(f"{n} is at its bound {values[n]:.6g}: the survey pushes it out of range")
    residual = -(A @ q - t)  # log(measured) - log(predicted)
    m = values["lambertian_order"]
    # Beyond exp's range the constant is nonsense anyway; the caller's range check says so.
    k = math.exp(min(values["log_k"], _MAX_LOG))
    if form == "optical":
        M = values["receiver_exponent"]
        model = RssModel(form="optical", lambertian_order=m, a=k / (m + 1.0), receiver_exponent=M)
    else:
        model = RssModel(form="electrical", lambertian_order=m, c=k)

    stderr = _stderr(form, A, residual, free, values)
    return RssFit(
        model=model,
        stderr=stderr,
        fixed=tuple(sorted(k for k in fixed_values if k in names)),
        notes=tuple(notes),
        residual_log=residual,
        at_bound=at_bound,
    )


def _unmeasurable_note(name: str, value: float) -> str:
    if name == "receiver_exponent":
        return (
            f"receiver_exponent held at {value:g}: on every row the photodiode's angle equals "
            "the lamp's (normals parallel), so the survey measures only m + M"
        )
    return f"lambertian_order held at {value:g}: the survey has too little variety of angles"


def _stderr(
    form: Form, A: FloatArray, residual: FloatArray, free: list[str], values: dict[str, float]
) -> dict[str, float]:
    n, p = A.shape
    out: dict[str, float] = {}
    if n <= p:
        return out
    s2 = float(residual @ residual) / (n - p)
    try:
        cov = s2 * np.linalg.inv(A.T @ A)
    except np.linalg.LinAlgError:
        return out
    for i, name in enumerate(free[1:], start=1):
        out[name] = math.sqrt(max(cov[i, i], 0.0))
    # Relative error of the constant: c = exp(log_k); a = exp(log_k) / (m + 1).
    var = cov[0, 0]
    key = "c_rel" if form == "electrical" else "a_rel"
    if form == "optical" and "lambertian_order" in free:
        j = free.index("lambertian_order")
        m1 = values["lambertian_order"] + 1.0
        var = var + cov[j, j] / m1**2 - 2.0 * cov[0, j] / m1
    out[key] = math.sqrt(max(var, 0.0))
    return {k: v for k, v in out.items() if math.isfinite(v)}


@dataclass(frozen=True)
class RssRowEvaluation:
    """A model against rows: predicted RSS, log residuals, the range the RSS implies."""

    predicted: FloatArray
    residual_log: FloatArray
    distance_rss_m: FloatArray
    distance_error_m: FloatArray


def evaluate_rows(model: RssModel, geom: RssGeometry, rss: ArrayLike) -> RssRowEvaluation:
    """Predicted RSS and the range each row's RSS implies at its true angles.

    Evaluated in log space (the model is a product of powers), so no input overflows: the
    range is the inversion of :func:`server.positioning.hou.distance_from_rss`.
    """
    r = np.asarray(rss, dtype=float)
    d = geom.distance_m
    lc, ls = np.log(geom.cos_phi), np.log(geom.cos_psi)
    m = model.lambertian_order
    if model.form == "optical":
        assert model.a is not None
        # log(a (m + 1) cos^m phi cos^M psi), and the power of d: RSS ~ 1 / d^2
        log_gain = math.log(model.a * (m + 1.0)) + m * lc + model.receiver_exponent * ls
        power = 2.0
    else:
        assert model.c is not None
        log_gain = math.log(model.c) + 2.0 * m * lc + 2.0 * ls
        power = 4.0
    log_pred = log_gain - power * np.log(d)
    log_d_rss = (log_gain - np.log(r)) / power
    d_rss = np.exp(np.clip(log_d_rss, -_MAX_LOG, _MAX_LOG))
    return RssRowEvaluation(
        predicted=np.exp(np.clip(log_pred, -_MAX_LOG, _MAX_LOG)),
        residual_log=np.log(r) - log_pred,
        distance_rss_m=d_rss,
        distance_error_m=np.abs(d_rss - d),
    )
