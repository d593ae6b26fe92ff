"""Association decides identities and pose together: duplicates and spurious blobs are
dropped, a misread or shared signal is settled by where the lamp is, over level, oblique and
far views (services/association)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from server.positioning.projection import project_points
from server.positioning.types import CameraIntrinsics, InputSigmas, Lamp, Observation
from server.services.association import Candidate, Detection, associate
from server.services.cache import BuildingSnapshot, CachedLamp

CAMERA = CameraIntrinsics(7712, 4352, 5620.0, 5620.0, 3855.5, 2175.5)


def _lamp(lamp_id: str, xyz: tuple[float, float, float], hz: float) -> CachedLamp:
    return CachedLamp(
        pk=0,
        lamp_id=lamp_id,
        level_ordinal=0,
        level_short_name="G",
        scheme="pwm",
        pwm_frequency_hz=hz,
        pwm_duty=0.5,
        itf_code=None,
        model=Lamp(position=np.array(xyz, dtype=float)),
        modulation={"scheme": "pwm", "frequency_hz": hz, "duty": 0.5},
    )


def _look_at(C: np.ndarray, target: np.ndarray) -> np.ndarray:
    z = target - C
    z /= np.linalg.norm(z)
    x = np.cross(z, [0.0, 0.0, 1.0]) if abs(z[2]) < 0.99 else np.array([1.0, 0.0, 0.0])
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


RIG = [  # the Luxapose rig: level phone 2.3 m below
    ("f2000", (-0.3556, -0.3683, 2.46), 2000.0),
    ("f2500", (0.3556, -0.3683, 2.46), 2500.0),
    ("f3000", (0.3556, 0.3683, 2.46), 3000.0),
    ("f3500", (-0.3556, 0.3683, 2.46), 3500.0),
    ("f4000", (0.0, 0.0, 2.46), 4000.0),
]
CHANDELIER = [  # four lamps 1 m apart, seen from 11 m to the side and 2 m below
    ("c2000", (-0.5, -0.5, 2.0), 2000.0),
    ("c3000", (0.5, -0.5, 2.3), 3000.0),
    ("c4000", (0.5, 0.5, 2.0), 4000.0),
    ("c5000", (-0.5, 0.5, 2.3), 5000.0),
]
GEOMETRIES = {
    "level-under-rig": (RIG, np.array([0.1, -0.05, 0.15]), None),
    "tilted-under-rig": (RIG, np.array([-0.4, 0.3, 0.2]), np.array([0.0, 0.0, 2.46])),
    "oblique-chandelier": (CHANDELIER, np.array([-11.0, 0.4, 0.0]), np.array([0.0, 0.0, 2.15])),
}
# Lamps elsewhere in the building, one sending a frequency that is also in view.
ELSEWHERE = [("far2000", (20.0, 5.0, 2.46), 2000.0), ("far6000", (25.0, 5.0, 2.46), 6000.0)]


def _scene(name: str, seed: int):
    lamps, C, target = GEOMETRIES[name]
    rng = np.random.default_rng(seed)
    R = np.eye(3) if target is None else _look_at(C, target)
    all_lamps = {lid: _lamp(lid, xyz, hz) for lid, xyz, hz in lamps + ELSEWHERE}
    snap = BuildingSnapshot(
        building_pk=1,
        building_id="b",
        lamp_db_version="1",
        lamps=all_lamps,
        calibrations={},
        levels={0: "G"},
    )
    uv = {
        lid: project_points(np.array(xyz), C, R, CAMERA) + rng.normal(0.0, 0.5, 2)
        for lid, xyz, _ in lamps
    }
    return snap, uv, lamps


def _by_signal(snap: BuildingSnapshot, hz: float) -> list[str]:
    return [lamp.lamp_id for lamp in snap.lamps.values() if lamp.pwm_frequency_hz == hz]


def _detection(i: int, uv, lamp_ids: list[tuple[str, float]], confident: bool, score=0.9):
    return Detection(
        index=i,
        observation=Observation(center_px=np.asarray(uv, dtype=float)),
        candidates=tuple(Candidate(lid, cost) for lid, cost in lamp_ids),
        confident=confident,
        evidence=score * (20.0 if confident else 1.0),
        size_px=45.0,
        reason=None if confident else "ambiguous",
    )


def _truthful(snap, uv, lamps) -> list[Detection]:
    return [
        _detection(i, uv[lid], [(c, 0.0) for c in _by_signal(snap, hz) if c == lid], True)
        for i, (lid, _, hz) in enumerate(lamps)
    ]


def _solve(detections, snap):
    return associate(detections, snap, CAMERA, None, InputSigmas())


@pytest.mark.parametrize("geometry", sorted(GEOMETRIES))
@pytest.mark.parametrize("seed", [0, 1])
def test_every_clear_lamp_is_assigned_and_nothing_else(geometry: str, seed: int) -> None:
    snap, uv, lamps = _scene(geometry, seed)
    out = _solve(_truthful(snap, uv, lamps), snap)
    assert dict(out.assigned) == {i: lid for i, (lid, _, _) in enumerate(lamps)}
    assert out.unassigned == () and out.pose is not None and out.pose.ok


@pytest.mark.parametrize("geometry", sorted(GEOMETRIES))
def test_a_weak_duplicate_of_a_lamp_is_dropped_and_named(geometry: str) -> None:
    snap, uv, lamps = _scene(geometry, 3)
    dets = _truthful(snap, uv, lamps)
    first, _, _ = lamps[0]
    # A reflection of the first lamp a little beside it, decoding to the same signal.
    dets.append(_detection(len(dets), uv[first] + [60.0, 25.0], [(first, 0.0)], True, score=0.37))
    out = _solve(dets, snap)
    assert dict(out.assigned) == {i: lid for i, (lid, _, _) in enumerate(lamps)}
    assert out.unassigned == ((len(lamps), f"duplicate-of:{first}"),)
    assert f"duplicate-detection:{first}" in out.flags


@pytest.mark.parametrize("geometry", sorted(GEOMETRIES))
def test_a_spurious_blob_with_a_weak_reading_is_not_sent(geometry: str) -> None:
    snap, uv, lamps = _scene(geometry, 4)
    dets = _truthful(snap, uv, lamps)
    # Unsure between a lamp elsewhere in the building and one of the frame's, and at
    # neither's place.
    spot = np.mean([uv[lid] for lid, _, _ in lamps], axis=0) + np.array([700.0, -400.0])
    dets.append(_detection(len(dets), spot, [("far6000", 0.0), (lamps[2][0], 1.0)], False))
    out = _solve(dets, snap)
    assert dict(out.assigned) == {i: lid for i, (lid, _, _) in enumerate(lamps)}
    assert out.unassigned == ((len(lamps), "not-on-a-lamp"),)
    assert "spurious-detection" in out.flags


@pytest.mark.parametrize("geometry", sorted(GEOMETRIES))
def test_an_ambiguous_reading_is_settled_by_where_the_lamp_is(geometry: str) -> None:
    snap, uv, lamps = _scene(geometry, 5)
    dets = _truthful(snap, uv, lamps)
    lid, _, _ = lamps[-1]
    other = lamps[0][0]
    # Its stripes favour other signals slightly (a lamp already seen, one elsewhere):
    # geometry must pick the right one.
    dets[-1] = _detection(
        len(lamps) - 1, uv[lid], [(other, 0.0), ("far2000", 0.5), (lid, 1.5)], False
    )
    out = _solve(dets, snap)
    assert dict(out.assigned) == {i: lamp for i, (lamp, _, _) in enumerate(lamps)}


def test_a_signal_two_lamps_send_is_given_to_the_one_in_view() -> None:
    snap, uv, lamps = _scene("level-under-rig", 6)
    dets = _truthful(snap, uv, lamps)
    # f2000's signal is also far2000's: both are candidates, the pose decides.
    dets[0] = _detection(0, uv["f2000"], [("f2000", 0.0), ("far2000", 0.0)], True)
    out = _solve(dets, snap)
    assert dict(out.assigned)[0] == "f2000"


@pytest.mark.parametrize("true_first", [True, False])
def test_an_unsure_third_lamp_without_the_imu_is_not_guessed(true_first: bool) -> None:
    snap, uv, lamps = _scene("level-under-rig", 7)
    dets = _truthful(snap, uv, lamps)[:2]
    # Two clear lamps cannot make a pose without the IMU, and three make an exact one that
    # fits a wrong third lamp as well as the right one: the unsure one is not guessed, even
    # when its likelier reading is right.
    options = [("f3000", 0.0), ("f3500", 0.5)]
    dets.append(_detection(2, uv["f3000"], options if true_first else options[::-1], False))
    out = _solve(dets, snap)
    assert dict(out.assigned) == {0: "f2000", 1: "f2500"}
    assert dict(out.unassigned) == {2: "ambiguous"}  # its own reason: not identified


@pytest.mark.parametrize("true_first", [True, False])
def test_unsure_lamps_enter_when_the_pose_can_check_them(true_first: bool) -> None:
    snap, uv, lamps = _scene("level-under-rig", 7)
    dets = _truthful(snap, uv, lamps)[:2]
    # With a fourth lamp the fit has a degree of freedom left, and a wrong lamp breaks it.
    for i, (right, wrong) in enumerate([("f3000", "f3500"), ("f4000", "f3500")], start=2):
        options = [(right, 0.0), (wrong, 0.5)]
        dets.append(_detection(i, uv[right], options if true_first else options[::-1], False))
    out = _solve(dets, snap)
    assert dict(out.assigned) == {0: "f2000", 1: "f2500", 2: "f3000", 3: "f4000"}


@pytest.mark.parametrize("geometry", ["level-under-rig", "tilted-under-rig"])
def test_a_reflection_of_a_lamp_out_of_view_is_left_out_by_the_pose(geometry: str) -> None:
    snap, uv, lamps = _scene(geometry, 8)
    dets = _truthful(snap, uv, lamps)
    # A confident reading of far6000 (out of view) in the middle of the frame: a reflection.
    spot = np.mean([uv[lid] for lid, _, _ in lamps], axis=0) + np.array([350.0, 250.0])
    dets.append(_detection(len(dets), spot, [("far6000", 0.0)], True, score=0.95))
    out = _solve(dets, snap)
    assert dict(out.assigned) == {i: lid for i, (lid, _, _) in enumerate(lamps)}
    assert dict(out.unassigned) == {len(lamps): "inconsistent-with-pose"}
    assert "detection-rejected-by-pose:far6000" in out.flags


def test_of_two_claimants_the_one_that_fits_is_the_lamp_not_the_brighter() -> None:
    snap, uv, lamps = _scene("level-under-rig", 9)
    dets = _truthful(snap, uv, lamps)[:4]  # f2000, f2500, f3000 and f3500: no lamp to spare
    # f3500 is claimed twice: its reflection (the brighter reading) 80 px beside it.
    dets.append(_detection(4, uv["f3500"] + [80.0, -30.0], [("f3500", 0.0)], True, score=0.99))
    out = _solve(dets, snap)
    assert dict(out.assigned) == {0: "f2000", 1: "f2500", 2: "f3000", 3: "f3500"}
    assert dict(out.unassigned) == {4: "duplicate-of:f3500"}


def test_a_pending_lamp_goes_to_the_detection_nearest_its_image() -> None:
    snap, uv, lamps = _scene("level-under-rig", 10)
    dets = _truthful(snap, uv, lamps)
    # Two unsure detections both read f4000: its faint image where the pose puts it, and
    # a stronger blob 15 px off, inside the gate. Nearest first, not strongest first.
    faint = _detection(4, uv["f4000"], [("f4000", 0.0)], False, score=0.2)
    strong = _detection(5, uv["f4000"] + [12.0, 9.0], [("f4000", 0.0)], False, score=0.99)
    out = _solve([*dets[:4], faint, strong], snap)
    assert dict(out.assigned)[4] == "f4000"
    assert dict(out.unassigned) == {5: "not-on-a-lamp"}


GRID = [  # a 3 x 3 ceiling, 1 m apart: turned by 90 degrees it falls onto itself
    (f"g{i}{j}", (i - 1.0, j - 1.0, 2.5), 2000.0 + 250.0 * (3 * i + j))
    for i in range(3)
    for j in range(3)
]


def _grid_view(seed: int):
    """The four lamps of one grid square, seen from below its centre: every detection
    unsure, as short windows leave them."""
    all_lamps = {lid: _lamp(lid, xyz, hz) for lid, xyz, hz in GRID}
    snap = BuildingSnapshot(1, "grid", "1", all_lamps, {}, {0: "G"})
    rng = np.random.default_rng(seed)
    C = np.array([0.5 + rng.uniform(-0.1, 0.1), 0.5 + rng.uniform(-0.1, 0.1), 0.8])
    seen = ["g11", "g21", "g22", "g12"]
    turned = ["g21", "g22", "g12", "g11"]  # the same square turned by 90 degrees
    xyz = {lid: np.array(p) for lid, p, _ in GRID}
    uv = [project_points(xyz[lid], C, np.eye(3), CAMERA) + rng.normal(0, 0.3, 2) for lid in seen]
    return snap, uv, seen, turned


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_grid_that_turns_onto_itself_lets_unsure_signals_name_no_lamp(seed: int) -> None:
    snap, uv, seen, turned = _grid_view(seed)
    # Each reading barely prefers its true lamp over the lamp the turned square puts there:
    # the fit is as good either way, so nothing is named.
    dets = [_detection(i, uv[i], [(seen[i], 0.0), (turned[i], 0.5)], False) for i in range(4)]
    out = _solve(dets, snap)
    assert out.assigned == () and out.pose is None


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_unsure_signals_that_rule_out_the_turned_grid_name_every_lamp(seed: int) -> None:
    snap, uv, seen, _ = _grid_view(seed)
    # The readings are unsure only between their lamp and lamps out of view.
    dets = [_detection(i, uv[i], [(seen[i], 0.0), ("g00", 1.0)], False) for i in range(4)]
    out = _solve(dets, snap)
    assert dict(out.assigned) == dict(enumerate(seen))
    assert out.pose is not None and out.pose.ok


def test_a_lamp_the_pose_rejected_does_not_widen_the_gate_it_is_judged_by() -> None:
    snap, uv, lamps = _scene("level-under-rig", 11)
    # A confident reading of f4000 150 px from f4000's image (its reflection; the lamp
    # itself went unseen), first in the frame: the fit rejects it, and its own residual
    # must not let it back in.
    dets = [_detection(0, uv["f4000"] + [120.0, 90.0], [("f4000", 0.0)], True)]
    for i, (lid, _, _) in enumerate(lamps[:4], start=1):
        dets.append(_detection(i, uv[lid], [(lid, 0.0)], True))
    out = _solve(dets, snap)
    assert dict(out.assigned) == {1: "f2000", 2: "f2500", 3: "f3000", 4: "f3500"}
    assert dict(out.unassigned) == {0: "inconsistent-with-pose"}


@pytest.mark.parametrize("seed", [12, 13])
def test_with_no_lamp_to_spare_the_claimant_whose_pose_misses_no_lamp_wins(seed: int) -> None:
    snap, uv, lamps = _scene("level-under-rig", seed)
    dets = _truthful(snap, uv, lamps)[:2]  # f2000 and f2500
    # f3000 and its brighter reflection; f3500 and f4000 are seen but unread. Three lamps
    # fit any claimant exactly, but only the true one's pose puts f3500 and f4000 where
    # the frame shows blobs (which that pose then names).
    dets.append(_detection(2, uv["f3000"] + [90.0, 140.0], [("f3000", 0.0)], True, score=0.99))
    dets.append(_detection(3, uv["f3000"], [("f3000", 0.0)], True, score=0.8))
    for i, lid in enumerate(["f3500", "f4000"], start=4):
        dets.append(_detection(i, uv[lid], [], False))
    out = _solve(dets, snap)
    assert dict(out.assigned) == {0: "f2000", 1: "f2500", 3: "f3000", 4: "f3500", 5: "f4000"}
    assert dict(out.unassigned) == {2: "duplicate-of:f3000"}


@pytest.mark.parametrize("geometry", sorted(GEOMETRIES))
def test_an_unread_blob_where_the_pose_puts_a_lamp_is_that_lamp(geometry: str) -> None:
    snap, uv, lamps = _scene(geometry, 14)
    dets = _truthful(snap, uv, lamps)
    last, _, _ = lamps[-1]
    # The last lamp's stripes were unreadable (no signal scored at all), and a second
    # unread blob lies where no lamp is: the pose names the first, not the second.
    dets[-1] = _detection(len(lamps) - 1, uv[last], [], False)
    spot = np.mean([uv[lid] for lid, _, _ in lamps], axis=0) + np.array([500.0, 300.0])
    dets.append(_detection(len(lamps), spot, [], False))
    out = _solve(dets, snap)
    assert dict(out.assigned) == {i: lid for i, (lid, _, _) in enumerate(lamps)}
    assert dict(out.unassigned) == {len(lamps): "not-on-a-lamp"}


def test_a_confident_reading_of_another_lamp_is_not_renamed_by_the_pose() -> None:
    snap, uv, lamps = _scene("level-under-rig", 15)
    dets = _truthful(snap, uv, lamps)[:4]
    # Where f4000 is, a confident reading of far6000: the pose does not overrule it.
    dets.append(_detection(4, uv["f4000"], [("far6000", 0.0)], True))
    out = _solve(dets, snap)
    assert "f4000" not in dict(out.assigned).values()
    assert 4 in dict(out.unassigned)


@pytest.mark.parametrize("seed", [0, 1])
def test_a_lamp_checked_only_by_a_line_of_lamps_is_not_named(seed: int) -> None:
    all_lamps = {lid: _lamp(lid, xyz, hz) for lid, xyz, hz in GRID}
    snap = BuildingSnapshot(1, "grid", "1", all_lamps, {}, {0: "G"})
    rng = np.random.default_rng(seed)
    C = np.array([0.2 + rng.uniform(-0.1, 0.1), -0.3 + rng.uniform(-0.1, 0.1), 0.9])
    R = _look_at(C, np.array([-0.5, 0.0, 2.5]))
    xyz = {lid: np.array(p) for lid, p, _ in GRID}
    uv = {lid: project_points(xyz[lid], C, R, CAMERA) + rng.normal(0, 0.3, 2) for lid in xyz}
    # g00, g01 and g02 lie in a line; g11 beside it is read unsure, and only that line could
    # check it: without the IMU the turn about the line is free.
    dets = [
        _detection(0, uv["g00"], [("g00", 0.0)], True),
        _detection(1, uv["g02"], [("g02", 0.0)], True),
        _detection(2, uv["g01"], [("g01", 0.0), ("g10", 0.5)], False),
        _detection(3, uv["g11"], [("g11", 0.0), ("g21", 0.5)], False),
    ]
    out = _solve(dets, snap)
    assert 3 not in dict(out.assigned)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_imu_heading_rules_out_the_turned_grid(seed: int) -> None:
    snap, uv, seen, turned = _grid_view(seed)
    # The readings of the first test above, which alone cannot tell the square from its
    # turned copy; an IMU whose compass is good to ten degrees can (a turn is 90 of them).
    dets = [_detection(i, uv[i], [(seen[i], 0.0), (turned[i], 0.5)], False) for i in range(4)]
    sigmas = InputSigmas(yaw_rad=np.deg2rad(10.0))
    heading_error, _ = cv2.Rodrigues(np.array([0.0, 0.0, np.deg2rad(8.0)]))
    out = associate(dets, snap, CAMERA, heading_error, sigmas)
    assert dict(out.assigned) == dict(enumerate(seen))
    assert out.pose is not None and out.pose.ok
