"""Evaluation reports published for a building: what is kept, the limits, the scope, and that
a report written by the evaluator's own code goes through unchanged."""

from __future__ import annotations

import json
from typing import Any

from fastapi.testclient import TestClient

from server.app import create_app
from server.settings import Settings
from tests.api.bodies import BUILDING, assert_problem
from tests.conftest import ADMIN_KEY

BASE = "/v1/buildings/lab/reports"


def _evaluated(frames: int = 6) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """report.json and results.jsonl's lines, from client/evaluate's own records and report."""
    from client.evaluate.records import EstimateResult, FrameResult
    from client.evaluate.report import build_report

    results = []
    for i in range(frames):
        t = (0.1 * i, 0.2, 1.0)
        est = tuple(
            EstimateResult(name, (t[0] + k * 0.01, t[1], 1.0), 0.05, k * 0.01, k * 0.01)
            for name, k in (("auto", 1), ("conic-pose", 3))
        )
        results.append(FrameResult(f"f{i}", "best", "all", "features", {}, t, True, estimates=est))
    report = build_report(results, meta={"dataset_name": "two-rooms"}).to_json()
    return report, [r.to_json() for r in results]


def test_publish_list_read_and_delete(client: TestClient) -> None:
    assert client.post("/v1/buildings", json=BUILDING).status_code == 201
    report, results = _evaluated()
    r = client.post(BASE, json={"report": report, "results": results})
    assert r.status_code == 201, r.text
    out = r.json()
    assert out["name"] == out["dataset"] == "two-rooms"
    assert (out["row_count"], out["result_count"]) == (len(report["rows"]), 6)
    assert out["modes"] == ["best"] and out["algorithms"][:2] == ["auto", "conic-pose"]
    assert r.headers["Location"] == f"{BASE}/{out['report_id']}"

    full = client.get(r.headers["Location"])
    assert full.status_code == 200 and full.headers["content-type"] == "application/json"
    body = full.json()
    assert body["bytes"] == len(full.content) == out["bytes"]
    # report.json is kept as written (a round trip through JSON, NaN already null).
    assert body["report"] == json.loads(json.dumps(report))
    # Of each result, the truth and every estimate's error; the rest of the line is dropped.
    first = body["results"][0]
    assert first["truth"] == results[0]["truth"] and "condition" not in first
    assert [e["error_h_m"] for e in first["estimates"]] == [
        e["error_h_m"] for e in results[0]["estimates"]
    ]

    second = client.post(BASE, json={"name": "after re-survey", "report": report}).json()
    listed = client.get(BASE).json()
    assert listed["total"] == 2
    assert [i["report_id"] for i in listed["items"]] == [second["report_id"], out["report_id"]]

    assert client.delete(f"{BASE}/{out['report_id']}").status_code == 204
    assert_problem(client.get(f"{BASE}/{out['report_id']}"), 404)
    assert_problem(client.delete(f"{BASE}/{out['report_id']}"), 404)
    assert client.get(BASE).json()["total"] == 1


def test_bad_reports_are_problems(client: TestClient) -> None:
    assert_problem(client.post(BASE, json={"report": {"rows": []}}), 404)  # no building
    assert client.post("/v1/buildings", json=BUILDING).status_code == 201
    assert_problem(client.post(BASE, json={"report": {"meta": {}}}), 422)  # no rows
    assert_problem(client.post(BASE, json={"report": {"rows": "x"}}), 422)
    assert_problem(client.post(BASE, json={"report": {"rows": []}, "extra": 1}), 422)
    report, results = _evaluated(1)
    results[0]["truth"] = [1e9, 0, 0]
    assert_problem(client.post(BASE, json={"report": report, "results": results}), 422)
    results[0]["truth"] = "here"
    assert_problem(client.post(BASE, json={"report": report, "results": results}), 422)
    bad = client.post(BASE, content=b"{not json", headers={"Content-Type": "application/json"})
    assert_problem(bad, 422)
    text = client.post(BASE, content=b"{}", headers={"Content-Type": "text/plain"})
    assert_problem(text, 415)
    assert client.get(BASE).json()["total"] == 0


def test_size_and_count_limits(database_url: str) -> None:
    settings = Settings(
        database_url=database_url,
        admin_key=ADMIN_KEY,
        seed_demo=False,
        max_report_bytes=30_000,
        max_reports_per_building=2,
    )
    with TestClient(create_app(settings), raise_server_exceptions=False) as client:
        client.headers["X-API-Key"] = ADMIN_KEY
        assert client.post("/v1/buildings", json=BUILDING).status_code == 201
        report, results = _evaluated(200)
        # Refused from its Content-Length, before the body is read.
        assert_problem(client.post(BASE, json={"report": report, "results": results}), 413)
        # Small enough a body, but the report's own text makes it large once stored.
        big = {"rows": [], "meta": {"notes": "x" * 29_700}}
        assert_problem(client.post(BASE, json={"report": big, "name": "y" * 200}), 413)
        small, few = _evaluated(2)
        for _ in range(2):
            assert client.post(BASE, json={"report": small, "results": few}).status_code == 201
        assert_problem(client.post(BASE, json={"report": small}), 409)
        assert client.get(BASE).json()["total"] == 2


def test_reports_need_the_survey_scope_and_go_with_their_building(client: TestClient) -> None:
    assert client.post("/v1/buildings", json=BUILDING).status_code == 201
    report, _ = _evaluated(1)
    rid = client.post(BASE, json={"report": report}).json()["report_id"]
    secret = client.post("/v1/keys", json={"name": "phone", "scopes": ["locate"]}).json()["secret"]
    phone = {"X-API-Key": secret}
    assert_problem(client.post(BASE, json={"report": report}, headers=phone), 403)
    assert_problem(client.get(BASE, headers=phone), 403)
    assert_problem(client.get(f"{BASE}/{rid}", headers=phone), 403)
    tag = client.get("/v1/buildings/lab").headers["ETag"]
    assert client.delete("/v1/buildings/lab", headers={"If-Match": tag}).status_code == 204
    assert client.post("/v1/buildings", json=BUILDING).status_code == 201
    assert_problem(client.get(f"{BASE}/{rid}"), 404)
    assert client.get(BASE).json()["total"] == 0
