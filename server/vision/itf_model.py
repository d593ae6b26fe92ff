"""ITF packets as a parametric model, and an ITF lamp's code as a likelihood decision over the
codes its building registers: the counterpart of :mod:`.pwm_model` for the on-off keyed
Interleaved 2-of-5 packets of Chen et al. (IEEE Access 2024; docs/conventions.md#itf-packet-layout).

A rolling-shutter row ``y`` integrates the lamp's light over its exposure, so a lamp keying
the packet's unit bits ``s_j`` (unit ``j`` lit over ``[phi + j u, phi + (j + 1) u)`` rows,
the packet repeating every ``L`` units) gives the row profile

    p(y) = A(t) + B(t) g(y; u, phi, w),
    g(y) = (1 / w) * on-time of the keyed packet in [y - w/2, y + w/2),

the exposure's box blur of the packet, with ``w`` the exposure in rows widened by the edge
smear of the LED driver, the optics and JPEG (a nuisance of 0-3 rows). ``A`` and ``B`` are
quadratic in the normalised row ``t``: the background (halo, ambient light) and the lamp's
brightness across its rows (vignetting, an uneven diffuser). Both enter linearly and are
solved in closed form for each ``(u, phi, w)`` (variable projection, Golub and Pereyra, SIAM
J. Numer. Anal. 10(2), 1973). ``u`` is the registered unit held within the row-time
uncertainty (``u_k (1 + delta)``, a Gaussian prior of ``sigma_rt`` on ``delta``); ``phi`` is
searched over the whole packet.

**Identification** (:func:`score_codes`): each registered code's score is the profile
log-likelihood under white Gaussian noise of unknown variance, ``-(n_eff / 2) ln RSS``, less
the unit's prior; ``n_eff`` discounts correlated residuals as :mod:`.pwm_model` does (the
codes of one lamp share it). Every code has the same parameters, so no complexity term
separates them. The margin of the best code over the runner-up decides, with
:data:`~.pwm_model.MARGIN_MIN`, whether the lamp is named: a window shorter than a packet
that two codes key alike gives them the same score, and the lamp is left to geometry.

Cost: every code is first fitted at its nominal unit on a half-unit phase grid; the
:data:`CODES_SCORED` best are then fitted over the unit's range and refined.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .stripes import ItfParams, itf_packet_bits

__all__ = ["CODES_SCORED", "ItfHypothesis", "score_codes"]

#: Codes fitted in full after the nominal-unit ranking (the rest are too far behind to
#: matter: a fourth code is never the runner-up of a clear reading).
CODES_SCORED = 4
_PHASE_STEP_UNITS = 1.0  # the ranking grid; the search refines it
_REFINE_PHASES = np.arange(-1.5, 1.51, 0.5)  # units around the ranking's best phase
_UNIT_STEPS = 5  # grid over the unit's +-3 sigma
_FREE_UNIT_SPREAD = 0.05  # the unit's range when the building does not register it
_SAMPLES_PER_UNIT = 2.5  # rows are averaged down to about this many samples per unit
_MAX_PACKETS = 2.5  # packets of a long window the model is fitted to (its middle)
_SMEAR_ROWS = 1.5  # the grid's smear; searched over 0-3 rows
_ZOOMS = 6
#: Ridge on the brightness's slope and curvature, in units of its level's information: they
#: must earn their place, or they trade against the phase on blurred edges.
_SHAPE_RIDGE = 0.1


@dataclass(frozen=True)
class ItfHypothesis:
    """One registered code's fit to a lamp's profile.

    ``log_likelihood`` compares across the hypotheses of one lamp only; ``unit_rows`` is the
    fitted unit (the registered one times the row-time nuisance), ``r2`` the fraction of the
    background-free variance the keyed packet explains.
    """

    code: str
    unit_rows: float
    log_likelihood: float
    r2: float


class _Packet:
    """One code's packet as a periodic on-time function (units)."""

    def __init__(self, code: str, params: ItfParams) -> None:
        self.bits = itf_packet_bits(code, params).astype(float)
        self.units = self.bits.size
        self.cum = np.concatenate([[0.0], np.cumsum(self.bits)])

    def on_time(self, x: np.ndarray) -> np.ndarray:
        """Lit units in ``[0, x)`` for any real ``x`` (units, the packet repeating)."""
        k = np.floor(x / self.units)
        r = x - k * self.units
        j = np.minimum(np.floor(r).astype(np.int64), self.units - 1)
        return k * self.cum[-1] + self.cum[j] + self.bits[j] * (r - j)


