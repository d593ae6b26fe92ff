"""Beacon separation on rendered scenario frames and against look-alikes
(docs/algorithms.md#lamp-shape-and-beacon).

``chen2024`` (``client.sim``): a 250-px ITF lamp (code 47, 5-row units, 8-row exposure) with
a 21-px constantly lit beacon 16 px beyond its rim. Seed 7's first six poses hold three
where the beacon lies wholly above or below the lamp's rows, so it cannot be compared with
the lamp row by row: it is proven constantly lit by being taller than the longest bright run
the lamp's signal can make (a 3-unit bar, 15 rows), or by the decoded packet extrapolated to
its rows being dark there. ``cheng2024`` (a PWM lamp, no beacon) must report none.

Look-alikes must not become beacons: a small disc lit by the lamp's own modulated light at
the beacon's place (a stripe fragment, an LED chip behind the diffuser), for ITF and for a
slow PWM whose spectral period is a few per cent off (so extrapolating it would be wrong).
"""

from __future__ import annotations

import copy
import json
import math
from pathlib import Path

import numpy as np
import pytest

from client.sim.dataset import simulate
from server.vision.decode import decode_grey
from server.vision.pipeline import extract_lamps
from server.vision.stripes import ItfSignal

from .synth import Frame, Itf, Lamp, Pwm, render

ROW_TIME = 10e-6


def _load(root: Path) -> tuple[dict, list[dict]]:
    sc = json.loads((root / "scenario.json").read_text())
    lines = [json.loads(x) for x in (root / "truth.jsonl").read_text().splitlines()]
    return sc, lines


def _extract(root: Path, sc: dict, line: dict, expected: list | None = None):
    cam = sc["camera"]
    grey = decode_grey((root / line["file"]).read_bytes())
    return extract_lamps(
        grey,
        row_time_s=cam["row_time_s"],
        exposure_s=cam["exposure_s"],
        rolling_axis=line["meta"]["rolling_axis"],
        expected=[lp["modulation"] for lp in sc["lamps"]] if expected is None else expected,
    )


@pytest.fixture(scope="module")
def chen(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict, list[dict]]:
    out = tmp_path_factory.mktemp("chen2024")
    simulate("chen2024", out, seed=7, frames=True, limit=6)
    return (out, *_load(out))


@pytest.fixture(scope="module")
def chen_results(chen) -> list:
    root, sc, lines = chen
    return [_extract(root, sc, line) for line in lines]


def test_chen2024_frames_report_the_beacon_within_0_3_px(chen, chen_results) -> None:
    _, _, lines = chen
    errs = []
    apart = 0
    for line, r in zip(lines, chen_results, strict=True):
        truth = line["truth"]["features"][0]
        assert "beacon_px" in truth  # wholly in view on every one of these poses
        e = truth["ellipse"]
        # the poses the check used to miss: the beacon shares no row with the lamp profile
        apart += abs(truth["beacon_px"][1] - e["center_px"][1]) > e["minor_px"] / 2.0
        assert len(r.lamps) == 1  # the beacon is not a lamp of its own
        lamp = r.lamps[0]
        assert isinstance(lamp.signal, ItfSignal) and lamp.signal.code == "47"
        assert math.dist(lamp.ellipse.center, truth["ellipse"]["center_px"]) < 0.3
        assert lamp.beacon_px is not None, line["frame_id"]
        errs.append(math.dist(lamp.beacon_px, truth["beacon_px"]))
        # 21 px seen; the raw mask at 20 % contrast is a little wider than the disc
        assert 18.0 < lamp.beacon_diameter_px < 27.0
    assert max(errs) < 0.3 and float(np.median(errs)) < 0.1, errs
    assert apart >= 2  # the fixture really holds such poses


def test_registered_lamp_bodies_gate_the_beacon(chen) -> None:
    root, sc, lines = chen
    bodies = sc["lamps"]  # lamp bodies: diameter_m and beacon {offset_m, diameter_m}
    no_beacon = [{k: v for k, v in lp.items() if k != "beacon"} for lp in bodies]
    wrong_size = copy.deepcopy(bodies)
    wrong_size[0]["beacon"]["diameter_m"] = 0.024  # twice the real one
    wrong_place = copy.deepcopy(bodies)
    wrong_place[0]["beacon"]["offset_m"] = {"x": 0.12, "y": 0.0}
    for line in lines[:3]:
        truth = line["truth"]["features"][0]["beacon_px"]
        got = _extract(root, sc, line, bodies).lamps[0]
        assert got.beacon_px is not None and math.dist(got.beacon_px, truth) < 0.3
        for exp in (no_beacon, wrong_size, wrong_place):
            got = _extract(root, sc, line, exp).lamps[0]
            assert got.beacon_px is None
            assert got.signal.code == "47"  # the registered geometry only gates the beacon


