"""Per-key rate limits (memory and Redis) and the bounded CPU pools: 429/503 with Retry-After."""

from __future__ import annotations

import os
import threading
import time
import uuid
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import pytest

from server.api.ratelimit import MemoryBackend, Rate
from server.services import locate as locate_service
from tests.api.bodies import assert_problem, make_lab
from tests.reliability.helpers import app_client, locate_body, migrate, new_key

REDIS_URL = os.environ.get("ONELAMP_TEST_REDIS_URL", "redis://127.0.0.1:6379/0")


@pytest.fixture
def url(tmp_path: Path) -> str:
    u = f"sqlite:///{tmp_path / 'onelamp.sqlite3'}"
    migrate(u)
    return u


def _redis_or_skip() -> None:
    import redis

    try:
        redis.Redis.from_url(REDIS_URL, socket_connect_timeout=1).ping()
    except (redis.RedisError, OSError):
        if os.environ.get("CI"):
            pytest.fail(f"Redis is required under CI and not reachable at {REDIS_URL}")
        pytest.skip(f"Redis not reachable at {REDIS_URL}")


def test_token_bucket_refills_at_its_rate() -> None:
    now = [100.0]
    bucket = MemoryBackend(clock=lambda: now[0])
    rate = Rate(per_s=2.0, burst=3)
    assert [bucket.hit("k", rate).allowed for _ in range(4)] == [True, True, True, False]
    d = bucket.hit("k", rate)
    assert not d.allowed and 0.4 < d.retry_after_s <= 0.5
    now[0] += 0.5
    assert bucket.hit("k", rate).allowed
    assert not bucket.hit("k", rate).allowed
    assert bucket.hit("other", rate).allowed  # buckets are per key


def test_per_key_limit_answers_429_with_retry_after(url: str) -> None:
    with app_client(url, rate_survey_per_s=0.5, rate_survey_burst=3) as c:
        _, a = new_key(c, "survey", name="a")
        _, b = new_key(c, "survey", name="b")
        for _ in range(3):
            assert c.get("/v1/buildings", headers={"X-API-Key": a}).status_code == 200
        r = c.get("/v1/buildings", headers={"X-API-Key": a})
        body = assert_problem(r, 429, "rate-limited")
        assert int(r.headers["Retry-After"]) >= 1
        assert body["retry_after_s"] == int(r.headers["Retry-After"])
        # Another key has its own bucket; the same key's locate scope has its own rate.
        assert c.get("/v1/buildings", headers={"X-API-Key": b}).status_code == 200
        # A key without the scope is refused 403 before it costs any tokens.
        _, loc = new_key(c, "locate", name="phone")
        assert c.get("/v1/buildings", headers={"X-API-Key": loc}).status_code == 403


def test_rate_limit_is_shared_by_workers_through_redis(url: str) -> None:
    _redis_or_skip()
    prefix = f"onelamp-test-{uuid.uuid4().hex[:8]}:"
    cfg: dict[str, Any] = {
        "redis_url": REDIS_URL,
        "redis_prefix": prefix,
        "rate_locate_per_s": 0.2,
        "rate_locate_burst": 4,
    }
    with app_client(url, **cfg) as a, app_client(url, **cfg) as b:
        key_id, secret = new_key(a, "locate")
        h = {"X-API-Key": secret}
        statuses = [w.get("/v1/ping", headers=h).status_code for w in (a, b, a, b, a, b)]
        assert statuses == [200, 200, 200, 200, 429, 429], statuses
        r = b.get("/v1/ping", headers=h)
        assert int(r.headers["Retry-After"]) >= 1
        assert b.get("/readyz").json()["redis"] == "up"
        import redis

        client = redis.Redis.from_url(REDIS_URL)
        ttl = client.pttl(f"{prefix}rl:locate:{key_id}")
        assert 0 < ttl <= 21_000  # the bucket expires once it would be full again
        for k in client.scan_iter(f"{prefix}*"):
            client.delete(k)


