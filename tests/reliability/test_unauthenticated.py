"""What a client without a valid key can cost: its failed authentications are limited per
client address (429 + Retry-After, memory and Redis), also when the Idempotency-Key middleware
looks the key up, and neither an upload nor a JSON body is read before its key is screened."""

from __future__ import annotations

import asyncio
import time
import uuid
from collections.abc import AsyncIterator
from pathlib import Path
from typing import Any

import httpx
import pytest
from fastapi.testclient import TestClient
from sqlalchemy import event
from uvicorn.middleware.proxy_headers import ProxyHeadersMiddleware

from server.api.operations import PUBLIC_PATHS
from server.api.ratelimit import client_address
from server.api.routing import KeyFirstRoute
from server.app import create_app
from tests.api.bodies import assert_problem, make_lab
from tests.conftest import ADMIN_KEY
from tests.reliability.helpers import app_client, migrate, new_key, settings_for
from tests.reliability.test_auth_scopes import _concrete, _is_api, _routes
from tests.reliability.test_overload import REDIS_URL, _redis_or_skip

WRONG = {"X-API-Key": "olk.key_0123456789ab.a-guess"}
# Three failures per address, refilled slowly enough that a test never sees one come back.
LIMIT = {"rate_unauthenticated_per_s": 0.1, "rate_unauthenticated_burst": 3}


@pytest.fixture
def url(tmp_path: Path) -> str:
    u = f"sqlite:///{tmp_path / 'onelamp.sqlite3'}"
    migrate(u)
    return u


def _from(app: Any, host: str) -> TestClient:
    """Another client address on a running app (the app's lifespan is already entered)."""
    return TestClient(app, raise_server_exceptions=False, client=(host, 40000))


def test_client_address_is_the_ip_and_ipv6_is_grouped_by_64() -> None:
    assert client_address("203.0.113.7") == "203.0.113.7"
    assert client_address("2001:db8:1:2:aaaa::1") == client_address("2001:db8:1:2:bbbb::9")
    assert client_address("2001:db8:1:2::1") == "2001:db8:1:2::/64"
    assert client_address("2001:db8:1:3::1") != client_address("2001:db8:1:2::1")
    assert client_address("::ffff:203.0.113.7") == "203.0.113.7"
    assert client_address(None) == "unknown"


def test_failed_authentications_are_limited_per_address(url: str) -> None:
    with app_client(url, **LIMIT) as admin:
        _, phone = new_key(admin, "locate")
        revoked_id, revoked = new_key(admin, "locate", name="old")
        assert admin.delete(f"/v1/keys/{revoked_id}").status_code == 204
        a = _from(admin.app, "203.0.113.7")
        # No key, a wrong key, a revoked key: each spends one of the address's failures.
        for headers in ({}, WRONG, {"X-API-Key": revoked}):
            assert_problem(a.get("/v1/ping", headers=headers), 401, "unauthorized")
        r = a.get("/v1/ping", headers=WRONG)
        body = assert_problem(r, 429, "rate-limited")
        assert int(r.headers["Retry-After"]) == body["retry_after_s"] >= 1
        assert "failed authentications" in body["detail"]
        assert_problem(a.post("/v1/locate/frame"), 429)
        # Locked out, the address is refused before its key is looked up: a right guess (a
        # valid key this worker has not seen) is answered like a wrong one ...
        assert_problem(a.get("/v1/ping", headers={"X-API-Key": phone}), 429)
        # ... while a key this worker confirmed lately, and the admin key, still pass: phones
        # behind the same NAT as the guesser keep working. Revoked, it is refused again.
        known_id, known = new_key(admin, "locate", name="known")
        assert admin.get("/v1/ping", headers={"X-API-Key": known}).status_code == 200
        assert a.get("/v1/ping", headers={"X-API-Key": known}).status_code == 200
        assert a.get("/v1/buildings", headers={"X-API-Key": ADMIN_KEY}).status_code == 200
        assert admin.delete(f"/v1/keys/{known_id}").status_code == 204
        assert_problem(a.get("/v1/ping", headers={"X-API-Key": known}), 429)
        # Another address has its own budget, and keys work from it.
        b = _from(admin.app, "198.51.100.9")
        assert_problem(b.get("/v1/ping", headers=WRONG), 401)
        assert b.get("/v1/ping", headers={"X-API-Key": phone}).status_code == 200
        metrics = admin.get("/metrics").text
        assert 'onelamp_rate_limited_total{scope="unauthenticated"}' in metrics


