"""End to end: data set -> ``onelamp eval`` -> uvicorn on loopback -> report.json / report.md.

The hand-built pinhole set has errors known in closed form (see conftest); the simulator's
``chen2024`` scenario (a few frames, no images) checks the report against numbers recomputed
here from ``results.jsonl``, independently of the evaluator's statistics code.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import httpx
import numpy as np
import pytest
from eval_helpers import ADMIN_KEY, FX, write_pinhole_dataset
from typer.testing import CliRunner

from client import OneLampClient
from client.cli import app
from client.evaluate.records import load_results
from client.evaluate.setup import setup_scenario

pytestmark = pytest.mark.e2e


def _eval(server_url: str, dataset: Path, *args: str) -> Any:
    argv = ["--server", server_url, "--key", ADMIN_KEY, "eval", str(dataset), "--no-progress"]
    result = CliRunner().invoke(app, [*argv, *args])
    return result


def _report(out: Path) -> dict[str, Any]:
    return json.loads((out / "report.json").read_text())


def _row(report: dict[str, Any], algorithm: str, mode: str, group: str = "all") -> dict[str, Any]:
    return next(
        r
        for r in report["rows"]
        if r["algorithm"] == algorithm and r["mode"] == mode and r["group"] == group
    )


def test_client_cli_registers_the_eval_command() -> None:
    assert "eval" in [command.name for command in app.registered_commands]


def test_noise_free_level_poses_are_exact_and_pixel_noise_gives_the_closed_form(
    server_url: str, tmp_path: Path
) -> None:
    exact = write_pinhole_dataset(tmp_path / "exact", building_id="pinhole-exact")
    result = _eval(server_url, exact.root, "--setup", "--no-figures")
    assert result.exit_code == 0, result.output
    report = _report(exact.root / "eval")
    for algorithm, mode in (
        ("ellipse-pinhole", "paper"),
        ("ellipse-pinhole", "best"),
        ("conic-pose", "best"),
        ("auto", "best"),
    ):
        row = _row(report, algorithm, mode)
        assert row["fixes"] == row["frames"] == 18
        assert row["horizontal"]["max_cm"] < 0.1 and row["spatial_3d"]["max_cm"] < 0.1  # < 1 mm

    noisy = write_pinhole_dataset(
        tmp_path / "noisy", building_id="pinhole-noisy", centre_noise_px=1.0, seed=5
    )
    result = _eval(server_url, noisy.root, "--setup", "--no-figures", "--mode", "paper")
    assert result.exit_code == 0, result.output
    expected = {fid: h / FX * n for fid, (h, n) in noisy.centre_noise_px.items()}
    # The service answers positions to 0.1 mm: the closed form holds to that.
    for r in load_results(noisy.root / "eval" / "results.jsonl"):
        estimate = r.estimate("ellipse-pinhole")
        assert estimate is not None
        assert estimate.error_h_m == pytest.approx(expected[r.frame_id], abs=1e-4)
    report = _report(noisy.root / "eval")
    tall = [v for fid, v in expected.items() if noisy.centre_noise_px[fid][0] == 2.0]
    row = _row(report, "ellipse-pinhole", "paper", "height_m=2.0")
    assert row["horizontal"]["mean_cm"] == pytest.approx(100 * np.mean(tall), abs=0.01)
    assert row["horizontal"]["p90_cm"] == pytest.approx(100 * np.percentile(tall, 90), abs=0.01)
    assert row["horizontal"]["max_cm"] == pytest.approx(100 * max(tall), abs=0.01)
    assert row["paper"] == {"mean_cm": 0.25, "p90_cm": 0.5, "max_cm": 0.75}
    markdown = (noisy.root / "eval" / "report.md").read_text()
    assert "paper mean (3-D)" in markdown  # no receiver height given: 3-D is compared


def _independent(results: list[Any], algorithm: str, mode: str) -> dict[str, float]:
    errors, radii = [], []
    for r in results:
        if r.mode != mode:
            continue
        e = r.estimate(algorithm)
        if e is not None:
            errors.append(e.error_h_m * 100)
            radii.append(e.radius_m * 100)
    a, rad = np.asarray(errors), np.asarray(radii)
    return {
        "n": a.size,
        "mean_cm": a.mean(),
        "median_cm": np.median(a),
        "p90_cm": np.percentile(a, 90),
        "p95_cm": np.percentile(a, 95),
        "max_cm": a.max(),
        "coverage": float(np.mean(a <= rad)),
    }


def test_chen2024_scenario_setup_eval_report_and_figures(server_url: str, tmp_path: Path) -> None:
    from client.sim.dataset import simulate

    dataset = tmp_path / "chen2024"
    simulate("chen2024", dataset, seed=7, frames=False, limit=10)
    result = _eval(server_url, dataset, "--setup", "--mode", "both", "--concurrency", "4")
    assert result.exit_code == 0, result.output
    out = dataset / "eval"
    report = _report(out)
    results = load_results(out / "results.jsonl")
    assert len(results) == 20  # 10 frames x 2 modes
    for algorithm, mode in (("beacon-linear", "paper"), ("conic-pose", "best"), ("auto", "best")):
        row = _row(report, algorithm, mode)
        ours = _independent(results, algorithm, mode)
        assert row["fixes"] == ours["n"] == 10
        for name in ("mean_cm", "median_cm", "p90_cm", "p95_cm", "max_cm"):
            assert row["horizontal"][name] == pytest.approx(ours[name], rel=1e-9)
        assert row["coverage_95"]["fraction"] == pytest.approx(ours["coverage"])
    # Plausible for the paper's own method at 2 m (the paper: 1.17 cm mean, 2.95 cm max).
    chen = _row(report, "beacon-linear", "paper", "height_m=2.0")
    assert 0.05 < chen["horizontal"]["mean_cm"] < 5.0
    assert chen["paper"]["mean_cm"] == 1.17 and report["paper_error"] == "horizontal"
    assert report["meta"]["calibration"]["paper"].startswith("per condition")
    markdown = (out / "report.md").read_text()
    assert "Chen et al., IEEE Access 2024" in markdown and "| 1.17 | 2.21 | 2.95 |" in markdown
    for name in ("cdf.png", "heatmap_beacon-linear_paper.png", "scatter_conic-pose_best.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name

    # Set-up again: everything already says what the scenario says, so it is reused.
    scenario = json.loads((dataset / "scenario.json").read_text())
    with OneLampClient(server_url, ADMIN_KEY) as client:
        again = setup_scenario(client, scenario)
    assert {a.kind: a.action for a in again.actions if a.kind != "calibration"} == {
        "building": "reused",
        "level": "reused",
        "lamp": "reused",
        "camera": "reused",
    }


def test_hou2016_best_mode_fits_the_rss_survey_and_beats_the_paper(
    server_url: str, tmp_path: Path
) -> None:
    # Seed 7, all 75 poses. Paper mode: Hou's method with the paper's c and m, biased short by
    # the room's reflections; best mode: the same solver after the installer's survey fit.
    from client.sim.dataset import simulate

    dataset = tmp_path / "hou2016"
    simulate("hou2016", dataset, seed=7, frames=False)
    result = _eval(server_url, dataset, "--setup", "--mode", "both", "--no-figures")
    assert result.exit_code == 0, result.output
    report = _report(dataset / "eval")
    assert report["meta"]["rss_models"]["best"].startswith("fitted on the server")
    for variant in ("centre", "edge", "wall"):
        paper = _row(report, "rss-aoa", "paper", f"variant={variant}")
        best = _row(report, "rss-aoa", "best", f"variant={variant}")
        assert paper["fixes"] == best["fixes"] == 25
        mean = {m: r["spatial_3d"]["mean_cm"] for m, r in (("paper", paper), ("best", best))}
        # better than our reproduction of the paper's method, and than the paper's own figure
        assert mean["best"] < 0.8 * mean["paper"], (variant, mean)
        assert mean["best"] < 0.5 * paper["paper"]["mean_cm"], (variant, mean)
    # The next set-up restores the scenario's (the paper's) models on the lamps.
    scenario = json.loads((dataset / "scenario.json").read_text())
    with OneLampClient(server_url, ADMIN_KEY) as client:
        again = setup_scenario(client, scenario)
    assert {a.action for a in again.actions if a.kind == "lamp"} == {"replaced"}


def test_an_interrupted_run_resumes_where_it_stopped(server_url: str, tmp_path: Path) -> None:
    data = write_pinhole_dataset(tmp_path / "resume", building_id="pinhole-resume")
    first = _eval(server_url, data.root, "--setup", "--mode", "best", "--limit", "5")
    assert first.exit_code == 0, first.output
    assert "sent 5 " in first.output
    second = _eval(server_url, data.root, "--mode", "best", "--no-figures")
    assert second.exit_code == 0, second.output
    assert "sent 13 (13 ok, 0 failed)" in second.output and "skipped 5" in second.output
    lines = (data.root / "eval" / "results.jsonl").read_text().splitlines()
    ids = [json.loads(line)["frame_id"] for line in lines]
    assert len(ids) == len(set(ids)) == 18
    assert _report(data.root / "eval")["meta"]["last_run"]["skipped"] == 5


def _errors(out: Path) -> dict[tuple[str, str], float]:
    return {
        (r.frame_id, e.algorithm): e.error_h_m
        for r in load_results(out / "results.jsonl")
        for e in r.estimates
    }


def test_offline_executors_give_the_same_numbers(server_url: str, tmp_path: Path) -> None:
    data = write_pinhole_dataset(
        tmp_path / "offline", building_id="pinhole-offline", centre_noise_px=0.5, seed=9
    )
    common = ("--mode", "best", "--no-figures")
    runs = {
        "async": ("--setup",),
        "thread": ("--executor", "thread", "--workers", "2", "--shard-size", "4"),
        "process": ("--executor", "process", "--workers", "2", "--shard-size", "5"),
    }
    for name, extra in runs.items():
        result = _eval(server_url, data.root, *common, "--out", str(tmp_path / name), *extra)
        assert result.exit_code == 0, result.output
    reference = _errors(tmp_path / "async")
    assert len(reference) == 18 * 3  # auto, conic-pose, ellipse-pinhole
    for name in ("thread", "process"):
        assert _errors(tmp_path / name) == pytest.approx(reference, abs=1e-12)


def test_frame_path_says_when_the_server_has_no_frame_route(
    server_url: str, tmp_path: Path
) -> None:
    data = write_pinhole_dataset(tmp_path / "frames", building_id="pinhole-frames", images=True)
    result = _eval(server_url, data.root, "--setup", "--path", "frame", "--no-figures")
    route = httpx.post(f"{server_url}/v1/locate/frame", headers={"X-API-Key": ADMIN_KEY})
    if route.status_code == 404:
        assert result.exit_code == 1
        assert "does not implement the frame path" in result.output
        assert not (data.root / "eval" / "results.jsonl").exists()
    else:  # the route exists now: blank images must come back as problems, not crashes
        assert result.exit_code == 0, result.output
        report = _report(data.root / "eval")
        assert sum(sum(p.values()) for p in report["problems"].values()) > 0
        assert not math.isnan(report["meta"]["frames"])


def test_eval_publishes_its_report_for_the_building_s_console(
    server_url: str, tmp_path: Path
) -> None:
    exact = write_pinhole_dataset(tmp_path / "pub", building_id="pinhole-pub")
    result = _eval(
        server_url,
        exact.root,
        "--setup",
        "--no-figures",
        "--mode",
        "paper",
        "--publish",
        "pinhole-pub",
        "--publish-name",
        "first walk",
    )
    assert result.exit_code == 0, result.output
    assert "published report" in result.output
    with OneLampClient(server_url, ADMIN_KEY) as client:
        listed = client.request_json("GET", "/v1/buildings/pinhole-pub/reports")
        assert listed["total"] == 1 and listed["items"][0]["name"] == "first walk"
        rid = listed["items"][0]["report_id"]
        stored = client.request_json("GET", f"/v1/buildings/pinhole-pub/reports/{rid}")
    assert stored["report"] == _report(exact.root / "eval")
    local = load_results(exact.root / "eval" / "results.jsonl")
    assert stored["result_count"] == len(local) == len(stored["results"])
    by_id = {r["frame_id"]: r for r in stored["results"]}
    for r in local:
        e = r.estimate("ellipse-pinhole")
        assert e is not None
        sent = next(x for x in by_id[r.frame_id]["estimates"] if x["algorithm"] == e.algorithm)
        assert sent["error_h_m"] == pytest.approx(e.error_h_m)
    # Publishing again from the files alone (nothing re-sent), to an unknown building: a
    # clear error, not a traceback.
    again = _eval(server_url, exact.root, "--report-only", "--no-figures", "--publish", "nowhere")
    assert again.exit_code == 1 and "Traceback" not in again.output
