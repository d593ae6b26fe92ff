"""One app key, many phones: each client address has its own bucket within a key, so one
abuser of a shared locate key spends its own bucket, not every phone's (issue 13).

Real HTTP through ``onelamp serve``: the clients connect from different loopback addresses
(127.0.0.2, 127.0.0.3), which is what the limit is keyed by.
"""

from __future__ import annotations

from pathlib import Path

import httpx

from server.api.ratelimit import RateLimiter, enforce
from server.errors import RateLimited
from server.settings import Settings
from tests.reliability.live import live_server


def _client(url: str, address: str, key: str) -> httpx.Client:
    transport = httpx.HTTPTransport(local_address=address)
    return httpx.Client(base_url=url, headers={"X-API-Key": key}, transport=transport, timeout=10)


def test_an_abuser_of_a_shared_key_does_not_starve_the_other_phones(tmp_path: Path) -> None:
    # Before: 60 cheap pings from one address emptied the key's bucket of 40 and every
    # other phone got 429 until it refilled.
    rates = {
        "rate_locate_per_s": 0.1,
        "rate_locate_burst": 40,
        "rate_per_client_per_s": 0.1,
        "rate_per_client_burst": 10,
    }
    with live_server(tmp_path, **rates) as live:
        with _client(live.url, "127.0.0.2", live.locate_key) as abuser:
            codes = [abuser.get("/v1/ping").status_code for _ in range(60)]
            assert codes[:10] == [200] * 10 and set(codes[10:]) == {429}
            refused = abuser.get("/v1/ping")
            assert "This address" in refused.json()["detail"] and refused.headers["Retry-After"]
        with _client(live.url, "127.0.0.3", live.locate_key) as phone:
            assert [phone.get("/v1/ping").status_code for _ in range(10)] == [200] * 10


def _allowed(limiter: RateLimiter, key_id: str, address: str) -> bool:
    try:
        enforce(limiter, "locate", key_id, address)
    except RateLimited:
        return False
    return True


def test_the_key_bucket_still_bounds_all_clients_together() -> None:
    limiter = RateLimiter(
        Settings(
            rate_locate_per_s=0.001,
            rate_locate_burst=5,
            rate_per_client_per_s=0.001,
            rate_per_client_burst=3,
        )
    )
    per_address = {
        address: [_allowed(limiter, "k1", address) for _ in range(4)] for address in ("a", "b")
    }
    # "a" is stopped by its own bucket (the key keeps 2); "b" then by the key's.
    assert per_address == {"a": [True, True, True, False], "b": [True, True, False, False]}
    # Another key's clients have their own buckets.
    assert _allowed(limiter, "k2", "a")
    # A client rate of 0 switches the per-client bucket off.
    open_limiter = RateLimiter(Settings(rate_per_client_per_s=0, rate_locate_burst=5))
    assert all(_allowed(open_limiter, "k1", "a") for _ in range(5))
