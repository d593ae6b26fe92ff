"""The async client shares the sync client's surface, request building and error mapping."""

from __future__ import annotations

import asyncio
import inspect
import json

import pytest

from client import AsyncOneLampClient, Lamp, OneLampClient, RateLimitedError, UnknownLampError
from tests.support.answers import locate_answer


def test_async_client_has_every_sync_method() -> None:
    sync = {n for n in dir(OneLampClient) if not n.startswith("_")} - {"close"}
    assert sync <= set(dir(AsyncOneLampClient))
    assert inspect.iscoroutinefunction(AsyncOneLampClient.aclose)


def test_async_get_list_iterate_and_close(
    fake, async_onelamp: AsyncOneLampClient, pwm_lamp
) -> None:
    async def scenario() -> None:
        async with async_onelamp as onelamp:
            fake.reply(200, pwm_lamp, headers={"ETag": '"2"'})
            lamp = await onelamp.get_lamp("lab", "L-1")
            assert isinstance(lamp, Lamp) and lamp.etag == '"2"'

            fake.reply(200, {"items": [pwm_lamp], "total": 2}).reply(
                200, {"items": [pwm_lamp], "total": 2}
            )
            ids = [item.lamp_id async for item in onelamp.iter_lamps("lab", page_size=1)]
            assert ids == ["L-1", "L-1"]

            fake.reply(200, locate_answer({"x": 1, "y": 2, "z": 0}, "rss-aoa"))
            fix = await onelamp.locate_frame(b"\x89PNG\r\n\x1a\n", {"building_id": "lab"})
            assert fix.position.y == 2.0

    asyncio.run(scenario())
    assert fake.requests[0].headers["X-API-Key"] == "sk-test"
    assert fake.requests[-1].url.path == "/v1/locate/frame"
    # The async client sends the frame as the body too.
    assert fake.requests[-1].headers["Content-Type"] == "image/png"
    assert fake.requests[-1].content == b"\x89PNG\r\n\x1a\n"
    assert fake.requests[-1].headers["X-Frame-Meta"] == '{"building_id":"lab"}'


def test_async_errors_and_retries(fake, async_onelamp: AsyncOneLampClient, pwm_lamp) -> None:
    async def scenario() -> None:
        async with async_onelamp as onelamp:
            fake.problem(404, "unknown-lamp")
            with pytest.raises(UnknownLampError):
                await onelamp.locate({"building_id": "lab"})

            fake.problem(429, "rate-limited", headers={"Retry-After": "1"})
            with pytest.raises(RateLimitedError):
                await onelamp.list_buildings()

            fake.problem(429, "rate-limited", headers={"Retry-After": "0"}).reply(201, pwm_lamp)
            await onelamp.create_lamp("lab", pwm_lamp, idempotency_key="k-1")

    asyncio.run(scenario())
    assert len(fake.sleeps) == 3 + 1  # awaited through the injected async sleep
    assert json.loads(fake.requests[-1].content)["lamp_id"] == "L-1"
