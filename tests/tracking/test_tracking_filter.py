"""The tracking filter on its own: measurement model, gate, covariance growth, consistency on
seeded walks, serialisation, smoother and step detection."""

from __future__ import annotations

import itertools
import json
import math

import numpy as np
import pytest

from client.sim.geometry import Pose, image_ellipse
from server.positioning.tracking import (
    FilterConfig,
    ImuBatch,
    LampMeasurement,
    StepEvent,
    TrackFilter,
    linearise,
    process_batch,
    rts_smooth,
)
from server.positioning.tracking.pdr import DetectorState, StepDetector
from server.positioning.tracking.types import IL, IPSI, IX, IY
from server.positioning.types import CameraIntrinsics
from tests.tracking.walk_driver import (
    camera_of,
    coverage,
    errors,
    measurement,
    nees,
    run_walk,
    simulate,
)

CAM = CameraIntrinsics(4000, 3000, 3100.0, 3100.0, 2000.0, 1500.0)
LAMPS = {"A": np.array([1.5, 1.2, 2.6]), "B": np.array([4.5, 1.2, 2.6])}


class _SimCam:
    """The simulator's view of CAM (its Intrinsics protocol)."""

    fx, fy, cx, cy = CAM.fx, CAM.fy, CAM.cx, CAM.cy
    width, height = CAM.width, CAM.height
    distortion: tuple[float, ...] = ()


def _observe(C: np.ndarray, yaw: float, pitch: float, roll: float, lamp: str, t: float = 0.0):
    """A noise-free measurement of ``lamp`` from camera centre ``C`` (radians)."""
    pose = Pose.from_euler(C, *(math.degrees(a) for a in (yaw, pitch, roll)))
    e = image_ellipse(LAMPS[lamp], (0.0, 0.0, -1.0), 0.15, pose, _SimCam())
    return LampMeasurement(
        t=t, lamp_id=lamp, lamp_position=LAMPS[lamp], lamp_normal=np.array([0.0, 0.0, -1.0]),
        diameter_m=0.15, center_px=np.asarray(e.center_px),
        mean_axis_px=0.5 * (e.major_px + e.minor_px), yaw=yaw, pitch=pitch, roll=roll, camera=CAM,
    )  # fmt: skip


def _still(t0: float, seconds: float, rate: float = 0.0) -> ImuBatch:
    """A phone lying flat: gravity only, turning at ``rate`` rad/s about the vertical."""
    t = t0 + np.arange(1, int(seconds * 200) + 1) / 200.0
    acc = np.tile([0.0, 0.0, 9.80665], (t.size, 1))
    gyro = np.tile([0.0, 0.0, rate], (t.size, 1))
    return ImuBatch(t, acc, gyro)


@pytest.mark.parametrize(
    ("C", "yaw", "pitch", "roll"),
    [((1.2, 1.0, 1.3), 0.3, 0.05, -0.08), ((2.0, 1.5, 1.1), -2.0, -0.2, 0.15)],
)
def test_prediction_matches_the_simulators_image_of_the_disc(C, yaw, pitch, roll) -> None:
    m = _observe(np.asarray(C), yaw, pitch, roll, "A")
    x = np.array([*C, yaw, 0.0, 0.7, 0.0])
    lin = linearise(x, m)
    np.testing.assert_allclose(lin.h, lin.z, atol=1e-6)
    # A position error shows in the pixels with the sign of the projection.
    moved = linearise(x + np.array([1e-3, 0, 0, 0, 0, 0, 0]), m)
    np.testing.assert_allclose(moved.h - lin.h, lin.H[:, IX] * 1e-3, rtol=1e-3, atol=1e-6)


