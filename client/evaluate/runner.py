"""Send a data set's frames to a server and log each result as it arrives.

Two ways to run the same :class:`~client.evaluate.records.FrameTask` list:

* :func:`run_async` — one process, an :class:`~client.AsyncOneLampClient`, at most
  ``concurrency`` requests in flight (a semaphore gates task creation too, so a data set of
  a million frames does not become a million pending tasks).
* :func:`run_with_executor` — "offline": the tasks are cut into shards, and each shard
  (send the requests, compute the per-frame errors) is mapped over any
  :class:`concurrent.futures.Executor`; each worker makes its own synchronous
  :class:`~client.OneLampClient`. :func:`make_executor` builds a thread, process or Dask
  distributed executor (Dask imported only then; it is the ``[dask]`` extra).

Both retry 429/503 and connect errors in the client (:class:`ClientSpec` turns retries on,
with a budget that outlasts a short overload), and both append to the same
:class:`~client.evaluate.records.ResultsLog`, so a run interrupted in one way can be resumed
in the other.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import contextlib
import importlib.util
import math
import os
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from client._client import AsyncOneLampClient, OneLampClient
from client.errors import ApiError, NotFoundError, OneLampError
from client.evaluate.records import (
    FrameResult,
    FrameTask,
    ResultsLog,
    result_from_error,
    result_from_response,
    result_without_request,
)

__all__ = [
    "ClientSpec",
    "EvaluationError",
    "ExecutorHandle",
    "FrameRouteMissingError",
    "RunSummary",
    "Shard",
    "check_frame_route",
    "check_frame_route_async",
    "make_executor",
    "preflight",
    "run_async",
    "run_shard",
    "run_with_executor",
    "send_async",
    "send_sync",
    "shards",
    "validate_executor",
]

LOCATE_PATH = "/v1/locate"
FRAME_PATH = "/v1/locate/frame"

OnResult = Callable[[FrameResult], None]


class EvaluationError(Exception):
    """The evaluation cannot run as asked (a message for the user, not a bug)."""


class FrameRouteMissingError(EvaluationError):
    """The server answers 404 on ``POST /v1/locate/frame``: it has no frame path (yet)."""

    def __init__(self, base_url: str) -> None:
        super().__init__(
            f"{base_url} answers 404 Not Found on POST {FRAME_PATH}: this server does not "
            "implement the frame path (yet). Evaluate the feature path instead "
            "(--path features, the default), or use a server that has the route."
        )


@dataclass(frozen=True)
class ClientSpec:
    """How to make a client; picklable, so that executor workers can make their own.

    Attributes
    ----------
    base_url, api_key : str
    timeout : float
        Seconds per request (the frame path decodes 12 MP images: be generous).
    max_retries : int
        Retries on 429/503/connect errors. The evaluator wants every frame answered, so the
        default is higher than the client's own (3).
    backoff_s, max_backoff_s : float
        Exponential backoff, and the longest ``Retry-After`` the client will sleep.
    """

    base_url: str
    api_key: str | None = None
    timeout: float = 60.0
    max_retries: int = 8
    backoff_s: float = 0.25
    max_backoff_s: float = 30.0

    def _options(self) -> dict[str, Any]:
        return {
            "timeout": self.timeout,
            "max_retries": self.max_retries,
            "backoff_s": self.backoff_s,
            "max_backoff_s": self.max_backoff_s,
        }

    def sync(self) -> OneLampClient:
        """A new synchronous client."""
        return OneLampClient(self.base_url, self.api_key, **self._options())

    def async_client(self) -> AsyncOneLampClient:
        """A new asynchronous client."""
        return AsyncOneLampClient(self.base_url, self.api_key, **self._options())


# --- one request ------------------------------------------------------------------------------


def _elapsed_ms(started: float) -> float:
    return (time.perf_counter() - started) * 1e3


NO_OBSERVATIONS = "no-observations"


def _unsendable(task: FrameTask) -> FrameResult | None:
    # The simulator records frames whose lamp is cut by the image edge with an empty
    # observation list; a phone would not send those, and the server would answer 422.
    if task.path == "features" and not task.body.get("observations"):
        return result_without_request(
            task, NO_OBSERVATIONS, "no lamp fully in view: the request has no observations"
        )
    return None


def send_sync(client: OneLampClient, task: FrameTask) -> FrameResult:
    """Send one task and turn the answer (or the error) into a result."""
    skipped = _unsendable(task)
    if skipped is not None:
        return skipped
    started = time.perf_counter()
    try:
        if task.path == "features":
            # request_json, not locate(): the typed LocateResponse drops the answer's
            # "failed" list (which algorithm ran and why it gave no position).
            response = client.request_json("POST", LOCATE_PATH, json=dict(task.body))
        else:
            if task.image is None:
                raise EvaluationError(f"frame {task.frame_id} has no image")
            image = Path(task.image).read_bytes()
            response = client.locate_frame(image, dict(task.body)).model_dump(mode="json")
    except OneLampError as error:
        return result_from_error(task, error, _elapsed_ms(started))
    return result_from_response(task, response, _elapsed_ms(started))


async def send_async(client: AsyncOneLampClient, task: FrameTask) -> FrameResult:
    """Asynchronous twin of :func:`send_sync`."""
    skipped = _unsendable(task)
    if skipped is not None:
        return skipped
    started = time.perf_counter()
    try:
        if task.path == "features":
            response = await client.request_json("POST", LOCATE_PATH, json=dict(task.body))
        else:
            if task.image is None:
                raise EvaluationError(f"frame {task.frame_id} has no image")
            image = await asyncio.to_thread(Path(task.image).read_bytes)
            answer = await client.locate_frame(image, dict(task.body))  # type: ignore[misc]
            response = answer.model_dump(mode="json")
    except OneLampError as error:
        return result_from_error(task, error, _elapsed_ms(started))
    return result_from_response(task, response, _elapsed_ms(started))


def preflight(client: OneLampClient, tasks: Iterable[FrameTask]) -> None:
    """Send the first sendable task once and stop early on an error every frame would repeat.

    The answer is discarded (the task runs again in its phase, under the calibration it
    needs). Raises :class:`EvaluationError` on 401/403 (the key), a 404 ``not-found`` (the
    building or camera is not on the server: forgotten ``--setup``?) or a 422 that names the
    request's ``algorithm`` or ``mode``; a per-frame problem (``no-fix``, ``unknown-lamp``, …)
    is left to the run.
    """
    first = next((t for t in tasks if _unsendable(t) is None), None)
    if first is None:
        return
    result = send_sync(client, first)
    if result.ok or result.status is None:
        return
    fatal = result.status in (401, 403) or result.problem == "not-found"
    detail = result.detail or ""
    if result.problem == "validation-error" and ("algorithm" in detail or "mode" in detail):
        fatal = True
    if fatal:
        hint = (
            " (is the scenario set up on this server? try --setup)" if result.status == 404 else ""
        )
        raise EvaluationError(
            f"the first request (frame {first.frame_id}, mode {first.mode}) was refused: "
            f"{result.status} {result.problem}: {detail}{hint}; nothing else was sent"
        )


def validate_executor(spec: str | None) -> None:
    """Refuse an executor spec that :func:`make_executor` could not build, before any work."""
    if spec is None:
        return
    kind = spec.partition(":")[0]
    if kind not in ("thread", "process", "dask"):
        raise EvaluationError(
            f"unknown executor {spec!r}: use thread, process, dask or dask:ADDRESS"
        )
    if kind == "dask" and importlib.util.find_spec("distributed") is None:
        raise EvaluationError("--executor dask needs the dask extra: pip install 'onelamp[dask]'")


def _route_missing(error: ApiError) -> bool:
    # A missing route is a plain 404 before any validation; a body-less POST to an existing
    # route is refused with 415/422 instead.
    return isinstance(error, NotFoundError) and error.problem.slug in (None, "not-found")


# Requests in flight by default: the feature path's, and the frame path's when the server does
# not say its frame pool (the service's default ONELAMP_CPU_CONCURRENCY has "frame": 2).
DEFAULT_CONCURRENCY = 8
DEFAULT_FRAME_POOL = 2


def server_cpu_pools(client: OneLampClient) -> dict[str, int]:
    """Requests each CPU pool of one server worker runs at once (``GET /v1/ping``); empty when
    the server does not say (an older server, or a key without the locate scope)."""
    try:
        answer = client.request_json("GET", "/v1/ping")
    except ApiError:
        return {}
    pools = answer.get("cpu_pools") if isinstance(answer, dict) else None
    if not isinstance(pools, dict):
        return {}
    return {str(k): v for k, v in pools.items() if isinstance(v, int) and v >= 1}


def auto_concurrency(client: OneLampClient, path: str) -> int:
    """Requests in flight for ``path`` when the user did not choose: the frame path sends as
    many frames as a worker's frame pool runs at once, so it does not meet 503 overloaded by
    design; the feature path's requests are cheap."""
    if path != "frame":
        return DEFAULT_CONCURRENCY
    return server_cpu_pools(client).get("frame", DEFAULT_FRAME_POOL)


