"""Bounded concurrency for CPU-heavy routes: past its bound a worker answers 503, never queues.

A worker's threadpool would otherwise accept every request and queue it, so under overload
latency grows without bound and every client times out together. Instead each CPU-heavy
route takes a slot of a named pool once its body has arrived and *before* anything else runs
(the body's validation, the key lookup, the threadpool); when the pool is full the request
queues, first come first served, for at most ``cpu_queue_wait_s`` and is then answered
``503 /problems/overloaded`` with ``Retry-After``. Accepted requests therefore see at most
``limit`` requests ahead of them plus those that queued before them within
``cpu_queue_wait_s``.

Declare the pool in the endpoint's route policy (server/api/policy.py); its route
(``server.api.routing.KeyFirstRoute``) reads the body, takes the slot and holds it until the
endpoint has returned::

    @router.post("/locate", ...)
    @route_policy(scope="locate", cpu_pool="locate", pure=True)
    def locate(...): ...

(The route does it rather than a generator dependency: FastAPI's per-request cost of one of
those is a fifth of the whole locate service.) An upload route declares
``cpu_held_by="endpoint"`` instead and holds its pool's slot once its key is checked and its
upload read (a slow upload must not hold a slot): from the event loop, so that no thread waits
for it, as ``/v1/locate/frame`` does in its upload dependency::

    async with pool_slot(request, "frame"):
        ...

or around a block of code from any thread, as the survey uploads that decode frames
(references, intrinsics and row-time calibrations) hold a slot of ``"calibration"``::

    with cpu_slot(request):
        ...

Pool sizes come from ``settings.cpu_concurrency`` (``{"locate": 4, "frame": 2,
"calibration": 1}`` by default;
``ONELAMP_CPU_CONCURRENCY='{"frame": 1}'``); a pool not named there gets 4. Pools are small on
purpose: the work holds the GIL, so more threads than a core can run only add latency and
starve the event loop that reads (and refuses) the next requests.

:class:`InFlightLimit` bounds all requests of a worker the same way (``max_requests_in_flight``),
from the moment a request's body has arrived, with its own time-bounded queue
(``request_queue_wait_s``).
"""

from __future__ import annotations

import asyncio
import threading
import time
from collections import deque
from collections.abc import AsyncIterator, Callable, Iterator
from contextlib import AbstractContextManager, asynccontextmanager, contextmanager
from typing import Any

from starlette.requests import Request

from server.api.policy import policy_of_request
from server.errors import OneLampError
from server.settings import Settings

DEFAULT_POOL_SIZE = 4


class Overloaded(OneLampError):
    status, slug, title = 503, "overloaded", "The server is at capacity"


class _Waiter:
    """One request queued for a slot; ``state`` changes only under its pool's lock."""

    __slots__ = ("state", "wake")

    def __init__(self, wake: Callable[[], None]) -> None:
        self.state = "waiting"  # -> "granted" (by release) or "gave-up" (by its own timeout)
        self.wake = wake


class Pool:
    """A counting semaphore with a first-come-first-served queue, usable from the event loop
    and from threads.

    A released slot is handed to the longest-waiting request, and a newcomer gets a free slot
    only when nobody waits: at exactly capacity, polling waiters lost to newcomers and timed
    out as 503s although the pool kept up.
    """

    def __init__(self, name: str, limit: int) -> None:
        self.name = name
        self.limit = max(1, int(limit))
        self._in_use = 0
        self._queue: deque[_Waiter] = deque()
        self._lock = threading.Lock()

    @property
    def in_use(self) -> int:
        return self._in_use

    @property
    def waiting(self) -> int:
        return len(self._queue)

    def try_acquire(self) -> bool:
        with self._lock:
            return self._take_free()

    def _take_free(self) -> bool:
        if self._in_use >= self.limit or self._queue:
            return False
        self._in_use += 1
        return True

    def release(self) -> None:
        with self._lock:
            while self._queue:
                waiter = self._queue.popleft()
                if waiter.state == "waiting":
                    waiter.state = "granted"  # the slot passes on: in_use stays
                    waiter.wake()
                    return
            self._in_use = max(0, self._in_use - 1)

    def enqueue(self, wake: Callable[[], None]) -> _Waiter | None:
        """A free slot now (None), or a place in the queue; ``wake`` runs when it is granted."""
        with self._lock:
            if self._take_free():
                return None
            waiter = _Waiter(wake)
            self._queue.append(waiter)
            return waiter

    def give_up(self, waiter: _Waiter) -> bool:
        """After a timeout: True if the waiter left the queue without a slot, False if it was
        granted one meanwhile (the caller then holds it)."""
        with self._lock:
            if waiter.state == "granted":
                return False
            waiter.state = "gave-up"
            self._queue.remove(waiter)  # a waiting waiter is always queued
            return True