def _started(config: FilterConfig | None = None) -> TrackFilter:
    f = TrackFilter(config)
    first = _observe(np.array([1.2, 1.0, 1.3]), 0.3, 0.0, 0.0, "A", t=-0.2)
    second = _observe(np.array([1.2, 1.0, 1.3]), 0.3, 0.0, 0.0, "A", t=0.0)
    res = f.process(_still(-0.5, 0.5), lamps=[first, second])
    reasons = [o.reason for o in res.outcomes if o.kind == "lamp"]
    assert reasons == ["first-lamp-awaiting-confirmation", None]
    assert res.estimate is not None
    return f


def test_a_misidentified_first_lamp_does_not_start_the_track() -> None:
    f = TrackFilter()
    C = np.array([1.2, 1.0, 1.3])
    seen = _observe(C, 0.3, 0.0, 0.0, "A", t=0.0)
    wrong = LampMeasurement(**{**seen.__dict__, "lamp_id": "B", "lamp_position": LAMPS["B"]})
    right = _observe(C, 0.3, 0.0, 0.0, "A", t=0.2)
    f.process(_still(-0.5, 0.7), lamps=[wrong, right])
    # The two fixes are 3 m apart: no start; a third agreeing with the second starts it.
    assert not f.initialized
    f.process(_still(0.2, 0.3), lamps=[_observe(C, 0.3, 0.0, 0.0, "A", t=0.4)])
    assert f.initialized
    np.testing.assert_allclose(f.x[:3], C, atol=0.01)


def test_first_lamp_starts_the_track_at_the_single_lamp_position() -> None:
    f = _started()
    est = f.estimate()
    assert est is not None
    np.testing.assert_allclose(est.position, [1.2, 1.0, 1.3], atol=0.01)
    assert est.horizontal_radius_95 < 0.1


def test_gate_rejects_a_misidentified_lamp_and_keeps_the_state() -> None:
    f = _started()
    true_C = np.array([1.2, 1.0, 1.3])
    # The phone sees lamp A, but the identity says B (3 m away).
    wrong = _observe(true_C, 0.3, 0.0, 0.0, "A", t=0.5)
    wrong = LampMeasurement(**{**wrong.__dict__, "lamp_id": "B", "lamp_position": LAMPS["B"]})
    before = f.x.copy()
    res = f.process(_still(0.0, 0.5), lamps=[wrong])
    lamp = [o for o in res.outcomes if o.kind == "lamp"]
    assert len(lamp) == 1 and not lamp[0].used
    assert lamp[0].reason == "mahalanobis-gate"
    assert lamp[0].mahalanobis_d2 is not None and lamp[0].gate_d2 is not None
    assert lamp[0].mahalanobis_d2 > lamp[0].gate_d2
    np.testing.assert_allclose(f.x[:3], before[:3], atol=1e-3)
    # The right identity passes the gate.
    right = _observe(true_C, 0.3, 0.0, 0.0, "A", t=1.5)
    res = f.process(_still(0.5, 1.0), lamps=[right])
    assert [o.used for o in res.outcomes if o.kind == "lamp"] == [True]


def test_an_oblique_wrong_lamp_the_linear_gate_admits_is_rejected_by_the_iterated_fit() -> None:
    # Two metres short of lamp A, looking up at it at 63 deg, with 0.9 m of position sigma
    # (a long gap, a stop's braking steps). The identity names a lamp 1.6 m away: linearised at
    # the prior its innovation is inside the gate; the iterated update's fit is far outside.
    f = _started()
    C = LAMPS["A"] - np.array([2.0, 0.0, 1.3])
    f.x[:3] = C
    f.P[IX, IX] = f.P[IY, IY] = 0.8
    f.P[IX, IY] = f.P[IY, IX] = 0.0
    seen = _observe(C, float(f.x[IPSI]), 1.1, 0.0, "A")
    wrong = LampMeasurement(
        **{**seen.__dict__, "lamp_id": "W", "lamp_position": LAMPS["A"] + [1.5, -0.5, 0.0]}
    )
    lin = linearise(f.x, wrong)
    nu = lin.z - lin.h
    d2 = float(nu @ np.linalg.solve(lin.H @ f.P @ lin.H.T + lin.R, nu))
    before = f.x.copy(), f.P.copy()
    out = f._update_lamp(wrong)
    assert out.gate_d2 is not None and out.mahalanobis_d2 is not None
    assert d2 < out.gate_d2 < out.mahalanobis_d2
    assert not out.used and out.reason == "mahalanobis-gate"
    np.testing.assert_array_equal(f.x, before[0])
    np.testing.assert_array_equal(f.P, before[1])
    # The right identity fits: used, and its iterated cost is a small chi-square value.
    out = f._update_lamp(seen)
    assert out.used and out.mahalanobis_d2 is not None and out.mahalanobis_d2 < 1.0


