"""PWM stripes as a parametric model, and a lamp's identity as a likelihood decision over
the signals its building registers (rather than estimate-then-round).

A rolling-shutter row ``y`` integrates the lamp's light over its exposure, so the row profile
of a lamp blinking a square wave of period ``P`` rows, duty ``d`` and phase ``phi`` is

    p(y) = A(t) + sum_j (b_j + c_j tau) g_j(y; P, phi, d, w),
    g(y) = (1 / w) * on-time of the square wave in [y - w/2, y + w/2),

the exposure's box blur of the square wave (docs/algorithms.md#rolling-shutter-stripes),
with ``g_j`` its part in the rows nearest pulse ``j`` and ``tau`` the row's offset from that
pulse's middle in periods. ``w`` is the exposure in rows widened by what else smears the
edges -- the LED driver's rise and fall, lens blur, JPEG -- a nuisance on a short grid above
the exposure. ``A`` is a quadratic background (halo, ambient light) in the normalised row
``t``. Every pulse has its own amplitude and slope because a row sees a different strip of
the lamp in each period: LED chips, a halo or vignetting make successive pulses of a real
lamp differ by factors of three, while the pulses' *timing* carries the period. ``A``, ``b``
and ``c`` enter linearly and are solved in closed form for every ``(P, phi, d, w)``
(variable projection, Golub and Pereyra, SIAM J. Numer. Anal. 10(2), 1973); the four
non-linear parameters are searched on a grid (the pulse placed by the phase of the profile's
fundamental), then by a vectorised compass search. A model that needs a pulse darker than the
background explains nothing.

**Identification** (:func:`score_hypotheses`): each registered ``(frequency, duty)`` is fitted
with its period held within the row-time uncertainty (``P_k (1 + delta)``, ``|delta| <= 3
sigma_rt``) and its duty free within ``+-0.3`` (real drivers bias duty by 0.1-0.2), with
Gaussian priors on both. Its score is the profile log-likelihood under white Gaussian noise of
unknown variance, ``-(n_eff / 2) ln RSS``, less the BIC's ``(1/2) ln n_eff`` per free
amplitude (a faster hypothesis has more pulses) and the priors; ``n_eff`` discounts rows whose
residuals are correlated (blur, JPEG): ``n (1 - rho) / (1 + rho)`` with ``rho`` the lag-one
residual autocorrelation. The margin is the best hypothesis's log-likelihood over the
runner-up's; :data:`MARGIN_MIN` decides whether it names the lamp at all.

**Free period** (:func:`fit_pwm`): the same model with the period free, searched as
side-by-side local searches tiling ``+-search_rel``; it is what an unidentified lamp reports
from a window of fewer than 2.5 periods, where the FFT peak is biased by 5-8 %
(``tests/benchmarks/bench_pwm_periods.py`` prints bias and spread per number of periods).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

__all__ = [
    "MARGIN_MIN",
    "MODULATION_R2_MIN",
    "UNREGISTERED_MIN",
    "PwmFit",
    "PwmHypothesis",
    "fit_pwm",
    "score_hypotheses",
]

#: Log-likelihood (nats) the best registered signal must beat the runner-up by to name a
#: lamp: a likelihood ratio of e^3 ~ 20, so a clear stripe pattern decides and a blurred
#: two-period window between two neighbouring frequencies does not.
MARGIN_MIN = 3.0
#: Log-likelihood a free period must gain over every registered one before the lamp is called
#: unregistered: the free fit has one parameter more, worth ~0.5 ln n ~ 2.5 nats by BIC, and
#: a misread is worse than an honest "unidentified".
UNREGISTERED_MIN = 6.0
#: Fraction of the dome-free variance the square wave must explain for the lamp to count as
#: modulated at all (a reflection's halo or a constantly lit blob explains little).
MODULATION_R2_MIN = 0.5

_ZOOMS = 7  # compass-search steps around the grid's best point (each halves the spans)
_DUTY_SPREAD = 0.3  # registered duty +- this is searched
_DUTY_SIGMA = 0.15  # prior on the duty's bias (real drivers: 0.1-0.2)
_BLUR_EXTRA_ROWS = (0.0, 3.0)
#: Ridge on each pulse's slope, in units of its amplitude's information (``saa / 12`` is
#: what a slope across a flat pulse would carry): a slope must earn its place. Free slopes
#: trade against the period on blurred edges -- a ramp inside a pulse moves a soft edge --
#: so that the fit hardly prefers the true period (bench_pwm_periods.py, seed 1, 150 trials:
#: at two periods 64 % right and 2.7 % wrong without it, 77 % and 0 % with it;
#: bench_gauntlet.py's blurred frames 78 -> 100 % right).
_SLOPE_RIDGE = 0.1
_MAX_PERIODS = 6.0  # periods of a long window the model is fitted to (its middle)
_SAMPLES_PER_PERIOD = 16  # rows are averaged down to about this many samples per period
_DARK_PULSE = 0.1  # a pulse may be dim, not darker than the background by 10 % of the brightest


@dataclass(frozen=True)
class PwmFit:
    """The model fitted to one profile.

    Attributes
    ----------
    period_rows, phase_rows, duty, width_rows : float
        ``P``, ``phi``, ``d``, ``w`` of the module's model.
    rss : float
        Residual sum of squares.
    r2 : float
        Fraction of the dome-free variance the square wave explains.
    n_eff : float
        Effective number of independent rows (see the module docstring).
    pulses : int
        Pulses in the window (each has its own amplitude).
    """

    period_rows: float
    phase_rows: float
    duty: float
    width_rows: float
    rss: float
    r2: float
    n_eff: float
    pulses: int = 0


@dataclass(frozen=True)
class PwmHypothesis:
    """One registered signal's fit to a lamp's profile.

    ``log_likelihood`` compares across the hypotheses of one lamp only; ``frequency_hz`` and
    ``duty`` are the fitted values (the registered ones times the fitted row-time and duty
    nuisances).
    """

    frequency_hz: float
    duty: float | None
    registered_hz: float
    registered_duty: float | None
    log_likelihood: float
    fit: PwmFit


class _Problem:
    """One profile, with its background dome projected out, ready for many models at once.

    Each pulse of the square wave gets its own amplitude: a row sees a different strip of
    the lamp in each period, so an LED array's chips, a halo or a vignette make successive
    pulses as bright as the lamp happens to be there (real frames: factors of three from one
    pulse to the next). The pulse's *timing* -- where it starts and stops -- is what carries
    the period, and that is shared. Rows are split into cells, one per pulse (the rows
    nearer that pulse's middle than any other's), so the pulse columns have disjoint
    supports and the least squares solve reduces to sums per cell and an ``m x m`` system
    for the dome (Woodbury).

    The models of one call are a few tens of parameter sets over ~100 rows: numpy's
    per-call overhead, not arithmetic, is the cost, so :meth:`fit` is written for few
    calls -- every per-cell sum is one batched product with the cells' indicator, and the
    dome's ``m x m`` systems are one batched solve.
    """

    def __init__(self, profile: np.ndarray, exposure_rows: float | None) -> None:
        p = np.asarray(profile, dtype=float)
        n = p.size
        self.n = n
        self.y = np.arange(n, dtype=float) + 0.5
        t = (2.0 * self.y / n) - 1.0
        # Background: constant and slope, and curvature once the window is long enough that
        # it cannot stand in for a stripe.
        dome = np.polynomial.legendre.legvander(t, 2)
        self.Q, _ = np.linalg.qr(dome)
        self.m = self.Q.shape[1]
        self.p = p - self.Q @ (self.Q.T @ p)
        self.pp = float(self.p @ self.p)
        # The columns every model's cell sums are taken of, after its g and g tau: p, Q.
        self._fixed = np.vstack((self.p, self.Q.T))
        e = exposure_rows if exposure_rows and math.isfinite(exposure_rows) else 1.0
        self.widths = tuple(max(0.5, e + b) for b in _BLUR_EXTRA_ROWS)

    def model(self, P: np.ndarray, phi: np.ndarray, d: np.ndarray, w: np.ndarray) -> np.ndarray:
        """``g`` for broadcast parameter arrays (trailing axis: rows)."""
        P, phi, d, w = (np.asarray(v, dtype=float)[..., None] for v in (P, phi, d, w))
        on = d * P

        def cum(x: np.ndarray) -> np.ndarray:  # on-time in [phi, x)
            r = x - phi
            k = np.floor(r / P)
            return k * on + np.minimum(r - k * P, on)

        return (cum(self.y + 0.5 * w) - cum(self.y - 0.5 * w)) / w

    def fit(
        self, P: np.ndarray, phi: np.ndarray, d: np.ndarray, w: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Residual sum of squares and number of free amplitudes, per model.

        Each pulse's amplitude is ``b + c tau`` (``tau``: rows from the pulse's middle over
        the period), so a lamp that brightens across a pulse does not pull its edges (``c``
        is shrunk by :data:`_SLOPE_RIDGE`, so it cannot stand in for the period). A model
        whose pulses would need to be darker than the background (below ``-_DARK_PULSE`` of
        its brightest pulse, at either end of a pulse) explains nothing (``pp``).
        """
        P, phi, d, w = _same_shape(P, phi, d, w)
        lead = P.shape
        P, phi, d, w = (v.reshape(-1) for v in (P, phi, d, w))
        M, m, n = P.size, self.m, self.n
        # cols[:, 0] = g, cols[:, 1] = g tau, then p and the dome's columns.
        cols = np.empty((M, 3 + m, n))
        cols[:, 2:] = self._fixed
        g = np.divide(self._exposed_on_time(P, phi, d, w), w[:, None], out=cols[:, 0])
        mid = phi + 0.5 * d * P
        pos = (self.y - mid[:, None]) / P[:, None]
        cell = np.floor(pos + 0.5)
        tau = np.subtract(pos, cell, out=pos)  # in [-0.5, 0.5)
        np.multiply(g, tau, out=cols[:, 1])
        cell -= cell[:, :1]
        K = int(cell[:, -1].max()) + 1
        onehot = np.equal(cell[:, :, None], np.arange(K, dtype=float), out=np.empty((M, n, K)))
        # Per model and cell: sums of g and g tau times every column (M, 2, 3 + m, K).
        sums = ((cols[:, :2, None] * cols[:, None]).reshape(M, -1, n) @ onehot).reshape(
            M, 2, 3 + m, K
        )
        saa, sab, ra, Ca = sums[:, 0, 0], sums[:, 0, 1], sums[:, 0, 2], sums[:, 0, 3:]
        sbb, rb, Cb = sums[:, 1, 1], sums[:, 1, 2], sums[:, 1, 3:]
        sbb = sbb + _SLOPE_RIDGE * saa / 12.0
        det = saa * sbb - sab * sab
        scale = np.maximum(saa.max(axis=1, keepdims=True), 1e-300)
        active = saa > 1e-6 * scale
        slope_ok = active & (det > 1e-9 * scale * scale)
        # Block inverse: full where the slope is determined, else the amplitude alone.
        inv_det = np.where(slope_ok, 1.0 / np.where(slope_ok, det, 1.0), 0.0)
        iaa = np.where(
            slope_ok, sbb * inv_det, np.where(active, 1.0 / np.where(active, saa, 1.0), 0.0)
        )
        iab = -sab * inv_det
        ibb = saa * inv_det
        ua, ub = iaa * ra + iab * rb, iab * ra + ibb * rb
        # b = (S - C C^T)^-1 r by Woodbury, with the m dome columns as the low-rank part.
        sca = iaa[:, None] * Ca + iab[:, None] * Cb  # (M, m, K)
        scb = iab[:, None] * Ca + ibb[:, None] * Cb
        CtSC = Ca @ sca.transpose(0, 2, 1) + Cb @ scb.transpose(0, 2, 1)  # (M, m, m)
        CtSr = Ca @ ua[:, :, None] + Cb @ ub[:, :, None]  # (M, m, 1)
        z = _solve_small(np.eye(m) - CtSC, CtSr).transpose(0, 2, 1)  # (M, 1, m)
        ba = ua + (z @ sca)[:, 0]
        bb = ub + (z @ scb)[:, 0]
        explained = (ba * ra + bb * rb).sum(axis=1)
        half = 0.5 * d[:, None]  # the pulse's ends, in periods from its middle
        low = np.minimum(ba - bb * half, ba + bb * half)
        bright = np.max(np.where(active, ba, 0.0), axis=1)
        valid = (
            np.isfinite(explained)
            & (bright > 0.0)
            & np.all(~active | (low >= -_DARK_PULSE * bright[:, None]), axis=1)
        )
        explained = np.minimum(np.maximum(np.where(valid, explained, 0.0), 0.0), self.pp)
        amplitudes = active.sum(axis=1) + slope_ok.sum(axis=1)
        return (self.pp - explained).reshape(lead), amplitudes.reshape(lead)

    def _exposed_on_time(
        self, P: np.ndarray, phi: np.ndarray, d: np.ndarray, w: np.ndarray
    ) -> np.ndarray:
        """``w g`` of flat parameter arrays, both ends of every row's exposure in one batch."""
        n = self.n
        half = (0.5 * w)[:, None]
        r = np.empty((P.size, 2 * n))
        np.add(self.y, half, out=r[:, :n])
        np.subtract(self.y, half, out=r[:, n:])
        r -= phi[:, None]
        Pc, on = P[:, None], (d * P)[:, None]
        k = np.floor(r / Pc)
        cum = k * on + np.minimum(r - k * Pc, on)  # on-time in [phi, x)
        return cum[:, :n] - cum[:, n:]

    def residual(self, P: float, phi: float, d: float, w: float) -> np.ndarray:
        """The residual rows of one model (for the noise's correlation)."""
        g = self.model(np.array([P]), np.array([phi]), np.array([d]), np.array([w]))[0]
        pos = (self.y - (phi + 0.5 * d * P)) / P
        cell = np.floor(pos + 0.5).astype(np.int64)
        tau = pos - cell
        cols = [np.where(cell == c, g * f, 0.0) for c in np.unique(cell) for f in (1.0, tau)]
        X = np.column_stack([self.Q, *cols])
        coef, *_ = np.linalg.lstsq(X, self.p, rcond=None)
        return self.p - X @ coef


