"""Service settings, read from the environment with the prefix ``ONELAMP_`` (and from a
``.env`` file in the working directory; the environment wins)."""

from __future__ import annotations

import difflib
import os
from collections.abc import Iterable, Mapping
from functools import cached_property
from pathlib import Path
from typing import Literal

from pydantic import Field, SecretStr
from pydantic_settings import BaseSettings, SettingsConfigDict

ENV_PREFIX = "ONELAMP_"
# ONELAMP_ variables that are not service settings: the client's and the test suite's.
OTHER_VARIABLES = frozenset(
    {
        "ONELAMP_URL",
        "ONELAMP_API_KEY",
        "ONELAMP_TEST_DATA_DIR",
        "ONELAMP_TEST_POSTGRES_URL",
        "ONELAMP_TEST_REDIS_URL",
        "ONELAMP_FUZZ_EXAMPLES",
        "ONELAMP_LOCATE_EXAMPLES",
    }
)


class Settings(BaseSettings):
    """Everything the service can be configured with; defaults run it on SQLite, no set-up."""

    model_config = SettingsConfigDict(
        env_prefix=ENV_PREFIX, extra="ignore", env_file=".env", env_file_encoding="utf-8"
    )

    data_dir: Path = Path("data")
    database_url: str | None = Field(
        default=None, description="SQLAlchemy URL; default is an SQLite file under data_dir."
    )
    admin_key: SecretStr | None = Field(
        default=None, description="Bootstrap admin API key (scope admin), never stored."
    )
    seed_demo: bool = True
    device_id_key: SecretStr | None = Field(
        default=None,
        description="Keys the fix log's device pseudonyms (HMAC); default: generated once in "
        "data_dir. Replicas sharing a database must share it.",
    )
    # Whether `onelamp serve` prints a key it has just generated (it always says where the key
    # is kept). The image sets it false: a container's stdout ends up in log collectors.
    print_admin_key: bool = True

    # Request bounds (docs/api.md#request-bounds): bodies, observations, imports.
    max_json_bytes: int = 1_000_000
    max_import_bytes: int = 5_000_000
    max_import_rows: int = 5_000
    max_observations: int = 16
    # Frame uploads: bytes, pixels and JPEG scans (all checked from the header and markers
    # before any decoding; each scan of a progressive JPEG is a pass over the image).
    max_image_bytes: int = 40_000_000
    max_image_pixels: int = 64_000_000
    max_jpeg_scans: int = Field(default=16, ge=1)
    # A level's floor-plan image (stored in the database, read by every installer's console).
    max_floor_plan_bytes: int = 10_000_000
    max_floor_plan_pixels: int = 40_000_000
    # Evaluation reports published by `onelamp eval --publish` (docs/api.md#evaluation-reports):
    # one report's stored bytes (its results included), and how many a building keeps.
    max_report_bytes: int = 20_000_000
    max_reports_per_building: int = Field(default=50, ge=1)
    max_list_limit: int = 1000
    # Camera intrinsics from a checkerboard: images per upload and the upload's bytes.
    max_calibration_images: int = 40
    max_calibration_bytes: int = 160_000_000
    # Upload bodies a worker parses in memory at once (server/api/uploads.py); past it, or
    # without a Content-Length, a body's files are spooled to temporary files. 0: always.
    max_upload_memory_bytes: int = Field(default=200_000_000, ge=0)

    # Lamp identification from a decoded PWM signal: relative frequency and absolute duty
    # tolerances. A measurement inside the tolerance of two lamps is ambiguous (409).
    pwm_frequency_tolerance_rel: float = 0.03
    pwm_duty_tolerance: float = 0.1

    # Native threads per worker process (server/native.py): a worker's parallelism is its
    # requests, and an idle OpenBLAS worker spin-waits on a core the next request needs.
    opencv_threads: int = Field(default=1, ge=1)
    blas_threads: int = Field(default=1, ge=1)

    log_level: str = "info"

    # Browser clients: origins allowed by CORS, comma-separated ("*" for any); empty (the
    # default) sends no CORS headers, so browsers keep other sites' pages out.
    cors_origins: str = ""

    # --- Reliability, security and observability (README "Operations") -------------------
    # Logs (request id, route, status, latency): "json", one object per line; "text" for
    # humans; "auto" is text when stderr is a terminal and JSON when it is a pipe or a file.
    log_format: Literal["auto", "json", "text"] = "auto"
    access_log: bool = True
    # Prometheus metrics at /metrics (multiprocess mode when PROMETHEUS_MULTIPROC_DIR is set).
    metrics_enabled: bool = True
    # Per-key rate limits per route scope: a token bucket of `burst` refilled at `per_s`
    # requests per second; 0 disables a scope's limit. Shared across workers through Redis
    # when redis_url is set, else held per process.
    rate_limit_enabled: bool = True
    rate_locate_per_s: float = Field(default=200.0, ge=0)
    rate_locate_burst: int = Field(default=400, ge=1)
    rate_survey_per_s: float = Field(default=20.0, ge=0)
    rate_survey_burst: int = Field(default=100, ge=1)
    rate_admin_per_s: float = Field(default=10.0, ge=0)
    rate_admin_burst: int = Field(default=50, ge=1)
    # Within a key, each client address (IPv6: its /64) has its own bucket too, spent first:
    # every copy of an app shares one locate key, and one client that extracted it must not
    # empty the key's bucket for every phone. 0 disables it.
    rate_per_client_per_s: float = Field(default=50.0, ge=0)
    rate_per_client_burst: int = Field(default=200, ge=1)
    # Failed authentication (no key, a wrong or revoked key) per client address: a bucket of
    # `burst` failures refilled at `per_s`. Once it is empty the address is answered 429,
    # whatever key it sends, until it has refilled a little. Keys never spend it, so only a
    # client that keeps failing meets it; 0 disables it.
    rate_unauthenticated_per_s: float = Field(default=5.0, ge=0)
    rate_unauthenticated_burst: int = Field(default=100, ge=1)
    # Routes that need no key (health, readiness, metrics) per client address: cheap, but
    # readiness asks the database and metrics reads every worker's files. Generous enough for
    # load balancers and scrapers behind one address; 0 disables it.
    rate_public_per_s: float = Field(default=20.0, ge=0)
    rate_public_burst: int = Field(default=100, ge=1)
    redis_url: str | None = Field(default=None, description="e.g. redis://127.0.0.1:6379/0")
    redis_prefix: str = "onelamp:"
    redis_timeout_s: float = 0.25
    # CPU-heavy routes: requests in flight per worker and pool, past which the worker answers
    # 503 with Retry-After instead of queueing. Pools: "locate" (features), "frame", and
    # "calibration" (the survey uploads that decode frames: references, intrinsics, row time).
    cpu_concurrency: dict[str, int] = Field(
        default_factory=lambda: {"locate": 4, "frame": 2, "calibration": 1}
    )
    cpu_queue_wait_s: float = Field(default=0.05, ge=0)
    overload_retry_after_s: int = Field(default=1, ge=1)
    # Every request in flight in one worker (0: unbounded). A request takes its slot once its
    # body has arrived; past the bound it waits in turn, then 503 with Retry-After. From that
    # moment it may spend request_queue_wait_s in queues in all (this one and its CPU pool's,
    # which waits at least cpu_queue_wait_s): a burst becomes 200s a little later.
    max_requests_in_flight: int = Field(default=128, ge=0)
    request_queue_wait_s: float = Field(default=2.0, ge=0)
    # Slow clients: the headers must arrive within header_timeout_s of the connection (or of
    # the previous response); a body within body_timeout_s plus its length at
    # body_min_bytes_per_s. Past either, 408 and the connection is closed.
    header_timeout_s: float = Field(default=10.0, gt=0)
    body_timeout_s: float = Field(default=10.0, gt=0)
    body_min_bytes_per_s: int = Field(default=50_000, ge=1)
    # Liveness: /healthz answers 503 once every request slot has been held this long with
    # none released (the worker cannot serve; let the supervisor restart it).
    liveness_stall_s: float = Field(default=30.0, gt=0)
    # Database outages: how long a worker keeps answering locate requests from what it last
    # validated (lamp snapshot, camera profile, API key); flagged "stale-lamp-db".
    db_outage_grace_s: float = Field(default=60.0, ge=0)
    # A database that hangs (a partition, a stopped server) must look like one that is down:
    # connecting (libpq's minimum is 2 s), each round trip (client side, also for a server
    # that accepts packets and never answers), a statement (server side), and waiting for a
    # pooled connection are bounded; after a timeout the worker stops trying for
    # db_down_hold_s, so one request meets at most one timeout. PostgreSQL only.
    db_connect_timeout_s: int = Field(default=2, ge=1)
    db_statement_timeout_s: float = Field(default=2.0, gt=0)
    db_io_timeout_s: float = Field(default=2.5, gt=0)
    db_pool_timeout_s: float = Field(default=1.0, gt=0)
    db_down_hold_s: float = Field(default=1.0, ge=0)
    # Idempotency-Key on POSTs: how long a stored response is replayed, and how long an
    # in-flight reservation blocks a retry before it counts as abandoned.
    idempotency_retention_s: int = Field(default=86_400, ge=60)
    idempotency_lease_s: int = Field(default=120, ge=1)
    # Fix log (opt-in per building): the default retention of a building that opts in.
    fix_log_default_retention_days: int = Field(default=30, ge=1, le=3650)
    # Fixes answered from the cache during a database outage, held per worker until the
    # database answers again and then logged; past this many they are counted as lost.
    fix_log_backlog: int = Field(default=1000, ge=0)
    # Tracks (/v1/tracks): a track no epoch has reached for this long is gone (404) and purged.
    track_idle_expiry_s: int = Field(default=3600, ge=60, le=30 * 86_400)
    # Audit log of admin and survey writes: rows older than this are never listed and are
    # purged as new rows arrive (the fix log's rule).
    audit_retention_days: int = Field(default=365, ge=1, le=3650)

    @cached_property
    def resolved_database_url(self) -> str:
        if self.database_url:
            return self.database_url
        return f"sqlite:///{(self.data_dir / 'onelamp.sqlite3').resolve()}"

    @property
    def is_sqlite(self) -> bool:
        return self.resolved_database_url.startswith("sqlite")

    @property
    def cors_origin_list(self) -> list[str]:
        return [o.strip() for o in self.cors_origins.split(",") if o.strip()]


