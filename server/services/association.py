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
   An exact fit finds its redundancy in the frame (:func:`_corroborate`), and a completion
   of unsure readings must beat the assignments the layout's symmetry makes fit as well
   (:func:`_unrivalled`).
3. **Verification.** Every other detection -- not identified, a duplicate, a lamp whose
   signal several lamps share, a lamp the fit rejected -- is given the lamp whose predicted
   image (from that pose) is nearest its centre, when within the gate (:func:`_gate_px`)
   and not taken, nearest pairs first (:func:`_matches`: a plausible lamp for a confident
   reading, any lamp for an unsure one); otherwise it is reported, never sent to the
   solver.

Nothing here speaks HTTP: :func:`associate` returns an :class:`Association`.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from server.positioning.layout import rigid_rivals
from server.positioning.multi import multi_lamp
from server.positioning.projection import project_points
from server.positioning.types import (
    CameraIntrinsics,
    InputSigmas,
    Observation,
    PoseEstimate,
)
from server.services.cache import BuildingSnapshot, CachedLamp

__all__ = [
    "MAX_COMPLETIONS",
    "OPTION_WINDOW",
    "RIVAL_MARGIN",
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
#: Nats by which the signals must prefer one assignment over another that the layout's
#: symmetry makes fit exactly as well (one :data:`OPTION_WINDOW`: three identification
#: margins).
RIVAL_MARGIN = OPTION_WINDOW
#: A lamp a pose predicts farther than this share of the frame's short side inside its edges
#: should have been detected, within the same distance of its predicted image
#: (:func:`_unseen`).
UNSEEN_MARGIN = 0.05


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
    #: What a lamp outside ``candidates`` costs at least: its signal was less plausible than
    #: every one scored (or than the runner-up a confident reading left out).
    unlisted_cost: float = OPTION_WINDOW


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
    window: float = OPTION_WINDOW,
) -> tuple[Candidate, ...]:
    """The lamps of the building whose signal is one of the plausible hypotheses.

    ``hypotheses`` are ``(registered signal, log-likelihood)``, best first; those within
    ``window`` nats of the best are kept (:data:`OPTION_WINDOW` by default). ``level``
    restricts to one level when it leaves any lamp.
    """
    if not hypotheses:
        return ()
    top = hypotheses[0][1]
    out: list[Candidate] = []
    for signal, ll in hypotheses:
        if top - ll > window:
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
    """The worst centre residual of the lamps the fit kept (a rejected lamp's is no measure
    of how well the pose predicts)."""
    diag = est.diagnostics
    kept = [k for k in range(n) if diag.get(f"lamp{k}.outlier") != 1.0]
    values = [diag.get(f"lamp{k}.residual_px", math.nan) for k in kept]
    finite = [v for v in values if math.isfinite(v)]
    return max(finite) if finite else 0.0


def _gate_px(det: Detection, core_residual_px: float) -> float:
    return max(GATE_MIN_PX, 0.5 * det.size_px, 3.0 * core_residual_px)


def _predicted(est: PoseEstimate, lamp: CachedLamp, camera: CameraIntrinsics) -> np.ndarray:
    return _predicted_many(est, [lamp], camera)[0]


def _predicted_many(
    est: PoseEstimate, lamps: Sequence[CachedLamp], camera: CameraIntrinsics
) -> np.ndarray:
    assert est.position is not None and est.R_wc is not None
    if not lamps:
        return np.empty((0, 2))
    points = np.array([lamp.model.position for lamp in lamps])
    return project_points(points, est.position, est.R_wc, camera)


