"""Uploads are parsed in memory within the worker's budget (server/api/uploads.py), spooled to
temporary files past it, and the budget is given back after every request, whatever its end."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest
import starlette.formparsers

from server.api import uploads
from tests.reliability.helpers import app_client, migrate


@pytest.fixture
def url(tmp_path: Path) -> str:
    u = f"sqlite:///{tmp_path / 'up.sqlite3'}"
    migrate(u)
    return u


@pytest.fixture
def spooled(monkeypatch: pytest.MonkeyPatch) -> list[Any]:
    """Every temporary file Starlette's parser makes, to see whether it went to disk."""
    made: list[Any] = []
    real = starlette.formparsers.SpooledTemporaryFile

    def recording(*args: Any, **kwargs: Any) -> Any:
        f = real(*args, **kwargs)
        made.append(f)
        return f

    monkeypatch.setattr(starlette.formparsers, "SpooledTemporaryFile", recording)
    return made


def _frame() -> bytes:
    """A JPEG well past Starlette's 1 MB spool size (noise does not compress)."""
    noise = np.random.default_rng(3).integers(0, 255, (1500, 2000), dtype=np.uint8)
    ok, buf = cv2.imencode(".jpg", noise, [cv2.IMWRITE_JPEG_QUALITY, 95])
    assert ok and buf.size > 2_000_000
    return buf.tobytes()


def _post(
    client: Any, data: bytes, meta: str = '{"building_id": "none", "camera_id": "none"}'
) -> Any:
    return client.post(
        "/v1/locate/frame", files={"image": ("f.jpg", data, "image/jpeg")}, data={"meta": meta}
    )


def test_a_frame_is_parsed_in_memory_and_the_budget_returned(url: str, spooled: list) -> None:
    with app_client(url) as client:
        r = _post(client, _frame())
        assert r.status_code == 404, r.text  # parsed, read, then no such building
        assert spooled and not any(f._rolled for f in spooled)
        # Bad meta (422) and a broken body (400) give it back too.
        assert _post(client, _frame(), meta="{").status_code == 422
        broken = client.post(
            "/v1/locate/frame",
            content=b"--x\r\nContent-Disposition: form-data; name=image; filename=a\r\n\r\n"
            + b"\0" * 2_000_000,
            headers={"Content-Type": "multipart/form-data; boundary=x"},
        )
        assert broken.status_code in (400, 422), broken.text
    assert uploads._memory.held == 0
    assert all(f.closed for f in spooled)


def test_past_the_budget_a_body_is_spooled_to_disk(url: str, spooled: list) -> None:
    with app_client(url, max_upload_memory_bytes=1_000_000) as client:
        r = _post(client, _frame())
        assert r.status_code == 404, r.text
    assert any(f._rolled for f in spooled)
    assert uploads._memory.held == 0


def test_an_image_part_in_memory_reaches_the_route_without_a_copy(
    spooled: list, monkeypatch: pytest.MonkeyPatch
) -> None:
    """No write goes through a thread, no temporary file is written, and the bytes handed on
    are the in-memory file's own buffer."""
    import asyncio

    import starlette.datastructures
    from starlette.datastructures import Headers

    threaded: list[Any] = []
    real_run = starlette.datastructures.run_in_threadpool

    async def recording_run(func: Any, *args: Any) -> Any:
        threaded.append(func)
        return await real_run(func, *args)

    monkeypatch.setattr(starlette.datastructures, "run_in_threadpool", recording_run)

    frame = _frame()
    boundary = "b0undary"
    body = (
        (
            f'--{boundary}\r\nContent-Disposition: form-data; name="image"; filename="f.jpg"\r\n'
            "Content-Type: image/jpeg\r\n\r\n"
        ).encode()
        + frame
        + f"\r\n--{boundary}--\r\n".encode()
    )

    async def chunks() -> Any:
        for i in range(0, len(body), 65536):
            yield body[i : i + 65536]

    async def parse(in_memory: bool) -> tuple[Any, uploads.Upload]:
        headers = Headers({"content-type": f"multipart/form-data; boundary={boundary}"})
        parser = uploads._Parser(headers, chunks(), in_memory=in_memory, max_part_size=10**6)
        form = await parser.parse()
        return form, uploads.Upload({"image": form.getlist("image")})

    form, upload = asyncio.run(parse(in_memory=True))
    part = upload.file("image").file
    data = upload.data("image", len(frame))
    assert data == frame
    assert data is part.getvalue()  # the buffer itself, not a copy of it
    assert not any(f._rolled for f in spooled)
    assert not threaded
    form, upload = asyncio.run(parse(in_memory=False))
    assert upload.data("image", len(frame)) == frame
    assert any(f._rolled for f in spooled)
    assert threaded  # past 1 MB Starlette writes through the threadpool
    asyncio.run(form.close())


def _post_whole(client: Any, data: bytes, **headers: str) -> Any:
    meta = '{"building_id": "none", "camera_id": "none"}'
    return client.post(
        "/v1/locate/frame",
        content=data,
        headers={"Content-Type": "image/jpeg", "X-Frame-Meta": meta, **headers},
    )


def test_a_whole_body_frame_is_held_within_the_budget(url: str, spooled: list) -> None:
    frame = _frame()
    with app_client(url) as client:
        assert _post_whole(client, frame).status_code == 404  # read, then no such building
        assert uploads._memory.held == 0
        # Chunked (no length): the image limit is reserved, and given back.
        chunked = client.post(
            "/v1/locate/frame",
            content=iter([frame[:1000], frame[1000:]]),
            headers={"Content-Type": "image/jpeg", "X-Frame-Meta": '{"building_id": "none"}'},
        )
        assert chunked.status_code in (404, 422), chunked.text
        assert uploads._memory.held == 0
    assert not spooled  # never a temporary file
    with app_client(url, max_upload_memory_bytes=1_000_000) as client:
        r = _post_whole(client, frame)
        assert r.status_code == 503, r.text
        assert r.headers["Retry-After"]
        assert r.json()["type"] == "/problems/overloaded"
    assert uploads._memory.held == 0


def test_a_chunked_whole_body_frame_holds_what_it_sent_not_the_image_limit(
    url: str, spooled: list
) -> None:
    """A body without a declared length grows its hold chunk by chunk: within a budget
    smaller than the image limit (40 MB) a 2-3 MB chunked frame is read, where reserving the
    limit up front answered 503; past the budget it is still 503, and the hold is given back."""
    frame = _frame()
    meta = {"Content-Type": "image/jpeg", "X-Frame-Meta": '{"building_id": "none"}'}
    with app_client(url, max_upload_memory_bytes=len(frame) + 1000) as client:
        chunked = client.post(
            "/v1/locate/frame", content=iter([frame[:1000], frame[1000:]]), headers=meta
        )
        assert chunked.status_code in (404, 422), chunked.text
        assert uploads._memory.held == 0
    with app_client(url, max_upload_memory_bytes=len(frame) // 2) as client:
        chunked = client.post(
            "/v1/locate/frame", content=iter([frame[:1000], frame[1000:]]), headers=meta
        )
        assert chunked.status_code == 503, chunked.text
        assert chunked.headers["Retry-After"]
        assert uploads._memory.held == 0
    assert not spooled
