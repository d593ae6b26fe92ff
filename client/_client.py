"""The HTTP clients: :class:`OneLampClient` (sync) and :class:`AsyncOneLampClient`.

Both expose the same methods (:class:`~client._endpoints.Endpoints`); they differ only in how a
:class:`~client._core.Call` is sent and how the client waits between retries.
"""

from __future__ import annotations

import asyncio
import time
from collections import Counter
from collections.abc import AsyncIterator, Awaitable, Callable, Iterator
from types import TracebackType
from typing import Any, Self, TypeVar, Unpack

import httpx

from client._core import (
    DEFAULT_USER_AGENT,
    Call,
    ClientOptions,
    Outcome,
    RetryPolicy,
    http_client_options,
    next_offset,
    retry_reason,
)
from client._endpoints import Endpoints, PageCall

T = TypeVar("T")


class _ClientBase(Endpoints):
    """Configuration both clients share."""

    def __init__(self, base_url: str, api_key: str | None, options: ClientOptions) -> None:
        self.base_url = base_url
        self.retry_policy = RetryPolicy(
            max_retries=options.get("max_retries", 3),
            backoff_s=options.get("backoff_s", 0.5),
            max_backoff_s=options.get("max_backoff_s", 30.0),
        )
        self._http_options = http_client_options(
            base_url,
            api_key,
            timeout=options.get("timeout", 10.0),
            user_agent=options.get("user_agent", DEFAULT_USER_AGENT),
        )
        # Retries this client made, by reason ("503 overloaded", "connect error", ...): a batch
        # run reports them, so an overloaded server is seen rather than hidden by the retries.
        self.retries: Counter[str] = Counter()

    def _note_retry(self, outcome: Outcome) -> None:
        self.retries[retry_reason(outcome)] += 1

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.base_url!r})"


class OneLampClient(_ClientBase):
    """Synchronous client of the OneLamp v1 API.

    Parameters
    ----------
    base_url
        Server root, e.g. ``"http://127.0.0.1:8000"``.
    api_key
        Sent as ``X-API-Key``; None sends no key (only public routes will answer).
    transport
        An ``httpx`` transport, e.g. ``httpx.MockTransport`` in tests.
    sleep
        How to wait between retries (tests pass a recorder instead of sleeping).
    **options
        ``timeout``, ``max_retries``, ``backoff_s``, ``max_backoff_s``, ``user_agent``
        (see :class:`~client._core.ClientOptions`).

    Use it as a context manager, or call :meth:`close`::

        with OneLampClient("http://127.0.0.1:8000", api_key) as onelamp:
            fix = onelamp.locate(request)
    """

    def __init__(
        self,
        base_url: str,
        api_key: str | None = None,
        *,
        transport: httpx.BaseTransport | None = None,
        sleep: Callable[[float], None] = time.sleep,
        **options: Unpack[ClientOptions],
    ) -> None:
        super().__init__(base_url, api_key, options)
        self._http = httpx.Client(transport=transport, **self._http_options)
        self._sleep = sleep

    def _run(self, call: Call[T]) -> T:
        request = call.build(self._http)
        attempt = 0
        while True:
            outcome: Outcome
            try:
                outcome = self._http.send(request)
            except httpx.TransportError as exc:
                outcome = exc
            delay = self.retry_policy.delay(call, attempt, outcome)
            if delay is None:
                return call.finish(outcome)
            self._note_retry(outcome)
            self._sleep(delay)
            attempt += 1

    def _iterate(self, page_call: PageCall) -> Iterator[Any]:
        offset: int | None = 0
        while offset is not None:
            page = self._run(page_call(offset))
            yield from page.items
            offset = next_offset(page, offset)

    def close(self) -> None:
        """Close the connection pool."""
        self._http.close()

    def __enter__(self) -> Self:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        self.close()


class AsyncOneLampClient(_ClientBase):
    """Asynchronous client: every method of :class:`OneLampClient`, awaited.

    ``await client.get_lamp(...)``; ``iter_*`` return async iterators (``async for``). Static
    type checkers see the synchronous return annotations (the methods are shared).
    ``sleep`` must be awaitable (default :func:`asyncio.sleep`).
    """

    def __init__(
        self,
        base_url: str,
        api_key: str | None = None,
        *,
        transport: httpx.AsyncBaseTransport | None = None,
        sleep: Callable[[float], Awaitable[None]] = asyncio.sleep,
        **options: Unpack[ClientOptions],
    ) -> None:
        super().__init__(base_url, api_key, options)
        self._http = httpx.AsyncClient(transport=transport, **self._http_options)
        self._sleep = sleep

    async def _run(self, call: Call[T]) -> T:
        request = call.build(self._http)
        attempt = 0
        while True:
            outcome: Outcome
            try:
                outcome = await self._http.send(request)
            except httpx.TransportError as exc:
                outcome = exc
            delay = self.retry_policy.delay(call, attempt, outcome)
            if delay is None:
                return call.finish(outcome)
            self._note_retry(outcome)
            await self._sleep(delay)
            attempt += 1

    async def _iterate(self, page_call: PageCall) -> AsyncIterator[Any]:
        offset: int | None = 0
        while offset is not None:
            page = await self._run(page_call(offset))
            for item in page.items:
                yield item
            offset = next_offset(page, offset)

    async def aclose(self) -> None:
        """Close the connection pool."""
        await self._http.aclose()

    async def __aenter__(self) -> Self:
        return self

    async def __aexit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        await self.aclose()