class _Problem:
    """One profile with its background projected out, ready for many models at once."""

    def __init__(self, profile: np.ndarray, exposure_rows: float) -> None:
        p = np.asarray(profile, dtype=float)
        n = p.size
        self.n = n
        self.y = np.arange(n, dtype=float) + 0.5
        t = 2.0 * self.y / n - 1.0
        self.Q, _ = np.linalg.qr(np.polynomial.legendre.legvander(t, 2))
        self.p = p - self.Q @ (self.Q.T @ p)
        self.pp = float(self.p @ self.p)
        self.shape = np.polynomial.legendre.legvander(t, 2).T  # B(t)'s columns, (3, n)
        self.exposure = max(exposure_rows, 0.5)
        # Every model's normal equations are sums over rows of g, g^2 times fixed columns:
        # B's columns times the dome's, B's pairwise, and B's times the data.
        S = self.shape
        self._by_dome = np.einsum("kn,nj->nkj", S, self.Q).reshape(n, -1)  # (n, 3 * m)
        self._by_shape = np.einsum("kn,ln->nkl", S, S).reshape(n, 9)
        self._by_data = (S * self.p).T  # (n, 3)

    def keyed(self, packet: _Packet, u: np.ndarray, psi: np.ndarray, w: np.ndarray) -> np.ndarray:
        """``g`` for flat parameter arrays, ``(M, n)``: unit ``u`` and smear ``w`` in rows,
        ``psi`` the packet's phase (units) at the window's middle, so that a change of unit
        stretches the packet about the middle instead of sliding it."""
        u, psi, w = (np.asarray(v, dtype=float)[:, None] for v in (u, psi, w))
        x = (self.y - 0.5 * self.n) / u + psi
        half = 0.5 * w / u
        return (packet.on_time(x + half) - packet.on_time(x - half)) * u / w

    def fit(self, g: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Residual sum of squares and brightness coefficients ``(M, 3)`` per model.

        A model whose brightness ``B(t)`` would be negative anywhere in the window (an
        inverted packet) explains nothing (``pp``).
        """
        M = g.shape[0]
        GQ = (g @ self._by_dome).reshape(M, 3, -1)
        A = (g * g) @ self._by_shape
        A = A.reshape(M, 3, 3) - GQ @ GQ.transpose(0, 2, 1)
        level = np.maximum(A[:, 0, 0], 1e-300)
        A[:, 1, 1] += _SHAPE_RIDGE * level
        A[:, 2, 2] += _SHAPE_RIDGE * level
        c = g @ self._by_data  # the data is orthogonal to the dome already
        try:
            b = np.linalg.solve(A, c[:, :, None])[:, :, 0]
        except np.linalg.LinAlgError:
            b = np.stack([np.linalg.lstsq(a, v, rcond=None)[0] for a, v in zip(A, c, strict=True)])
        explained = np.einsum("mk,mk->m", b, c)
        ends = b @ np.polynomial.legendre.legvander(np.array([-1.0, 0.0, 1.0]), 2).T
        valid = np.isfinite(explained) & np.all(ends >= 0.0, axis=1) & (ends[:, 1] > 0.0)
        explained = np.clip(np.where(valid, explained, 0.0), 0.0, self.pp)
        return self.pp - explained, b

    def residual(self, g: np.ndarray, b: np.ndarray) -> np.ndarray:
        G = g[None, :] * self.shape
        G = G - (G @ self.Q) @ self.Q.T
        return self.p - b @ G


@dataclass(frozen=True)
class _Code:
    code: str
    packet: _Packet
    unit: float  # nominal unit, rows of the reduced profile
    sigma: float  # the unit's relative prior sigma (inf: no prior, bounded spread)


def _grid(rels: np.ndarray, phases: np.ndarray, width: float) -> np.ndarray:
    """Every ``(rel, psi, w)`` of the grid, ``(M, 3)``."""
    R, Ph = np.meshgrid(rels, phases, indexing="ij")
    return np.column_stack([R.ravel(), Ph.ravel(), np.full(R.size, width)])


def _objective(
    problem: _Problem, codes: Sequence[_Code], points: Sequence[np.ndarray]
) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """``n ln RSS`` plus the unit's prior, and the RSS, of each code's ``(M_k, 3)`` points:
    the keyed packets of all codes fitted in one batch (numpy's per-call overhead, not
    arithmetic, is the cost at these sizes)."""
    g = np.concatenate(
        [
            problem.keyed(c.packet, c.unit * (1.0 + pt[:, 0]), pt[:, 1], pt[:, 2])
            for c, pt in zip(codes, points, strict=True)
        ]
    )
    rss, _ = problem.fit(g)
    floor = 1e-12 * max(problem.pp, 1e-300)
    data = problem.n * np.log(np.maximum(rss, floor))
    cuts = np.cumsum([len(pt) for pt in points])[:-1]
    objs, rsss = [], []
    for c, pt, d, r in zip(codes, points, np.split(data, cuts), np.split(rss, cuts), strict=True):
        prior = (pt[:, 0] / c.sigma) ** 2 if math.isfinite(c.sigma) else 0.0
        objs.append(d + prior)
        rsss.append(r)
    return objs, rsss


def _spread(c: _Code) -> float:
    return 3.0 * c.sigma if math.isfinite(c.sigma) else _FREE_UNIT_SPREAD


@dataclass
class _Fit:
    point: np.ndarray  # (rel, psi, w)
    value: float
    rss: float


def _grid_fits(problem: _Problem, codes: Sequence[_Code], grids: list[np.ndarray]) -> list[_Fit]:
    objs, rsss = _objective(problem, codes, grids)
    fits = []
    for grid, o, r in zip(grids, objs, rsss, strict=True):
        k = int(np.argmin(o))
        fits.append(_Fit(grid[k], float(o[k]), float(r[k])))
    return fits


def _refine(problem: _Problem, codes: Sequence[_Code], fits: list[_Fit], rel_step: float) -> None:
    """Compass search from each code's point, side by side: each step tries the point's
    neighbours one span away along each parameter and halves the spans."""
    span = np.array([rel_step, 0.5 * _PHASE_STEP_UNITS, 0.75])
    offs = np.vstack([np.eye(3), -np.eye(3)])
    lo = [np.array([-_spread(c), -np.inf, problem.exposure]) for c in codes]
    hi = [np.array([_spread(c), np.inf, problem.exposure + 2.0 * _SMEAR_ROWS]) for c in codes]
    for _ in range(_ZOOMS):
        cands = [np.clip(f.point + span * offs, a, b) for f, a, b in zip(fits, lo, hi, strict=True)]
        objs, rsss = _objective(problem, codes, cands)
        for f, cand, o, r in zip(fits, cands, objs, rsss, strict=True):
            j = int(np.argmin(o))
            if o[j] < f.value:
                f.point, f.value, f.rss = cand[j], float(o[j]), float(r[j])
        span = span * 0.5


def _n_eff(problem: _Problem, c: _Code, point: np.ndarray) -> float:
    rel, psi, w = (np.array([v]) for v in point)
    g = problem.keyed(c.packet, c.unit * (1.0 + rel), psi, w)
    _, b = problem.fit(g)
    r = problem.residual(g[0], b[0])
    den = float(r @ r)
    rho = float(r[1:] @ r[:-1]) / den if den > 0 else 0.0
    rho = min(max(rho, 0.0), 0.95)
    return max(2.0, problem.n * (1.0 - rho) / (1.0 + rho))


def _reduce(profile: np.ndarray, unit_rows: float, packet_units: int) -> tuple[np.ndarray, int]:
    """The middle ``_MAX_PACKETS`` packets of the profile, averaged in bins of about
    ``unit / _SAMPLES_PER_UNIT`` rows, and the rows per bin."""
    p = np.asarray(profile, dtype=float)
    keep = math.ceil(_MAX_PACKETS * packet_units * unit_rows)
    if p.size > keep:
        start = (p.size - keep) // 2
        p = p[start : start + keep]
    b = max(1, int(unit_rows // _SAMPLES_PER_UNIT))
    if b > 1:
        m = p.size // b
        p = p[: m * b].reshape(m, b).mean(axis=1)
    return p, b


def _codes(
    codes: Sequence[tuple[str, ItfParams]],
    row_time_s: float,
    unit_hint_rows: float,
    row_time_sigma: float,
    b: int,
) -> list[_Code]:
    out: list[_Code] = []
    for code, prm in dict.fromkeys(codes):
        try:
            packet = _Packet(code, prm)
        except ValueError:
            continue
        if prm.unit_hz:
            unit, sigma = 1.0 / (prm.unit_hz * row_time_s), max(row_time_sigma, 1e-6)
        else:
            unit, sigma = unit_hint_rows, math.inf
        out.append(_Code(code, packet, unit / b, sigma))
    return out


def score_codes(
    profile: np.ndarray,
    codes: Sequence[tuple[str, ItfParams]],
    *,
    row_time_s: float,
    unit_hint_rows: float,
    row_time_sigma: float = 0.01,
    exposure_rows: float | None = None,
) -> list[ItfHypothesis]:
    """Score registered ITF codes against one lamp's row profile (module docstring).

    Parameters
    ----------
    profile : float array
        Raw row profile (consecutive rows).
    codes : sequence of (code, ItfParams)
        The building's ITF codes with their packet layouts (duplicates are scored once).
    row_time_s : float
        The camera profile's (or calibration's) row time.
    unit_hint_rows : float
        The decoder's measured unit: the unit of codes that register none, and the bin size.
    row_time_sigma : float
        The row time's relative uncertainty (the registered unit's nuisance).
    exposure_rows : float, optional
        Exposure over row time (the smear's lower bound; one row when unknown).

    Returns
    -------
    list of ItfHypothesis
        The :data:`CODES_SCORED` best, best first; empty when the profile is too short to
        hold two units or no code has a packet.
    """
    if not (math.isfinite(unit_hint_rows) and unit_hint_rows >= 1.0) or not codes:
        return []
    longest = max((len(code) for code, _ in codes), default=2)
    units = 19 + 9 * longest  # quiet, start, stop: docs/conventions.md#itf-packet-layout
    reduced, b = _reduce(profile, unit_hint_rows, units)
    if reduced.size < 8:
        return []
    exposure = ((exposure_rows or 1.0) + b - 1) / b  # averaging b rows widens the box
    problem = _Problem(reduced, exposure)
    cands = _codes(codes, row_time_s, unit_hint_rows, row_time_sigma, b)
    if problem.pp <= 0 or not cands:
        return []
    # Rank at the nominal unit over the whole packet, then search the best few over the
    # unit's range near their best phase.
    width = problem.exposure + _SMEAR_ROWS
    nominal = _grid_fits(
        problem,
        cands,
        [
            _grid(np.zeros(1), np.arange(0.0, c.packet.units, _PHASE_STEP_UNITS), width)
            for c in cands
        ],
    )
    order = np.argsort([f.value for f in nominal])[:CODES_SCORED]
    ranked = [cands[i] for i in order]
    rels = np.linspace(-3.0, 3.0, _UNIT_STEPS)
    grids = [
        _grid(rels * _spread(c) / 3.0, nominal[i].point[1] + _REFINE_PHASES, width)
        for i, c in zip(order, ranked, strict=True)
    ]
    fits = _grid_fits(problem, ranked, grids)
    _refine(problem, ranked, fits, float(rels[1] - rels[0]) / 3.0 * _spread(ranked[0]))
    lead = int(np.argmin([f.value for f in fits]))
    n_eff = _n_eff(problem, ranked[lead], fits[lead].point)
    floor = 1e-12 * max(problem.pp, 1e-300)
    out = []
    for c, f in zip(ranked, fits, strict=True):
        prior = (f.point[0] / c.sigma) ** 2 if math.isfinite(c.sigma) else 0.0
        ll = -0.5 * (n_eff * math.log(max(f.rss, floor)) + prior)
        unit_rows = c.unit * (1.0 + f.point[0]) * b
        out.append(ItfHypothesis(c.code, unit_rows, ll, 1.0 - f.rss / problem.pp))
    out.sort(key=lambda h: -h.log_likelihood)
    return out
