"""Per-frame results, the resumable log, task planning and the report, without a server."""

from __future__ import annotations

import json
import math
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import httpx
import pytest

from client.errors import error_from_response
from client.evaluate.pipeline import build_tasks, plan_phases
from client.evaluate.records import (
    FrameResult,
    FrameTask,
    ResultsLog,
    load_results,
    result_from_error,
    result_from_response,
)
from client.evaluate.report import build_report, condition_key, groupings, render_markdown
from client.evaluate.setup import matches


def _task(frame_id: str = "000001", truth=(1.0, 2.0, 0.5), **kw: Any) -> FrameTask:
    base = {
        "frame_id": frame_id,
        "mode": "best",
        "algorithm": "all",
        "path": "features",
        "body": {},
        "truth": truth,
        "condition": {"height_m": 2.0},
    }
    base.update(kw)
    return FrameTask(**base)


def _at(x: float, y: float, z: float) -> dict[str, float]:
    return {"x": x, "y": y, "z": z}


def _problem(status: int, slug: str, **headers: str) -> Exception:
    body = {"type": f"/problems/{slug}", "title": slug, "status": status, "detail": "why"}
    response = httpx.Response(
        status,
        json=body,
        headers={"Content-Type": "application/problem+json", **headers},
        request=httpx.Request("POST", "http://x/v1/locate"),
    )
    return error_from_response(response)


def test_result_from_response_computes_errors_per_algorithm() -> None:
    response = {
        "position": _at(1.03, 2.04, 0.5),  # 3-4-5: 5 cm horizontal
        "accuracy": {"horizontal_m": 0.06},
        "algorithm": "conic-pose",
        "estimates": [
            {"algorithm": "conic-pose", "position": _at(1.03, 2.04, 0.5)},
            {"algorithm": "ellipse-pinhole", "position": _at(1.0, 2.0, 0.62)},  # 12 cm up
            # a second lamp's estimate by the same algorithm: the smaller radius wins
            {
                "algorithm": "rss-aoa",
                "position": _at(9.0, 9.0, 9.0),
                "accuracy": {"horizontal_m": 1.0},
            },
            {
                "algorithm": "rss-aoa",
                "position": _at(1.0, 2.01, 0.5),
                "accuracy": {"horizontal_m": 0.5},
            },
        ],
        "failed": [{"algorithm": "beacon-linear", "lamp_id": "L", "reason": "no calibration"}],
        "timing_ms": {"total": 12.5},
    }
    r = result_from_response(_task(), response, elapsed_ms=20.0)
    assert r.ok and r.server_ms == 12.5 and r.elapsed_ms == 20.0
    auto = r.estimate("auto")
    assert auto is not None and auto.chosen == "conic-pose"
    assert auto.error_h_m == pytest.approx(0.05) and auto.radius_m == 0.06
    pinhole = r.estimate("ellipse-pinhole")
    assert pinhole is not None
    assert pinhole.error_h_m == pytest.approx(0.0) and pinhole.error_3d_m == pytest.approx(0.12)
    assert math.isnan(pinhole.radius_m)  # no stated accuracy
    rss = r.estimate("rss-aoa")
    assert rss is not None and rss.error_h_m == pytest.approx(0.01)
    assert r.failed == (("beacon-linear", "no calibration"),)
    again = FrameResult.from_json(json.loads(json.dumps(r.to_json(), allow_nan=False)))
    assert again == r or again.to_json() == r.to_json()  # NaN != NaN: compare the JSON


def test_a_named_algorithm_reports_under_its_name_and_unknown_z_gives_no_3d_error() -> None:
    task = _task(algorithm="ellipse-pinhole", truth=(0.0, 0.0, math.nan))
    r = result_from_response(task, {"position": _at(0.0, 0.01, 0.3), "algorithm": "x"})
    assert [e.algorithm for e in r.estimates] == ["ellipse-pinhole"]
    assert r.estimates[0].error_h_m == pytest.approx(0.01)
    assert math.isnan(r.estimates[0].error_3d_m)


def test_result_from_error_keeps_the_problem_type_and_marks_transient_ones() -> None:
    from client.errors import TransportError

    final = result_from_error(_task(), _problem(422, "insufficient-inputs"))
    assert (final.ok, final.status, final.problem, final.transient) == (
        False,
        422,
        "insufficient-inputs",
        False,
    )
    assert final.detail == "why"
    busy = result_from_error(_task(), _problem(429, "rate-limited", **{"Retry-After": "60"}))
    assert busy.transient and busy.problem == "rate-limited"
    down = result_from_error(_task(), TransportError("refused"))
    assert down.transient and down.problem == "transport-error" and down.status is None