async def wait_for_slot(pool: Pool, wait_s: float) -> bool:
    """Take a slot of ``pool`` from the event loop, waiting in turn up to ``wait_s``; False if
    none came in time (the caller then holds nothing)."""
    loop = asyncio.get_running_loop()
    granted = loop.create_future()

    def grant() -> None:
        if not granted.done():
            granted.set_result(None)

    def wake() -> None:  # may run on a thread that released the slot
        loop.call_soon_threadsafe(grant)

    waiter = pool.enqueue(wake)
    if waiter is None:
        return True
    try:
        await asyncio.wait_for(asyncio.shield(granted), wait_s)
    except TimeoutError:
        if pool.give_up(waiter):
            return False
    except asyncio.CancelledError:  # the client went away while waiting
        if not pool.give_up(waiter):
            pool.release()  # granted just then: pass it on
        raise
    return True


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

    async def acquire_async(self, name: str, wait_s: float | None = None) -> Pool:
        """A slot of ``name`` (waiting in turn up to ``wait_s``, default the pools'), else 503."""
        pool = self.pool(name)
        if not await wait_for_slot(pool, self.wait_s if wait_s is None else wait_s):
            raise self.overloaded(name)
        return pool

    @contextmanager
    def slot(self, name: str, wait_s: float | None = None) -> Iterator[None]:
        """Hold a slot of ``name`` for the block (waiting in turn up to ``wait_s``, default
        the pools'), else 503."""
        pool = self.pool(name)
        event = threading.Event()
        waiter = pool.enqueue(event.set)
        wait = self.wait_s if wait_s is None else wait_s
        if waiter is not None and not event.wait(wait) and pool.give_up(waiter):
            raise self.overloaded(name)
        try:
            yield
        finally:
            pool.release()


def cpu_slot(request: Request) -> AbstractContextManager[None]:
    """A slot of the pool the request's route declares (``RoutePolicy.cpu_pool``), for an
    endpoint that holds it itself (``cpu_held_by="endpoint"``) once its upload is read; queued
    as long as :func:`slot_wait_s` allows, as :func:`pool_slot` is (a frame or a calibration
    takes far longer than the pools' own wait)."""
    name = policy_of_request(request).cpu_pool
    if name is None:
        raise TypeError(f"{request.url.path}: its route policy declares no CPU pool")
    pools: CpuPools = request.app.state.cpu_pools
    return pools.slot(name, slot_wait_s(pools, request.state))


ADMISSION = "onelamp_admission"


class RequestSlots:
    """The worker's bound on requests in flight (``app.state.request_slots``).

    A request takes its slot only once its body has arrived (:func:`admit`, called by the
    route), so clients that send their bodies slowly hold no slot; a request that finds every
    slot taken queues, first come first served, for at most ``queue_wait_s`` (a burst is
    served a little later instead of refused) and is then answered 503 with ``Retry-After``.
    """

    def __init__(self, settings: Settings) -> None:
        self.limit = settings.max_requests_in_flight
        self.pool = Pool("requests", self.limit)
        self.queue_wait_s = settings.request_queue_wait_s
        self.retry_after_s = settings.overload_retry_after_s
        self.stall_s = settings.liveness_stall_s
        self._last_release = time.monotonic()

    @property
    def enabled(self) -> bool:
        return self.limit > 0

    async def take(self, wait_s: float) -> None:
        if not await wait_for_slot(self.pool, wait_s):
            from server.observability.metrics import OVERLOAD_REJECTIONS

            OVERLOAD_REJECTIONS.labels(pool="requests").inc()
            raise Overloaded(
                "This worker has as many requests in flight as it may; retry shortly.",
                headers={"Retry-After": str(self.retry_after_s)},
                retry_after_s=self.retry_after_s,
            )

    def release(self) -> None:
        self._last_release = time.monotonic()
        self.pool.release()

    def stalled(self) -> bool:
        """Every slot taken and none released for ``stall_s``: the worker cannot serve."""
        full = self.enabled and self.pool.in_use >= self.pool.limit
        return full and time.monotonic() - self._last_release > self.stall_s


