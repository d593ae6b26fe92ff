"""Which detection in a frame is which lamp: identities and pose decided together.

The frame pipeline scores every registered signal against every detected lamp
(:class:`server.vision.Identity`). Signals alone cannot settle everything: several lamps may
send one signal, a reflection or a weak duplicate of a real lamp decodes like it, and a
short, blurred window may leave two frequencies close. Geometry can: the lamps' surveyed
positions must all be seen from one camera pose. The rule, in order:

1. **Core.** Detections identified with a clear margin whose signal names one lamp of the
   building. Two such detections of one lamp (the lamp and its reflection) wait for the
   pose to tell which is where the lamp is, unless the rest cannot make a pose.
2. **Pose.** With enough core lamps (two with the IMU, three otherwise) the multi-lamp solver
   (:func:`server.positioning.multi.multi_lamp`) fits one pose and leaves out a lamp its
   chi-square test rejects. With too few, the other detections' plausible lamps are tried,
   at most :data:`MAX_COMPLETIONS` combinations, and the consistent one with most lamps wins
   -- among those whose fit keeps a degree of freedom: an exact fit (three lamps without
   the IMU) agrees with a wrong lamp as readily as with the right one, so it confirms no
   unsure identity.
3. **Verification.** Every other detection -- not identified, a duplicate, a lamp whose
   signal several lamps share, a lamp the fit rejected -- is given the plausible lamp whose
   predicted image (from that pose) is nearest its centre, when within the gate
   (:func:`_gate_px`) and not taken; otherwise it is reported, never sent to the solver.

Nothing here speaks HTTP: :func:`associate` returns an :class:`Association`.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from server.positioning.multi import multi_lamp
from server.positioning.projection import project_points
from server.positioning.types import CameraIntrinsics, InputSigmas, Observation, PoseEstimate
from server.services.cache import BuildingSnapshot, CachedLamp

__all__ = [
    "MAX_COMPLETIONS",
    "OPTION_WINDOW",
    "Association",
    "Candidate",
    "Detection",
    "associate",
]

#: Hypotheses within this many nats of a detection's best stay plausible for geometry to pick
#: from (three identification margins: a lamp read badly is still likelier its true signal
#: than a random one).
OPTION_WINDOW = 9.0
#: Combinations of uncertain detections tried to complete a pose (each is one multi-lamp fit).
MAX_COMPLETIONS = 16
#: A detection belongs to a lamp whose predicted image centre is within the larger of this,
#: half the detection's minor axis (lamps are many diameters apart) and three times the
#: core fit's worst centre residual.
GATE_MIN_PX = 8.0


@dataclass(frozen=True)
class Candidate:
    """A lamp a detection may show, ``cost`` nats below the detection's best hypothesis."""

    lamp_id: str
    cost: float


@dataclass(frozen=True)
class Detection:
    """One detected lamp as association sees it.

    ``observation`` is the undistorted positioning input; ``confident`` says its signal was
    identified with a clear margin (``reason`` says why not); ``evidence`` ranks detections
    (decode score times the capped margin); ``size_px`` is its minor axis.
    """

    index: int
    observation: Observation
    candidates: tuple[Candidate, ...]
    confident: bool
    evidence: float
    size_px: float
    reason: str | None = None


@dataclass(frozen=True)
class Association:
    """The outcome: detection index -> lamp id for the lamps to solve with; for the rest,
    why not (``duplicate-of:<lamp>``, ``not-on-a-lamp``, ``inconsistent-with-pose``,
    ``ambiguous``, ``unverified``, ...); flags for the answer."""

    assigned: tuple[tuple[int, str], ...]
    unassigned: tuple[tuple[int, str], ...]
    flags: tuple[str, ...] = ()
    pose: PoseEstimate | None = None


@dataclass(frozen=True)
class _Scene:
    """What every step of one association shares: the detections, the building, the camera,
    the IMU orientation (or None) and the measurement sigmas."""

    by_index: Mapping[int, Detection]
    snap: BuildingSnapshot
    camera: CameraIntrinsics
    R_wc: np.ndarray | None
    sigmas: InputSigmas

    @property
    def imu(self) -> bool:
        return self.R_wc is not None


def _lamp_matches(lamp: CachedLamp, signal: Mapping[str, object]) -> bool:
    if signal.get("scheme") == "itf":
        return lamp.scheme == "itf" and lamp.itf_code == signal.get("code")
    if lamp.scheme != "pwm" or lamp.pwm_frequency_hz is None:
        return False
    freq = signal.get("frequency_hz")
    duty = signal.get("duty")
    same_duty = duty is None or lamp.pwm_duty is None or abs(lamp.pwm_duty - float(duty)) < 1e-9  # type: ignore[arg-type]
    return freq is not None and abs(lamp.pwm_frequency_hz - float(freq)) < 1e-6 and same_duty  # type: ignore[arg-type]


