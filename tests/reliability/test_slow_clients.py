"""Attacks on a real uvicorn worker on loopback, bounded in count and time: slow bodies and
slow headers hold no request slot and are cut off, and a fake key costs the worker almost no
CPU whatever body it sends (measured from /proc, not from the wall clock)."""

from __future__ import annotations

import contextlib
import json
import socket
import threading
import time
from collections.abc import Iterator

import httpx
import pytest

from tests.reliability.helpers import locate_body
from tests.reliability.live import Live, live_server

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def live(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Live]:
    with live_server(
        tmp_path_factory.mktemp("live"),
        body_timeout_s=2,
        body_min_bytes_per_s=50_000,
        header_timeout_s=2,
        rate_unauthenticated_burst=20,
        rate_unauthenticated_per_s=0.01,
    ) as server:
        yield server


def _connect(live: Live) -> socket.socket:
    s = socket.create_connection(("127.0.0.1", live.port), timeout=10)
    s.settimeout(10)
    return s


def _head(path: str, key: str, length: int, host_port: int) -> bytes:
    return (
        f"POST {path} HTTP/1.1\r\nHost: 127.0.0.1:{host_port}\r\n"
        f"Content-Type: application/json\r\nX-API-Key: {key}\r\n"
        f"Content-Length: {length}\r\nConnection: close\r\n\r\n"
    ).encode()


def _read_response(s: socket.socket) -> tuple[int, bytes]:
    """The status and everything up to the connection's close (the answers here close it)."""
    data = b""
    try:
        while chunk := s.recv(65536):
            data += chunk
    except (ConnectionResetError, TimeoutError):
        pass
    if not data.startswith(b"HTTP/1.1 "):
        return 0, data
    return int(data[9:12]), data


def _locate_s(live: Live) -> tuple[int, float]:
    started = time.perf_counter()
    r = httpx.post(
        f"{live.url}/v1/locate",
        json=locate_body(),
        headers={"X-API-Key": live.locate_key},
        timeout=10,
    )
    return r.status_code, time.perf_counter() - started


def test_slow_bodies_hold_no_slot_and_are_cut_off(live: Live) -> None:
    # 300 connections announce a 100 kB locate body with a valid key and send 10 bytes of it:
    # past ONELAMP_MAX_REQUESTS_IN_FLIGHT (128), they used to hold every slot (503s for all).
    held = []
    try:
        for _ in range(300):
            s = _connect(live)
            s.sendall(_head("/v1/locate", live.locate_key, 100_000, live.port) + b'{"pad": "')
            held.append(s)
        time.sleep(0.5)  # every one is past its headers and waiting for its body
        opened = time.monotonic()
        timings = [_locate_s(live) for _ in range(3)]
        assert all(status == 200 for status, _ in timings), timings
        assert min(t for _, t in timings) < 1.0, timings
        assert httpx.get(f"{live.url}/healthz", timeout=5).status_code == 200
        # Cut off once body_timeout_s (2 s) plus 100 kB at 50 kB/s (2 s) is over: 408, closed.
        statuses = [_read_response(s) for s in held[:20]]
        waited = time.monotonic() - opened
        assert [status for status, _ in statuses] == [408] * 20, statuses[0]
        assert b"/problems/request-timeout" in statuses[0][1]
        assert waited < 15, waited
    finally:
        for s in held:
            s.close()


def test_slow_headers_are_cut_off(live: Live) -> None:
    s = _connect(live)
    try:
        started = time.monotonic()
        s.sendall(b"POST /v1/locate HTTP/1.1\r\nHost: x\r\nX-API-Key: ")
        for _ in range(40):  # a byte every 0.25 s would keep it open for 10 s
            try:
                s.sendall(b"a")
            except OSError:
                break
            time.sleep(0.25)
            s.settimeout(0.01)
            try:
                if s.recv(1) == b"":
                    break
            except TimeoutError:
                continue
            except OSError:
                break
        assert time.monotonic() - started < 6, "a connection trickling its headers stayed open"
    finally:
        s.close()


def _nested(size: int) -> bytes:
    depth = size // 2
    return b"[" * depth + b"]" * depth


def _send_and_read(live: Live, key: str, body: bytes) -> int:
    s = _connect(live)
    try:
        head = _head("/v1/locate", key, len(body), live.port)

        def push() -> None:
            # Refused before the body was read, the server may close before it is all sent.
            with contextlib.suppress(OSError):
                s.sendall(head + body)

        sender = threading.Thread(target=push)
        sender.start()
        status, _ = _read_response(s)
        sender.join(15)
        return status
    finally:
        s.close()


def test_a_fake_key_megabyte_body_costs_the_worker_little_cpu(live: Live) -> None:
    assert _locate_s(live)[0] == 200  # this worker now knows the phone's key
    body = _nested(960_000)
    fakes = ["bogus", "olk.key_0123456789ab.not-a-key", "x"]
    before = live.cpu_s()
    statuses = [_send_and_read(live, fakes[i % 3], body) for i in range(24)]
    per_request_s = (live.cpu_s() - before) / len(statuses)
    # Each fake key is charged to the address: 20 failures, then the address is locked out.
    assert statuses[:20] == [401] * 20 and statuses[20:] == [429] * 4, statuses
    assert per_request_s < 0.020, f"{per_request_s * 1e3:.1f} ms of server CPU per fake key"
    # A key this worker knows still passes the address's lockout.
    status, _ = _locate_s(live)
    assert status == 200


def test_a_json_body_arrives_then_is_judged(live: Live) -> None:
    # The control: the same framing with a valid key and a whole body is read and answered.
    raw = json.dumps(locate_body()).encode()
    assert _send_and_read(live, live.locate_key, raw) == 200


def test_requests_answered_after_their_body_keep_their_connection(live: Live) -> None:
    with httpx.Client(base_url=live.url, headers={"X-API-Key": live.locate_key}) as c:
        for r in (c.get("/v1/ping"), c.post("/v1/locate", json=locate_body())):
            assert r.status_code == 200
            assert r.headers.get("connection") != "close", r.request.url
