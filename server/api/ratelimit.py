"""Per-key rate limits: a token bucket per (scope, key), answered 429 with ``Retry-After``.

The bucket is the generic cell rate algorithm (GCRA): one timestamp per bucket, the
"theoretical arrival time" ``tat``. A request at ``now`` is allowed when
``tat - burst * interval <= now``; it then moves ``tat`` to ``max(tat, now) + interval``.
That is a token bucket of ``burst`` tokens refilled at ``1 / interval`` per second, kept in a
single number, so it is one atomic Lua script in Redis.

- With ``ONELAMP_REDIS_URL`` the buckets live in Redis and every worker and replica shares
  them. Redis keys expire as soon as their bucket is full again.
- Without it (or while Redis does not answer) each process keeps its own buckets in memory;
  a Redis failure is logged and the process falls back to memory for a few seconds before
  trying Redis again, so an outage of the limiter never becomes an outage of the API.

Rates come from settings per route scope (``rate_<scope>_per_s``, ``rate_<scope>_burst``).
:func:`enforce` is called by the scope check in ``server.api.deps`` after authentication, so
every scoped route is limited with its scope's rate.

Within a key, each client address also has a bucket of its own (``rate_per_client_*``),
spent before the key's: every copy of an app shares one locate key, so without it one client
that extracted the key could spend the key's bucket with cheap calls and get every phone
429s. A refusal by the client's bucket spends nothing of the key's.

Routes that need no key (health, readiness, metrics) spend a bucket of the client address
(``rate_public_*``, :func:`enforce_public`). Requests that fail authentication (no key, a
wrong or revoked key) spend another bucket of their client address
(``rate_unauthenticated_*``, :func:`charge_failed_authentication`). An address that has
emptied it is refused before its key is even looked up
(:func:`refuse_locked_out`), for the ``Retry-After`` it was told: answering a right guess
differently from the 429s would leave guessing unbounded. Valid keys never spend it.

The client address is the connection's peer as uvicorn reports it: with ``--proxy-headers``
that is the ``X-Forwarded-For`` client only when the peer is a proxy listed in
``--forwarded-allow-ips``, so a client cannot pick its own bucket. IPv6 clients are limited
per /64, the block one subscriber usually holds.
"""

from __future__ import annotations

import ipaddress
import logging
import math
import threading
import time
from collections import OrderedDict
from dataclasses import dataclass
from typing import Any, Protocol

from server.errors import RateLimited
from server.settings import Settings

log = logging.getLogger("onelamp.ratelimit")

UNAUTHENTICATED = "unauthenticated"
PUBLIC = "public"
IPV6_PREFIX = 64


@dataclass(frozen=True)
class Rate:
    per_s: float
    burst: int

    @property
    def interval_s(self) -> float:
        return 1.0 / self.per_s


@dataclass(frozen=True)
class Decision:
    allowed: bool
    retry_after_s: float = 0.0


class Backend(Protocol):
    def hit(self, bucket: str, rate: Rate) -> Decision: ...


class MemoryBackend:
    """Buckets of this process: a bounded LRU of ``tat`` per bucket, thread-safe."""

    def __init__(self, max_buckets: int = 100_000, clock: Any = time.monotonic) -> None:
        self._tat: OrderedDict[str, float] = OrderedDict()
        self._lock = threading.Lock()
        self._max = max_buckets
        self._clock = clock

    def hit(self, bucket: str, rate: Rate) -> Decision:
        now = self._clock()
        with self._lock:
            tat = max(self._tat.get(bucket, now), now)
            allow_at = tat + rate.interval_s - rate.burst * rate.interval_s
            if allow_at > now:
                return Decision(False, allow_at - now)
            self._tat[bucket] = tat + rate.interval_s
            self._tat.move_to_end(bucket)
            while len(self._tat) > self._max:
                self._tat.popitem(last=False)
        return Decision(True)

    def reset(self) -> None:
        with self._lock:
            self._tat.clear()