def _solve_small(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Solve the ``(M, k, k)`` systems ``a x = b`` (``b``: ``(M, k, 1)``) in one batch.

    The matrices are ``I - C^T S^-1 C`` of positive semi-definite Gram matrices; one that
    is singular makes that model's ``x`` NaN, which the caller treats as "explains nothing".
    """
    try:
        return np.linalg.solve(a, b)
    except np.linalg.LinAlgError:  # one singular system: solve them one by one
        x = np.full(b.shape, np.nan)
        for i in range(a.shape[0]):
            try:
                x[i] = np.linalg.solve(a[i], b[i])
            except np.linalg.LinAlgError:
                continue
        return x


def _same_shape(*v: np.ndarray) -> list[np.ndarray]:
    """The parameters as float arrays of one shape (no copy when they already are)."""
    if all(
        isinstance(x, np.ndarray) and x.dtype == np.float64 and x.shape == v[0].shape for x in v
    ):
        return list(v)
    return list(np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in v)))


def _n_eff(problem: _Problem, P: float, phi: float, d: float, w: float) -> float:
    r = problem.residual(P, phi, d, w)
    den = float(r @ r)
    rho = float(r[1:] @ r[:-1]) / den if den > 0 else 0.0
    rho = min(max(rho, 0.0), 0.95)
    return max(2.0, problem.n * (1.0 - rho) / (1.0 + rho))


@dataclass(frozen=True)
class _Searches:
    """``B`` independent searches of one profile, run side by side (leading axis ``B``).

    Per search: a grid of ``periods`` and ``duties`` (the same count for every search), the
    bounds of the period and duty, and Gaussian priors -- period ``P0 (1 + N(0, sP))``, duty
    ``N(d0, sd)`` -- in the objective's units (``n ln RSS``: twice a negative log-likelihood;
    an infinite sigma is no prior).
    """

    periods: np.ndarray  # (B, nP)
    duties: np.ndarray  # (B, nd)
    p_bounds: np.ndarray  # (B, 2)
    d_bounds: np.ndarray  # (B, 2)
    prior: np.ndarray  # (B, 4): P0, sP, d0, sd

    def penalty(self, P: np.ndarray, d: np.ndarray) -> np.ndarray:
        shape = (-1,) + (1,) * (P.ndim - 1)
        P0, sP, d0, sd = (self.prior[:, i].reshape(shape) for i in range(4))
        return ((P / P0 - 1.0) / sP) ** 2 + ((d - d0) / sd) ** 2


def _objective(
    problem: _Problem,
    P: np.ndarray,
    phi: np.ndarray,
    d: np.ndarray,
    w: np.ndarray,
    searches: _Searches,
) -> np.ndarray:
    rss, pulses = problem.fit(P, phi, d, w)
    return _data_term(problem, rss, pulses, problem.n) + searches.penalty(P, d)


def _data_term(problem: _Problem, rss: np.ndarray, pulses: np.ndarray, n: float) -> np.ndarray:
    """``n ln RSS + pulses ln n``: twice the negative profile log-likelihood of white noise
    of unknown variance over ``n`` independent rows, with the BIC's price of each pulse's
    own amplitude (so a faster hypothesis does not win by its extra amplitudes)."""
    floor = 1e-12 * max(problem.pp, 1e-300)
    return n * np.log(np.maximum(rss, floor)) + pulses * math.log(max(n, 2.0))


def _search(
    problem: _Problem, searches: _Searches, groups: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Best ``(P, phi, d, w)`` per search (``(B, 4)``) and its objective (``(B,)``).

    A grid over period, duty and smear width, the pulse placed by the phase of the profile's
    fundamental at each period (the blurred square wave is symmetric about the middle of its
    on-time, so no phase grid is needed); then a compass search: each step tries the best
    point's neighbours one span away along each parameter (8 models) and halves the spans.
    Every step evaluates all searches' candidates in one vectorised batch: at these
    sizes numpy's per-call overhead, not arithmetic, is the cost.
    """
    B = searches.periods.shape[0]
    widths = np.asarray(problem.widths)
    Pg = np.broadcast_to(
        searches.periods[:, :, None, None],
        (B, *searches.periods.shape[1:], searches.duties.shape[1], widths.size),
    )
    dg = np.broadcast_to(searches.duties[:, None, :, None], Pg.shape)
    wg = np.broadcast_to(widths, Pg.shape)
    fundamental = np.exp(-2j * np.pi * problem.y / searches.periods[..., None]) @ problem.p
    centre = -np.angle(fundamental) / (2.0 * np.pi) * searches.periods
    phig = centre[:, :, None, None] - 0.5 * dg * Pg
    obj = _objective(problem, Pg, phig, dg, wg, searches).reshape(B, -1)
    k = np.argmin(obj, axis=1)
    rows = np.arange(B)
    best = np.stack([a.reshape(B, -1)[rows, k] for a in (Pg, phig, dg, wg)], axis=1)
    value = obj[rows, k]
    span = np.stack(
        [
            np.median(np.diff(searches.periods, axis=1), axis=1)
            if searches.periods.shape[1] > 1
            else np.zeros(B),
            best[:, 0] / 8.0,
            np.median(np.diff(searches.duties, axis=1), axis=1)
            if searches.duties.shape[1] > 1
            else np.full(B, 0.05),
            np.ones(B),
        ],
        axis=1,
    )
    lo = np.stack(
        [searches.p_bounds[:, 0], np.full(B, -np.inf), searches.d_bounds[:, 0], np.full(B, 0.5)],
        axis=1,
    )
    hi = np.stack(
        [searches.p_bounds[:, 1], np.full(B, np.inf), searches.d_bounds[:, 1], np.full(B, np.inf)],
        axis=1,
    )
    best, value = _compass(problem, searches, best, value, span, (lo, hi))
    if groups is not None and np.unique(groups).size < groups.size:
        # Searches of one period range (a frequency registered with several duties) fit the
        # same data: each starts again from the others' optima within its own bounds, so
        # that their scores differ by their priors, not by where each search stalled (the
        # building scenario's 0.3-duty lamps lost to the 0.5 hypothesis by 23 nats when its
        # search stalled at duty 0.14 with a 21-row smear).
        best, value = _shared(problem, searches, best, value, groups, (lo, hi))
        best, value = _compass(problem, searches, best, value, span / 16.0, (lo, hi))
        best, value = _shared(problem, searches, best, value, groups, (lo, hi))
    best[:, 1] = best[:, 1] % best[:, 0]
    return best, value


