"""Pedestrian dead reckoning from raw inertial samples: steps and the vertical turn rate.

Steps are peaks of the low-passed acceleration magnitude (a heel strike lifts it above ``g``),
at least ``min_interval_s`` apart. The turn rate about the world vertical is the gyro vector
projected on the gravity direction, itself the slowly low-passed accelerometer: that holds for
any way the phone is held, not only flat. Both run sample by sample in spirit but vectorised
over a batch; what must survive between batches (filter memories, the last two low-passed
values, the last step time) is a small :class:`DetectorState` that serialises to JSON.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from functools import lru_cache
from typing import Any

import numpy as np
from scipy.signal import butter, lfilter, lfilter_zi

from .types import FloatArray, ImuBatch

G = 9.80665


@dataclass(frozen=True)
class StepDetector:
    """Step detection parameters.

    Parameters
    ----------
    cutoff_hz : float
        Low-pass cut-off of the acceleration magnitude (walking cadence is 1.4-2.4 Hz).
    threshold : float
        Height above ``g`` a peak must reach, m/s^2.
    min_interval_s : float
        Shortest time between steps.
    gravity_tau_s : float
        Time constant of the gravity-direction low-pass.
    still_threshold, still_after_s : float
        The phone is still once the low-passed magnitude has stayed within this of ``g``
        (m/s^2) for this long: a walker who stops stops moving, whatever the last step said.
    """

    cutoff_hz: float = 3.0
    threshold: float = 0.6
    min_interval_s: float = 0.3
    gravity_tau_s: float = 0.5
    still_threshold: float = 0.3
    still_after_s: float = 0.4


@dataclass
class DetectorState:
    """What the detector carries from one batch to the next (JSON-serialisable)."""

    zi: list[float] = field(default_factory=list)  # low-pass memories of |a|
    prev: list[float] = field(default_factory=list)  # the last two low-passed values
    prev_t: list[float] = field(default_factory=list)  # and their times
    last_step_t: float = -math.inf
    gravity: list[float] = field(default_factory=list)  # low-passed accelerometer vector
    last_t: float | None = None  # time of the last sample seen
    last_active_t: float | None = None  # last sample whose |a| was off g by the threshold

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["last_step_t"] = None if not math.isfinite(self.last_step_t) else self.last_step_t
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> DetectorState:
        last = d.get("last_step_t")
        return cls(
            zi=list(d.get("zi", [])),
            prev=list(d.get("prev", [])),
            prev_t=list(d.get("prev_t", [])),
            last_step_t=-math.inf if last is None else float(last),
            gravity=list(d.get("gravity", [])),
            last_t=d.get("last_t"),
            last_active_t=d.get("last_active_t"),
        )


@dataclass(frozen=True)
class PdrBatch:
    """A batch turned into dead-reckoning inputs."""

    t: FloatArray  # sample times
    turn: FloatArray  # cumulative turn about the world vertical at each sample, rad
    t0: float  # time the cumulative turn starts from (the previous sample)
    steps: FloatArray  # step times
    moving: FloatArray  # cumulative time the phone was not still, at each sample
    # Stops confirmed in this batch: (time the detector confirmed it, the last active sample
    # before it). The phone has been still since the second; the first is ``still_after_s``
    # later, and what was walked in between was not walked.
    stills: tuple[tuple[float, float], ...] = ()


@lru_cache(maxsize=8)
def _butter(cutoff_hz: float, fs: float) -> tuple[FloatArray, FloatArray]:
    b, a = butter(2, min(cutoff_hz / (0.5 * fs), 0.99))
    return np.asarray(b, dtype=float), np.asarray(a, dtype=float)


def _sample_rate(t: FloatArray) -> float:
    if t.size < 2:
        return 200.0
    dt = float(np.median(np.diff(t)))
    # Rates are quantised so the cached filter design is reused across batches.
    return float(round(1.0 / dt)) if dt > 0 else 200.0


def _peaks(lp: FloatArray, t: FloatArray, state: DetectorState, det: StepDetector) -> list[float]:
    """Local maxima above threshold, spaced by ``min_interval_s``; the batch's last sample
    waits for the next batch to decide (it needs its successor)."""
    vals = np.concatenate([np.asarray(state.prev, dtype=float), lp])
    times = np.concatenate([np.asarray(state.prev_t, dtype=float), t])
    if vals.size < 3:
        return []
    mid = vals[1:-1]
    is_peak = (mid > vals[:-2]) & (mid >= vals[2:]) & (mid > G + det.threshold)
    steps: list[float] = []
    last = state.last_step_t
    for ti in times[1:-1][is_peak].tolist():
        if ti - last >= det.min_interval_s:
            steps.append(ti)
            last = ti
    state.last_step_t = last
    return steps


def _vertical_rate(
    batch: ImuBatch, state: DetectorState, det: StepDetector, fs: float
) -> FloatArray:
    """Rotation rate about the world vertical: gyro . unit(low-passed specific force)."""
    acc = batch.accel
    alpha = 1.0 / (1.0 + det.gravity_tau_s * fs)
    g0 = np.asarray(state.gravity, dtype=float) if state.gravity else acc[0]
    # A first-order low-pass, run as a linear filter per axis with the carried memory.
    b, a = np.array([alpha]), np.array([1.0, alpha - 1.0])
    grav, _ = lfilter(b, a, acc, axis=0, zi=((1.0 - alpha) * g0)[None, :])
    state.gravity = grav[-1].tolist()
    norm = np.linalg.norm(grav, axis=1)
    norm[norm == 0.0] = 1.0
    rate: FloatArray = np.einsum("ij,ij->i", batch.gyro, grav) / norm
    return rate


def process_batch(batch: ImuBatch, state: DetectorState, det: StepDetector) -> PdrBatch:
    """Detect steps and integrate the vertical turn over one batch (updates ``state``).

    Parameters
    ----------
    batch : ImuBatch
        Samples in time order, strictly after those of earlier batches.
    state : DetectorState
        The detector's memory; updated in place.
    det : StepDetector

    Returns
    -------
    PdrBatch
    """
    t = np.asarray(batch.t, dtype=float)
    fs = _sample_rate(t)
    mag = np.linalg.norm(batch.accel, axis=1)
    b, a = _butter(det.cutoff_hz, fs)
    zi = np.asarray(state.zi, dtype=float) if state.zi else lfilter_zi(b, a) * mag[0]
    lp, zf = lfilter(b, a, mag, zi=zi)
    state.zi = zf.tolist()
    steps = _peaks(lp, t, state, det)
    keep = min(2, t.size)
    state.prev = np.concatenate([np.asarray(state.prev, dtype=float), lp])[-keep:].tolist()
    state.prev_t = np.concatenate([np.asarray(state.prev_t, dtype=float), t])[-keep:].tolist()
    rate = _vertical_rate(batch, state, det, fs)
    t0 = state.last_t if state.last_t is not None else float(t[0]) - 1.0 / fs
    dt = np.diff(np.concatenate([[t0], t]))
    # Each sample's rate holds over the interval that ends at it (rectangle rule).
    turn = np.cumsum(rate * dt)
    state.last_t = float(t[-1])
    active = np.abs(lp - G) > det.still_threshold
    seed = -np.inf if state.last_active_t is None else state.last_active_t
    last_active = np.maximum.accumulate(np.where(active, t, -np.inf))
    last_active = np.maximum(last_active, seed)
    if np.isfinite(last_active[-1]):
        state.last_active_t = float(last_active[-1])
    held = t - last_active <= det.still_after_s
    moving = np.cumsum(np.where(held, dt, 0.0))
    return PdrBatch(
        t=t,
        turn=turn,
        t0=float(t0),
        steps=np.asarray(steps, dtype=float),
        moving=moving,
        stills=_stills(t, last_active, held, bool(t0 - seed <= det.still_after_s)),
    )


def _stills(
    t: FloatArray, last_active: FloatArray, held: FloatArray, held_before: bool
) -> tuple[tuple[float, float], ...]:
    """The samples where the still detector confirms a stop (the first sample past the hold
    after activity), with the last active time before each."""
    before = np.concatenate([[held_before], held[:-1]])
    idx = np.flatnonzero(before & np.logical_not(held) & np.isfinite(last_active))
    return tuple((float(t[i]), float(last_active[i])) for i in idx)


def _between(pdr: PdrBatch, cumulative: FloatArray, ta: float, tb: float) -> tuple[float, float]:
    lo, hi = max(ta, pdr.t0), min(tb, float(pdr.t[-1]))
    if hi <= lo:
        return 0.0, 0.0
    tt = np.concatenate([[pdr.t0], pdr.t])
    cum = np.concatenate([[0.0], cumulative])
    a, b = np.interp([lo, hi], tt, cum)
    return float(b - a), hi - lo


def turn_between(pdr: PdrBatch, ta: float, tb: float) -> tuple[float, float]:
    """Integrated vertical turn over ``[ta, tb]`` and the time of it the gyro covered."""
    return _between(pdr, pdr.turn, ta, tb)


def moving_between(pdr: PdrBatch, ta: float, tb: float) -> tuple[float, float]:
    """Time the phone was not still within ``[ta, tb]``, and the time the samples covered."""
    return _between(pdr, pdr.moving, ta, tb)
