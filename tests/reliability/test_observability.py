"""Request ids, Prometheus metrics by route template, and metrics across several workers."""

from __future__ import annotations

import json
import os
import re
import socket
import subprocess
import sys
import time
from pathlib import Path

import httpx
import pytest

from tests.api.bodies import assert_problem, make_lab
from tests.reliability.helpers import app_client, locate_body, migrate

ROOT = Path(__file__).resolve().parents[2]
ADMIN = "obs-admin-key-abcdefghijklmnop-0123"


@pytest.fixture
def url(tmp_path: Path) -> str:
    u = f"sqlite:///{tmp_path / 'onelamp.sqlite3'}"
    migrate(u)
    return u


def _sample(text: str, name: str, **labels: str) -> float:
    total = 0.0
    for line in text.splitlines():
        if not line.startswith(name + "{") and not line.startswith(name + " "):
            continue
        if all(f'{k}="{v}"' in line for k, v in labels.items()):
            total += float(line.rsplit(" ", 1)[1])
    return total


def test_request_id_in_header_body_and_generated_when_absent(url: str) -> None:
    with app_client(url) as c:
        r = c.get("/v1/buildings/nope", headers={"X-Request-ID": "client-chosen-42"})
        body = assert_problem(r, 404)
        assert r.headers["X-Request-ID"] == body["request_id"] == "client-chosen-42"
        r = c.get("/v1/buildings/nope", headers={"X-Request-ID": "x" * 65})
        assert r.headers["X-Request-ID"] != "x" * 65
        assert len(r.headers["X-Request-ID"]) == 32
        r = c.get("/healthz")
        assert re.fullmatch(r"[0-9a-f]{32}", r.headers["X-Request-ID"])
        # A refusal before the app runs carries the same id in header and body.
        r = c.post(
            "/v1/buildings",
            content=b"{}",
            headers={
                "Content-Type": "application/json",
                "Content-Length": "99999999",
                "X-Request-ID": "big-1",
            },
        )
        assert assert_problem(r, 413)["request_id"] == "big-1" == r.headers["X-Request-ID"]
        make_lab(c)
        out = c.post("/v1/locate", json=locate_body(), headers={"X-Request-ID": "fix-7"}).json()
        assert out["request_id"] == "fix-7"


def test_metrics_by_route_template_fixes_and_no_fix(url: str) -> None:
    with app_client(url) as c:
        make_lab(c)
        before = c.get("/metrics").text
        for building in ("lab", "other-1", "other-2"):
            c.get(f"/v1/buildings/{building}")
        c.get("/v1/no/such/path/123")
        assert c.post("/v1/locate", json=locate_body()).status_code == 200
        assert c.post("/v1/locate", json=locate_body(algorithm="beacon-linear")).status_code == 422
        text = c.get("/metrics").text
        assert "/v1/buildings/lab" not in text and "other-1" not in text
        tmpl = {"route": "/v1/buildings/{building_id}", "method": "GET"}
        grown = _sample(text, "onelamp_http_requests_total", **tmpl) - _sample(
            before, "onelamp_http_requests_total", **tmpl
        )
        assert grown == 3
        assert _sample(text, "onelamp_http_requests_total", route="<unmatched>", status="404") >= 1
        assert _sample(text, "onelamp_http_request_duration_seconds_count", route="/v1/locate") >= 2
        assert _sample(text, "onelamp_fixes_total", algorithm="ellipse-pinhole") >= 1
        assert _sample(text, "onelamp_no_fix_total", path="features") >= 1
        assert _sample(text, "onelamp_locate_requests_total", outcome="insufficient-inputs") >= 1
        assert _sample(text, "onelamp_locate_requests_total", outcome="fix") >= 1
        assert "onelamp_decode_failures_total" in text


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.mark.e2e
@pytest.mark.slow
def test_metrics_and_json_logs_across_two_uvicorn_workers(tmp_path: Path) -> None:
    port = _free_port()
    env = {k: v for k, v in os.environ.items() if not k.startswith(("ONELAMP_", "PROMETHEUS_"))}
    env.update(
        {
            "ONELAMP_ADMIN_KEY": ADMIN,
            "ONELAMP_DATA_DIR": str(tmp_path),
            "PROMETHEUS_MULTIPROC_DIR": str(tmp_path / "metrics"),
        }
    )
    log_path = tmp_path / "server.log"
    with log_path.open("w") as log:
        proc = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "server",
                "serve",
                "--port",
                str(port),
                "--workers",
                "2",
                "--no-demo",
            ],
            cwd=ROOT,
            env=env,
            stdout=log,
            stderr=subprocess.STDOUT,
        )
    base = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + 60
        while True:
            assert proc.poll() is None, log_path.read_text()
            try:
                if httpx.get(f"{base}/readyz", timeout=1).status_code == 200:
                    break
            except httpx.TransportError:
                pass
            assert time.monotonic() < deadline, log_path.read_text()
            time.sleep(0.2)
        n = 60
        with httpx.Client(base_url=base, headers={"X-API-Key": ADMIN}) as c:
            for i in range(n):
                # A new connection each time, so both workers get some of them.
                r = httpx.get(
                    f"{base}/v1/ping", headers={"X-API-Key": ADMIN, "X-Request-ID": f"e2e-{i}"}
                )
                assert r.status_code == 200
            files = list((tmp_path / "metrics").glob("counter_*.db"))
            assert len(files) >= 2, "both workers should have written samples"
            for _ in range(3):  # whichever worker answers, it reports all of them
                text = c.get("/metrics").text
                assert _sample(text, "onelamp_http_requests_total", route="/v1/ping") == n
    finally:
        proc.terminate()
        proc.wait(timeout=20)
    lines = [ln for ln in log_path.read_text().splitlines() if ln.startswith("{")]
    records = [json.loads(ln) for ln in lines]
    access = [r for r in records if r.get("logger") == "onelamp.access"]
    assert {f"e2e-{i}" for i in range(n)} <= {r.get("request_id") for r in access}
    assert all(r["http"]["route"] in ("/v1/ping", "/readyz", "/metrics") for r in access)
    assert ADMIN not in log_path.read_text()