def _objective_at(problem: _Problem, searches: _Searches, cand: np.ndarray) -> np.ndarray:
    """The objective of each search's ``(P, phi, d, w)`` points ``(B, K, 4)``."""
    return _objective(problem, cand[..., 0], cand[..., 1], cand[..., 2], cand[..., 3], searches)


def _compass(
    problem: _Problem,
    searches: _Searches,
    best: np.ndarray,
    value: np.ndarray,
    span: np.ndarray,
    bounds: tuple[np.ndarray, np.ndarray],
) -> tuple[np.ndarray, np.ndarray]:
    """Each step tries every search's point and its 8 neighbours one span away along each
    parameter (all searches in one batch) and halves the spans."""
    lo, hi = bounds
    rows = np.arange(best.shape[0])
    offs = np.vstack([np.zeros(4), np.eye(4), -np.eye(4)])
    for _ in range(_ZOOMS):
        cand = np.clip(best[:, None, :] + span[:, None, :] * offs, lo[:, None], hi[:, None])
        o = _objective_at(problem, searches, cand)
        j = np.argmin(o, axis=1)
        better = o[rows, j] <= value
        best = np.where(better[:, None], cand[rows, j], best)
        value = np.where(better, o[rows, j], value)
        span = span * 0.5
    return best, value


