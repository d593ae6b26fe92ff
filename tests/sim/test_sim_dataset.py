"""Scenarios and the data-set writer/reader: determinism, layout, round trip, CLI."""

from __future__ import annotations

import json
import re
from pathlib import Path

import cv2
import numpy as np
import pytest
import typer
from typer.testing import CliRunner

from client.sim.dataset import condition_key, generate_dataset, load_dataset, simulate
from client.sim.geometry import Pose, image_ellipse
from client.sim.models import Camera, Lamp
from client.sim.nuisance import Nuisance
from client.sim.scenarios import build_scenario, scenario_names

CLIENT = Path(__file__).resolve().parents[2] / "client"


def _lines(path: Path) -> list[dict]:
    return [json.loads(x) for x in (path / "truth.jsonl").read_text().splitlines()]


def test_client_never_imports_the_server():
    pat = re.compile(r"^\s*(import\s+server\b|from\s+server\b)", re.M)
    offenders = [str(p) for p in CLIENT.rglob("*.py") if pat.search(p.read_text())]
    assert offenders == []


@pytest.mark.parametrize(
    "name",
    # building renders 34 lamps twice: the full suite runs it.
    ["chen2024", "cheng2024", "hou2016", pytest.param("building", marks=pytest.mark.slow)],
)
def test_generation_is_deterministic_for_a_seed(tmp_path, name):
    limit = 40
    simulate(name, tmp_path / "a", seed=3, frames=False, limit=limit)
    simulate(name, tmp_path / "b", seed=3, frames=False, limit=limit)
    simulate(name, tmp_path / "c", seed=4, frames=False, limit=limit)
    a, b, c = ((tmp_path / d / "truth.jsonl").read_text() for d in "abc")
    assert a == b and a != c
    assert (tmp_path / "a" / "scenario.json").read_text() == (
        tmp_path / "b" / "scenario.json"
    ).read_text()
    # --limit writes the first N frames of the full set
    simulate(name, tmp_path / "d", seed=3, frames=False, limit=limit // 2)
    assert (tmp_path / "d" / "truth.jsonl").read_text().splitlines() == a.splitlines()[: limit // 2]


def test_scenario_sizes_and_paper_figures():
    rng = np.random.default_rng(0)
    sizes = {n: len(build_scenario(n, rng).poses) for n in scenario_names()}
    assert sizes == {"chen2024": 490, "cheng2024": 1600, "hou2016": 75, "building": 200}
    chen = build_scenario("chen2024", rng)
    assert chen.paper["conditions"]["height_m=2.0"]["mean_cm"] == 1.17
    assert len(chen.calibrations) == 2 and all(len(c.poses) == 3 for c in chen.calibrations)
    hou = build_scenario("hou2016", rng)
    assert {lamp.lamp_id for lamp in hou.lamps} == {"XML-centre", "XML-edge", "XML-wall"}
    b = build_scenario("building", rng)
    mods = [lamp.modulation.to_body() for lamp in b.lamps]
    assert len({json.dumps(m, sort_keys=True) for m in mods}) == len(b.lamps) >= 30
    assert {m["scheme"] for m in mods} == {"pwm", "itf"}


def test_dataset_layout_and_round_trip(tmp_path):
    summary = simulate("chen2024", tmp_path, seed=7, frames=False, limit=12)
    assert summary.frames == 12 and summary.images == 0
    sj = json.loads((tmp_path / "scenario.json").read_text())
    for key in (
        "format",
        "name",
        "seed",
        "created_by",
        "building",
        "levels",
        "lamps",
        "camera",
        "true_camera",
        "true_lamps",
        "calibration",
        "nuisance",
        "paper",
        "algorithms",
    ):
        assert key in sj
    assert sj["format"] == "onelamp-dataset/1" and sj["seed"] == 7
    assert (tmp_path / "frames").is_dir()
    cal = sj["calibration"]
    assert set(cal) == {"lamp_id", "references"} and len(cal["references"]) == 3
    assert set(cal["references"][0]) == {"receiver_position", "center_px", "beacon_px"}
    # nominal vs true camera, surveyed vs true lamp
    nom, true = sj["camera"], sj["true_camera"]
    assert abs(true["cx"] - nom["cx"]) <= 0.015 * nom["width"] + 1e-9
    assert abs(true["fx"] / nom["fx"] - 1) <= 0.01 + 1e-12
    assert abs(true["row_time_s"] / nom["row_time_s"] - 1) <= 0.005 + 1e-12
    assert sj["lamps"][0]["position"] != sj["true_lamps"][0]["position"]

    ds = load_dataset(tmp_path)
    lines = _lines(tmp_path)
    assert len(ds) == 12 and [f.raw for f in ds] == lines
    f = ds.frames[0]
    assert f.file is None and f.path is None and f.read_image() is None
    req = f.request_body()
    assert set(req) == {
        "building_id",
        "camera_id",
        "observations",
        "orientation",
        "receiver_height_m",
        "algorithm",
    }
    assert req["camera_id"] == nom["camera_id"] and req["algorithm"] == "auto"
    o = req["observations"][0]
    assert o["lamp_id"] == "L-017" and o["center_px"] == o["ellipse"]["center_px"]
    assert "beacon_px" in o and "observations" not in f.meta_body()
    assert ds.camera == Camera.from_body(nom) and ds.true_camera.cx == true["cx"]
    assert isinstance(ds.lamps[0], Lamp) and ds.lamps[0].beacon is not None
    assert ds.name == "chen2024" and ds.building_id == "chen2024"
    assert set(ds.groups()) <= set(ds.paper["conditions"])
    assert condition_key({"height_m": 2.0}) == "height_m=2.0" and condition_key({}) == "all"
    np.testing.assert_allclose(f.position, [0.125, 0.125, 0.0])
    # measured centre = true ellipse centre (TRUE camera) + pixel noise
    t = f.truth["features"][0]
    err = np.subtract(o["center_px"], t["ellipse"]["center_px"])
    assert np.all(np.abs(err) < 5 * sj["nuisance"]["pixel_sigma_px"])
    # the features follow the true camera, not the nominal one
    pose = Pose(tuple(f.position), tuple(f.quaternion))
    lamp = ds.true_lamps[0]
    e_true = image_ellipse(lamp.position, lamp.normal, lamp.diameter_m, pose, ds.true_camera)
    e_nom = image_ellipse(lamp.position, lamp.normal, lamp.diameter_m, pose, ds.camera)
    np.testing.assert_allclose(t["ellipse"]["center_px"], e_true.center_px, atol=1e-9)
    assert np.hypot(*np.subtract(e_true.center_px, e_nom.center_px)) > 1.0


def test_frames_written_decode_and_do_not_change_the_numbers(tmp_path):
    simulate("cheng2024", tmp_path / "f", seed=1, frames=True, limit=3, jpeg_quality=85)
    simulate("cheng2024", tmp_path / "n", seed=1, frames=False, limit=3)
    with_frames, without = _lines(tmp_path / "f"), _lines(tmp_path / "n")
    for a, b in zip(with_frames, without, strict=True):
        assert a["file"] == f"frames/{a['frame_id']}.jpg" and b["file"] is None
        a["file"] = None
        assert a == b
    ds = load_dataset(tmp_path / "f")
    img = ds.frames[0].read_image()
    assert img.shape == (1080, 2046) and img.dtype == np.uint8
    u, v = ds.frames[0].truth["features"][0]["ellipse"]["center_px"]
    assert img[int(v) - 20 : int(v) + 20, int(u)].max() > 150  # the lamp is where truth says


def test_hou_has_rss_and_pd(tmp_path):
    simulate("hou2016", tmp_path, seed=2, frames=False)
    ds = load_dataset(tmp_path)
    by = ds.groups()
    assert set(by) == {"variant=centre", "variant=edge", "variant=wall"}
    assert all(len(v) == 25 for v in by.values())
    for f in ds:
        o = f.request["observations"][0]
        assert o["rss"] > 0 and "ellipse" not in o and f.meta["rss"] == o["rss"]
        feat = f.truth["features"][0]["rss"]
        assert feat["total"] > feat["los"] > 0  # NLoS on
        pd = f.truth["pd_position"]
        assert np.hypot(pd["x"] - f.position[0], pd["y"] - f.position[1]) == pytest.approx(0.10)
    assert ds.scenario["camera"]["photodiode"]["offset_m"] == {"x": 0.0, "y": 0.1, "z": 0.0}


def test_hou_rss_survey_interleaves_the_test_points_and_sees_the_reflections(tmp_path):
    simulate("hou2016", tmp_path, seed=2, frames=False)
    ds = load_dataset(tmp_path)
    survey = ds.scenario["rss_survey"]
    lamps = {lp["lamp_id"]: lp for lp in ds.scenario["true_lamps"]}
    assert {k: len(v) for k, v in survey.items()} == {
        "XML-centre": 25,
        "XML-edge": 20,
        "XML-wall": 15,
    }
    tests = np.array([[f.truth["receiver_center"][k] for k in "xyz"] for f in ds])
    for lamp_id, rows in survey.items():
        pts = np.array([[r["position"][k] for k in "xyz"] for r in rows])
        nearest = np.min(np.linalg.norm(pts[:, None, :] - tests[None, :, :], axis=2), axis=1)
        assert nearest.min() > 0.14  # midway between test points, never on one
        assert np.ptp(pts[:, 2]) == 0  # on the receivers' plane
        # Reflections add light: readings exceed the LoS-only model of the true lamp, on average
        # by more than the 2 % reading noise could.
        lamp = lamps[lamp_id]
        model = lamp["rss_model"]
        L = np.array([lamp["position"][k] for k in "xyz"])
        n = np.array(lamp["normal"], float)
        d = pts - L
        dist = np.linalg.norm(d, axis=1)
        cos_phi = (d @ n) / dist
        cos_psi = -d[:, 2] / dist
        los = model["c"] * cos_phi ** (2 * model["lambertian_order"]) * cos_psi**2 / dist**4
        excess = np.array([r["rss"] for r in rows]) / los
        assert np.mean(excess) > 1.03, (lamp_id, np.mean(excess))
    chen = tmp_path / "chen"
    simulate("chen2024", chen, seed=2, frames=False, limit=2)
    assert load_dataset(chen).scenario["rss_survey"] is None


def test_building_identifies_by_signal_and_has_partial_lamps(tmp_path):
    simulate("building", tmp_path, seed=5, frames=False, limit=80)
    ds = load_dataset(tmp_path)
    obs = [o for f in ds for o in f.request["observations"]]
    assert obs and all("signal" in o and "lamp_id" not in o for o in obs)
    assert {o["signal"]["scheme"] for o in obs} == {"pwm", "itf"}
    assert any(f.truth["partially_visible_lamps"] for f in ds)
    # a decoded PWM frequency carries the row-time error
    true, nom = ds.true_camera, ds.camera
    lamps = {lp.lamp_id: lp for lp in ds.true_lamps}
    for f in ds:
        for lid, o in zip(f.truth["visible_lamps"], f.request["observations"], strict=True):
            if o["signal"]["scheme"] == "pwm":
                f_true = lamps[lid].modulation.frequency_hz
                ratio = o["signal"]["frequency_hz"] / f_true
                assert ratio == pytest.approx(true.row_time_s / nom.row_time_s, abs=0.01)


def test_ideal_nuisance_gives_true_features(tmp_path):
    rng = np.random.default_rng(0)
    scen = build_scenario("cheng2024", rng)
    from dataclasses import replace

    generate_dataset(replace(scen, nuisance=Nuisance.ideal()), tmp_path, rng, frames=False, limit=4)
    sj = json.loads((tmp_path / "scenario.json").read_text())
    assert sj["camera"]["cx"] == sj["true_camera"]["cx"]
    for line in _lines(tmp_path):
        o, t = line["request"]["observations"][0], line["truth"]["features"][0]
        assert o["center_px"] == t["ellipse"]["center_px"]
        imu = line["request"]["orientation"]["euler_deg"]
        assert imu == pytest.approx(line["truth"]["euler_deg"])


def test_cli_simulate(tmp_path):
    from client.sim.cli import register

    app = typer.Typer()
    register(app)

    @app.callback()
    def _root() -> None:
        pass

    runner = CliRunner()
    out = tmp_path / "ds"
    res = runner.invoke(
        app,
        [
            "simulate",
            "hou2016",
            "--out",
            str(out),
            "--seed",
            "4",
            "--limit",
            "3",
            "--frames",
            "--jpeg-quality",
            "80",
        ],
    )
    assert res.exit_code == 0, res.output
    ds = load_dataset(out)
    assert len(ds) == 3 and ds.scenario["seed"] == 4
    assert cv2.imread(str(ds.frames[0].path), cv2.IMREAD_GRAYSCALE).shape == (960, 1280)
    again = runner.invoke(app, ["simulate", "hou2016", "--out", str(out), "--no-frames"])
    assert again.exit_code != 0  # refuses to overwrite without --force
    bad = runner.invoke(app, ["simulate", "nope", "--out", str(tmp_path / "x")])
    assert bad.exit_code != 0
