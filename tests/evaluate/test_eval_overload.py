"""The frame evaluation does not overload the server: its default concurrency is the server's
frame pool (``GET /v1/ping``'s ``cpu_pools``), and the retries the clients had to make (503
overloaded, 429, connect errors) are counted and reported.

A fake server behind ``httpx.MockTransport`` answers; no network.
"""

from __future__ import annotations

import asyncio
import json
import threading
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import httpx
import pytest
from eval_helpers import write_pinhole_dataset
from typer.testing import CliRunner

from client import AsyncOneLampClient, OneLampClient
from client.evaluate import pipeline
from client.evaluate.pipeline import EvalConfig, evaluate
from client.evaluate.runner import (
    DEFAULT_CONCURRENCY,
    DEFAULT_FRAME_POOL,
    ClientSpec,
    RunSummary,
    auto_concurrency,
)

BASE = "http://onelamp.test"
Handler = Callable[[httpx.Request], httpx.Response]


def _problem(status: int, slug: str) -> httpx.Response:
    return httpx.Response(
        status,
        json={"type": f"/problems/{slug}", "title": slug, "status": status, "detail": slug},
        headers={"Content-Type": "application/problem+json", "Retry-After": "0"},
    )


def _ping(pools: dict[str, int] | None) -> Handler:
    def handler(request: httpx.Request) -> httpx.Response:
        if pools is None:
            return _problem(403, "forbidden")
        return httpx.Response(200, json={"status": "ok", "key_id": "k", "cpu_pools": pools})

    return handler


@pytest.mark.parametrize(
    ("pools", "path", "expected"),
    [
        ({"locate": 4, "frame": 3}, "frame", 3),
        (None, "frame", DEFAULT_FRAME_POOL),  # a key without the locate scope, an old server
        ({"locate": 4}, "frame", DEFAULT_FRAME_POOL),
        ({"locate": 4, "frame": 3}, "features", DEFAULT_CONCURRENCY),
    ],
)
def test_default_concurrency_follows_the_servers_frame_pool(
    pools: dict[str, int] | None, path: str, expected: int
) -> None:
    with OneLampClient(BASE, "k", transport=httpx.MockTransport(_ping(pools))) as client:
        assert auto_concurrency(client, path) == expected


def test_clients_count_their_retries_by_reason() -> None:
    attempts = {"n": 0}

    def handler(request: httpx.Request) -> httpx.Response:
        attempts["n"] += 1
        if attempts["n"] <= 2:
            return _problem(503, "overloaded")
        if attempts["n"] == 3:
            return _problem(429, "rate-limited")
        return httpx.Response(200, json={"status": "ok"})

    async def no_sleep(_: float) -> None:
        return None

    async def main() -> Any:
        async with AsyncOneLampClient(
            BASE, "k", transport=httpx.MockTransport(handler), sleep=no_sleep, max_retries=5
        ) as client:
            await client.request_json("GET", "/v1/ping")
            return client.retries

    assert dict(asyncio.run(main())) == {"503 overloaded": 2, "429 rate-limited": 1}


@dataclass(frozen=True)
class FakeSpec(ClientSpec):
    """A ClientSpec whose clients talk to ``handler`` instead of the network."""

    handler: Handler | None = None

    def sync(self) -> OneLampClient:
        return OneLampClient(self.base_url, self.api_key, transport=httpx.MockTransport(self._h))

    def async_client(self) -> AsyncOneLampClient:
        async def no_sleep(_: float) -> None:
            return None

        return AsyncOneLampClient(
            self.base_url,
            self.api_key,
            transport=httpx.MockTransport(self._h),
            sleep=no_sleep,
            max_retries=self.max_retries,
        )

    def _h(self, request: httpx.Request) -> httpx.Response:
        assert self.handler is not None
        return self.handler(request)