def _shared(
    problem: _Problem,
    searches: _Searches,
    best: np.ndarray,
    value: np.ndarray,
    groups: np.ndarray,
    bounds: tuple[np.ndarray, np.ndarray],
) -> tuple[np.ndarray, np.ndarray]:
    """Every search's objective at the optima of the searches of its group (clipped to its own
    bounds); the better point is kept."""
    lo, hi = bounds
    B = best.shape[0]
    same = groups[:, None] == groups[None, :]
    cand = np.clip(np.broadcast_to(best[None], (B, B, 4)), lo[:, None], hi[:, None])
    o = np.where(same, _objective_at(problem, searches, cand), np.inf)
    j = np.argmin(o, axis=1)
    rows = np.arange(B)
    better = o[rows, j] < value
    return np.where(better[:, None], cand[rows, j], best), np.where(better, o[rows, j], value)


def _finish_all(problem: _Problem, best: np.ndarray, n_eff_of: int) -> list[PwmFit]:
    """:class:`PwmFit` of each search's best point (one batch); ``n_eff`` from search
    ``n_eff_of``'s residuals (the likelihoods of one lamp share it)."""
    rss, pulses = problem.fit(best[:, 0], best[:, 1], best[:, 2], best[:, 3])
    P, phi, d, w = (float(v) for v in best[n_eff_of])
    n_eff = _n_eff(problem, P, phi, d, w)
    return [
        PwmFit(b[0], b[1], b[2], b[3], float(r), 1.0 - float(r) / problem.pp, n_eff, int(k))
        for b, r, k in zip(best.tolist(), rss, pulses, strict=True)
    ]