def check_reachable(spec: ClientSpec) -> None:
    """Raise :class:`client.errors.TransportError` at once when nothing answers at the
    server's URL: the run's own requests retry connect errors for a minute, which is right
    while a server restarts and wrong when none was started."""
    probe = replace(spec, max_retries=0, timeout=min(spec.timeout, 10.0)).sync()
    # Something that answers, even with an error, is reachable: the run's requests say what
    # they meet.
    with probe, contextlib.suppress(ApiError):
        probe.request_json("GET", "/healthz")


def check_frame_route(client: OneLampClient) -> None:
    """Raise :class:`FrameRouteMissingError` when the server has no frame route."""
    try:
        client.request_json("POST", FRAME_PATH)
    except ApiError as error:
        if _route_missing(error):
            raise FrameRouteMissingError(client.base_url) from error


async def check_frame_route_async(client: AsyncOneLampClient) -> None:
    """Asynchronous twin of :func:`check_frame_route`."""
    try:
        await client.request_json("POST", FRAME_PATH)
    except ApiError as error:
        if _route_missing(error):
            raise FrameRouteMissingError(client.base_url) from error


# --- in-process, asynchronous -----------------------------------------------------------------


async def run_async(
    tasks: Iterable[FrameTask],
    client: AsyncOneLampClient,
    log: ResultsLog,
    *,
    concurrency: int = 8,
    on_result: OnResult | None = None,
) -> int:
    """Send every task with at most ``concurrency`` requests in flight.

    Each result is appended to ``log`` the moment it arrives. On cancellation (Ctrl-C) the
    requests in flight are abandoned; everything logged stays, and a new run resumes.

    Returns
    -------
    int
        The number of results logged.
    """
    if concurrency < 1:
        raise ValueError("concurrency must be at least 1")
    gate = asyncio.Semaphore(concurrency)
    logged = 0

    async def one(task: FrameTask) -> None:
        nonlocal logged
        try:
            result = await send_async(client, task)
        finally:
            gate.release()
        log.append(result)
        logged += 1
        if on_result is not None:
            on_result(result)

    async with asyncio.TaskGroup() as group:
        for task in tasks:
            await gate.acquire()
            group.create_task(one(task))
    return logged