def test_covariance_grows_without_lamps_at_the_imu_noise_rate() -> None:
    config = FilterConfig()
    f = _started(config)
    n = config.noise
    radii, psi_var = [], []
    t = 0.0
    for _ in range(20):
        p_before = f.P.copy()
        res = f.process(_still(t, 0.5))
        t += 0.5
        assert res.estimate is not None
        radii.append(res.estimate.horizontal_radius_95)
        psi_var.append(f.P[IPSI, IPSI])
        # Still phone, no steps: x and y grow by the position random walk only, the heading
        # by the gyro's white noise and the bias uncertainty integrated over the interval.
        dt = 0.5
        assert f.P[IX, IX] - p_before[IX, IX] == pytest.approx(n.position_walk**2 * dt, rel=1e-6)
        expected = (
            p_before[IPSI, IPSI]
            - 2 * dt * p_before[IPSI, 4]
            + dt * dt * p_before[4, 4]
            + n.gyro_arw**2 * dt
            + n.gyro_bias_walk**2 * dt**3 / 3
        )
        assert f.P[IPSI, IPSI] == pytest.approx(expected, rel=1e-6)
    assert all(b > a for a, b in itertools.pairwise(radii))
    assert all(b > a for a, b in itertools.pairwise(psi_var))


def test_walking_without_lamps_grows_faster_than_standing() -> None:
    # The phone's own step events (no raw IMU): two steps a second, the cadence model's length.
    standing, walking = _started(), _started()
    for k in range(10):
        end = 0.5 * (k + 1)
        standing.process(until=end)
        walking.process(steps=[StepEvent(end - 0.25)], until=end)
        if k >= 2:
            w, s = walking.estimate(), standing.estimate()
            assert w is not None and s is not None
            assert w.horizontal_radius_95 > s.horizontal_radius_95
    moved = float(np.hypot(*(walking.x[:2] - standing.x[:2])))
    n = FilterConfig().noise
    step = n.step_length0 * (1 / 0.5) / n.cadence_ref_hz
    # Ten steps: half of the first at once, the last one half walked by the end.
    assert moved == pytest.approx(10 * step, rel=0.1)


def test_state_round_trips_through_json() -> None:
    a = _started()
    a.process(_still(0.0, 0.5), steps=[StepEvent(0.2)])
    b = TrackFilter.from_dict(json.loads(json.dumps(a.to_dict())))
    batch = _still(0.5, 0.5, rate=0.1)
    m = _observe(np.array([1.4, 1.0, 1.3]), 0.35, 0.0, 0.0, "A", t=0.9)
    ra = a.process(batch, steps=[StepEvent(0.7)], lamps=[m])
    rb = b.process(batch, steps=[StepEvent(0.7)], lamps=[m])
    np.testing.assert_array_equal(a.x, b.x)
    np.testing.assert_array_equal(a.P, b.P)
    assert ra.outcomes == rb.outcomes