def _finish(problem: _Problem, P: float, phi: float, d: float, w: float) -> PwmFit:
    rss, pulses = problem.fit(np.array(P), np.array(phi), np.array(d), np.array(w))
    r2 = 1.0 - float(rss) / problem.pp if problem.pp > 0 else 0.0
    return PwmFit(P, phi, d, w, float(rss), r2, _n_eff(problem, P, phi, d, w), int(pulses))


def fit_pwm(
    profile: np.ndarray,
    period_guess_rows: float,
    *,
    exposure_rows: float | None = None,
    search_rel: float = 0.2,
) -> PwmFit | None:
    """Fit the square-wave model with a free period near ``period_guess_rows``.

    Parameters
    ----------
    profile : float array
        Raw row profile of one lamp (consecutive rows).
    period_guess_rows : float
        A start (FFT peak or edge fit); the period is searched within ``+-search_rel`` of it,
        which covers the FFT's short-window bias.
    exposure_rows : float, optional
        Exposure over row time; the smear's lower bound.

    Returns
    -------
    PwmFit or None
        None for a profile shorter than 8 rows or a guess outside 2 rows .. the window.
    """
    n = np.asarray(profile).size
    if n < 8 or not (2.0 <= period_guess_rows < 2.0 * n) or not math.isfinite(period_guess_rows):
        return None
    reduced, b = _reduce(profile, period_guess_rows)
    problem = _Problem(reduced, _binned_exposure(exposure_rows, b))
    if problem.pp <= 0 or reduced.size < 8:
        return None
    period_guess_rows /= b
    n = reduced.size
    # A global search as side-by-side local ones: period bands of +-1 % tiling the range,
    # each searched on its own (one batch), the best kept. A single descent from the best
    # grid point would stay in whichever of the many near-equal minima of a two-period window
    # it started next to.
    centres = period_guess_rows * np.exp(np.arange(-search_rel, search_rel + 1e-9, 0.02))
    centres = centres[centres >= 2.0]
    if centres.size == 0:
        return None
    searches = _hypothesis_searches(n, [(float(c), None) for c in centres], 1.0 / 300.0)
    searches = _Searches(
        searches.periods,
        np.tile(np.linspace(0.15, 0.85, 8), (centres.size, 1)),
        searches.p_bounds,
        np.tile([0.05, 0.95], (centres.size, 1)),
        np.column_stack(
            [
                centres,
                np.full(centres.size, np.inf),
                np.full(centres.size, 0.5),
                np.full(centres.size, np.inf),
            ]
        ),
    )
    best, objective = _search(problem, searches)
    P, phi, d, w = (float(v) for v in best[int(np.argmin(objective))])
    return _in_rows(_finish(problem, P, phi, d, w), b)