def test_without_redis_the_limit_is_held_per_process(url: str) -> None:
    # Nothing listens on port 1: the limiter falls back to memory, requests are still served.
    cfg = {"redis_url": "redis://127.0.0.1:1/0", "rate_locate_per_s": 0.2, "rate_locate_burst": 2}
    with app_client(url, **cfg) as c:
        _, secret = new_key(c, "locate")
        h = {"X-API-Key": secret}
        statuses = [c.get("/v1/ping", headers=h).status_code for _ in range(3)]
        assert statuses == [200, 200, 429]
        assert c.get("/readyz").json()["redis"] == "down"


def test_cpu_pool_answers_503_instead_of_queueing(url: str, monkeypatch) -> None:
    release = threading.Event()
    entered = threading.Event()
    original = locate_service.locate

    def slow_locate(*args: Any, **kwargs: Any) -> Any:
        entered.set()
        assert release.wait(10)
        return original(*args, **kwargs)

    monkeypatch.setattr(locate_service, "locate", slow_locate)
    cfg = {"cpu_concurrency": {"locate": 2}, "cpu_queue_wait_s": 0.0, "request_queue_wait_s": 0.0}
    with app_client(url, **cfg) as c:
        make_lab(c)
        body = locate_body()
        with ThreadPoolExecutor(2) as pool:
            held = [pool.submit(c.post, "/v1/locate", json=body) for _ in range(2)]
            assert entered.wait(10)
            deadline = time.monotonic() + 10
            while c.app.state.cpu_pools.pool("locate").in_use < 2:
                assert time.monotonic() < deadline
                time.sleep(0.01)
            started = time.perf_counter()
            rejected = [c.post("/v1/locate", json=body) for _ in range(5)]
            reject_s = time.perf_counter() - started
            for r in rejected:
                assert_problem(r, 503, "overloaded")
                assert int(r.headers["Retry-After"]) >= 1
            assert reject_s < 2.0, "rejections must be immediate, not queued"
            # Other routes are not bounded by the locate pool.
            assert c.get("/v1/ping").status_code == 200
            release.set()
            assert [f.result(timeout=20).status_code for f in held] == [200, 200]
        assert c.app.state.cpu_pools.pool("locate").in_use == 0
        assert c.post("/v1/locate", json=body).status_code == 200
        text = c.get("/metrics").text
        assert 'onelamp_overload_rejections_total{pool="locate"}' in text


def test_cpu_slot_helper_bounds_a_block_from_any_thread(url: str) -> None:
    from server.api.concurrency import CpuPools, Overloaded
    from server.settings import Settings

    pools = CpuPools(Settings(cpu_concurrency={"frame": 1}, cpu_queue_wait_s=0.0))
    with pools.slot("frame"):
        with pytest.raises(Overloaded) as err, pools.slot("frame"):
            pass
        assert err.value.headers["Retry-After"] == "1"
    with pools.slot("frame"):
        pass


def test_worker_bounds_all_requests_in_flight(url: str, monkeypatch) -> None:
    release, entered = threading.Event(), threading.Event()
    original = locate_service.locate

    def slow_locate(*args: Any, **kwargs: Any) -> Any:
        entered.set()
        assert release.wait(10)
        return original(*args, **kwargs)

    monkeypatch.setattr(locate_service, "locate", slow_locate)
    cfg = {"max_requests_in_flight": 1, "request_queue_wait_s": 0.0, "liveness_stall_s": 0.3}
    with app_client(url, **cfg) as c:
        make_lab(c)
        with ThreadPoolExecutor(1) as pool:
            held = pool.submit(c.post, "/v1/locate", json=locate_body())
            assert entered.wait(10)
            r = c.get("/v1/buildings")
            assert_problem(r, 503, "overloaded")
            assert r.headers["Retry-After"] == "1"
            assert c.get("/healthz").status_code == 200  # the load balancer still sees it
            # Every slot held, none released for liveness_stall_s: the worker cannot serve.
            time.sleep(0.5)
            body = assert_problem(c.get("/healthz"), 503, "not-live")
            assert body["requests_in_flight"] == 1
            release.set()
            assert held.result(timeout=20).status_code == 200
        assert c.get("/v1/buildings").status_code == 200
        assert c.get("/healthz").status_code == 200


