"""An extended Kalman filter for a walking phone between (and under) ceiling lamps.

Motion model (pedestrian dead reckoning): the yaw ``psi`` turns with the gyro's vertical rate
minus its bias; position moves only at steps, by the step length along ``psi``; the bias and the
step length are random walks; position and height get a small random walk for what steps do not
explain. Measurements: a lamp's pixel centre and outline size (:mod:`.measurement`), the IMU yaw
of each frame, a phone's own step events (heading, length), and barometer readings as the
pressure altitude ``z + b_h`` (:mod:`.barometer`; ``b_h``, the unknown reference, is a state).
Lamp measurements are gated by their Mahalanobis distance against the chi-square quantile of
``gate_probability``; a lamp that fails is reported, not used. Updates of a lamp are iterated
(Gauss-Newton on the prior) while the position is uncertain, where one linearisation would
overshoot.

Every event (step, lamp, end of a batch) stores a :class:`~.types.Node` for the fixed-interval
smoother (:mod:`.smoother`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from scipy.stats import chi2

from .._util import wrap_angle
from ..rotations import R_from_euler
from ..types import FloatArray
from ..uncertainty import horizontal_radius
from .barometer import altitude_sigma, pressure_altitude
from .measurement import MeasurementError, linearise
from .pdr import (
    DetectorState,
    PdrBatch,
    StepDetector,
    moving_between,
    process_batch,
    turn_between,
)
from .types import (
    IBG,
    IBH,
    IDL,
    IL,
    IPSI,
    IX,
    IY,
    IZ,
    N_STATE,
    BarometerReading,
    ImuBatch,
    LampMeasurement,
    MeasurementOutcome,
    MotionNoise,
    Node,
    StepEvent,
    TrackEstimate,
)

_EYE = np.eye(N_STATE)
# Position sigma (m) above which a lamp update is iterated.
_ITERATE_ABOVE_M = 0.15
# Prior sigma of the first fix's position around the single-lamp solution.
_INIT_POSITION_SIGMA_M = 0.5
# Step intervals (s) taken as a cadence; outside them a step starts a walk at the default.
_MIN_STEP_S, _MAX_STEP_S, _DEFAULT_STEP_S = 0.25, 1.5, 0.55
# Consecutive gated lamps (over at least this span, s) after which the track restarts from them.
_REINIT_AFTER, _REINIT_SPAN_S = 4, 0.3
# A first lamp is confirmed by a second whose fix is within this (m, plus walking at most
# _WALK_MAX_M_S for the time between them), at most _CONFIRM_WITHIN_S later.
_CONFIRM_M, _WALK_MAX_M_S, _CONFIRM_WITHIN_S = 0.5, 1.5, 3.0
# Variance of b_h before the first barometer reading sets it: a placeholder that keeps the
# smoother's priors invertible; the first reading replaces b_h's row and column.
_UNSET_BARO_VAR = 1.0


def pad_state(x: FloatArray, P: FloatArray) -> tuple[FloatArray, FloatArray]:
    """A state stored before ``b_h`` existed (7 states), with ``b_h`` unset."""
    if x.size == N_STATE:
        return x, P
    k = x.size
    xn, Pn = np.zeros(N_STATE), np.zeros((N_STATE, N_STATE))
    xn[:k], Pn[:k, :k] = x, P
    Pn[IBH, IBH] = _UNSET_BARO_VAR
    return xn, Pn


def pad_transition(F: FloatArray) -> FloatArray:
    """A transition Jacobian stored before ``b_h`` existed, ``b_h`` constant."""
    if F.shape[0] == N_STATE:
        return F
    Fn = np.eye(N_STATE)
    Fn[: F.shape[0], : F.shape[1]] = F
    return Fn


@dataclass(frozen=True)
class FilterConfig:
    """Noise, detector and gate of a :class:`TrackFilter`."""

    noise: MotionNoise = field(default_factory=MotionNoise)
    detector: StepDetector = field(default_factory=StepDetector)
    gate_probability: float = 0.999
    prior_height_m: float | None = None  # camera z for a first lamp without an outline


@dataclass(frozen=True)
class EpochResult:
    """What one :meth:`TrackFilter.process` call did."""

    outcomes: tuple[MeasurementOutcome, ...]
    nodes: tuple[Node, ...]
    estimate: TrackEstimate | None


@dataclass(frozen=True)
class _Event:
    t: float
    order: int  # steps before frames before barometer readings at one instant
    step: StepEvent | None = None
    still_since: float | None = None  # a confirmed stop: the last active sample's time
    lamp: LampMeasurement | None = None
    baro: BarometerReading | None = None


def _pooled_pressure(readings: Sequence[BarometerReading]) -> BarometerReading | None:
    """A batch's readings as one: the mean time and pressure, the noise of a mean of
    independent readings. Phones report 1-25 Hz; one update per batch keeps the smoother's
    nodes (one per update) at the lamps' and steps' rate, and the height hardly moves in 0.5 s.
    """
    if not readings:
        return None
    n = len(readings)
    var = sum(r.sigma_pa**2 for r in readings) / n
    return BarometerReading(
        t=sum(r.t for r in readings) / n,
        pressure_pa=sum(r.pressure_pa for r in readings) / n,
        sigma_pa=math.sqrt(var / n),
    )


def _gate(dof: int, probability: float) -> float:
    return float(chi2.ppf(probability, dof))


class TrackFilter:
    """The track's estimator; its whole state round-trips through :meth:`to_dict`."""

    def __init__(self, config: FilterConfig | None = None) -> None:
        self.config = config or FilterConfig()
        self.x: FloatArray = np.zeros(N_STATE)
        self.P: FloatArray = np.eye(N_STATE)
        self.t: float | None = None
        self.initialized = False
        self.detector = DetectorState()
        self.step_times: list[float] = []
        # The step being walked: its time, duration, length (None: the state's) and variance.
        self.motion: dict[str, Any] = {}
        # Consecutive lamps the gate rejected: [time, lamp_id] (see _locked_out).
        self.rejected: list[list[Any]] = []
        self._restarted = False  # the last lamp restarted the track (a smoother boundary)
        # The first lamp's fix, waiting for a second to agree: {t, C, lamp_id}.
        self.candidate: dict[str, Any] = {}
        # Barometer readings beyond the gate in a row, [time, altitude], and whether b_h
        # has been set from a first reading.
        self.baro_rejected: list[list[float]] = []
        self.baro_ready = False
        self._F = np.eye(N_STATE)
        self._gates = {d: _gate(d, self.config.gate_probability) for d in (1, 2, 3)}

    # ------------------------------------------------------------------ serialisation

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready state (lists of floats), enough to continue the track anywhere."""
        return {
            "x": self.x.tolist(),
            "P": self.P.tolist(),
            "t": self.t,
            "initialized": self.initialized,
            "detector": self.detector.to_dict(),
            "step_times": list(self.step_times),
            "motion": dict(self.motion),
            "rejected": [list(r) for r in self.rejected],
            "candidate": dict(self.candidate),
            "F": self._F.tolist(),
            "baro_rejected": [list(r) for r in self.baro_rejected],
            "baro_ready": self.baro_ready,
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any], config: FilterConfig | None = None) -> TrackFilter:
        """Inverse of :meth:`to_dict`."""
        f = cls(config)
        f.x, f.P = pad_state(np.asarray(d["x"], dtype=float), np.asarray(d["P"], dtype=float))
        f.t = None if d.get("t") is None else float(d["t"])
        f.initialized = bool(d["initialized"])
        f.detector = DetectorState.from_dict(d.get("detector", {}))
        f.step_times = [float(v) for v in d.get("step_times", [])]
        f.motion = dict(d.get("motion", {}))
        f.rejected = [list(r) for r in d.get("rejected", [])]
        f.candidate = dict(d.get("candidate", {}))
        f._F = pad_transition(np.asarray(d.get("F", np.eye(N_STATE).tolist()), dtype=float))
        f.baro_rejected = [list(r) for r in d.get("baro_rejected", [])]
        f.baro_ready = bool(d.get("baro_ready", False))
        return f

    # ------------------------------------------------------------------ time update

    def _predict(self, t: float, pdr: PdrBatch | None) -> None:
        """Propagate to ``t``: heading by the gyro's turn, position by the current step, and the
        covariance by the IMU and step noise."""
        if self.t is None or t <= self.t:
            self.t = t if self.t is None else self.t
            return
        t0, dt = self.t, t - self.t
        turn, covered = turn_between(pdr, t0, t) if pdr is not None else (0.0, 0.0)
        self.t = t
        if not self.initialized:
            return
        n = self.config.noise
        F = np.eye(N_STATE)
        F[IPSI, IBG] = -dt
        self.x[IPSI] = wrap_angle(float(self.x[IPSI] + turn - self.x[IBG] * dt))
        q = np.zeros((N_STATE, N_STATE))
        qb = n.gyro_bias_walk**2
        q[IPSI, IPSI] = (
            n.gyro_arw**2 * covered
            + n.heading_walk_no_gyro**2 * max(dt - covered, 0.0)
            + (n.gyro_scale_rel * turn) ** 2
            + qb * dt**3 / 3.0
        )
        q[IPSI, IBG] = q[IBG, IPSI] = -qb * dt * dt / 2.0
        q[IBG, IBG] = qb * dt
        q[IX, IX] = q[IY, IY] = n.position_walk**2 * dt
        q[IZ, IZ] = n.height_walk**2 * dt
        q[IDL, IDL] = n.walk_offset_walk**2 * dt
        q[IBH, IBH] = n.baro_offset_walk**2 * dt
        self.P = F @ self.P @ F.T + q
        self._F = F @ self._F
        m = self.motion
        if m.get("t_step") is not None:
            lo, hi = max(t0, m["t_step"]), min(t, m["t_step"] + m["interval"])
            if hi > lo:
                moving, seen = moving_between(pdr, lo, hi) if pdr is not None else (0.0, 0.0)
                # Without samples the step is walked; with them, only while the phone moves.
                span = moving + (hi - lo - seen)
                if span > 0:
                    self._move(span / m["interval"])

    def _move(self, frac: float) -> None:
        """Advance ``frac`` of the current step along the heading (a step's displacement is
        spread over the step's duration, so the track moves smoothly, as the walker does); a
        negative ``frac`` takes back what was walked (its noise stays: conservative)."""
        n, m = self.config.noise, self.motion
        psi, L = float(self.x[IPSI] + self.x[IDL]), float(self.x[IL])
        c, s = math.cos(psi), math.sin(psi)
        F = np.eye(N_STATE)
        if m.get("length") is not None:
            length, along_var = float(m["length"]), float(m["length_var"])
        else:
            g = 1.0 - n.cadence_slope + n.cadence_slope / (m["interval"] * n.cadence_ref_hz)
            length = L * g
            along_var = n.step_along**2 + n.step_miss_rate * length * length
            if m.get("walk_steps", n.transient_steps) < n.transient_steps:
                along_var += (n.transient_along_rel * length) ** 2
            F[IX, IL], F[IY, IL] = frac * g * c, frac * g * s
        F[IX, IPSI], F[IY, IPSI] = -frac * length * s, frac * length * c
        F[IX, IDL], F[IY, IDL] = F[IX, IPSI], F[IY, IPSI]
        self.x[IX] += frac * length * c
        self.x[IY] += frac * length * s
        rot = np.array([[c, -s], [s, c]])
        q = np.zeros((N_STATE, N_STATE))
        q[:2, :2] = max(frac, 0.0) * (
            rot @ np.diag([along_var, (length * n.step_cross_rad) ** 2]) @ rot.T
        )
        self.P = F @ self.P @ F.T + q
        self._F = F @ self._F

    def _still(self, t_conf: float, last_active: float) -> None:
        """The detector confirmed at ``t_conf`` that the phone has been still since
        ``last_active``: the part of the current step walked in between is taken back."""
        m = self.motion
        if not self.initialized or m.get("t_step") is None:
            return
        lo = max(last_active, float(m["t_step"]))
        hi = min(t_conf, float(m["t_step"]) + float(m["interval"]))
        if hi > lo:
            self._move(-(hi - lo) / float(m["interval"]))
        n = self.config.noise
        walked = min(int(m.get("walk_steps", 0)) + 1, n.stopping_steps)
        if walked > 0:
            psi = float(self.x[IPSI] + self.x[IDL])
            u = np.array([math.cos(psi), math.sin(psi)])
            length = n.transient_along_rel * float(self.x[IL])
            self.P[:2, :2] += walked * length * length * np.outer(u, u)

    def _step(self, ev: StepEvent) -> MeasurementOutcome:
        """A step: the rest of the previous one is walked at once, and the next step's length
        is spread over the interval the cadence predicts."""
        m = self.motion
        prev = m.get("t_step")
        self.step_times = [*self.step_times[-1:], ev.t]
        interval = _DEFAULT_STEP_S
        if prev is not None and _MIN_STEP_S <= ev.t - prev <= _MAX_STEP_S:
            interval = ev.t - prev
        if not self.initialized:
            m.update(t_step=ev.t, interval=interval, length=ev.length_m)
            return MeasurementOutcome("step", ev.t, False, reason="not-initialized")
        if prev is not None:
            left = (prev + m["interval"] - ev.t) / m["interval"]
            if left > 0:
                self._move(min(left, 1.0))
        starting = prev is None or ev.t - prev > _MAX_STEP_S
        m.update(
            t_step=ev.t,
            interval=interval,
            length=ev.length_m,
            length_var=ev.length_sigma_m**2,
            walk_steps=0 if starting else int(m.get("walk_steps", 0)) + 1,
        )
        self.P[IL, IL] += self.config.noise.step_length_walk**2
        if starting:
            # The first heel strike of a walk comes half a step after the walker set off.
            self._move(0.5)
        return MeasurementOutcome("step", ev.t, True)

    # ------------------------------------------------------------------ measurement updates

    def _apply(self, H: FloatArray, R: FloatArray, nu: FloatArray) -> None:
        """Kalman update with innovation ``nu`` (Joseph form, symmetric result)."""
        S = H @ self.P @ H.T + R
        K = np.linalg.solve(S, H @ self.P).T
        self.x = self.x + K @ nu
        self.x[IPSI] = wrap_angle(float(self.x[IPSI]))
        A = _EYE - K @ H
        P = A @ self.P @ A.T + K @ R @ K.T
        self.P = 0.5 * (P + P.T)

    def _update_heading(self, yaw: float, sigma: float) -> MeasurementOutcome:
        nu = wrap_angle(yaw - float(self.x[IPSI]))
        s = float(self.P[IPSI, IPSI]) + sigma * sigma
        d2 = nu * nu / s
        gate = self._gates[1]
        if d2 > gate:
            return MeasurementOutcome(
                "heading", self.t or 0.0, False, reason="heading-gated", mahalanobis_d2=d2,
                gate_d2=gate,
            )  # fmt: skip
        H = np.zeros((1, N_STATE))
        H[0, IPSI] = 1.0
        self._apply(H, np.array([[sigma * sigma]]), np.array([nu]))
        return MeasurementOutcome("heading", self.t or 0.0, True, mahalanobis_d2=d2, gate_d2=gate)

    def _update_lamp(self, m: LampMeasurement, *, gated: bool = True) -> MeasurementOutcome:
        try:
            lin = linearise(self.x, m)
        except MeasurementError as exc:
            return MeasurementOutcome("lamp", m.t, False, lamp_id=m.lamp_id, reason=str(exc))
        nu = lin.z - lin.h
        S = lin.H @ self.P @ lin.H.T + lin.R
        d2 = float(nu @ np.linalg.solve(S, nu))
        gate = self._gates[nu.size]
        if gated and not d2 <= gate:
            return MeasurementOutcome(
                "lamp", m.t, False, lamp_id=m.lamp_id, reason="mahalanobis-gate",
                mahalanobis_d2=d2, gate_d2=gate,
            )  # fmt: skip
        sigma_pos = math.sqrt(max(float(self.P[IX, IX] + self.P[IY, IY]), 0.0))
        if sigma_pos > _ITERATE_ABOVE_M:
            keep = self.x.copy(), self.P.copy()
            cost = self._iterated(m, lin)
            if gated and not cost <= gate:
                # The linearisation at the prior admitted the lamp; the solution it leads to
                # does not fit prior and pixel together: a lamp seen far off the axis (where
                # the pixel saturates with the range) pulled the track beyond its gate.
                self.x, self.P = keep
                return MeasurementOutcome(
                    "lamp", m.t, False, lamp_id=m.lamp_id, reason="mahalanobis-gate",
                    mahalanobis_d2=cost, gate_d2=gate,
                )  # fmt: skip
            d2 = max(d2, cost)
        else:
            self._apply(lin.H, lin.R, nu)
        return MeasurementOutcome(
            "lamp", m.t, True, lamp_id=m.lamp_id, mahalanobis_d2=d2, gate_d2=gate
        )

    def _iterated(self, m: LampMeasurement, lin0: Any, iterations: int = 3) -> float:
        """Iterated EKF update: relinearise at the running estimate (Gauss-Newton on the prior).

        Returns
        -------
        float
            The Gauss-Newton cost at the solution, ``dx' P^-1 dx + r' R^-1 r`` (``dx`` from the
            prior, ``r`` the pixel residual there): the squared Mahalanobis distance of the
            innovation for a linear model, and its nonlinear counterpart here, so it is gated
            against the same chi-square quantile.
        """
        x0, P0 = self.x.copy(), self.P
        xi, lin = x0, lin0
        lin_at_solution = True
        for _ in range(iterations):
            S = lin.H @ P0 @ lin.H.T + lin.R
            K = np.linalg.solve(S, lin.H @ P0).T
            dx = x0 - xi
            dx[IPSI] = wrap_angle(float(dx[IPSI]))
            xn = x0 + K @ (lin.z - lin.h - lin.H @ dx)
            step = float(np.linalg.norm((xn - xi)[:3]))
            xi = xn
            try:
                lin = linearise(xi, m)
            except MeasurementError:
                lin_at_solution = False
                break
            if step < 1e-4:
                break
        S = lin.H @ P0 @ lin.H.T + lin.R
        K = np.linalg.solve(S, lin.H @ P0).T
        A = _EYE - K @ lin.H
        P = A @ P0 @ A.T + K @ lin.R @ K.T
        self.x = xi
        self.x[IPSI] = wrap_angle(float(self.x[IPSI]))
        self.P = 0.5 * (P + P.T)
        dx = xi - x0
        dx[IPSI] = wrap_angle(float(dx[IPSI]))
        if not lin_at_solution:
            return math.inf  # the lamp is not in view from the solution
        r = lin.z - lin.h
        return float(dx @ np.linalg.solve(P0, dx) + r @ np.linalg.solve(lin.R, r))

    def _barometer(self, b: BarometerReading) -> MeasurementOutcome:
        """A pressure altitude ``h = z + b_h``. The first reading sets ``b_h = h - z`` (its
        prior is unbounded: only changes of pressure carry height); later ones are gated
        and update ``z`` and ``b_h``; a run of gated ones over ``level_change_span_s`` is a
        vertical move the height random walk cannot follow, and restarts ``z`` from them."""
        h = pressure_altitude(b.pressure_pa)
        r = altitude_sigma(b.pressure_pa, b.sigma_pa) ** 2
        if not self.baro_ready:
            # b = h - z: its covariance follows z's, plus the reading's noise.
            self.x[IBH] = h - self.x[IZ]
            self.P[IBH, :] = self.P[:, IBH] = -self.P[IZ, :]
            self.P[IBH, IBH] = self.P[IZ, IZ] + r
            self.baro_ready = True
            return MeasurementOutcome("barometer", b.t, True, reason="barometer-reference-set")
        H = np.zeros((1, N_STATE))
        H[0, IZ] = H[0, IBH] = 1.0
        nu = h - float(self.x[IZ] + self.x[IBH])
        S = float((H @ self.P @ H.T)[0, 0]) + r
        d2, gate = nu * nu / S, self._gates[1]
        if d2 <= gate:
            self.baro_rejected = []
            self._apply(H, np.array([[r]]), np.array([nu]))
            return MeasurementOutcome("barometer", b.t, True, mahalanobis_d2=d2, gate_d2=gate)
        n = self.config.noise
        self.baro_rejected = [*self.baro_rejected[-(n.level_change_after - 1) :], [b.t, h]]
        run = self.baro_rejected
        if len(run) >= n.level_change_after and run[-1][0] - run[0][0] >= n.level_change_span_s:
            self._vertical_restart(h, r)
            return MeasurementOutcome(
                "barometer", b.t, True, reason="height-reset-to-barometer", mahalanobis_d2=d2,
                gate_d2=gate,
            )  # fmt: skip
        return MeasurementOutcome(
            "barometer", b.t, False, reason="barometer-gated", mahalanobis_d2=d2, gate_d2=gate
        )

    def _vertical_restart(self, h: float, r: float) -> None:
        """The walker changed height (stairs, a lift): ``z = h - b_h``, its covariance
        ``b_h``'s plus the reading's, uncorrelated with the horizontal state."""
        self.x[IZ] = h - self.x[IBH]
        pzz = float(self.P[IBH, IBH]) + r
        self.P[IZ, :] = self.P[:, IZ] = 0.0
        self.P[IZ, IBH] = self.P[IBH, IZ] = -float(self.P[IBH, IBH])
        self.P[IZ, IZ] = pzz
        self.baro_rejected = []
        self._restarted = True

    # ------------------------------------------------------------------ first fix

    def _first_lamp(self, m: LampMeasurement) -> MeasurementOutcome:
        """Start the track once two single-lamp fixes agree: one misidentified lamp cannot
        start it in the wrong place (there is no state yet to gate it against)."""
        C, reason = self._single_fix(m)
        if C is None:
            return MeasurementOutcome("lamp", m.t, False, lamp_id=m.lamp_id, reason=reason)
        cand = self.candidate
        if cand:
            dt = m.t - float(cand["t"])
            near = float(np.hypot(*(C[:2] - np.asarray(cand["C"])[:2])))
            if 0.0 <= dt <= _CONFIRM_WITHIN_S and near <= _CONFIRM_M + _WALK_MAX_M_S * dt:
                self.candidate = {}
                self.initialise(m)
                return self._update_lamp(m, gated=False)
        self.candidate = {"t": m.t, "C": C.tolist(), "lamp_id": m.lamp_id}
        return MeasurementOutcome(
            "lamp", m.t, False, lamp_id=m.lamp_id, reason="first-lamp-awaiting-confirmation"
        )

    def _single_fix(self, m: LampMeasurement) -> tuple[FloatArray | None, str | None]:
        """Camera centre from one lamp: range from its imaged size, else the prior height."""
        R = R_from_euler(m.yaw, m.pitch, m.roll)
        cam = m.camera
        ray = np.array([(m.center_px[0] - cam.cx) / cam.fx, (m.center_px[1] - cam.cy) / cam.fy, 1])
        if m.mean_axis_px is not None and m.diameter_m is not None and m.mean_axis_px > 0:
            depth = math.sqrt(cam.fx * cam.fy) * m.diameter_m / m.mean_axis_px
            return m.lamp_position - depth * (R @ ray), None
        if self.config.prior_height_m is not None:
            w = R @ ray
            if w[2] <= 1e-6:
                return None, "lamp-not-above-camera"
            scale = (m.lamp_position[2] - self.config.prior_height_m) / w[2]
            return m.lamp_position - scale * w, None
        return None, "first-lamp-needs-outline-or-height"

    def initialise(self, m: LampMeasurement, position: FloatArray | None = None) -> str | None:
        """Start the state from one lamp (size gives the range) or a given position.

        Returns
        -------
        str or None
            A reason when this lamp cannot start the track.
        """
        C, reason = (
            (np.asarray(position, dtype=float), None)
            if position is not None
            else self._single_fix(m)
        )
        if C is None:
            return reason
        n = self.config.noise
        self.x = np.array([C[0], C[1], C[2], m.yaw, 0.0, n.step_length0, 0.0, 0.0])
        ps = _INIT_POSITION_SIGMA_M
        self.P = np.diag(
            [ps**2, ps**2, ps**2, m.sigmas.yaw_rad**2, n.gyro_bias_sigma0**2,
             n.step_length_sigma0**2, n.walk_offset_sigma0**2, _UNSET_BARO_VAR]
        )  # fmt: skip
        self.baro_ready, self.baro_rejected = False, []
        self.initialized = True
        self._F = np.eye(N_STATE)
        return None

    # ------------------------------------------------------------------ epochs

    def _node(self, x_pred: FloatArray, P_pred: FloatArray, *, reset: bool = False) -> Node:
        walking = len(self.step_times) > 0 and (self.t or 0.0) - self.step_times[-1] < 1.0
        node = Node(
            t=float(self.t or 0.0), F=self._F, x_pred=x_pred, P_pred=P_pred,
            x=self.x.copy(), P=self.P.copy(), walking=walking, reset=reset,
        )  # fmt: skip
        self._F = np.eye(N_STATE)
        return node

    def _lamp_event(self, m: LampMeasurement) -> list[MeasurementOutcome]:
        out: list[MeasurementOutcome] = []
        if not self.initialized:
            return [self._first_lamp(m)]
        out.append(self._update_heading(m.yaw, m.sigmas.yaw_rad))
        outcome = self._update_lamp(m)
        if outcome.used or outcome.reason != "mahalanobis-gate":
            self.rejected = [] if outcome.used else self.rejected
            out.append(outcome)
            return out
        self.rejected = [*self.rejected[-(_REINIT_AFTER - 1) :], [m.t, m.lamp_id]]
        if self._locked_out():
            # The lamps agree with each other and not with the track: the track is wrong
            # (a long gap, a missed turn), not they. Restart its position from this lamp.
            keep = self.x.copy(), self.P.copy()
            self.initialized = False
            if self.initialise(m) is None:
                self.x[IPSI:], self.P[IPSI:, IPSI:] = keep[0][IPSI:], keep[1][IPSI:, IPSI:]
                self._update_lamp(m, gated=False)
                self.rejected = []
                self._restarted = True
                outcome = replace(outcome, used=True, reason="track-reset-to-lamp")
            else:
                self.x, self.P, self.initialized = keep[0], keep[1], True
        out.append(outcome)
        return out

    def _locked_out(self) -> bool:
        """Several consecutive gated lamps over more than one frame, the last two the same
        lamp: one misidentified lamp cannot do that, a track that lost its way does."""
        r = self.rejected
        return (
            len(r) >= _REINIT_AFTER
            and r[-1][0] - r[0][0] >= _REINIT_SPAN_S
            and r[-1][1] == r[-2][1]
        )

    def process(
        self,
        imu: ImuBatch | None = None,
        steps: Sequence[StepEvent] = (),
        lamps: Sequence[LampMeasurement] = (),
        until: float | None = None,
        barometer: Sequence[BarometerReading] = (),
    ) -> EpochResult:
        """Run one batch: IMU samples, step events, lamp frames and barometer readings, in
        time order.

        Parameters
        ----------
        imu : ImuBatch, optional
            Raw samples; steps are detected from them and the heading integrated.
        steps : sequence of StepEvent
            The phone's own step events (used as well as any detected from ``imu``).
        lamps : sequence of LampMeasurement
            Lamp observations, each with its frame's IMU orientation.
        until : float, optional
            Time to report the state at (default: the batch's last stamp).
        barometer : sequence of BarometerReading
            Static pressure readings (ignored before the first lamp starts the track).

        Returns
        -------
        EpochResult
        """
        pdr = process_batch(imu, self.detector, self.config.detector) if imu is not None else None
        events = [_Event(s.t, 0, step=s) for s in steps]
        if pdr is not None:
            events += [_Event(float(t), 0, step=StepEvent(float(t))) for t in pdr.steps]
            events += [_Event(tc, 0, still_since=ta) for tc, ta in pdr.stills]
        events += [_Event(m.t, 1, lamp=m) for m in lamps]
        baro = _pooled_pressure(barometer)
        events += [_Event(baro.t, 2, baro=baro)] if baro is not None else []
        events.sort(key=lambda e: (e.t, e.order))
        outcomes: list[MeasurementOutcome] = []
        nodes: list[Node] = []
        for ev in events:
            self._predict(ev.t, pdr)
            was_init = self.initialized
            if ev.step is not None:
                # The step's motion is part of the transition; its heading is a measurement.
                outcomes.append(self._step(ev.step))
            if ev.still_since is not None:
                self._still(ev.t, ev.still_since)
            x_pred, P_pred = self.x.copy(), self.P.copy()
            if ev.step is not None and ev.step.heading is not None and self.initialized:
                outcomes.append(self._update_heading(ev.step.heading, ev.step.heading_sigma))
            if ev.lamp is not None:
                outcomes.extend(self._lamp_event(ev.lamp))
            if ev.baro is not None:
                o = (
                    self._barometer(ev.baro)
                    if self.initialized
                    else MeasurementOutcome("barometer", ev.t, False, reason="not-initialized")
                )
                # The batch's readings entered as their mean: each has the mean's outcome.
                outcomes += [replace(o, t=r.t) for r in barometer]
            if self.initialized:
                restarted = not was_init or self._restarted
                prior = (self.x.copy(), self.P.copy()) if restarted else (x_pred, P_pred)
                nodes.append(self._node(*prior, reset=restarted))
                self._restarted = False
        stamps = [e.t for e in events] + ([float(pdr.t[-1])] if pdr is not None else [])
        end = until if until is not None else max(stamps, default=self.t)
        if end is not None:
            self._predict(end, pdr)
            if self.initialized and (not nodes or nodes[-1].t < end):
                nodes.append(self._node(self.x.copy(), self.P.copy()))
        return EpochResult(tuple(outcomes), tuple(nodes), self.estimate())

    # ------------------------------------------------------------------ output

    def estimate(self) -> TrackEstimate | None:
        """The state now, or None before the first lamp."""
        if not self.initialized or self.t is None:
            return None
        return estimate_of(self.t, self.x, self.P, self.step_times)


def estimate_of(
    t: float, x: FloatArray, P: FloatArray, step_times: Sequence[float] = ()
) -> TrackEstimate:
    """:class:`TrackEstimate` of a state; velocity from the step cadence (zero when stopped)."""
    psi, L = float(x[IPSI]), float(x[IL])
    walk = psi + float(x[IDL])
    velocity, vcov = np.zeros(2), np.zeros((2, 2))
    if len(step_times) == 2:
        interval = step_times[1] - step_times[0]
        if 0 < interval < 2.0 and t - step_times[1] < max(1.5 * interval, 1.0):
            c, s = math.cos(walk), math.sin(walk)
            velocity = np.array([c, s]) * L / interval
            J = np.array([[c, -L * s, -L * s], [s, L * c, L * c]]) / interval
            sub = P[np.ix_([IL, IPSI, IDL], [IL, IPSI, IDL])]
            vcov = J @ sub @ J.T
    cov = P[:3, :3].copy()
    return TrackEstimate(
        t=t,
        position=x[:3].copy(),
        covariance=cov,
        heading=psi,
        heading_sigma=math.sqrt(max(float(P[IPSI, IPSI]), 0.0)),
        velocity=velocity,
        velocity_covariance=vcov,
        step_length=L,
        gyro_bias=float(x[IBG]),
        horizontal_radius_95=horizontal_radius(cov, 0.95),
    )