class _Admission:
    """One request's claim on a slot: taken at most once, released when the request ends."""

    __slots__ = ("deadline", "held", "slots")

    def __init__(self, slots: RequestSlots) -> None:
        self.slots = slots
        self.held = False
        self.deadline = 0.0

    async def enter(self) -> None:
        if not self.held:
            # One budget for every queue the request meets (this one, then its CPU pool's).
            self.deadline = time.monotonic() + self.slots.queue_wait_s
            await self.slots.take(self.slots.queue_wait_s)
            self.held = True

    def leave(self) -> None:
        if self.held:
            self.held = False
            self.slots.release()


async def admit(state: Any) -> None:
    """Take the request's slot now that its body is in (idempotent; 503 once the queue wait is
    over). ``state`` is the request's ``request.state`` or its scope's ``state`` dict."""
    admission = state.get(ADMISSION) if isinstance(state, dict) else getattr(state, ADMISSION, None)
    if admission is not None:
        await admission.enter()


def slot_wait_s(pools: CpuPools, state: Any) -> float:
    """How long a request may queue for its CPU pool's slot: the pools' own wait, or what is
    left of the request's queueing budget if that is longer (``request_queue_wait_s`` from the
    moment its body was in, shared with the worker's request slot). A route that takes its
    slot itself (:meth:`CpuPools.slot`) waits as long as a route-held one does: a frame
    takes far longer than ``cpu_queue_wait_s``, so with only that wait a frame that found the
    pool busy was refused although a slot came free a frame later."""
    return max(pools.wait_s, queue_time_left(state))


@asynccontextmanager
async def pool_slot(request: Any, name: str) -> AsyncIterator[None]:
    """Hold a slot of pool ``name`` for the block, taken from the event loop: queued in turn
    for :func:`slot_wait_s` (so no threadpool thread waits for it), else 503."""
    pools: CpuPools = request.app.state.cpu_pools
    pool = await pools.acquire_async(name, slot_wait_s(pools, request.state))
    try:
        yield
    finally:
        pool.release()


def queue_time_left(state: Any) -> float:
    """What is left of the request's queueing budget (``request_queue_wait_s`` from the moment
    its body was in), for the CPU pool's queue: 0 without one."""
    admission = getattr(state, ADMISSION, None)
    if admission is None:
        return 0.0
    return max(0.0, admission.deadline - time.monotonic())


class InFlightLimit:
    """ASGI middleware: at most ``slots.limit`` requests of this worker past their body at
    once (see :class:`RequestSlots`); the route takes the slot with :func:`admit`. Health,
    readiness and metrics are exempt (a load balancer must still see the worker). Requests
    that never reach a route (404, 405) hold none: they cost no more than their refusal."""

    EXEMPT = ("/healthz", "/readyz", "/metrics")

    def __init__(self, app: Any, slots: RequestSlots) -> None:
        self.app = app
        self.slots = slots

    async def __call__(self, scope: dict[str, Any], receive: Any, send: Any) -> None:
        if scope["type"] != "http" or not self.slots.enabled or scope.get("path") in self.EXEMPT:
            await self.app(scope, receive, send)
            return
        admission = _Admission(self.slots)
        scope.setdefault("state", {})[ADMISSION] = admission
        try:
            await self.app(scope, receive, send)
        finally:
            admission.leave()