def known_variables() -> frozenset[str]:
    """Every ``ONELAMP_`` variable something in the project reads."""
    fields = {ENV_PREFIX + name.upper() for name in Settings.model_fields}
    return frozenset(fields) | OTHER_VARIABLES


def unknown_variables(names: Iterable[str]) -> list[tuple[str, str | None]]:
    """The ``ONELAMP_`` names nothing reads, each with the closest known name (or None).

    Parameters
    ----------
    names : iterable of str
        Variable names, e.g. the environment's and a ``.env`` file's.

    Returns
    -------
    list of (str, str or None)
        Sorted by name.
    """
    known = known_variables()
    out = []
    for name in sorted(set(names)):
        upper = name.upper()
        if not upper.startswith(ENV_PREFIX) or upper in known:
            continue
        # Compared without the shared prefix, which would make every pair look alike.
        suffixes = sorted(k.removeprefix(ENV_PREFIX) for k in known)
        close = difflib.get_close_matches(upper.removeprefix(ENV_PREFIX), suffixes, n=1)
        out.append((name, ENV_PREFIX + close[0] if close else None))
    return out


def environment_names(
    environ: Mapping[str, str] | None = None, env_file: str = ".env"
) -> list[str]:
    """The variable names the settings see: the environment's and the ``.env`` file's."""
    from dotenv import dotenv_values

    names = list(os.environ if environ is None else environ)
    if os.path.isfile(env_file):
        names += [n for n in dotenv_values(env_file) if n]
    return names