def candidates(
    snap: BuildingSnapshot,
    hypotheses: Sequence[tuple[Mapping[str, object], float]],
    level: int | None = None,
) -> tuple[Candidate, ...]:
    """The lamps of the building whose signal is one of the plausible hypotheses.

    ``hypotheses`` are ``(registered signal, log-likelihood)``, best first; those within
    :data:`OPTION_WINDOW` of the best are kept. ``level`` restricts to one level when it
    leaves any lamp.
    """
    if not hypotheses:
        return ()
    top = hypotheses[0][1]
    out: list[Candidate] = []
    for signal, ll in hypotheses:
        if top - ll > OPTION_WINDOW:
            break
        lamps = [lamp for lamp in snap.lamps.values() if _lamp_matches(lamp, signal)]
        if level is not None and any(lamp.level_ordinal == level for lamp in lamps):
            lamps = [lamp for lamp in lamps if lamp.level_ordinal == level]
        out += [Candidate(lamp.lamp_id, top - ll) for lamp in lamps]
    return tuple(out)


def _enough(n_lamps: int, imu: bool) -> bool:
    return n_lamps >= (2 if imu else 3)


def _solve(chosen: Mapping[int, str], scene: _Scene) -> tuple[PoseEstimate, list[int]]:
    order = sorted(chosen)
    pairs = [(scene.by_index[i].observation, scene.snap.lamps[chosen[i]].model) for i in order]
    est = multi_lamp(pairs, scene.camera, scene.R_wc, sigmas=scene.sigmas, reject_outliers=True)
    rejected = [i for k, i in enumerate(order) if est.diagnostics.get(f"lamp{k}.outlier") == 1.0]
    return est, rejected


def _residual_px(est: PoseEstimate, n: int) -> float:
    values = [est.diagnostics.get(f"lamp{k}.residual_px", math.nan) for k in range(n)]
    finite = [v for v in values if math.isfinite(v)]
    return max(finite) if finite else 0.0


def _gate_px(det: Detection, core_residual_px: float) -> float:
    return max(GATE_MIN_PX, 0.5 * det.size_px, 3.0 * core_residual_px)


def _predicted(est: PoseEstimate, lamp: CachedLamp, camera: CameraIntrinsics) -> np.ndarray:
    assert est.position is not None and est.R_wc is not None
    return project_points(lamp.model.position, est.position, est.R_wc, camera)


def _core(detections: Sequence[Detection], imu: bool) -> tuple[dict[int, str], dict[int, str]]:
    """Confident detections naming exactly one lamp; the rest, with why.

    Two confident detections of one lamp (the lamp and its reflection, or a halo split off)
    both wait for the pose, which tells which one sits where the lamp is -- the brighter
    image is not always the direct one. Only when the other lamps cannot make a pose with
    a lamp to spare does the stronger one enter the core.
    """
    chosen: dict[int, str] = {}
    pending: dict[int, str] = {}
    claims: dict[str, list[Detection]] = {}
    for det in sorted(detections, key=lambda d: -d.evidence):
        best = [c for c in det.candidates if c.cost == 0.0]
        if not det.confident:
            pending[det.index] = det.reason or "not-identified"
        elif len(best) != 1:
            pending[det.index] = "signal-shared-by-lamps" if best else "unregistered-signal"
        else:
            claims.setdefault(best[0].lamp_id, []).append(det)
    for lamp_id, dets in claims.items():
        if len(dets) == 1:
            chosen[dets[0].index] = lamp_id
    contested = {lamp_id: dets for lamp_id, dets in claims.items() if len(dets) > 1}
    # Deferring needs a pose with redundancy to judge by (one lamp more than the minimum:
    # an exact P3P fit has several roots and cannot check anything).
    take_strongest = not _enough(len(chosen) - 1, imu)
    for lamp_id, dets in contested.items():
        for k, det in enumerate(dets):
            if take_strongest and k == 0:
                chosen[det.index] = lamp_id
            else:
                pending[det.index] = f"duplicate-of:{lamp_id}"
    return chosen, pending


def _complete(
    chosen: dict[int, str], pending: Mapping[int, str], scene: _Scene
) -> tuple[dict[int, str], PoseEstimate | None]:
    """Too few core lamps for a pose: try the pending detections' plausible lamps."""
    by_index = scene.by_index
    uncertain = sorted(pending, key=lambda i: -by_index[i].evidence)[:3]
    options = [
        [*(c.lamp_id for c in sorted(by_index[i].candidates, key=lambda c: c.cost)[:3]), None]
        for i in uncertain
    ]
    # Likeliest first: each detection's best reading before its alternatives, "spurious"
    # last, so the cap cuts the least likely combinations.
    combos = sorted(
        itertools.product(*(range(len(o)) for o in options)), key=lambda ks: (sum(ks), ks)
    )
    best: tuple[tuple[int, float], dict[int, str], PoseEstimate] | None = None
    for ks in combos[:MAX_COMPLETIONS]:
        combo = [options[j][k] for j, k in enumerate(ks)]
        trial = dict(chosen)
        for i, lamp_id in zip(uncertain, combo, strict=True):
            if lamp_id is not None and lamp_id not in trial.values():
                trial[i] = lamp_id
        if len(trial) == len(chosen) or not _enough(len(trial), scene.imu):
            continue
        est, rejected = _solve(trial, scene)
        if not _consistent(est) or rejected or est.diagnostics.get("dof", 0.0) < 1.0:
            # An exact fit (no degree of freedom left) agrees with any lamp it is given: it
            # cannot tell a detection's true lamp from a wrong one, so it confirms nothing.
            continue
        cost = sum(
            next(c.cost for c in by_index[i].candidates if c.lamp_id == lamp)
            for i, lamp in trial.items()
            if i in uncertain
        )
        key = (len(trial), -cost - est.diagnostics.get("chi2", 0.0))
        if best is None or key > best[0]:
            best = (key, trial, est)
    if best is None:
        return chosen, None
    return best[1], best[2]


