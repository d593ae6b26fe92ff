"""Sending: bounded concurrency, retries, problem answers, the frame-route check, executors.

A fake server behind ``httpx.MockTransport`` answers; no network.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import importlib.util
import json
import pickle
import threading
from pathlib import Path

import httpx
import pytest

from client import AsyncOneLampClient, OneLampClient
from client.evaluate.records import FrameResult, FrameTask, ResultsLog, load_results
from client.evaluate.runner import (
    ClientSpec,
    EvaluationError,
    FrameRouteMissingError,
    Shard,
    check_frame_route,
    check_frame_route_async,
    make_executor,
    preflight,
    run_async,
    run_with_executor,
    send_sync,
    shards,
    validate_executor,
)
from tests.support.answers import locate_answer

BASE = "http://onelamp.test"


def _tasks(n: int) -> list[FrameTask]:
    return [
        FrameTask(
            frame_id=f"{i:06d}",
            mode="best",
            algorithm="all",
            path="features",
            body={"building_id": "b", "frame": i, "observations": [{"lamp_id": "L"}]},
            truth=(float(i), 0.0, 0.0),
            condition={"height_m": 2.0},
        )
        for i in range(n)
    ]


def _answer(request: httpx.Request) -> httpx.Response:
    """A fix 1 cm east of the truth (x = frame number), stated radius 2 cm."""
    i = json.loads(request.content)["frame"]
    return httpx.Response(
        200,
        json={
            "position": {"x": i + 0.01, "y": 0.0, "z": 0.0},
            "accuracy": {"horizontal_m": 0.02},
            "algorithm": "conic-pose",
            "estimates": [],
        },
    )


def _problem(status: int, slug: str, headers: dict[str, str] | None = None) -> httpx.Response:
    return httpx.Response(
        status,
        json={"type": f"/problems/{slug}", "title": slug, "status": status, "detail": slug},
        headers={"Content-Type": "application/problem+json", **(headers or {})},
    )


async def _no_sleep(_: float) -> None:
    return None


def test_run_async_keeps_at_most_concurrency_requests_in_flight(tmp_path: Path) -> None:
    in_flight = 0
    peak = 0

    async def handler(request: httpx.Request) -> httpx.Response:
        nonlocal in_flight, peak
        in_flight += 1
        peak = max(peak, in_flight)
        await asyncio.sleep(0.005)
        in_flight -= 1
        return _answer(request)

    seen: list[FrameResult] = []

    async def main() -> int:
        async with AsyncOneLampClient(BASE, transport=httpx.MockTransport(handler)) as client:
            log = ResultsLog(tmp_path / "results.jsonl")
            with log:
                return await run_async(
                    _tasks(40), client, log, concurrency=3, on_result=seen.append
                )

    assert asyncio.run(main()) == 40
    assert peak == 3
    results = load_results(tmp_path / "results.jsonl")
    assert sorted(r.frame_id for r in results) == [f"{i:06d}" for i in range(40)]
    assert len(seen) == 40
    assert all(r.ok and r.estimate("auto").error_h_m == pytest.approx(0.01) for r in results)


def test_429_and_503_are_retried_and_problems_are_recorded(tmp_path: Path) -> None:
    spec = ClientSpec(BASE, "k")
    with spec.sync() as sync_client:
        assert sync_client.retry_policy.max_retries >= 3  # retries are on
    assert spec.max_retries >= 3
    calls: dict[int, int] = {}

    def handler(request: httpx.Request) -> httpx.Response:
        i = json.loads(request.content)["frame"]
        calls[i] = calls.get(i, 0) + 1
        if i == 0 and calls[i] == 1:
            return _problem(429, "rate-limited", {"Retry-After": "0"})
        if i == 1 and calls[i] <= 2:
            return _problem(503, "service-unavailable", {"Retry-After": "0"})
        if i == 2:
            return _problem(422, "insufficient-inputs")
        return _answer(request)

    async def main() -> None:
        client = AsyncOneLampClient(
            BASE,
            transport=httpx.MockTransport(handler),
            sleep=_no_sleep,
            max_retries=spec.max_retries,
        )
        async with client:
            with ResultsLog(tmp_path / "r.jsonl") as log:
                await run_async(_tasks(3), client, log, concurrency=2)

    asyncio.run(main())
    by_id = {r.frame_id: r for r in load_results(tmp_path / "r.jsonl")}
    assert by_id["000000"].ok and calls[0] == 2
    assert by_id["000001"].ok and calls[1] == 3
    failed = by_id["000002"]
    assert (failed.ok, failed.status, failed.problem, failed.transient) == (
        False,
        422,
        "insufficient-inputs",
        False,
    )
    assert calls[2] == 1  # a 422 is final: not retried


def test_a_frame_without_observations_is_recorded_not_sent() -> None:
    sent: list[httpx.Request] = []

    def handler(request: httpx.Request) -> httpx.Response:
        sent.append(request)
        return _answer(request)

    empty = FrameTask("000009", "best", "all", "features", {"observations": []}, (0, 0, 0))
    with OneLampClient(BASE, transport=httpx.MockTransport(handler)) as client:
        result = send_sync(client, empty)
    assert not sent
    assert (result.ok, result.problem, result.transient) == (False, "no-observations", False)


def test_a_missing_frame_route_is_reported_clearly() -> None:
    def missing(request: httpx.Request) -> httpx.Response:
        return _problem(404, "not-found")

    def present(request: httpx.Request) -> httpx.Response:
        return _problem(422, "validation-error")

    with (
        OneLampClient(BASE, transport=httpx.MockTransport(missing)) as client,
        pytest.raises(FrameRouteMissingError) as caught,
    ):
        check_frame_route(client)
    message = str(caught.value)
    assert "404" in message and "/v1/locate/frame" in message and "--path features" in message
    with OneLampClient(BASE, transport=httpx.MockTransport(present)) as client:
        check_frame_route(client)  # the route exists: a body-less POST is merely invalid

    async def main() -> None:
        async with AsyncOneLampClient(BASE, transport=httpx.MockTransport(missing)) as client:
            await check_frame_route_async(client)

    with pytest.raises(FrameRouteMissingError):
        asyncio.run(main())


def test_frame_path_sends_the_image_and_meta(tmp_path: Path) -> None:
    image = tmp_path / "000000.png"
    image.write_bytes(b"\x89PNG\r\n\x1a\n" + b"0" * 16)
    seen: list[httpx.Request] = []

    def handler(request: httpx.Request) -> httpx.Response:
        seen.append(request)
        return httpx.Response(200, json=locate_answer({"x": 0.0, "y": 0.0, "z": 0.0}, "conic-pose"))

    task = FrameTask(
        "000000", "best", "all", "frame", {"building_id": "b"}, (0.0, 0.0, 0.0), {}, str(image)
    )
    with OneLampClient(BASE, transport=httpx.MockTransport(handler)) as client:
        result = send_sync(client, task)
    assert result.ok and seen[0].url.path == "/v1/locate/frame"
    # The frame as the whole body, its meta in a header (docs/api.md#frame-uploads).
    assert seen[0].read() == image.read_bytes()
    assert seen[0].headers["content-type"] == "image/png"
    assert json.loads(seen[0].headers["x-frame-meta"])["building_id"] == "b"


def _mock_shard_runner(shard: Shard) -> list[FrameResult]:
    """Like run_shard, but with a fake server; records the worker thread."""
    with OneLampClient(shard.client.base_url, transport=httpx.MockTransport(_answer)) as client:
        results = [send_sync(client, task) for task in shard.tasks]
    _WORKERS.add(threading.get_ident())
    return results


_WORKERS: set[int] = set()


def test_offline_mode_maps_shards_over_a_thread_pool(tmp_path: Path) -> None:
    tasks = _tasks(10)
    assert [len(s) for s in shards(tasks, 4)] == [4, 4, 2]
    log = ResultsLog(tmp_path / "results.jsonl")
    with concurrent.futures.ThreadPoolExecutor(max_workers=2) as pool, log:
        logged = run_with_executor(
            tasks,
            pool,
            ClientSpec(BASE),
            log,
            shard_size=3,
            shard_runner=_mock_shard_runner,
        )
    assert logged == 10
    assert threading.get_ident() not in _WORKERS
    results = load_results(log.path)
    assert sorted(r.frame_id for r in results) == [t.frame_id for t in tasks]
    # What a process pool or a Dask worker receives must pickle.
    shard = Shard(ClientSpec(BASE, "k"), tuple(tasks[:2]))
    assert pickle.loads(pickle.dumps(shard)) == shard


def test_preflight_stops_on_errors_every_frame_would_repeat() -> None:
    answers = {
        "missing building": (_problem(404, "not-found"), "--setup"),
        "bad key": (_problem(401, "unauthorized"), "401"),
        "unknown algorithm": (
            httpx.Response(
                422,
                json={"type": "/problems/validation-error", "detail": "body.algorithm: no"},
                headers={"Content-Type": "application/problem+json"},
            ),
            "algorithm",
        ),
    }
    for answer, expected in answers.values():
        with (
            OneLampClient(BASE, transport=httpx.MockTransport(lambda _, a=answer: a)) as client,
            pytest.raises(EvaluationError, match=expected),
        ):
            preflight(client, _tasks(2))
    per_frame = _problem(422, "no-fix")
    sent: list[httpx.Request] = []

    def no_fix(request: httpx.Request) -> httpx.Response:
        sent.append(request)
        return per_frame

    with OneLampClient(BASE, transport=httpx.MockTransport(no_fix)) as client:
        preflight(client, _tasks(3))  # a per-frame problem is the run's business
        assert len(sent) == 1
        empty = FrameTask("x", "best", "all", "features", {"observations": []}, (0, 0, 0))
        preflight(client, [empty])  # nothing sendable: nothing sent
        assert len(sent) == 1


def test_make_executor_kinds() -> None:
    for kind in ("thread", "process"):
        handle = make_executor(kind, 1)
        try:
            assert isinstance(handle.executor, concurrent.futures.Executor)
        finally:
            handle.close()
    for check in (make_executor, validate_executor):
        with pytest.raises(EvaluationError, match="unknown executor"):
            check("gpu")
    validate_executor(None)
    validate_executor("process")
    if importlib.util.find_spec("distributed") is None:
        for check in (make_executor, validate_executor):
            with pytest.raises(EvaluationError, match=r"onelamp\[dask\]"):
                check("dask:tcp://127.0.0.1:1")