def test_step_events_with_heading_move_the_track_along_it() -> None:
    f = _started()
    steps = [StepEvent(0.5 * k + 0.25, heading=math.pi / 2, length_m=0.7) for k in range(10)]
    res = f.process(steps=steps, until=5.25)
    assert res.estimate is not None
    # Ten 0.7 m steps north. The first headings are 73 deg off a 2 deg prior and are gated;
    # with no gyro the heading's uncertainty grows until they are taken.
    kinds = [(o.kind, o.used, o.reason) for o in res.outcomes if o.kind == "heading"]
    assert kinds[0] == ("heading", False, "heading-gated") and kinds[-1][1]
    assert res.estimate.position[1] - 1.0 == pytest.approx(7.0, abs=0.6)
    assert abs(res.estimate.heading - math.pi / 2) < math.radians(5)


def test_step_detector_finds_the_simulated_steps() -> None:
    w = simulate(21, duration_s=60)
    state, det = DetectorState(), StepDetector()
    found: list[float] = []
    for start in np.arange(0.0, w.t[-1], 0.5):
        sel = (w.t >= start) & (w.t < start + 0.5)
        found += process_batch(
            ImuBatch(w.t[sel], w.accel[sel], w.gyro[sel]), state, det
        ).steps.tolist()
    true = w.true_steps
    d = np.abs(np.asarray(found)[:, None] - true[None, :])
    missed = float((d.min(axis=0) > 0.15).mean())
    false = float((d.min(axis=1) > 0.15).mean())
    # 2 % of the simulated steps are too weak to detect, and jolts look like steps.
    assert missed < 0.05 and false < 0.05


@pytest.mark.slow
@pytest.mark.parametrize("seed", [11, 12, 13])
def test_filter_is_consistent_on_seeded_walks(seed: int) -> None:
    walk = simulate(seed, duration_s=120)
    run = run_walk(walk)
    e = nees(run.filtered, run.filtered_cov, run.truth)
    # 2-D NEES is chi-square with 2 dof for a consistent filter (median 1.39, mean 2); walks
    # have heavy-tailed transients (stops, sharp turns), so the mean gets a wider bound.
    assert 0.3 < float(np.median(e)) < 2.5
    assert float(e.mean()) < 8.0
    assert 0.85 <= coverage(run.filtered, run.filtered_cov, run.truth) <= 1.0
    # Smoothing uses the future: never worse on average, and its covariance is never larger.
    assert errors(run.smoothed, run.truth).mean() <= errors(run.filtered, run.truth).mean()
    assert np.all(
        np.trace(run.smoothed_cov, axis1=1, axis2=2)
        <= np.trace(run.filtered_cov, axis1=1, axis2=2) + 1e-12
    )


def test_smoother_of_one_node_is_the_filter() -> None:
    f = _started()
    res = f.process(_still(0.0, 0.5))
    out = rts_smooth(res.nodes[-1:])
    np.testing.assert_array_equal(out[0][0], res.nodes[-1].x)


def test_measurement_helper_uses_the_surveyed_lamp() -> None:
    w = simulate(5, duration_s=30)
    cam = camera_of(w)
    m = measurement(w.frames[0], w, cam)
    lamp = next(lp for lp in w.lamps if lp.lamp_id == w.frames[0]["lamp_id"])
    np.testing.assert_array_equal(m.lamp_position, lamp.position)
    assert IY == 1


def test_a_walks_first_steps_add_along_track_variance() -> None:
    """``MotionNoise.transient_steps``: the first steps of a walk (and of the walk after a stop)
    are less certain along the track; later steps are not affected."""
    from dataclasses import replace

    n = FilterConfig().noise
    transient = FilterConfig(noise=replace(n, transient_steps=3, transient_along_rel=0.5))
    plain = _started(FilterConfig(noise=replace(n, transient_steps=0)))
    inflated = _started(transient)

    def along_var(f: TrackFilter) -> float:
        c, s = math.cos(float(f.x[IPSI])), math.sin(float(f.x[IPSI]))
        u = np.array([c, s])
        return float(u @ f.P[np.ix_([IX, IY], [IX, IY])] @ u)

    gaps = []
    for k in range(8):
        before = (along_var(plain), along_var(inflated))
        end = 0.5 * (k + 1)
        for f in (plain, inflated):
            f.process(steps=[StepEvent(end - 0.25)], until=end)
        gaps.append((along_var(inflated) - before[1]) - (along_var(plain) - before[0]))
    # Steps 0-2 of the walk add more along the track; from step 4 on the two grow alike (step 3
    # walks the rest of step 2's length).
    assert all(g > 1e-4 for g in gaps[:3])
    assert all(abs(g) < 2e-3 * along_var(plain) for g in gaps[5:])


