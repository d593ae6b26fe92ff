"""Which pose, and which lamps: the multi-lamp fit's candidates and its outlier search.

:func:`fit_model` refines the closed-form starts of one model and picks the pose
(docs/algorithms.md#multi-lamp): the closed-form starts the measurements do not rule out
are refined, the others only as a fallback. :func:`reject_outliers` is the backward
elimination over lamps.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import replace
from typing import Literal

import numpy as np
from scipy.special import chdtrc, chdtri

from .._util import SolveError
from ..types import FloatArray
from .model import Model
from .residuals import log_so3, pose_residuals
from .solve import Fit, refine
from .start import Inconsistent, collinear, cylinder_margin, point_world, start_imu, starts_p3p

_AMBIGUOUS_DCHI2 = 9.0  # candidates this close in cost are indistinguishable by the image

Start = tuple[FloatArray, FloatArray]  # (R_wc, C)
#: Which P3P roots of an exact three-point fit are refined (:func:`_p3p_starts`).
Starts = Literal["all", "plausible"]


def consistent(fit: Fit, alpha: float) -> bool:
    """The chi-square test of the whole fit at false-alarm probability ``alpha``."""
    return fit.md.dof <= 0 or fit.cost <= float(chdtri(fit.md.dof, alpha))


def _facing_angle(md: Model, R: FloatArray) -> float:
    """Angle between the optical axis and the lamps' mean facing direction (minus normal)."""
    up = -md.lamp_normal.mean(axis=0)
    nu = float(np.linalg.norm(up))
    if nu < 1e-9:
        return 0.0
    return math.acos(max(-1.0, min(1.0, float(R[:, 2] @ up) / nu)))


def check_front(md: Model, C: FloatArray, R: FloatArray, dL: FloatArray) -> None:
    """:class:`Inconsistent` when the camera is behind a lamp's face or a lamp behind it."""
    Lw = md.lamp_xyz + dL
    side = np.sum((C - Lw) * md.lamp_normal, axis=1)
    if np.any(side <= 0):
        i = md.lamp_index[int(np.flatnonzero(side <= 0)[0])]
        raise Inconsistent(f"the camera would be behind lamp {i}'s emitting face")
    z = ((Lw - C) @ R)[:, 2]
    if np.any(z <= 0):
        i = md.lamp_index[int(np.flatnonzero(z <= 0)[0])]
        raise Inconsistent(f"lamp {i} would be behind the camera")


def _fit_with_imu(md: Model, R_imu: FloatArray) -> Fit:
    fit = refine(md, start_imu(md, R_imu), R_imu)
    if fit is None:
        raise Inconsistent("the lamps are not all in front of the camera for this orientation")
    check_front(md, fit.C, fit.R, fit.dL)
    return fit


def _p3p_starts(md: Model, starts: Starts) -> tuple[list[Start], list[Start]]:
    """Distinct P3P starts split into the plausible ones (best first) and the rest.

    A start whose whitened residual exceeds the best start's by more than ``10 c_min + 100``
    (chi-square units) is ruled out by the other measurements. An exact fit (``dof`` 0: three
    point features, nothing else) has none, so with ``starts="all"`` every root is kept;
    with ``"plausible"`` the same test runs on the three points themselves (the exact roots
    cost 0, a merged pair's real part far from them is dropped instead of being refined for
    up to :data:`~.solve.MAX_ITER` steps).
    """
    found: list[Start] = []
    for Rw, C in starts_p3p(md):  # a merged (complex) pair gives one start twice
        if all(np.linalg.norm(C - c) > 1e-9 for _, c in found):
            found.append((Rw, C))
    if len(found) <= 1 or (md.dof <= 0 and starts == "all"):
        return found, []
    rs, ok = pose_residuals(
        md, np.array([c for _, c in found]), np.array([r for r, _ in found]), np.zeros((md.n, 3))
    )
    c0 = np.where(ok, np.sum(rs * rs, axis=1), np.inf)
    if not np.isfinite(np.min(c0)):
        return found, []
    keep = np.flatnonzero(c0 <= 10.0 * np.min(c0) + 100.0)
    rest = [s for i, s in enumerate(found) if i not in keep]
    return [found[i] for i in keep[np.argsort(c0[keep])]], rest