def _gated_body(gate: threading.Event) -> Any:
    """A locate body whose last bytes wait for ``gate`` (a client sending its body slowly)."""
    import json

    raw = json.dumps(locate_body()).encode()

    async def chunks() -> Any:
        import asyncio

        yield raw[:10]
        while not gate.is_set():
            await asyncio.sleep(0.01)
        yield raw[10:]

    return chunks()


def test_a_request_takes_its_slot_only_once_its_body_is_in(url: str) -> None:
    import asyncio

    import httpx

    gate = threading.Event()
    with app_client(url, max_requests_in_flight=1, request_queue_wait_s=0.0) as c:
        make_lab(c)
        headers = {"X-API-Key": c.headers["X-API-Key"], "Content-Type": "application/json"}

        async def scenario() -> tuple[int, int, int]:
            transport = httpx.ASGITransport(app=c.app)
            async with httpx.AsyncClient(transport=transport, base_url="http://t") as client:
                slow = asyncio.create_task(
                    client.post("/v1/locate", content=_gated_body(gate), headers=headers)
                )
                await asyncio.sleep(0.3)  # the slow request is past its headers, body pending
                fast = await client.get("/v1/buildings", headers=headers)
                in_use = c.app.state.request_slots.pool.in_use
                gate.set()
                return fast.status_code, in_use, (await slow).status_code

        assert asyncio.run(scenario()) == (200, 0, 200)


def test_past_the_bound_a_request_queues_for_a_bounded_time(url: str, monkeypatch) -> None:
    release, entered = threading.Event(), threading.Event()
    original = locate_service.locate

    def slow_locate(*args: Any, **kwargs: Any) -> Any:
        entered.set()
        assert release.wait(10)
        return original(*args, **kwargs)

    monkeypatch.setattr(locate_service, "locate", slow_locate)
    with app_client(url, max_requests_in_flight=1, request_queue_wait_s=5.0) as c:
        make_lab(c)
        with ThreadPoolExecutor(2) as pool:
            held = pool.submit(c.post, "/v1/locate", json=locate_body())
            assert entered.wait(10)
            queued = pool.submit(c.get, "/v1/buildings")
            time.sleep(0.3)
            assert not queued.done()  # waiting in turn, not refused
            release.set()
            assert held.result(timeout=20).status_code == 200
            assert queued.result(timeout=20).status_code == 200
        c.app.state.request_slots.queue_wait_s = 0.2
        slots = c.app.state.request_slots
        assert slots.pool.try_acquire()  # every slot taken: the wait ends in a 503
        try:
            started = time.monotonic()
            assert_problem(c.get("/v1/buildings"), 503, "overloaded")
            assert time.monotonic() - started >= 0.2
        finally:
            slots.release()


def test_cpu_pool_serves_waiters_first_come_first_served_and_leaks_no_slot() -> None:
    import asyncio

    from server.api.concurrency import CpuPools, Overloaded
    from server.settings import Settings

    pools = CpuPools(Settings(cpu_concurrency={"frame": 1}, cpu_queue_wait_s=5.0))
    pool = pools.pool("frame")
    order: list[str] = []

    def worker(name: str) -> None:
        with pools.slot("frame"):
            order.append(name)

    def wait_for(cond) -> None:
        deadline = time.monotonic() + 5
        while not cond():
            assert time.monotonic() < deadline
            time.sleep(0.001)

    threads = [threading.Thread(target=worker, args=(n,)) for n in "ABC"]
    with pools.slot("frame"):
        for k, t in enumerate(threads, start=1):
            t.start()
            wait_for(lambda k=k: pool.waiting == k)
        assert not pool.try_acquire()  # a newcomer does not jump the queue
    for t in threads:
        t.join(5)
    assert order == ["A", "B", "C"] and pool.in_use == 0 and pool.waiting == 0

    async def scenario() -> list[str]:
        got: list[str] = []

        async def task(name: str) -> None:
            held = await pools.acquire_async("frame")
            got.append(name)
            held.release()

        assert pool.try_acquire()
        tasks = []
        for k, name in enumerate("xyz", start=1):
            tasks.append(asyncio.create_task(task(name)))
            while pool.waiting < k:
                await asyncio.sleep(0.001)
        # A slot released on another thread wakes the first async waiter.
        await asyncio.to_thread(pool.release)
        await asyncio.gather(*tasks)
        # Timing out in the queue leaves it, and leaks nothing.
        assert pool.try_acquire()
        pools.wait_s = 0.02
        try:
            await pools.acquire_async("frame")
        except Overloaded:
            got.append("503")
        assert pool.waiting == 0 and pool.in_use == 1
        pool.release()
        return got

    assert asyncio.run(scenario()) == ["x", "y", "z", "503"]
    assert pool.in_use == 0