def test_valid_keys_never_spend_the_budget_and_a_lockout_ends(url: str) -> None:
    with app_client(url, rate_unauthenticated_per_s=1.0, rate_unauthenticated_burst=3) as c:
        _, phone = new_key(c, "locate")
        h = {"X-API-Key": phone}
        for _ in range(20):
            assert c.get("/v1/ping", headers=h).status_code == 200
            assert c.get("/v1/buildings").status_code == 200  # the admin key
        statuses = [c.get("/v1/ping", headers=WRONG).status_code for _ in range(4)]
        assert statuses == [401, 401, 401, 429]
        assert c.get("/v1/ping", headers=h).status_code == 200  # known here: passes
        _, fresh = new_key(c, "locate", name="fresh")
        r = c.get("/v1/ping", headers={"X-API-Key": fresh})  # never seen here: locked out
        assert_problem(r, 429)
        time.sleep(int(r.headers["Retry-After"]) + 0.05)
        assert c.get("/v1/ping", headers={"X-API-Key": fresh}).status_code == 200


def test_the_budget_is_shared_by_workers_through_redis(url: str) -> None:
    _redis_or_skip()
    import redis

    prefix = f"onelamp-test-{uuid.uuid4().hex[:8]}:"
    with (
        app_client(url, redis_url=REDIS_URL, redis_prefix=prefix, **LIMIT) as a,
        app_client(url, redis_url=REDIS_URL, redis_prefix=prefix, **LIMIT) as b,
    ):
        statuses = [w.get("/v1/ping", headers=WRONG).status_code for w in (a, b, a, b, a)]
        assert statuses == [401, 401, 401, 429, 429], statuses
        client = redis.Redis.from_url(REDIS_URL)
        try:
            assert client.pttl(f"{prefix}rl:unauthenticated:testclient") > 0
        finally:
            for k in client.scan_iter(f"{prefix}*"):
                client.delete(k)


def test_forwarded_for_counts_only_from_a_trusted_proxy(url: str) -> None:
    app = create_app(settings_for(url, **LIMIT))
    # What `onelamp serve --proxy-headers --forwarded-allow-ips 10.0.0.2` runs the app in.
    behind = ProxyHeadersMiddleware(app, trusted_hosts="10.0.0.2")
    with TestClient(behind, raise_server_exceptions=False, client=("10.0.0.2", 40000)) as proxy:

        def via_proxy(client_ip: str) -> int:
            xff = {"X-Forwarded-For": f"192.0.2.1, {client_ip}"}  # the client's own entry first
            return proxy.get("/v1/ping", headers={**WRONG, **xff}).status_code

        assert [via_proxy("203.0.113.7") for _ in range(4)] == [401, 401, 401, 429]
        assert via_proxy("203.0.113.8") == 401  # another client behind the same proxy
        # A client that is not a trusted proxy cannot pick its bucket with the header.
        direct = TestClient(behind, raise_server_exceptions=False, client=("198.51.100.9", 1))
        spoofed = [
            direct.get("/v1/ping", headers={**WRONG, "X-Forwarded-For": f"192.0.2.{i}"})
            for i in range(4)
        ]
        assert [r.status_code for r in spoofed] == [401, 401, 401, 429]


# Each upload route, and what its key must hold.
UPLOAD_ROUTES = [
    "/v1/locate/frame",
    "/v1/cameras/vivo-y3/intrinsics:calibrate",
    "/v1/cameras/vivo-y3/row-time:calibrate",
    "/v1/buildings/lab/lamps/L-017/references",
]
BOUNDARY = "onelamp-test-boundary"


async def _post_counting(app: Any, path: str, headers: dict[str, str], chunks: int) -> Any:
    """POST a multipart body of ``chunks`` x 64 KiB, streamed without a Content-Length, and
    count how many of its chunks the app pulled."""
    pulled = {"chunks": 0}

    async def body() -> AsyncIterator[bytes]:
        head = (
            f'--{BOUNDARY}\r\nContent-Disposition: form-data; name="meta"\r\n\r\n{{}}\r\n'
            f'--{BOUNDARY}\r\nContent-Disposition: form-data; name="image"; filename="f.jpg"'
            "\r\nContent-Type: image/jpeg\r\n\r\n"
        )
        pulled["chunks"] += 1
        yield head.encode()
        for _ in range(chunks):
            pulled["chunks"] += 1
            yield b"\xff" * 65536
        pulled["chunks"] += 1
        yield f"\r\n--{BOUNDARY}--\r\n".encode()

    ctype = {"Content-Type": f"multipart/form-data; boundary={BOUNDARY}"}
    transport = httpx.ASGITransport(app=app)
    async with httpx.AsyncClient(transport=transport, base_url="http://test") as client:
        r = await client.post(path, content=body(), headers={**ctype, **headers})
    return r, pulled["chunks"]