# --- offline, over an executor ----------------------------------------------------------------


@dataclass(frozen=True)
class Shard:
    """A slice of the tasks, and how the worker makes its client (both picklable)."""

    client: ClientSpec
    tasks: tuple[FrameTask, ...]


def run_shard(shard: Shard) -> list[FrameResult]:
    """Worker side: send one shard's tasks with a synchronous client of its own."""
    with shard.client.sync() as client:
        return [send_sync(client, task) for task in shard.tasks]


def shards(tasks: Sequence[FrameTask], size: int) -> Iterator[tuple[FrameTask, ...]]:
    """Consecutive slices of at most ``size`` tasks."""
    if size < 1:
        raise ValueError("shard size must be at least 1")
    for start in range(0, len(tasks), size):
        yield tuple(tasks[start : start + size])


def run_with_executor(
    tasks: Sequence[FrameTask],
    executor: concurrent.futures.Executor,
    client: ClientSpec,
    log: ResultsLog,
    *,
    shard_size: int = 32,
    on_result: OnResult | None = None,
    shard_runner: Callable[[Shard], list[FrameResult]] = run_shard,
) -> int:
    """Map :func:`run_shard` over ``executor`` and log every shard's results as it completes.

    On an exception (including KeyboardInterrupt) the shards not yet started are cancelled;
    what was logged stays.

    Returns
    -------
    int
        The number of results logged.
    """
    futures = [
        executor.submit(shard_runner, Shard(client, chunk)) for chunk in shards(tasks, shard_size)
    ]
    logged = 0
    try:
        for future in concurrent.futures.as_completed(futures):
            for result in future.result():
                log.append(result)
                logged += 1
                if on_result is not None:
                    on_result(result)
    except BaseException:
        for future in futures:
            future.cancel()
        raise
    return logged