class FrameServer:
    """Answers the frame path with a pool of ``pool`` frames: past it, 503 overloaded."""

    def __init__(self, pool: int) -> None:
        self.pool = pool
        self.in_flight = 0
        self.overloaded = 0
        self.lock = threading.Lock()

    def __call__(self, request: httpx.Request) -> httpx.Response:
        if request.url.path == "/v1/ping":
            return _ping({"locate": 4, "frame": self.pool})(request)
        # The frame-route probe sends no upload (neither a multipart body nor an image body).
        upload = request.content.startswith(b"--") or request.headers.get(
            "content-type", ""
        ).startswith("image/")
        if not upload:
            return _problem(422, "validation-error")
        with self.lock:
            if self.in_flight >= self.pool:
                self.overloaded += 1
                return _problem(503, "overloaded")
            self.in_flight += 1
        try:
            return httpx.Response(
                200,
                json={
                    "position": {"x": 0.0, "y": 0.0, "z": 0.0},
                    "accuracy": {"horizontal_m": 0.02},
                    "algorithm": "conic-pose",
                    "estimates": [],
                },
            )
        finally:
            with self.lock:
                self.in_flight -= 1


def test_frame_evaluation_reports_the_retries_it_needed(tmp_path: Path) -> None:
    data = write_pinhole_dataset(tmp_path / "set", building_id="pinhole", images=True)
    server = FrameServer(pool=2)
    spec = FakeSpec(BASE, "k", handler=server)
    config = EvalConfig(
        dataset=data.root, client=spec, path="frame", modes=("best",), figures=False
    )
    seen: list[int] = []
    outcome = evaluate(config, on_plan=lambda todo, done, concurrency: seen.append(concurrency))
    assert seen == [2]  # the server's frame pool
    assert outcome.summary.sent == 18 and outcome.summary.retries == {}
    # A mock answers each request at once, so nothing overlaps: force the overload. Each of
    # the two frames is tried twice (max_retries 1), fails, and both retries are reported.
    server.pool = 0
    refused = evaluate(
        EvalConfig(
            dataset=data.root,
            client=FakeSpec(BASE, "k", handler=server, max_retries=1),
            path="frame",
            modes=("best",),
            figures=False,
            restart=True,
            limit=2,
        )
    )
    assert refused.summary.failed == 2
    assert refused.summary.retries == {"503 overloaded": 2}


def test_eval_prints_the_retries_and_what_to_do(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from client.cli import app

    data = write_pinhole_dataset(tmp_path / "set", building_id="pinhole")
    real = pipeline.evaluate

    def with_retries(config: EvalConfig, **kwargs: Any) -> Any:
        spec = FakeSpec(config.client.base_url, "k", handler=_flaky_locate())
        outcome = real(EvalConfig(**{**config.__dict__, "client": spec}), **kwargs)
        assert outcome.summary.retries == {"503 overloaded": 3}
        return outcome

    monkeypatch.setattr(pipeline, "evaluate", with_retries)
    result = CliRunner().invoke(
        app,
        ["--server", BASE, "--key", "k", "eval", str(data.root), "--no-progress", "--no-figures"],
    )
    assert result.exit_code == 0, result.output
    said = " ".join(result.output.split())  # rich wraps long lines
    assert "retried 3 requests (3 × 503 overloaded); lower --concurrency" in said
    assert "requests to send (concurrency 8)" in said  # the feature path's default


def _flaky_locate() -> Handler:
    """Answers /v1/locate, but refuses the 2nd to 4th request (after the preflight's) 503."""
    seen = {"n": 0}
    lock = threading.Lock()

    def handler(request: httpx.Request) -> httpx.Response:
        if request.url.path != "/v1/locate":
            return _ping({"locate": 4, "frame": 2})(request)
        body = json.loads(request.content)
        with lock:
            seen["n"] += 1
            if 2 <= seen["n"] <= 4:
                return _problem(503, "overloaded")
        return httpx.Response(
            200,
            json={
                "position": {"x": 0.0, "y": 0.0, "z": body.get("receiver_height_m") or 0.0},
                "accuracy": {"horizontal_m": 0.02},
                "algorithm": "ellipse-pinhole",
                "estimates": [],
            },
        )

    return handler


def test_run_summary_json_has_the_retries() -> None:
    summary = RunSummary(1, 0, 1, 0, 1.0, retries={"503 overloaded": 2})
    assert summary.to_json()["retries"] == {"503 overloaded": 2}