# KEYS[1] bucket; ARGV[1] interval (µs), ARGV[2] burst. Redis' own clock, so workers on
# different machines agree. Returns {allowed, retry_after_us}.
_GCRA_LUA = """
local interval = tonumber(ARGV[1])
local burst = tonumber(ARGV[2])
local t = redis.call('TIME')
local now = tonumber(t[1]) * 1000000 + tonumber(t[2])
local tat = tonumber(redis.call('GET', KEYS[1]) or now)
if tat < now then tat = now end
local new_tat = tat + interval
local allow_at = new_tat - burst * interval
if allow_at > now then
  return {0, allow_at - now}
end
local ttl_ms = math.ceil((new_tat - now) / 1000) + 1
redis.call('SET', KEYS[1], string.format('%d', new_tat), 'PX', ttl_ms)
return {1, 0}
"""


class RedisBackend:
    """Buckets shared by every worker through Redis; falls back to memory while it fails."""

    RETRY_AFTER_FAILURE_S = 5.0

    def __init__(self, url: str, prefix: str, timeout_s: float, fallback: MemoryBackend) -> None:
        import redis

        self._client = redis.Redis.from_url(
            url, socket_timeout=timeout_s, socket_connect_timeout=timeout_s
        )
        self._script = self._client.register_script(_GCRA_LUA)
        self._prefix = f"{prefix}rl:"
        self._fallback = fallback
        self._down_until = 0.0
        self._errors = (redis.RedisError, OSError)

    def hit(self, bucket: str, rate: Rate) -> Decision:
        if time.monotonic() < self._down_until:
            return self._fallback.hit(bucket, rate)
        try:
            allowed, retry_us = self._script(
                keys=[self._prefix + bucket],
                args=[int(rate.interval_s * 1e6), rate.burst],
            )
        except self._errors as exc:
            self._down_until = time.monotonic() + self.RETRY_AFTER_FAILURE_S
            log.warning(
                "rate limiter: Redis unavailable (%s); limiting per process for %.0f s",
                type(exc).__name__,
                self.RETRY_AFTER_FAILURE_S,
            )
            return self._fallback.hit(bucket, rate)
        return Decision(bool(allowed), float(retry_us) / 1e6)

    def ping(self) -> bool:
        try:
            return bool(self._client.ping())
        except self._errors:
            return False

    def close(self) -> None:
        self._client.close()


def client_address(host: str | None) -> str:
    """The address a client's failed authentications are counted by (IPv6: its /64)."""
    if not host:
        return "unknown"
    try:
        ip = ipaddress.ip_address(host)
    except ValueError:  # not an IP (a test client, a unix socket): the name itself
        return host
    if isinstance(ip, ipaddress.IPv6Address):
        if ip.ipv4_mapped is not None:
            return str(ip.ipv4_mapped)
        return str(ipaddress.ip_network(f"{ip}/{IPV6_PREFIX}", strict=False))
    return str(ip)


class LockedOut:
    """Addresses this process was told are out of failures, with when they may try again
    (monotonic): a bounded map, so a flood of addresses only forgets the oldest."""

    def __init__(self, max_items: int = 100_000) -> None:
        self._until: OrderedDict[str, float] = OrderedDict()
        self._lock = threading.Lock()
        self._max = max_items

    def lock(self, address: str, for_s: float) -> None:
        with self._lock:
            self._until[address] = time.monotonic() + for_s
            self._until.move_to_end(address)
            while len(self._until) > self._max:
                self._until.popitem(last=False)

    def remaining_s(self, address: str) -> float:
        with self._lock:
            until = self._until.get(address)
            if until is None:
                return 0.0
            left = until - time.monotonic()
            if left <= 0:
                del self._until[address]
            return max(0.0, left)