def _reduce(profile: np.ndarray, period_rows: float) -> tuple[np.ndarray, int]:
    """The part of a profile the model is fitted to, and the rows per sample.

    At most ``_MAX_PERIODS`` periods (the middle ones: more only cost time, the margins are
    decided long before), averaged in bins of ``period / _SAMPLES_PER_PERIOD`` rows (a tall
    lamp's slow stripes need no more samples than a small lamp's): the model's cost is
    bounded by the periods in view, not by the lamp's size in rows.
    """
    p = np.asarray(profile, dtype=float)
    keep = math.ceil(_MAX_PERIODS * period_rows)
    if p.size > keep:
        start = (p.size - keep) // 2
        p = p[start : start + keep]
    b = max(1, int(period_rows // _SAMPLES_PER_PERIOD))
    if b > 1:
        m = p.size // b
        p = p[: m * b].reshape(m, b).mean(axis=1)
    return p, b


def _in_rows(fit: PwmFit, b: int) -> PwmFit:
    """A fit made on ``b``-row bins, in rows."""
    if b == 1:
        return fit
    return replace(
        fit,
        period_rows=fit.period_rows * b,
        phase_rows=fit.phase_rows * b,
        width_rows=fit.width_rows * b,
    )


def _binned_exposure(exposure_rows: float | None, b: int) -> float | None:
    # averaging b rows widens the exposure's box by about b - 1 rows
    return None if exposure_rows is None else (exposure_rows + b - 1) / b


def _hypothesis_searches(
    n: int, hypotheses: Sequence[tuple[float, float | None]], row_time_sigma: float
) -> _Searches:
    """One search per registered ``(period_rows, duty)``: the period within three row-time
    sigmas (a Gaussian prior of one), the duty within ``_DUTY_SPREAD`` of the registered one
    (prior ``_DUTY_SIGMA``; none when the duty is not registered)."""
    spread = 3.0 * row_time_sigma
    longest = max(period for period, _ in hypotheses)
    count = max(3, math.ceil(2.0 * spread / max(longest / (8.0 * n), 0.002)) + 1)
    rel = np.linspace(-spread, spread, count)
    periods, duties, p_bounds, d_bounds, prior = [], [], [], [], []
    for period, duty in hypotheses:
        d0 = 0.5 if duty is None else duty
        d_lo, d_hi = max(0.05, d0 - _DUTY_SPREAD), min(0.95, d0 + _DUTY_SPREAD)
        periods.append(period * (1.0 + rel))
        duties.append(np.linspace(d_lo, d_hi, 7))
        p_bounds.append((period * (1.0 - spread), period * (1.0 + spread)))
        d_bounds.append((d_lo, d_hi))
        sd = _DUTY_SIGMA if duty is not None else np.inf
        prior.append((period, max(row_time_sigma, 1e-6), d0, sd))
    return _Searches(
        *(np.asarray(v, dtype=float) for v in (periods, duties, p_bounds, d_bounds, prior))
    )


def score_hypotheses(
    profile: np.ndarray,
    registered: Sequence[tuple[float, float | None]],
    *,
    row_time_s: float,
    period_hint_rows: float,
    row_time_sigma: float = 0.01,
    exposure_rows: float | None = None,
    free: PwmFit | None = None,
) -> tuple[list[PwmHypothesis], float | None]:
    """Score every registered PWM signal against one lamp's row profile.

    Parameters
    ----------
    profile : float array
        Raw row profile (consecutive rows).
    registered : sequence of (frequency_hz, duty or None)
        The building's PWM signals.
    row_time_s : float
        The camera profile's (or calibration's) row time.
    period_hint_rows : float
        The measured period (sets the model's smoothness, the same for every hypothesis).
    row_time_sigma : float
        Its relative uncertainty (a nuisance of the period; module docstring).
    exposure_rows : float, optional
    free : PwmFit, optional
        The free-period fit (:func:`fit_pwm`), for the "unregistered signal" test.

    Returns
    -------
    hypotheses : list of PwmHypothesis
        Best first; empty when the profile is too short.
    unregistered_gain : float or None
        How many nats the free fit beats the best registered signal by, when its period lies
        outside every hypothesis's range (compare with :data:`UNREGISTERED_MIN`); else None.
    """
    n = np.asarray(profile).size
    if n < 8 or not registered:
        return [], None
    reduced, b = _reduce(profile, period_hint_rows)
    problem = _Problem(reduced, _binned_exposure(exposure_rows, b))
    if problem.pp <= 0 or reduced.size < 8:
        return [], None
    n = reduced.size
    row_time_s *= b  # the model's rows are bins of b rows
    signals = [
        (freq, duty)
        for freq, duty in dict.fromkeys(registered)
        # beyond Nyquist, or far too slow to show a stripe in this window
        if 2.0 <= 1.0 / (freq * row_time_s) < 4.0 * n
    ]
    if not signals:
        return [], None
    periods = [(1.0 / (freq * row_time_s), duty) for freq, duty in signals]
    groups = np.unique([freq for freq, _ in signals], return_inverse=True)[1]
    best, objective = _search(problem, _hypothesis_searches(n, periods, row_time_sigma), groups)
    fits = _finish_all(problem, best, int(np.argmin(objective)))
    n_eff = fits[0].n_eff
    out = []
    for (freq, duty), fit, obj in zip(signals, fits, objective, strict=True):
        # Rescale the data term from n rows to n_eff independent ones; the priors stay.
        prior = float(obj) - float(_data_term(problem, np.array(fit.rss), np.array(fit.pulses), n))
        data = float(_data_term(problem, np.array(fit.rss), np.array(fit.pulses), n_eff))
        ll = -0.5 * (data + prior)
        out.append(
            PwmHypothesis(
                frequency_hz=1.0 / (fit.period_rows * row_time_s),
                duty=fit.duty,
                registered_hz=freq,
                registered_duty=duty,
                log_likelihood=ll,
                fit=_in_rows(fit, b),
            )
        )
    out.sort(key=lambda h: -h.log_likelihood)
    gain = None
    if free is not None and free.rss > 0:
        spread = 3.0 * row_time_sigma
        # (free was fitted to the same reduction: its rows are original rows, its RSS the
        # reduced profile's)
        inside = any(
            abs(free.period_rows / b * h.registered_hz * row_time_s - 1.0) <= spread for h in out
        )
        if not inside:
            ll_free = -0.5 * float(
                _data_term(problem, np.array(free.rss), np.array(free.pulses), n_eff)
            )
            gain = ll_free - out[0].log_likelihood
    return out, gain