def test_cheng2024_pwm_lamp_has_no_beacon(tmp_path_factory: pytest.TempPathFactory) -> None:
    out = tmp_path_factory.mktemp("cheng2024")
    simulate("cheng2024", out, seed=7, frames=True, limit=4)
    sc, lines = _load(out)
    for line in lines:
        r = _extract(out, sc, line)
        assert r.lamps, line["frame_id"]
        assert all(lp.beacon_px is None for lp in r.lamps)


# ------------------------------------------------------------------ synthetic look-alikes


def _rim_point(center, radius: float, dy: float) -> tuple[float, float]:
    return center[0] + math.sqrt(radius**2 - dy**2), center[1] + dy


@pytest.mark.parametrize(
    ("signal", "exposure_s", "dy", "diameter"),
    [
        (Itf("47", 20000.0, phase_units=1.3), 80e-6, -145.0, 21.0),
        (Itf("47", 20000.0, phase_units=1.3), 80e-6, 145.0, 26.0),
        (Itf("90", 20000.0, phase_units=7.1), 60e-6, -140.0, 16.0),
        (Pwm(2000.0, 0.5), 40e-6, -140.0, 21.0),
        # 2.3 periods: the spectral period is ~5 % off; extrapolating it would call the
        # fragment's rows dark.
        (Pwm(1000.0, 0.6), 40e-6, -149.0, 26.0),
        (Pwm(1000.0, 0.6), 40e-6, -149.0, 12.0),
    ],
    ids=["itf-above", "itf-below", "itf90-above", "pwm2k", "pwm1k-26", "pwm1k-12"],
)
def test_a_modulated_fragment_at_the_beacon_place_is_not_a_beacon(
    signal, exposure_s, dy, diameter
) -> None:
    c = (320.0, 320.0)
    frag = Lamp(_rim_point(c, 150.0, dy), diameter, diameter, 0.0, signal)
    frame = Frame(
        660, 660, [Lamp(c, 250.0, 250.0, 0.0, signal), frag], ROW_TIME, exposure_s, seed=3
    )
    r = extract_lamps(render(frame, jpeg_quality=90), row_time_s=ROW_TIME, exposure_s=exposure_s)
    assert r.lamps and all(lp.beacon_px is None for lp in r.lamps)


@pytest.mark.parametrize("dy", [-140.0, -60.0, 0.0, 75.0, 140.0])
def test_a_constant_beacon_anywhere_on_the_rim_of_an_itf_lamp(dy) -> None:
    c = (320.0, 320.0)
    b = _rim_point(c, 150.0, dy)
    sig = Itf("47", 20000.0, phase_units=1.3)
    lamp = Lamp(c, 250.0, 250.0, 0.0, sig, beacon=b, beacon_diameter=21.0)
    frame = Frame(660, 660, [lamp], ROW_TIME, 80e-6, seed=5)
    r = extract_lamps(render(frame, jpeg_quality=90), row_time_s=ROW_TIME, exposure_s=80e-6)
    assert len(r.lamps) == 1
    assert r.lamps[0].beacon_px is not None
    assert math.dist(r.lamps[0].beacon_px, b) < 0.3


def test_the_beacon_does_not_move_the_lamp_ellipse() -> None:
    c = (320.3, 318.6)
    sig = Itf("47", 20000.0, phase_units=4.0)
    b = _rim_point(c, 150.0, -140.0)
    with_b = Lamp(c, 250.0, 246.0, 10.0, sig, beacon=b, beacon_diameter=21.0)
    without = Lamp(c, 250.0, 246.0, 10.0, sig)
    got = []
    for lamp in (with_b, without):
        frame = Frame(660, 660, [lamp], ROW_TIME, 80e-6, seed=9)
        r = extract_lamps(render(frame, jpeg_quality=90), row_time_s=ROW_TIME, exposure_s=80e-6)
        got.append(r.lamps[0])
    assert got[0].beacon_px is not None and got[1].beacon_px is None
    assert math.dist(got[0].ellipse.center, got[1].ellipse.center) < 0.02
    assert got[0].ellipse.major_px == pytest.approx(got[1].ellipse.major_px, abs=0.05)


def test_a_beacon_cut_by_the_frame_edge_is_not_reported() -> None:
    for bx, reported in ((5.0, False), (20.0, True)):
        lamp = Lamp(
            (bx + 150.0, 300.0),
            250.0,
            250.0,
            0.0,
            Itf("47", 20000.0, phase_units=3.0),
            beacon=(bx, 290.0),
            beacon_diameter=21.0,
        )
        frame = Frame(640, 620, [lamp], ROW_TIME, 80e-6)
        r = extract_lamps(render(frame, jpeg_quality=90), row_time_s=ROW_TIME, exposure_s=80e-6)
        assert len(r.lamps) == 1
        assert (r.lamps[0].beacon_px is not None) is reported