def _consistent(est: PoseEstimate) -> bool:
    return est.ok and "lamps-inconsistent" not in est.quality_flags


def _leave_one_out(
    chosen: Mapping[int, str], scene: _Scene, first: PoseEstimate
) -> tuple[PoseEstimate, list[int]]:
    """The core without the one detection whose absence leaves a consistent fit with a lamp
    to spare (so that consistency means something), lowest chi-square first; else the
    first fit as it was."""
    if not _enough(len(chosen) - 2, scene.imu):
        return first, []
    best: tuple[float, PoseEstimate, int] | None = None
    for i in chosen:
        rest = {k: v for k, v in chosen.items() if k != i}
        est, rejected = _solve(rest, scene)
        if rejected or not _consistent(est):
            continue
        chi2 = est.diagnostics.get("chi2", math.inf)
        if best is None or chi2 < best[0]:
            best = (chi2, est, i)
    return (first, []) if best is None else (best[1], [best[2]])


def _verify(
    pending: Mapping[int, str], chosen: dict[int, str], est: PoseEstimate, scene: _Scene
) -> tuple[dict[int, str], dict[int, str]]:
    """Give each pending detection the plausible lamp its position shows, if any."""
    residual = _residual_px(est, len(chosen))
    unassigned: dict[int, str] = {}
    for i in sorted(pending, key=lambda i: -scene.by_index[i].evidence):
        det = scene.by_index[i]
        gate = _gate_px(det, residual)
        best: tuple[float, str] | None = None
        for cand in det.candidates:
            if cand.lamp_id in chosen.values():
                continue
            uv = _predicted(est, scene.snap.lamps[cand.lamp_id], scene.camera)
            dist = float(np.hypot(*(uv - det.observation.center_px)))
            if math.isfinite(dist) and dist <= gate and (best is None or dist < best[0]):
                best = (dist, cand.lamp_id)
        if best is not None:
            chosen[i] = best[1]
        else:
            reason = pending[i]
            keep = reason.startswith("duplicate-of:") or reason == "inconsistent-with-pose"
            unassigned[i] = reason if keep else "not-on-a-lamp"
    return chosen, unassigned


def associate(
    detections: Sequence[Detection],
    snap: BuildingSnapshot,
    camera: CameraIntrinsics,
    R_wc: np.ndarray | None,
    sigmas: InputSigmas,
) -> Association:
    """Decide which detection shows which lamp (module docstring).

    Parameters
    ----------
    detections : sequence of Detection
        Every detected lamp with its plausible lamps.
    snap : BuildingSnapshot
        The building's lamps.
    camera : CameraIntrinsics
        The camera profile (observations are undistorted already).
    R_wc : (3, 3) array or None
        The IMU orientation, when the request has one.
    sigmas : InputSigmas
        The request's measurement sigmas.

    Returns
    -------
    Association
    """
    scene = _Scene({d.index: d for d in detections}, snap, camera, R_wc, sigmas)
    chosen, pending = _core(detections, scene.imu)
    flags: list[str] = []
    est: PoseEstimate | None = None
    if _enough(len(chosen), scene.imu):
        est, rejected = _solve(chosen, scene)
        if not est.ok or "lamps-inconsistent" in est.quality_flags:
            # No single lamp the solver could leave out explains the misfit (or no pose at
            # all: a reflection of a lamp out of view can put it behind the camera).
            est, rejected = _leave_one_out(chosen, scene, est)
        for i in rejected:
            flags.append(f"detection-rejected-by-pose:{chosen.pop(i)}")
            pending[i] = "inconsistent-with-pose"
        if not est.ok:
            est = None
    elif pending:
        chosen, est = _complete(chosen, pending, scene)
        for i in chosen:
            pending.pop(i, None)
    unassigned: dict[int, str] = {}
    if est is not None and est.ok and pending:
        chosen, unassigned = _verify(pending, chosen, est, scene)
    else:
        unassigned = {i: ("unverified" if r == "not-identified" else r) for i, r in pending.items()}
    for _, reason in sorted(unassigned.items()):
        if reason.startswith("duplicate-of:"):
            flags.append(f"duplicate-detection:{reason.split(':', 1)[1]}")
        elif reason == "not-on-a-lamp":
            flags.append("spurious-detection")
    return Association(
        tuple(sorted(chosen.items())),
        tuple(sorted(unassigned.items())),
        tuple(dict.fromkeys(flags)),
        est,
    )