@dataclass(frozen=True)
class ExecutorHandle:
    """An executor and how to release it (a Dask client must be closed too)."""

    executor: concurrent.futures.Executor
    description: str
    close: Callable[[], None]


def make_executor(spec: str, workers: int | None = None) -> ExecutorHandle:
    """Build the executor ``--executor`` names.

    Parameters
    ----------
    spec : str
        ``"thread"``, ``"process"``, ``"dask"`` (a local Dask cluster) or
        ``"dask:ADDRESS"`` (an existing scheduler, e.g. ``dask:tcp://10.0.0.5:8786``).
    workers : int, optional
        Worker count for thread, process and local Dask (default: the executor's own).

    Raises
    ------
    EvaluationError
        For an unknown spec, or ``dask`` without the ``[dask]`` extra installed.
    """
    kind, _, address = spec.partition(":")
    if kind == "thread":
        thread_pool = concurrent.futures.ThreadPoolExecutor(max_workers=workers)
        return ExecutorHandle(
            thread_pool, f"threads ({workers or 'default'})", thread_pool.shutdown
        )
    if kind == "process":
        process_pool = concurrent.futures.ProcessPoolExecutor(max_workers=workers)
        return ExecutorHandle(
            process_pool, f"processes ({workers or os.cpu_count()})", process_pool.shutdown
        )
    if kind == "dask":
        try:
            import distributed  # the [dask] extra; imported only when asked for
        except ImportError as exc:
            raise EvaluationError(
                "--executor dask needs the dask extra: pip install 'onelamp[dask]'"
            ) from exc
        if address:
            dask_client = distributed.Client(address)
        else:
            dask_client = distributed.Client(
                n_workers=workers, threads_per_worker=1, processes=True
            )
        executor = dask_client.get_executor()

        def close() -> None:
            executor.shutdown(wait=False)
            dask_client.close()

        where = address or "local cluster"
        return ExecutorHandle(executor, f"dask ({where})", close)
    raise EvaluationError(f"unknown executor {spec!r}: use thread, process, dask or dask:ADDRESS")


# --- summary of a run -------------------------------------------------------------------------


@dataclass(frozen=True)
class RunSummary:
    """Counts of one invocation (not of the whole log).

    ``sent`` counts the tasks of this run, ``unsendable`` those of them that needed no request
    (no lamp in view); ``skipped`` the tasks already logged by an earlier run.
    """

    sent: int
    skipped: int
    ok: int
    failed: int
    seconds: float
    unsendable: int = 0
    # Retries the clients made (429/503 answers, connect errors), by reason.
    retries: dict[str, int] = field(default_factory=dict)

    @property
    def rate(self) -> float:
        """Requests per second of this invocation."""
        return self.sent / self.seconds if self.seconds > 0 else math.nan

    def to_json(self) -> dict[str, Any]:
        """JSON object."""
        rate = self.rate
        return {
            "sent": self.sent,
            "skipped": self.skipped,
            "ok": self.ok,
            "failed": self.failed,
            "unsendable": self.unsendable,
            "retries": dict(self.retries),
            "seconds": self.seconds,
            "requests_per_s": rate if math.isfinite(rate) else None,
        }