def _steps_then_still(t0: float, n_steps: int, still_s: float) -> ImuBatch:
    """A phone lying flat, a heel-strike pulse every 0.5 s, then still for ``still_s``."""
    t = t0 + np.arange(1, int((0.5 * n_steps + still_s) * 200) + 1) / 200.0
    peaks = t0 + 0.3 + 0.5 * np.arange(n_steps)
    az = 2.5 * np.exp(-0.5 * ((t[:, None] - peaks[None, :]) / 0.05) ** 2).sum(axis=1)
    acc = np.column_stack([np.zeros(t.size), np.zeros(t.size), 9.80665 + az])
    return ImuBatch(t, acc, np.zeros((t.size, 3)))


def test_a_confirmed_stop_takes_back_the_hold_and_adds_the_braking_steps_variance() -> None:
    """The still detector confirms a stop ``still_after_s`` after the last active sample: what
    was walked in between is taken back along the heading, and the braking steps
    (``MotionNoise.stopping_steps``) add along-track variance at that instant."""
    det = StepDetector()
    imu = _steps_then_still(0.0, 6, 2.0)
    pdr = process_batch(imu, DetectorState(), det)
    assert len(pdr.steps) == 6
    assert len(pdr.stills) == 1
    t_conf, last_active = pdr.stills[0]
    assert last_active > pdr.steps[-1]
    assert t_conf - last_active == pytest.approx(det.still_after_s, abs=0.006)

    from dataclasses import replace

    n = FilterConfig().noise
    runs = {}
    for steps in (n.stopping_steps, 0):
        f = _started(FilterConfig(noise=replace(n, stopping_steps=steps)))
        psi = float(f.x[IPSI])
        u = np.array([math.cos(psi), math.sin(psi)])
        track = []
        for k in range(100):
            sel = (imu.t > 0.05 * k) & (imu.t <= 0.05 * (k + 1))
            f.process(ImuBatch(imu.t[sel], imu.accel[sel], imu.gyro[sel]))
            track.append((f.t, float(u @ f.x[:2]), float(u @ f.P[:2, :2] @ u)))
        runs[steps] = track
    track = runs[n.stopping_steps]
    before = [a for t, a, _ in track if t < t_conf]
    after = [a for t, a, _ in track if t > t_conf]
    # The track moved forward while walking, then stepped back at the confirmation by what the
    # hold walked of the last step (0.5 s steps, the cadence model's length), and stays.
    assert before[-1] > before[0]
    step = float(f.x[IL]) / (0.5 * n.cadence_ref_hz)
    last = float(pdr.steps[-1])
    held = min(t_conf, last + 0.5) - max(last_active, last)
    assert held > 0.05
    assert before[-1] - after[0] == pytest.approx(step * held / 0.5, rel=0.05)
    assert after[-1] == pytest.approx(after[0], abs=1e-9)
    # The braking steps' variance: the same before the stop, more by exactly the figure after.
    extra = [v - w for (_, _, v), (_, _, w) in zip(track, runs[0], strict=True)]
    added = n.stopping_steps * (n.transient_along_rel * float(f.x[IL])) ** 2
    assert max(abs(e) for (t, _, _), e in zip(track, extra, strict=True) if t < t_conf) < 1e-12
    assert extra[-1] == pytest.approx(added, rel=1e-6)