class RateLimiter:
    """The app's limiter: rates per scope and the backend that keeps the buckets."""

    def __init__(self, settings: Settings) -> None:
        self.enabled = settings.rate_limit_enabled
        self.rates: dict[str, Rate | None] = {}
        for scope in ("locate", "survey", "admin", UNAUTHENTICATED, PUBLIC):
            per_s = float(getattr(settings, f"rate_{scope}_per_s"))
            burst = int(getattr(settings, f"rate_{scope}_burst"))
            self.rates[scope] = Rate(per_s, burst) if per_s > 0 else None
        per_client = settings.rate_per_client_per_s
        self.per_client = (
            Rate(per_client, settings.rate_per_client_burst) if per_client > 0 else None
        )
        self.memory = MemoryBackend()
        self.redis: RedisBackend | None = None
        if settings.redis_url:
            self.redis = RedisBackend(
                settings.redis_url, settings.redis_prefix, settings.redis_timeout_s, self.memory
            )
        self.backend: Backend = self.redis or self.memory
        self.locked_out = LockedOut()

    def check(self, scope: str, key_id: str) -> Decision:
        rate = self.rates.get(scope)
        if not self.enabled or rate is None:
            return Decision(True)
        return self.backend.hit(f"{scope}:{key_id}", rate)

    def check_client(self, scope: str, key_id: str, address: str) -> Decision:
        """The bucket of one client address within a key's scope (allowed when disabled)."""
        if not self.enabled or self.per_client is None or self.rates.get(scope) is None:
            return Decision(True)
        return self.backend.hit(f"{scope}:{key_id}@{address}", self.per_client)

    def close(self) -> None:
        if self.redis is not None:
            self.redis.close()


def _retry_s(seconds: float) -> int:
    return max(1, math.ceil(seconds))


def _rate_limited(scope: str, retry: int, reason: str) -> RateLimited:
    from server.observability.metrics import RATE_LIMITED

    RATE_LIMITED.labels(scope=scope).inc()
    return RateLimited(
        f"{reason}; retry in {retry} s.", headers={"Retry-After": str(retry)}, retry_after_s=retry
    )


def enforce(limiter: RateLimiter | None, scope: str, key_id: str, address: str) -> None:
    """Raise 429 with ``Retry-After`` when the client ``address`` has used up its bucket
    within the key, or the key its scope's bucket (the client's is spent first)."""
    if limiter is None:
        return
    decision = limiter.check_client(scope, key_id, address)
    if not decision.allowed:
        reason = f"This address's share of this key's '{scope}' rate limit is used up"
        raise _rate_limited(scope, _retry_s(decision.retry_after_s), reason)
    decision = limiter.check(scope, key_id)
    if not decision.allowed:
        reason = f"This key's '{scope}' rate limit is used up"
        raise _rate_limited(scope, _retry_s(decision.retry_after_s), reason)


def enforce_public(limiter: RateLimiter | None, address: str) -> None:
    """Raise 429 with ``Retry-After`` when ``address`` has used up its bucket for the routes
    that need no key."""
    if limiter is None:
        return
    decision = limiter.check(PUBLIC, address)
    if not decision.allowed:
        reason = "This address's rate limit for routes without a key is used up"
        raise _rate_limited(PUBLIC, _retry_s(decision.retry_after_s), reason)


_LOCKED_OUT = "Too many failed authentications from this address"


def lockout_remaining_s(limiter: RateLimiter | None, address: str) -> float:
    """Seconds ``address`` stays locked out for its failed authentications (0: it is not)."""
    return 0.0 if limiter is None else limiter.locked_out.remaining_s(address)


def refuse_locked_out(remaining_s: float) -> None:
    """Raise 429 for a lockout with ``remaining_s`` left, before any key it sends is checked."""
    if remaining_s > 0:
        raise _rate_limited(UNAUTHENTICATED, _retry_s(remaining_s), _LOCKED_OUT)


def charge_failed_authentication(limiter: RateLimiter | None, address: str) -> None:
    """Spend one of ``address``'s failures; with none left, lock it out for the Retry-After
    it is answered (429)."""
    if limiter is None:
        return
    decision = limiter.check(UNAUTHENTICATED, address)
    if not decision.allowed:
        retry = _retry_s(decision.retry_after_s)
        limiter.locked_out.lock(address, retry)
        raise _rate_limited(UNAUTHENTICATED, retry, _LOCKED_OUT)