@pytest.mark.parametrize("path", UPLOAD_ROUTES)
def test_an_upload_is_refused_before_its_body_is_read(url: str, path: str) -> None:
    with app_client(url) as c:
        make_lab(c)
        for headers in ({}, WRONG):
            r, pulled = asyncio.run(_post_counting(c.app, path, headers, chunks=400))  # 25 MiB
            assert_problem(r, 401)
            assert pulled == 0, f"{pulled} chunks of an unauthenticated upload were read"
        # The control: with a key the same stream is read to its end (and then judged).
        r, pulled = asyncio.run(_post_counting(c.app, path, {"X-API-Key": ADMIN_KEY}, chunks=4))
        assert r.status_code not in (401, 403, 500), r.text
        assert pulled == 6


PAD_CHUNKS = 14  # x 64 KiB: a 900 kB JSON body, under the 1 MB limit
JSON_ROUTES = ["/v1/locate", "/v1/buildings", "/v1/keys"]


async def _json_counting(
    app: Any,
    path: str,
    headers: dict[str, str],
    *,
    method: str = "POST",
    chunks: int = PAD_CHUNKS,
    host: str = "127.0.0.1",
    content_type: str | None = "application/json",
) -> Any:
    """Send a JSON object padded to ``chunks`` x 64 KiB, streamed without a Content-Length
    from ``host``, and count how many of its chunks the app pulled."""
    pulled = {"chunks": 0}

    async def body() -> AsyncIterator[bytes]:
        pulled["chunks"] += 1
        yield b'{"building_id": "lab", "pad": "'
        for _ in range(chunks):
            pulled["chunks"] += 1
            yield b"x" * 65536
        pulled["chunks"] += 1
        yield b'"}'

    ctype = {"Content-Type": content_type} if content_type else {}
    transport = httpx.ASGITransport(app=app, client=(host, 40000))
    async with httpx.AsyncClient(transport=transport, base_url="http://test") as client:
        r = await client.request(method, path, content=body(), headers={**ctype, **headers})
    return r, pulled["chunks"]


@pytest.mark.parametrize("path", JSON_ROUTES)
def test_a_json_body_without_a_key_is_refused_before_it_is_read(url: str, path: str) -> None:
    with app_client(url) as c:
        r, pulled = asyncio.run(_json_counting(c.app, path, {}))
        body = assert_problem(r, 401, "unauthorized")
        assert body["detail"] == "Send an API key in the X-API-Key header."
        assert r.headers["X-Request-ID"] == body["request_id"]
        assert pulled == 0, f"{pulled} chunks of a keyless JSON body were read"
        # A wrong key (well formed, an unknown key id, or malformed) is looked up or refused
        # before the body is read, also through the Idempotency-Key middleware, and charged.
        charged = c.app.state.rate_limiter.memory._tat.get("unauthenticated:127.0.0.1", 0.0)
        wrong = [WRONG, {"X-API-Key": "x"}, {"X-API-Key": "olk.key_0123456789ab." + "y" * 300}]
        if path != "/v1/locate":
            wrong.append({**WRONG, "Idempotency-Key": "k-1"})
        for headers in wrong:
            r, pulled = asyncio.run(_json_counting(c.app, path, headers))
            assert_problem(r, 401, "unauthorized")
            assert pulled == 0, f"{pulled} chunks of a fake-key JSON body were read"
        after = c.app.state.rate_limiter.memory._tat["unauthenticated:127.0.0.1"]
        assert after > charged, "the failures were not charged to the address"
        # A right key gets the whole body read, and judged (an unknown field).
        r, pulled = asyncio.run(_json_counting(c.app, path, {"X-API-Key": ADMIN_KEY}))
        assert_problem(r, 422, "validation-error")
        assert pulled == PAD_CHUNKS + 2


