"""Bounded concurrency for CPU-heavy routes: past its bound a worker answers 503, never queues.

A worker's threadpool would otherwise accept every request and queue it, so under overload
latency grows without bound and every client times out together. Instead each CPU-heavy
route takes a slot of a named pool *before* anything else runs (authentication, the body's
validation, the threadpool); when the pool is full the request waits at most
``cpu_queue_wait_s`` for a slot and is then answered ``503 /problems/overloaded`` with
``Retry-After``. Accepted requests therefore see at most ``limit`` requests ahead of them.

Use it on a route as a dependency (it is resolved first when listed in the decorator)::

    from server.api.concurrency import cpu_slot

    @router.post("/locate", dependencies=[cpu_slot("locate")], ...)
    def locate(...): ...

or around a block of code, from any thread, as the upload route ``/v1/locate/frame`` does once
its key is checked and its frame read (a slow upload must not hold a slot)::

    with request.app.state.cpu_pools.slot("frame"):
        ...

Pool sizes come from ``settings.cpu_concurrency`` (``{"locate": 4, "frame": 2}`` by default;
``ONELAMP_CPU_CONCURRENCY='{"frame": 1}'``); a pool not named there gets 4. Pools are small on
purpose: the work holds the GIL, so more threads than a core can run only add latency and
starve the event loop that reads (and refuses) the next requests.

:class:`InFlightLimit` bounds all requests of a worker the same way, at the outermost layer
(``max_requests_in_flight``).
"""

from __future__ import annotations

import asyncio
import threading
import time
from collections.abc import AsyncIterator, Iterator
from contextlib import contextmanager
from typing import Any

from fastapi import Depends, Request

from server.errors import OneLampError
from server.settings import Settings

DEFAULT_POOL_SIZE = 4


class Overloaded(OneLampError):
    status, slug, title = 503, "overloaded", "The server is at capacity"


class Pool:
    """A non-blocking counting semaphore, usable from the event loop and from threads."""

    def __init__(self, name: str, limit: int) -> None:
        self.name = name
        self.limit = max(1, int(limit))
        self._in_use = 0
        self._lock = threading.Lock()

    @property
    def in_use(self) -> int:
        return self._in_use

    def try_acquire(self) -> bool:
        with self._lock:
            if self._in_use >= self.limit:
                return False
            self._in_use += 1
            return True

    def release(self) -> None:
        with self._lock:
            self._in_use = max(0, self._in_use - 1)


class CpuPools:
    """The app's pools by name (``app.state.cpu_pools``)."""

    def __init__(self, settings: Settings) -> None:
        self._sizes = dict(settings.cpu_concurrency)
        self.wait_s = settings.cpu_queue_wait_s
        self.retry_after_s = settings.overload_retry_after_s
        self._pools: dict[str, Pool] = {}
        self._lock = threading.Lock()

    def pool(self, name: str) -> Pool:
        with self._lock:
            if name not in self._pools:
                self._pools[name] = Pool(name, self._sizes.get(name, DEFAULT_POOL_SIZE))
            return self._pools[name]

    def overloaded(self, name: str) -> Overloaded:
        from server.observability.metrics import OVERLOAD_REJECTIONS

        OVERLOAD_REJECTIONS.labels(pool=name).inc()
        return Overloaded(
            f"This worker is running as many '{name}' requests as it may; retry shortly.",
            headers={"Retry-After": str(self.retry_after_s)},
            retry_after_s=self.retry_after_s,
        )

    async def acquire_async(self, name: str) -> Pool:
        pool = self.pool(name)
        if pool.try_acquire():
            return pool
        deadline = time.monotonic() + self.wait_s
        while time.monotonic() < deadline:
            await asyncio.sleep(0.002)
            if pool.try_acquire():
                return pool
        raise self.overloaded(name)

    @contextmanager
    def slot(self, name: str) -> Iterator[None]:
        """Hold a slot of ``name`` for the block (blocking wait up to ``wait_s``), else 503."""
        pool = self.pool(name)
        deadline = time.monotonic() + self.wait_s
        while not pool.try_acquire():
            if time.monotonic() >= deadline:
                raise self.overloaded(name)
            time.sleep(0.002)
        try:
            yield
        finally:
            pool.release()


def get_cpu_pools(request: Request) -> CpuPools:
    pools: CpuPools = request.app.state.cpu_pools
    return pools


def cpu_slot(name: str) -> Any:
    """A route dependency holding a slot of pool ``name`` until the route has returned."""

    async def _slot(request: Request) -> AsyncIterator[None]:
        pool = await get_cpu_pools(request).acquire_async(name)
        try:
            yield
        finally:
            pool.release()

    _slot.__name__ = f"cpu_slot_{name}"
    return Depends(_slot, scope="function")


class InFlightLimit:
    """ASGI middleware: at most ``limit`` requests inside this worker at once; past it, an
    immediate ``503 /problems/overloaded`` with ``Retry-After``, before routing or body
    parsing, so a flood costs the worker as little as possible. Health, readiness and
    metrics are exempt (a load balancer must still see the worker)."""

    EXEMPT = ("/healthz", "/readyz", "/metrics")

    def __init__(self, app: Any, limit: int, retry_after_s: int) -> None:
        self.app = app
        self.limit = limit
        self.retry_after_s = retry_after_s
        self.in_flight = 0

    async def __call__(self, scope: dict[str, Any], receive: Any, send: Any) -> None:
        if scope["type"] != "http" or self.limit <= 0 or scope.get("path") in self.EXEMPT:
            await self.app(scope, receive, send)
            return
        if self.in_flight >= self.limit:
            from server.api.idempotency import send_problem
            from server.observability.metrics import OVERLOAD_REJECTIONS

            OVERLOAD_REJECTIONS.labels(pool="requests").inc()
            await send_problem(
                send,
                scope,
                503,
                "overloaded",
                "The server is at capacity",
                "This worker has as many requests in flight as it may; retry shortly.",
                headers={"Retry-After": str(self.retry_after_s)},
            )
            return
        self.in_flight += 1
        try:
            await self.app(scope, receive, send)
        finally:
            self.in_flight -= 1