def test_results_log_resumes_skips_final_keys_and_survives_a_torn_line(tmp_path: Path) -> None:
    log = ResultsLog(tmp_path / "out" / "results.jsonl")
    ok = result_from_response(_task("a"), {"position": _at(1.0, 2.0, 0.5), "algorithm": "x"})
    flaky = result_from_error(_task("b"), _problem(503, "service-unavailable"))
    with log:
        log.append(ok)
        log.append(flaky)
    with log.path.open("a") as fh:
        fh.write('{"frame_id": "c", "mo')  # killed mid-line
    assert [r.frame_id for r in load_results(log.path)] == ["a", "b"]
    assert log.done() == {ok.key}  # b was transient: a resumed run sends it again
    retried = result_from_response(_task("b"), {"position": _at(1.0, 2.0, 0.5), "algorithm": "x"})
    log.append(retried)  # starts on a fresh line despite the torn one
    log.close()
    assert log.done() == {ok.key, retried.key}
    assert {r.frame_id: r.ok for r in log.results()} == {"a": True, "b": True}
    log.reset()
    assert not log.path.exists() and log.done() == set()


def _result(
    frame_id: str,
    condition: dict[str, Any],
    errors_cm: dict[str, float],
    *,
    mode: str = "best",
    radius_cm: float = 3.0,
) -> FrameResult:
    estimates = [
        {
            "algorithm": name,
            "position": _at(err / 100.0, 0.0, 0.0),
            "accuracy": {"horizontal_m": radius_cm / 100.0},
        }
        for name, err in errors_cm.items()
        if name != "auto"
    ]
    response = {
        "position": _at(errors_cm["auto"] / 100.0, 0.0, 0.0),
        "accuracy": {"horizontal_m": radius_cm / 100.0},
        "algorithm": "conic-pose",
        "estimates": estimates,
        "failed": [],
    }
    task = _task(frame_id, truth=(0.0, 0.0, 0.0), condition=condition, mode=mode)
    return result_from_response(task, response)


def test_report_groups_counts_failures_and_puts_the_paper_beside_ours() -> None:
    results = [
        _result("1", {"height_m": 2.0, "tilt_deg": 0}, {"auto": 1.0, "conic-pose": 1.0}),
        _result("2", {"height_m": 2.0, "tilt_deg": 15}, {"auto": 2.0, "conic-pose": 2.0}),
        _result("3", {"height_m": 1.5, "tilt_deg": 0}, {"auto": 4.0, "conic-pose": 4.0}),
        _result("4", {"height_m": 1.5, "tilt_deg": 15}, {"auto": 9.0}),  # conic-pose: none
        result_from_error(
            _task("5", condition={"height_m": 1.5, "tilt_deg": 0}), _problem(422, "no-fix")
        ),
    ]
    scenario = {
        "paper": {
            "reference": "Someone 2024",
            "algorithm": "conic-pose",
            "conditions": {"height_m=2.0": {"mean_cm": 1.17, "p90_cm": 2.21, "max_cm": 2.95}},
        }
    }
    report = build_report(results, scenario, meta={"dataset_name": "t"}, fixed_plane=True)
    assert report.paper_error == "horizontal"
    everything = report.row("auto", "best")
    assert (everything.stats.frames, everything.stats.fixes) == (5, 4)
    assert everything.stats.horizontal.mean_cm == pytest.approx(4.0)  # (1 + 2 + 4 + 9) / 4
    assert everything.stats.failures == {"no-fix": 1}
    assert everything.stats.coverage.fraction == pytest.approx(0.5)  # 1, 2 <= 3 cm; 4, 9 not
    conic = report.row("conic-pose", "best", "height_m=1.5")
    assert conic.stats.fixes == 1 and conic.stats.horizontal.max_cm == pytest.approx(4.0)
    assert conic.stats.failures == {"no-estimate": 1, "no-fix": 1}
    tall = report.row("conic-pose", "best", "height_m=2.0")
    assert tall.paper == {"mean_cm": 1.17, "p90_cm": 2.21, "max_cm": 2.95}
    assert tall.stats.horizontal.mean_cm == pytest.approx(1.5)
    combined = report.row("auto", "best", "height_m=1.5,tilt_deg=15")
    assert combined.grouping == ("height_m", "tilt_deg")
    assert combined.stats.horizontal.mean_cm == pytest.approx(9.0)
    assert report.problems == {"best": {"no-fix": 1}}
    markdown = render_markdown(report)
    assert "### height_m=2.0" in markdown and "paper mean (H)" in markdown
    assert "| `conic-pose` | best | 2 / 2 | 1.50 |" in markdown
    assert "| 1.17 | 2.21 | 2.95 |" in markdown
    json.dumps(report.to_json(), allow_nan=False)


def test_condition_keys_and_groupings_match_the_paper_spelling() -> None:
    assert condition_key({"height_m": 2.0, "tilt_deg": 15.0}, ["height_m"]) == "height_m=2.0"
    assert condition_key({"variant": "centre"}, []) == "all"
    assert groupings([{"height_m": 1, "tilt_deg": 0}, {"height_m": 2}]) == [
        (),
        ("height_m",),
        ("tilt_deg",),
        ("height_m", "tilt_deg"),
    ]


