"""The multi-lamp solver: Levenberg-Marquardt on the whitened model (docs/algorithms.md#multi-lamp).

Marquardt (1963); Hartley and Zisserman, *Multiple View Geometry*, 2nd ed., appendix A6. The
state is the camera centre ``C``, the orientation ``R_wc = exp([w]_x) R`` (world-frame
increments) and the lamp offsets ``dL``; residuals and Jacobian come from
:func:`.residuals.evaluate`. :func:`refine` is the interface the search uses: one start in,
one :class:`Fit` (or ``None``) out.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..rotations import rotvec_to_R
from ..types import FloatArray
from .model import Model
from .residuals import Evaluation, evaluate

#: Iteration cap of a full refinement (the search's fallback).
MAX_ITER = 50


@dataclass(frozen=True)
class Fit:
    """A refined state of one model.

    Attributes
    ----------
    C : ndarray, shape (3,)
        Camera centre, world frame (m).
    R : ndarray, shape (3, 3)
        Camera-to-world rotation ``R_wc``.
    dL : ndarray, shape (n, 3)
        Estimated offsets of the model's lamps from their surveyed positions (m).
    r, J : ndarray
        Whitened residual vector and its Jacobian at the solution (the covariance reuses ``J``).
    cost : float
        ``r @ r`` (chi-square).
    iterations : int
        Accepted Levenberg-Marquardt steps.
    md : Model
        The model fitted.
    alt : tuple (C, R, cost) or None
        An indistinguishable other pose (three centre-only lamps without the IMU).
    ambiguous : bool
        Whether ``alt`` is set.
    cylinder_margin : float or None
        Relative distance from the P3P danger cylinder (bare three-point fits only).
    """

    C: FloatArray
    R: FloatArray
    dL: FloatArray
    r: FloatArray
    J: FloatArray
    cost: float
    iterations: int
    md: Model
    alt: tuple[FloatArray, FloatArray, float] | None = None
    ambiguous: bool = False
    cylinder_margin: float | None = None


State = tuple[FloatArray, FloatArray, FloatArray]  # (C, R, dL)
#: An accepted step: new state, its evaluation, cost, the step, the damping used.
Accepted = tuple[State, Evaluation, float, FloatArray, float]


def _damped_step(
    md: Model, state: State, A: FloatArray, g: FloatArray, cost: float, lam: float
) -> Accepted | None:
    """Raise the damping until a step lowers the cost; None when none does below 1e12."""
    C, R, dL = state
    dA = np.diag(A).copy()
    dA[dA <= 0] = 1.0
    while lam < 1e12:
        try:
            step = np.linalg.solve(A + lam * np.diag(dA), -g)
        except np.linalg.LinAlgError:
            lam *= 10.0
            continue
        new: State = (C + step[:3], rotvec_to_R(step[3:6]) @ R, dL + step[6:].reshape(-1, 3))
        step = np.asarray(step, dtype=np.float64)
        ev = evaluate(md, *new)
        if ev is not None:
            cn = float(ev.r @ ev.r)
            if cn <= cost:
                return new, ev, cn, step, lam
        lam *= 10.0
    return None


def _gn_decrease_negligible(A: FloatArray, g: FloatArray) -> bool:
    try:
        gn = np.linalg.solve(A, -g)
    except np.linalg.LinAlgError:
        return False
    return -float(g @ gn) < 1e-6


def refine(md: Model, C0: FloatArray, R0: FloatArray, max_iter: int = MAX_ITER) -> Fit | None:
    """Levenberg-Marquardt with Marquardt's diagonal scaling; None if the start is invalid.

    Stops when the Gauss-Newton step would lower the cost (chi-square units) by less than
    1e-6, when the step is far below any uncertainty, when no damping lowers the cost, or
    after ``max_iter`` accepted steps.
    """
    state = (np.array(C0, dtype=float), np.array(R0, dtype=float), np.zeros((md.n, 3)))
    ev = evaluate(md, *state)
    if ev is None:
        return None
    r, J = ev.r, ev.jacobian(md)
    cost = float(r @ r)
    lam = 1e-4
    it = 0
    while it < max_iter:
        A, g = J.T @ J, J.T @ r
        if _gn_decrease_negligible(A, g):
            break
        it += 1
        out = _damped_step(md, state, A, g, cost, lam)
        if out is None:
            break
        state, ev, cost, step, lam = out
        r, J = ev.r, ev.jacobian(md)  # assembled for accepted steps only
        lam = max(lam * 0.1, 1e-9)
        if np.linalg.norm(step[:3]) < 1e-9 and np.linalg.norm(step[3:6]) < 1e-10:
            break
    C, R, dL = state
    # re-orthonormalise (products of many small rotations drift at 1e-16 per step)
    U, _, Vt = np.linalg.svd(R)
    return Fit(C, U @ Vt, dL, r, J, cost, it, md)
