"""Per-fix covariance by first-order propagation, and the horizontal radius it implies.

Every solver exposes its pure solve as a function of one flat input vector (pixels, axes, IMU
rotation increments, RSS, lamp position, ...). :func:`propagate` differentiates that function
numerically with central differences and returns ``Sigma = J diag(sigma^2) J^T`` (first-order
propagation, e.g. JCGM 100:2008 "GUM" section 5). The step for input ``i`` is ``sigma_i`` itself:
a central difference over +-1 sigma is the first-order "divided difference" filter of Norgaard,
Poulsen and Ravn (2000), which captures the mild curvature of the solvers over the range the noise
actually spans better than an infinitesimal step, at the same cost. Inputs with zero sigma are
skipped. Calibration uncertainty (Chen) is not propagated: a calibration is a fixed map here.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import replace

import numpy as np
from numpy.typing import ArrayLike
from scipy.optimize import brentq
from scipy.special import erf, ndtri

from ._util import SolveError
from .types import FloatArray, PoseEstimate

# What every solver's internal entry returns: the estimate and, when sigmas were given, the
# flat-input solve function, its nominal input vector and the input sigmas.
Solved = tuple[
    PoseEstimate,
    Callable[[FloatArray], FloatArray] | None,
    FloatArray | None,
    FloatArray | None,
]

# Probabilists' Gauss-Hermite rule: E[f(Z)] for Z ~ N(0, 1) = sum w_i f(x_i).
_GH_X, _GH_W = np.polynomial.hermite_e.hermegauss(48)
_GH_W = _GH_W / math.sqrt(2.0 * math.pi)
_GH_X2 = _GH_X * _GH_X
# Gauss-Legendre nodes on [-pi/2, pi/2] for the clipped case of the conditional form.
_GL_X, _GL_W = np.polynomial.legendre.leggauss(64)
_GL_X = 0.5 * math.pi * _GL_X
_GL_W = 0.5 * math.pi * _GL_W
_GL_SIN, _GL_COS = np.sin(_GL_X), np.cos(_GL_X)
# Midpoint nodes on a quarter period for the polar form (spectrally accurate, periodic integrand).
_N_POLAR = 128
_T = (np.arange(_N_POLAR) + 0.5) * (0.5 * math.pi / _N_POLAR)
_COS2 = np.cos(_T) ** 2
_SIN2 = np.sin(_T) ** 2


def numerical_jacobian(
    fun: Callable[[FloatArray], FloatArray], x0: ArrayLike, steps: ArrayLike
) -> FloatArray:
    """Central-difference Jacobian ``d fun / d x`` at ``x0``.

    Parameters
    ----------
    fun : callable
        Maps an input vector to an output vector; may raise :class:`SolveError`.
    x0 : array_like, shape (n,)
    steps : array_like, shape (n,)
        Step per input; zero skips that input (its column is zero).

    Notes
    -----
    If a perturbed solve fails (the step crossed a degeneracy) the step is shrunk tenfold, twice;
    after that a one-sided difference is tried before giving up with :class:`SolveError`.
    """
    x = np.asarray(x0, dtype=float)
    h = np.asarray(steps, dtype=float)
    y0: FloatArray | None = None
    J: FloatArray | None = None
    # Only the stepped inputs are solved for; the loop's own overhead matters because the
    # locate path calls this on every fix.
    for i in np.flatnonzero(h).tolist():
        xi = float(x[i])
        step = float(h[i])
        col = None
        for _ in range(3):
            xp, xm = x.copy(), x.copy()
            xp[i] = xi + step
            xm[i] = xi - step
            try:
                col = (fun(xp) - fun(xm)) / (2.0 * step)
                break
            except SolveError:
                step *= 0.1
        if col is None:
            if y0 is None:
                y0 = np.asarray(fun(x), dtype=float)
            for sgn in (1.0, -1.0):
                xs = x.copy()
                xs[i] = xi + sgn * step
                try:
                    col = (fun(xs) - y0) / (sgn * step)
                    break
                except SolveError:
                    continue
        if col is None:
            raise SolveError(f"covariance: solve fails around input {i}")
        if J is None:
            J = np.zeros((np.size(col), x.size))
        J[:, i] = col
    if J is None:
        J = np.zeros((np.asarray(fun(x)).size, x.size))
    return J


def propagate(
    fun: Callable[[FloatArray], FloatArray],
    x0: ArrayLike,
    sigmas: ArrayLike,
    steps: ArrayLike | None = None,
) -> FloatArray:
    """First-order covariance ``J diag(sigma^2) J^T`` of ``fun`` at ``x0``.

    Parameters
    ----------
    fun, x0 :
        As for :func:`numerical_jacobian`.
    sigmas : array_like, shape (n,)
        Independent one-sigma uncertainty of each input.
    steps : array_like, optional
        Difference steps; default ``sigmas`` (see the module notes).
    """
    s = np.asarray(sigmas, dtype=float)
    J = numerical_jacobian(fun, x0, s if steps is None else steps)
    Js = J * s
    cov = Js @ Js.T
    return 0.5 * (cov + cov.T)


# Each form's r-independent part is computed once: the root find evaluates it several times.


def _radius_polar(l1: float, l2: float, confidence: float, k: float) -> float:
    # P(|X| <= r) = (2/pi) int_0^{pi/2} [1 - exp(-r^2 / (2 g(t)))] dt with g = l1 cos^2 + l2 sin^2:
    # in whitened polar coordinates the radius is Rayleigh and the angle uniform. As a function
    # of u = r^2 it is increasing and concave, so every Newton step from any start lands at or
    # below the root and the steps then climb to it monotonically. The start, the circular
    # radius of the mean variance, is exact for circles and a few steps off otherwise.
    a = 0.5 / (l1 * _COS2 + l2 * _SIN2)
    u = k * k * 0.5 * (l1 + l2)
    for _ in range(50):
        e = np.exp(-u * a)
        deficit = confidence - (1.0 - float(e.sum()) / _N_POLAR)
        du = deficit * _N_POLAR / float(a @ e)
        u += du
        if abs(du) <= 1e-13 * u:
            break
    return math.sqrt(u)


def _p_inside_conditional(l1: float, l2: float) -> Callable[[float], float]:
    # Condition on the minor component: P = E_z[ erf( sqrt((r^2 - l2 z^2) / (2 l1)) ) ] over
    # |z| <= zc = r / sqrt(l2). Smooth in z when l2 << l1, where the polar integrand is sharp.
    s1, s2 = math.sqrt(2.0 * l1), math.sqrt(l2)

    def p(r: float) -> float:
        zc = r / s2
        if zc > 12.0:  # the cut-off lies beyond every Gauss-Hermite node that carries weight
            w = np.maximum(r * r - l2 * _GH_X2, 0.0) / (2.0 * l1)
            return float(_GH_W @ erf(np.sqrt(w)))
        # z = zc sin(s) removes the square-root kink at the cut-off (Gauss-Legendre in s).
        z = zc * _GL_SIN
        f = np.exp(-0.5 * z * z) / math.sqrt(2 * math.pi) * erf(r * _GL_COS / s1)
        return float(_GL_W @ (f * zc * _GL_COS))

    return p


def horizontal_radius(cov: ArrayLike, confidence: float = 0.95) -> float:
    """Radius of the circle about the estimate holding ``confidence`` of its horizontal error.

    For a 2-D Gaussian with the x-y block ``S`` of ``cov`` (eigenvalues ``l1 >= l2``) solves
    ``P(l1 Z1^2 + l2 Z2^2 <= r^2) = confidence`` exactly (not the ``2.45 sigma`` shortcut, which
    only holds for circular errors and overstates elongated ones):

    * ``l2 / l1 >= 0.09``: whitened polar coordinates, ``P(r) = (2/pi) int_0^{pi/2}
      [1 - exp(-r^2 / (2 (l1 cos^2 t + l2 sin^2 t)))] dt`` (the Rayleigh integral generalised),
      midpoint rule on 128 nodes (spectrally accurate for this smooth periodic integrand),
      solved by Newton's method in ``r^2`` (concave there, so it converges from below);
    * more elongated: ``P(r) = E_Z[erf(sqrt((r^2 - l2 Z^2) / (2 l1)))]`` by 48-node
      Gauss-Hermite quadrature, solved by a bracketed root find (Brent) between the radii of
      the two axes' circular cases;
    * ``l2 = 0``: the 1-D quantile ``sqrt(l1) Phi^-1((1 + confidence) / 2)``.

    Parameters
    ----------
    cov : array_like, shape (2, 2) or (3, 3)
        Covariance, m^2; only the x-y block is used.
    confidence : float
        In (0, 1).

    Returns
    -------
    float
        Metres.
    """
    if not 0.0 < confidence < 1.0:
        raise ValueError("confidence must be in (0, 1)")
    c = np.asarray(cov, dtype=float)
    sxx, sxy, syy = float(c[0, 0]), 0.5 * float(c[0, 1] + c[1, 0]), float(c[1, 1])
    if not (math.isfinite(sxx) and math.isfinite(sxy) and math.isfinite(syy)):
        raise ValueError("covariance is not finite")
    # the 2x2 eigenvalues in closed form; the minor one from the determinant, which keeps its
    # relative accuracy when the ellipse is very elongated
    l1 = 0.5 * (sxx + syy) + math.hypot(0.5 * (sxx - syy), sxy)
    if l1 <= 0.0:
        return 0.0
    if not math.isfinite(l1):
        raise ValueError("covariance is not finite")
    ratio = min(max(((sxx / l1) * syy - (sxy / l1) * sxy) / l1, 0.0), 1.0)
    # The radius scales with sqrt(l1): solve for (1, ratio) so that no square of a huge or
    # tiny variance overflows the quadrature (it made Brent's root find meet NaN, issue 13).
    return math.sqrt(l1) * _unit_radius(ratio, confidence)


def _unit_radius(ratio: float, confidence: float) -> float:
    """:func:`horizontal_radius` for the eigenvalues ``1`` and ``ratio`` (in ``[0, 1]``)."""
    l1, l2 = 1.0, ratio
    k = math.sqrt(-2.0 * math.log1p(-confidence))  # circular (Rayleigh) quantile per sigma
    if ratio >= 1.0 - 1e-12:
        return k * math.sqrt(l1)
    if ratio < 1e-12:
        return math.sqrt(l1) * float(ndtri(0.5 * (1.0 + confidence)))
    if ratio >= 0.09:
        return _radius_polar(l1, l2, confidence, k)
    p = _p_inside_conditional(l1, l2)
    lo = math.sqrt(l1) * float(ndtri(0.5 * (1.0 + confidence)))  # 1-D: smallest possible
    hi = k * math.sqrt(l1)  # both axes as large as the major one
    flo, fhi = p(lo) - confidence, p(hi) - confidence
    if flo >= 0.0:
        return lo
    if fhi <= 0.0:
        return hi
    return float(brentq(lambda r: p(r) - confidence, lo, hi, xtol=1e-12, rtol=1e-12))


def with_covariance(
    estimate: PoseEstimate,
    fun: Callable[[FloatArray], FloatArray],
    x0: ArrayLike,
    sigmas: ArrayLike,
    extra: FloatArray | None = None,
) -> PoseEstimate:
    """``estimate`` with its covariance filled by :func:`propagate` (plus ``extra``, if given).

    A propagation that cannot be evaluated leaves the fix as it is and adds the quality flag
    ``covariance-unavailable``: a fix without an accuracy is better than no fix.
    """
    if not estimate.ok:
        return estimate
    try:
        cov = propagate(fun, x0, sigmas)
    except SolveError:
        return replace(estimate, quality_flags=(*estimate.quality_flags, "covariance-unavailable"))
    if extra is not None:
        cov = cov + extra
    if not np.isfinite(cov).all():
        return replace(estimate, quality_flags=(*estimate.quality_flags, "covariance-unavailable"))
    return replace(estimate, covariance=cov)