def _frame(frame_id: str, *, image: str | None = None, height: float | None = 0.0) -> Any:
    request = {"building_id": "b", "camera_id": "c", "observations": [{}], "algorithm": "auto"}
    request["receiver_height_m"] = height
    return SimpleNamespace(
        frame_id=frame_id,
        condition={"height_m": 2.0},
        truth={"position": {"x": 1.0, "y": 2.0, "z": 0.0}},
        request=request,
        path=None if image is None else Path(image),
        request_body=lambda: json.loads(json.dumps(request)),
        meta_body=lambda: {k: v for k, v in request.items() if k != "observations"},
    )


def test_build_tasks_sets_algorithm_and_mode_per_pass() -> None:
    frames = [_frame("1"), _frame("2", image="/x/2.jpg"), _frame("3")]
    plan = build_tasks(frames, modes=("paper", "best"), algorithm="all", limit=2)
    assert plan.frames == 2 and plan.fixed_plane
    assert [(t.frame_id, t.mode) for t in plan.tasks] == [
        ("1", "paper"),
        ("2", "paper"),
        ("1", "best"),
        ("2", "best"),
    ]
    assert plan.tasks[0].body["algorithm"] == "all" and plan.tasks[0].body["mode"] == "paper"
    assert plan.tasks[0].truth == (1.0, 2.0, 0.0)
    framed = build_tasks(frames, modes=("best",), path="frame")
    assert [t.frame_id for t in framed.tasks] == ["2"] and framed.no_input == ("1", "3")
    assert "observations" not in framed.tasks[0].body and framed.tasks[0].image == "/x/2.jpg"
    assert not build_tasks([_frame("1", height=None)], modes=("best",)).fixed_plane


def test_phases_post_each_planes_calibration_in_paper_mode_only() -> None:
    tasks = [
        _task(str(i), mode=mode, condition={"height_m": h})
        for mode in ("paper", "best")
        for i, h in enumerate((2.0, 1.5, 1.0))
    ]
    cal_2 = {"lamp_id": "L", "condition": {"height_m": 2.0}, "references": [2]}
    cal_15 = {"lamp_id": "L", "condition": {"height_m": 1.5}, "references": [15]}
    scenario = {"calibration": cal_2, "calibrations": [cal_2, cal_15]}
    phases = plan_phases(tasks, scenario, modes=("paper", "best"))
    assert [(p.mode, p.label, len(p.tasks)) for p in phases] == [
        ("paper", "height_m=2.0", 1),
        ("paper", "height_m=1.5", 1),
        ("paper", "once", 1),  # height 1.0 has no calibration of its own
        ("best", "once", 3),
    ]
    assert phases[1].calibration is cal_15
    as_is = plan_phases(tasks, scenario, modes=("paper", "best"), setup=False)
    assert [(p.label, p.calibration) for p in as_is] == [("as is", None), ("as is", None)]
    every = plan_phases(tasks, scenario, modes=("best",), policy="per-condition")
    assert [p.label for p in every] == ["height_m=2.0", "height_m=1.5", "once"]


def test_best_modes_first_phase_fits_the_rss_survey_and_paper_mode_never_does() -> None:
    tasks = [_task(str(i), mode=mode) for mode in ("paper", "best") for i in range(2)]
    survey = {"rss_survey": {"L": [{"position": {"x": 0, "y": 0, "z": 0}, "rss": 1.0}]}}
    phases = plan_phases(tasks, survey, modes=("paper", "best"))
    assert [(p.mode, p.fit_rss_survey) for p in phases] == [("paper", False), ("best", True)]
    assert not any(
        p.fit_rss_survey for p in plan_phases(tasks, survey, modes=("paper", "best"), setup=False)
    )
    assert not any(p.fit_rss_survey for p in plan_phases(tasks, {}, modes=("paper", "best")))
    cal = {"lamp_id": "L", "condition": {"height_m": 2.0}, "references": [2]}
    both = {**survey, "calibration": cal, "calibrations": [cal]}
    flagged = [
        p.fit_rss_survey for p in plan_phases(tasks, both, modes=("best",), policy="per-condition")
    ]
    assert flagged[0] and not any(flagged[1:])


def test_setup_compares_what_the_scenario_says_with_tolerance() -> None:
    stored = {"lamp_id": "L", "normal": [0.0, 0.0, -1.0000000000001], "version": 3, "x": None}
    assert matches({"lamp_id": "L", "normal": [0, 0, -1], "x": None}, stored)
    assert not matches({"lamp_id": "L", "normal": [0, 0.1, -1]}, stored)
    assert not matches({"beacon": {"diameter_m": 0.01}}, stored)
    assert not matches({"flag": True}, {"flag": 1})