def test_the_cpu_pool_queue_uses_what_is_left_of_the_request_budget(url: str, monkeypatch) -> None:
    release, entered = threading.Event(), threading.Event()
    original = locate_service.locate
    calls = {"n": 0}

    def slow_first(*args: Any, **kwargs: Any) -> Any:
        calls["n"] += 1
        if calls["n"] == 1:
            entered.set()
            assert release.wait(10)
        return original(*args, **kwargs)

    monkeypatch.setattr(locate_service, "locate", slow_first)
    cfg = {"cpu_concurrency": {"locate": 1}, "cpu_queue_wait_s": 0.0, "request_queue_wait_s": 5}
    with app_client(url, **cfg) as c:
        make_lab(c)
        with ThreadPoolExecutor(2) as pool:
            held = pool.submit(c.post, "/v1/locate", json=locate_body())
            assert entered.wait(10)
            queued = pool.submit(c.post, "/v1/locate", json=locate_body())
            time.sleep(0.3)
            assert not queued.done()  # waiting for the locate pool, not refused at once
            release.set()
            assert [held.result(timeout=20).status_code, queued.result(timeout=20).status_code] == [
                200,
                200,
            ]


def test_a_locate_whose_client_left_while_it_queued_is_not_solved(url: str, monkeypatch) -> None:
    # Issue 13: /v1/locate did not ask whether its client was still there; a burst's queued
    # requests were solved for clients that had timed out.
    import asyncio
    import json

    solved: list[int] = []
    original = locate_service.locate

    def counted(*args: Any, **kwargs: Any) -> Any:
        solved.append(1)
        return original(*args, **kwargs)

    monkeypatch.setattr(locate_service, "locate", counted)
    with app_client(url, cpu_concurrency={"locate": 1}) as c:
        make_lab(c)
        raw = json.dumps(locate_body()).encode()
        headers = [
            (b"host", b"t"),
            (b"content-type", b"application/json"),
            (b"content-length", str(len(raw)).encode()),
            (b"x-api-key", c.headers["X-API-Key"].encode()),
        ]

        async def send_and_leave() -> list[dict[str, Any]]:
            """The body, then the client is gone (what the server sees once it has left)."""
            messages = iter([{"type": "http.request", "body": raw, "more_body": False}])
            sent: list[dict[str, Any]] = []

            async def receive() -> dict[str, Any]:
                return next(messages, {"type": "http.disconnect"})

            async def send(message: dict[str, Any]) -> None:
                sent.append(message)

            scope = {
                "type": "http",
                "asgi": {"version": "3.0"},
                "http_version": "1.1",
                "method": "POST",
                "scheme": "http",
                "path": "/v1/locate",
                "raw_path": b"/v1/locate",
                "root_path": "",
                "query_string": b"",
                "headers": headers,
                "client": ("127.0.0.1", 50000),
                "server": ("t", 80),
            }
            await c.app(scope, receive, send)
            return sent

        pool = c.app.state.cpu_pools.pool("locate")
        assert pool.try_acquire()  # the pool is busy: the request queues
        threading.Timer(0.2, pool.release).start()
        sent = asyncio.run(send_and_leave())
        start = next(m for m in sent if m["type"] == "http.response.start")
        assert start["status"] == 499, sent
        assert solved == []
        assert 'path="locate",stage="before-work"' in c.get("/metrics").text
        # A client that stays is served as before.
        assert c.post("/v1/locate", json=locate_body()).status_code == 200
        assert solved == [1]