def test_a_locked_out_address_is_refused_before_its_json_body_is_read(url: str) -> None:
    locked = "203.0.113.7"
    with app_client(url, **LIMIT) as admin:
        _, unseen = new_key(admin, "locate", "survey", "admin")
        a = _from(admin.app, locked)
        statuses = [a.get("/v1/ping", headers=WRONG).status_code for _ in range(4)]
        assert statuses == [401, 401, 401, 429]
        idem = {"Idempotency-Key": "locked-1"}
        for path in JSON_ROUTES:
            for headers in ({}, WRONG, {"X-API-Key": unseen}, {**WRONG, **idem}):
                r, pulled = asyncio.run(_json_counting(admin.app, path, headers, host=locked))
                body = assert_problem(r, 429, "rate-limited")
                assert int(r.headers["Retry-After"]) == body["retry_after_s"] >= 1
                assert r.headers["X-Request-ID"] == body["request_id"]
                assert pulled == 0, (path, headers, pulled)
            # The admin key passes the lockout and is read as usual.
            h = {"X-API-Key": ADMIN_KEY}
            r, pulled = asyncio.run(_json_counting(admin.app, path, h, host=locked))
            assert_problem(r, 422, "validation-error")
            assert pulled == PAD_CHUNKS + 2


def test_every_route_with_a_body_screens_the_key_before_reading_it(url: str) -> None:
    with app_client(url, rate_unauthenticated_burst=10_000) as c:
        checked = 0
        for route in _routes(c.app):
            if not _is_api(route) or route.path in PUBLIC_PATHS:
                continue
            original = route.original_route
            for method in sorted(route.methods & {"POST", "PUT", "PATCH"}):
                where = f"{method} {route.path}"
                assert isinstance(original, KeyFirstRoute), f"{where}: not a KeyFirstRoute"
                assert original.screens_key_first, f"{where} does not screen its key first"

                # No Content-Type: a multipart-only route would otherwise be refused 415 by
                # the body limit, and an unscreened JSON route reads the body all the same.
                path = _concrete(route.path)
                r, pulled = asyncio.run(
                    _json_counting(c.app, path, {}, method=method, chunks=2, content_type=None)
                )
                assert_problem(r, 401, "unauthorized")
                assert pulled == 0, f"{where}: {pulled} chunks read without a key"
                checked += 1
        assert checked >= 20


def _count_key_lookups(app: Any) -> dict[str, int]:
    """How many statements read the api_keys table, from now on."""
    seen = {"lookups": 0}

    def count(conn: Any, cursor: Any, statement: str, *args: Any) -> None:
        if "api_keys" in statement:
            seen["lookups"] += 1

    event.listen(app.state.engine, "before_cursor_execute", count)
    return seen


def test_idempotency_key_lookups_respect_the_lockout_and_are_charged_once(url: str) -> None:
    building = {"building_id": "lab", "name": "Lab"}
    with app_client(url, **LIMIT) as admin:
        _, unseen = new_key(admin, "survey")
        seen = _count_key_lookups(admin.app)
        a = _from(admin.app, "203.0.113.7")

        def post(headers: dict[str, str], idem: str) -> Any:
            return a.post(
                "/v1/buildings", json=building, headers={**headers, "Idempotency-Key": idem}
            )

        # Each wrong key is looked up once (by the middleware, not again by the route) and
        # charged once: three failures, then the lockout.
        answers = [post(WRONG, f"guess-{i}") for i in range(4)]
        assert [r.status_code for r in answers] == [401, 401, 401, 429]
        assert answers[0].json()["detail"].startswith("The API key is unknown")
        assert seen["lookups"] == 4
        # Locked out, the address costs no lookup, with a wrong key or a right guess (which
        # the middleware's lookup would also have made known here, passing the lockout) ...
        for headers in (WRONG, {"X-API-Key": unseen}):
            r = post(headers, "guess-locked")
            assert_problem(r, 429, "rate-limited")
            assert int(r.headers["Retry-After"]) >= 1
        assert seen["lookups"] == 4
        # ... while the admin key still creates, once.
        r = post({"X-API-Key": ADMIN_KEY}, "create-lab")
        assert r.status_code == 201, r.text
        again = post({"X-API-Key": ADMIN_KEY}, "create-lab")
        assert again.headers["Idempotent-Replayed"] == "true"


def test_routes_without_a_key_are_limited_per_address(url: str) -> None:
    # /readyz asks the database and /metrics reads every worker's files: a flood from one
    # address must not cost those without bound.
    with app_client(url, rate_public_per_s=0.1, rate_public_burst=3) as c:
        for path in ("/healthz", "/readyz", "/metrics"):
            assert c.get(path).status_code == 200
        for path in ("/healthz", "/readyz", "/metrics"):
            r = c.get(path)
            assert_problem(r, 429, "rate-limited")
            assert int(r.headers["Retry-After"]) >= 1
        # another address has its own bucket; keyed routes never spend this one
        assert _from(c.app, "198.51.100.9").get("/healthz").status_code == 200
        assert c.get("/v1/buildings").status_code == 200