def _core(detections: Sequence[Detection], scene: _Scene) -> tuple[dict[int, str], dict[int, str]]:
    """Confident detections naming exactly one lamp; the rest, with why.

    Two confident detections of one lamp (the lamp and its reflection, or a halo split off)
    both wait for the pose, which tells which one sits where the lamp is -- the brighter
    image is not always the direct one. Only when the other lamps cannot make a pose with
    a lamp to spare does one of them enter the core: the one whose fit with the others is
    most consistent (:func:`_settle_contests`).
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
    if contested and not _enough(len(chosen) - 1, scene.imu):
        chosen = _settle_contests(chosen, contested, scene)
    for lamp_id, dets in contested.items():
        for det in dets:
            if det.index not in chosen:
                pending[det.index] = f"duplicate-of:{lamp_id}"
    return chosen, pending


def _settle_contests(
    chosen: Mapping[int, str], contested: Mapping[str, Sequence[Detection]], scene: _Scene
) -> dict[int, str]:
    """One detection for each lamp that several confident detections claim.

    Of the combinations (strongest first, at most :data:`MAX_COMPLETIONS`) whose fit with
    the uncontested lamps is consistent: one that keeps a degree of freedom, with the fewest
    lamps predicted in view where nothing was seen (:func:`_unseen`), then the lowest
    chi-square. With no degree of freedom to spare, an exact fit is taken only when it alone
    sees nothing missing; otherwise none of the claimants: the brighter one is as often the
    reflection, and an exact fit on it states a centimetre radius on a wrong pose. When no
    combination makes a consistent pose at all, the strongest claimants enter, and the pose
    (or the lack of one) judges them later as any other core lamp.
    """
    lamps = list(contested)
    combos = itertools.islice(itertools.product(*(contested[k] for k in lamps)), MAX_COMPLETIONS)
    fits: list[tuple[bool, int, float, dict[int, str]]] = []
    for combo in combos:
        trial = {**chosen, **{det.index: lamp for det, lamp in zip(combo, lamps, strict=True)}}
        if not _enough(len(trial), scene.imu):
            break  # every combination has as many lamps: none makes a pose
        est, rejected = _solve(trial, scene)
        if rejected or not _consistent(est):
            continue
        spare = est.diagnostics.get("dof", 0.0) >= 1.0
        chi2 = est.diagnostics.get("chi2", math.inf)
        fits.append((spare, -_unseen(est, trial.values(), scene), -chi2, trial))
    fits.sort(key=lambda f: f[:3], reverse=True)
    if not fits:
        return {**chosen, **{dets[0].index: lamp for lamp, dets in contested.items()}}
    spare, unseen, _, trial = fits[0]
    exact_tie = len(fits) > 1 and fits[1][1] == unseen
    if spare or (unseen == 0 and not exact_tie):
        return trial
    return dict(chosen)


def _unseen(est: PoseEstimate, used: Iterable[str], scene: _Scene) -> int:
    """Lamps a pose shows well inside the frame where no detection is: on the levels of the
    lamps it was fitted to, and no farther than half as far again as the farthest of them
    (farther ones may be hidden by walls or too small to find). A wrong pose of a grid of
    lamps predicts lamps where the frame shows none."""
    assert est.position is not None and est.R_wc is not None
    lamps = scene.snap.lamps
    fitted = [lamps[k] for k in used]
    fitted_ids = {lamp.lamp_id for lamp in fitted}
    levels = {lamp.level_ordinal for lamp in fitted}
    reach = 1.5 * max(float(np.linalg.norm(lamp.model.position - est.position)) for lamp in fitted)
    others = [
        lamp.model.position
        for lamp in lamps.values()
        if lamp.lamp_id not in fitted_ids
        and lamp.level_ordinal in levels
        and float(np.linalg.norm(lamp.model.position - est.position)) <= reach
    ]
    if not others:
        return 0
    cam = scene.camera
    uv = project_points(np.array(others), est.position, est.R_wc, cam)
    margin = UNSEEN_MARGIN * min(cam.width, cam.height)
    with np.errstate(invalid="ignore"):
        inside = (uv[:, 0] > margin) & (uv[:, 0] < cam.width - margin)
        inside &= (uv[:, 1] > margin) & (uv[:, 1] < cam.height - margin)
    centres = np.array([d.observation.center_px for d in scene.by_index.values()])
    near = np.linalg.norm(uv[inside][:, None, :] - centres[None, :, :], axis=-1) <= margin
    return int(np.sum(~near.any(axis=1)))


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
        exact = est.diagnostics.get("dof", 0.0) < 1.0
        if exact and _consistent(est) and not rejected:
            trial, est, rejected = _corroborate(trial, est, scene)
        if not _consistent(est) or rejected or est.diagnostics.get("dof", 0.0) < 1.0:
            # An exact fit (no degree of freedom left) agrees with any lamp it is given: it
            # cannot tell a detection's true lamp from a wrong one, so it confirms nothing.
            continue
        if not all(_checked(i, trial, scene) for i in trial if i not in chosen):
            continue
        cost = sum(_signal_cost(by_index[i], lamp) for i, lamp in trial.items() if i not in chosen)
        key = (len(trial), -cost - est.diagnostics.get("chi2", 0.0))
        if best is None or key > best[0]:
            best = (key, trial, est)
    if best is None:
        return chosen, None
    return _unrivalled(chosen, best[1], best[2], scene)


def _signal_cost(det: Detection, lamp_id: str) -> float:
    """Nats by which ``lamp_id`` is less likely than the detection's best reading; a lamp
    outside its plausible set counts as the least it could cost (``unlisted_cost``)."""
    return next((c.cost for c in det.candidates if c.lamp_id == lamp_id), det.unlisted_cost)


def _unrivalled(
    chosen: dict[int, str], trial: dict[int, str], est: PoseEstimate, scene: _Scene
) -> tuple[dict[int, str], PoseEstimate | None]:
    """A completion, unless the layout's symmetry lets other lamps fit as well.

    A grid turned or shifted onto itself (:func:`server.positioning.layout.rigid_rivals`)
    puts other lamps exactly where the completion's are: the fit cannot tell them apart, so
    the signals must, by :data:`RIVAL_MARGIN`. The likeliest assignment wins when they do
    (refitted if it is a rival); when they do not, only the confident core is kept. With the
    IMU, a rival whose fit its orientation rejects (a turn) competes no more.
    """
    ids = list(scene.snap.lamps)
    layout = np.array([scene.snap.lamps[k].model.position for k in ids])
    seen = np.array([scene.snap.lamps[k].model.position for k in trial.values()])
    options = [trial] + [
        dict(zip(trial, (ids[j] for j in images), strict=True))
        for images in rigid_rivals(seen, layout)
    ]
    costs = [sum(_signal_cost(scene.by_index[i], lamp) for i, lamp in o.items()) for o in options]
    order = [int(k) for k in np.argsort(costs, kind="stable")]
    if scene.imu:
        # The IMU's orientation tells a turned grid from the grid: a rival whose fit it
        # rejects is no rival (shifts and scales stay, they keep the orientation).
        # (Rivals the signals rule out anyway need no fit.)
        order = [
            k
            for k in order
            if k == 0 or costs[k] - costs[0] >= RIVAL_MARGIN or _fits(options[k], scene)
        ]
    if len(order) > 1 and costs[order[1]] - costs[order[0]] < RIVAL_MARGIN:
        return chosen, None
    if order[0] == 0:
        return trial, est
    winner = options[order[0]]
    est, rejected = _solve(winner, scene)
    return (winner, est) if _consistent(est) and not rejected else (chosen, None)


def _fits(assignment: Mapping[int, str], scene: _Scene) -> bool:
    est, rejected = _solve(assignment, scene)
    return _consistent(est) and not rejected


def _corroborate(
    trial: dict[int, str], est: PoseEstimate, scene: _Scene
) -> tuple[dict[int, str], PoseEstimate, list[int]]:
    """An exact fit's lamps and every other detection its pose puts on a plausible lamp, fitted
    again: a detection where the pose predicts one of its lamps is the redundancy the exact
    fit lacked (a wrong trial lamp predicts the others' images elsewhere)."""
    others = {i: "" for i in scene.by_index if i not in trial}
    grown = dict(trial)
    for _, i, lamp_id in _matches(others, set(trial.values()), est, scene, 0.0):
        if i not in grown and lamp_id not in grown.values():
            grown[i] = lamp_id
    if len(grown) == len(trial):
        return trial, est, []
    est, rejected = _solve(grown, scene)
    return grown, est, rejected


def _checked(i: int, trial: Mapping[int, str], scene: _Scene) -> bool:
    """Whether the other lamps of a trial pin a pose that detection ``i`` is checked against:
    enough of them, and without the IMU not in a line (a line of lamps leaves the turn about
    it free, and some turn puts any lamp on the detection)."""
    rest = [scene.snap.lamps[lamp].model.position for k, lamp in trial.items() if k != i]
    return _enough(len(rest), scene.imu) and (scene.imu or not _in_a_line(rest))


def _in_a_line(positions: Sequence[np.ndarray], ratio: float = 0.1) -> bool:
    """Whether lamps lie nearly on one line: their spread across it is under ``ratio`` of
    their spread along it."""
    pts = np.asarray(positions, dtype=float)
    sv = np.linalg.svd(pts - pts.mean(axis=0), compute_uv=False)
    return bool(sv[0] <= 0.0 or sv[1] < ratio * sv[0])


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


def _matches(
    pending: Mapping[int, str], taken: set[str], est: PoseEstimate, scene: _Scene, residual: float
) -> list[tuple[float, int, str]]:
    """Every (distance, detection, lamp) pair of a pending detection and a lamp it may show,
    not taken, whose predicted image centre lies within the detection's gate, nearest first.

    A confident reading may show only its plausible lamps (one the pose rejected keeps
    its word). An unsure one -- a short window, no stripes, a misread -- may show any lamp
    on the pose's levels: its reading is no evidence against one, and a detection where
    the pose predicts a lamp is that lamp (lamps are many diameters apart).
    """
    lamps = scene.snap.lamps
    levels = {lamps[k].level_ordinal for k in taken}
    anywhere = [k for k, lamp in lamps.items() if lamp.level_ordinal in levels and k not in taken]
    uv = dict(
        zip(anywhere, _predicted_many(est, [lamps[k] for k in anywhere], scene.camera), strict=True)
    )
    pairs: list[tuple[float, int, str]] = []
    for i in pending:
        det = scene.by_index[i]
        gate = _gate_px(det, residual)
        options = [c.lamp_id for c in det.candidates] if det.confident else anywhere
        for lamp_id in options:
            if lamp_id in taken:
                continue
            at = uv.get(lamp_id)
            if at is None:
                at = _predicted(est, lamps[lamp_id], scene.camera)
            dist = float(np.hypot(*(at - det.observation.center_px)))
            if math.isfinite(dist) and dist <= gate:
                pairs.append((dist, i, lamp_id))
    return sorted(pairs)


def _verify(
    pending: Mapping[int, str], chosen: dict[int, str], est: PoseEstimate, scene: _Scene
) -> tuple[dict[int, str], dict[int, str]]:
    """Give each pending detection the plausible lamp its position shows, if any.

    Nearest pairs first, over all pending detections at once: a lamp and its reflection may
    both name it, and the one nearer the lamp's predicted image is the lamp (the brighter or
    better-read one need not be).
    """
    residual = _residual_px(est, len(chosen))
    for _, i, lamp_id in _matches(pending, set(chosen.values()), est, scene, residual):
        if i not in chosen and lamp_id not in chosen.values():
            chosen[i] = lamp_id
    unassigned: dict[int, str] = {}
    for i in pending:
        if i not in chosen:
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
    chosen, pending = _core(detections, scene)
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