def _refined(md: Model, starts: Sequence[Start]) -> list[Fit]:
    """Refinements of ``starts`` that are valid and see every lamp in front, lowest cost first."""
    fits = []
    for Rw, C in starts:
        f = refine(md, C, Rw)
        if f is None:
            continue
        try:
            check_front(md, f.C, f.R, f.dL)
        except SolveError:
            continue
        fits.append(f)
    fits.sort(key=lambda f: f.cost)
    return fits


def _choose(md: Model, fits: list[Fit], X: FloatArray) -> Fit:
    """The lowest-cost fit; among fits the image cannot tell apart (within ``_AMBIGUOUS_DCHI2``)
    the one looking most squarely at the lamps' faces, the runner-up kept as ``alt``."""
    best = fits[0]
    twins = [
        f
        for f in fits[1:]
        if f.cost - best.cost < _AMBIGUOUS_DCHI2
        and (
            np.linalg.norm(f.C - best.C) > 0.01
            or np.linalg.norm(log_so3((f.R @ best.R.T)[None])[0]) > math.radians(1.0)
        )
    ]
    chosen = best
    if twins:
        group = sorted([best, *twins], key=lambda f: _facing_angle(md, f.R))
        other = group[1]
        chosen = replace(group[0], alt=(other.C, other.R, other.cost), ambiguous=True)
    if md.dof <= 0 and len(X) == 3:
        chosen = replace(chosen, cylinder_margin=cylinder_margin(X, chosen.C))
    return chosen


def fit_model(md: Model, alpha: float, starts: Starts = "all") -> Fit:
    """Closed-form start(s), refinement, choice among candidates; SolveError if none works.

    Without the IMU the plausible P3P starts (:func:`_p3p_starts`) are refined; with
    ``starts="plausible"`` the others too when those give no fit that passes the
    chi-square test at ``alpha`` (with ``"all"`` the ruled-out ones are never refined).
    """
    if md.R_imu is not None:
        return _fit_with_imu(md, md.R_imu)
    X, _ = point_world(md)
    if len(X) < 3:
        raise SolveError(
            "insufficient inputs: without an orientation, multi-lamp needs three lamp centres "
            "or beacons (or give the IMU orientation)"
        )
    if collinear(X):
        raise SolveError(
            "the lamps (and beacons) are collinear: the rotation about their line is "
            "undetermined without an orientation (give the IMU orientation or a third lamp)"
        )
    plausible, rest = _p3p_starts(md, starts)
    fits = _refined(md, plausible)
    if starts == "plausible" and rest and (not fits or not consistent(fits[0], alpha)):
        fits = sorted([*fits, *_refined(md, rest)], key=lambda f: f.cost)  # the fallback
    if not fits:
        raise Inconsistent("no camera pose sees these lamps in front of it (check their identity)")
    return _choose(md, fits, X)


def _can_solve(md: Model, imu: bool) -> bool:
    if md.n < 2:
        return False
    if imu:
        return True
    X, _ = point_world(md)
    return len(X) >= 3 and not collinear(X)


def _best_without_one(
    active: list[int],
    build: Callable[[list[int]], Model],
    imu: bool,
    alpha: float,
    starts: Starts,
) -> tuple[int, Fit] | None:
    """The lamp of ``active`` whose removal leaves the most consistent fit, and that fit."""
    best: tuple[float, float, int, Fit] | None = None
    for k in active:
        md = build([i for i in active if i != k])
        if md.dof < 1 or not _can_solve(md, imu):
            continue
        try:
            f = fit_model(md, alpha, starts)
        except SolveError:
            continue
        key = (float(chdtrc(md.dof, f.cost)), -f.cost / md.dof)
        if best is None or key > best[:2]:
            best = (*key, k, f)
    return None if best is None else (best[2], best[3])


def reject_outliers(
    n_lamps: int,
    build: Callable[[list[int]], Model],
    imu: bool,
    alpha: float,
    starts: Starts = "all",
) -> tuple[list[int], Fit] | None:
    """Backward elimination: leave out the lamp whose removal leaves the most consistent fit,
    until a fit passes the test or no redundancy is left to show it.

    Returns the first consistent ``(rejected input lamps, fit)`` on the path, or None.
    """
    active = list(range(n_lamps))
    while True:
        step = _best_without_one(active, build, imu, alpha, starts)
        if step is None:
            return None
        active.remove(step[0])
        if consistent(step[1], alpha):
            return [i for i in range(n_lamps) if i not in active], step[1]


__all__ = ["Starts", "check_front", "consistent", "fit_model", "reject_outliers"]
